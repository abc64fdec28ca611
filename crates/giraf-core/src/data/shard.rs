//! Corpus storage: safetensors shards of per-frame arrays plus a JSON manifest of per-sequence
//! metadata. Safetensors because every ecosystem reads it (burn-store, PyTorch, numpy) with no
//! code from us, and because it is a flat, mmap-able layout.
//!
//! Each shard holds consecutive sequences; sequence `s` owns frames
//! `frame_offsets[s] .. frame_offsets[s + 1]` of every per-frame tensor:
//!
//! | tensor | dtype | shape | meaning |
//! | --- | --- | --- | --- |
//! | `frame_offsets` | I64 | [S+1] | frame range of each sequence |
//! | `root_translation` | F32 | [F, 3] | pelvis world position (m) |
//! | `rotations_6d` | F32 | [F, 52, 6] | local joint rotations, 6D (first two rows, PyTorch3D) |
//! | `object_state` | F32 | [F] | primary joint value (rad or m; 0 without an object) |
//! | `effectors` | F32 | [F, 12, 3] | hand effectors, world (m) |
//! | `effectors_canonical` | F32 | [F, 12, 3] | hand effectors in the part's normalized canonical frame |
//! | `contact_bits` | U8 | [F, ceil(K/8)] | dynamic-BPS contact labels, 8 per byte, LSB first |
//! | `locomotion_mask` | U8 | [F] | 1 where the body is > 0.5 m from the object |
//! | `hand_contact` | U8 | [F, 2] | generator grasp flags [left, right] |
//! | `foot_contact` | U8 | [F, 2] | generator foot plants [left, right] |
//! | `hand_part_distance` | F32 | [F, 2] | nearest hand effector to the part surface (m; 1e3 without an object) |
//! | `world_from_part` | F32 | [F, 3, 4] | primary part transform (rows of the 3×4 affine) |
//! | `object_distances` | F32 | [S, K] | o_d per sequence (normalized units) |
use std::collections::HashMap;

use glam::{Affine3A, Mat3, Vec3};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use super::labels::{pack_bits, unpack_bits, FrameLabels};
use super::sequence::{Action, HandUse, MotionSequence, ObjectSpec, Provenance, Segment};
use crate::error::{Error, Result};
use crate::object::Placement;
use crate::skeleton::joints::{NUM_HAND_EFFECTORS, NUM_JOINTS};
use crate::skeleton::{matrix_from_6d, matrix_to_6d, Pose};

/// Format tag written into every shard and the manifest.
pub const SHARD_FORMAT: &str = "giraf-shard-v1";

/// Per-sequence metadata kept in the manifest (everything that is not per-frame).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SequenceEntry {
    pub id: String,
    pub split: String,
    pub shard: String,
    /// Index of the sequence within its shard.
    pub index: usize,
    pub frames: usize,
    pub fps: f32,
    pub text: String,
    pub action: Action,
    pub hands: HandUse,
    pub object: Option<ObjectSpec>,
    pub placement: Option<Placement>,
    pub segments: Vec<Segment>,
    pub provenance: Provenance,
}

/// A sequence with its labels, ready to store.
pub struct Record {
    pub sequence: MotionSequence,
    pub labels: FrameLabels,
    pub split: String,
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Serializes records into one shard.
pub fn write_shard(records: &[&Record], num_points: usize) -> Result<Vec<u8>> {
    let total: usize = records.iter().map(|r| r.sequence.num_frames()).sum();
    let kb = num_points.div_ceil(8);
    let mut offsets: Vec<i64> = vec![0];
    let (mut root, mut rot, mut state, mut eff, mut effc, mut dist, mut wfp) = (
        Vec::with_capacity(total * 3),
        Vec::with_capacity(total * NUM_JOINTS * 6),
        Vec::with_capacity(total),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    let (mut bits, mut loco, mut hand, mut foot) =
        (Vec::with_capacity(total * kb), Vec::new(), Vec::new(), Vec::new());
    let mut od = Vec::new();
    for r in records {
        let s = &r.sequence;
        let l = &r.labels;
        let n = s.num_frames();
        if l.effectors.len() != n || l.contact.len() != n {
            return Err(Error::invalid(format!(
                "sequence {:?}: labels cover {} frames, sequence has {n}",
                s.id,
                l.effectors.len()
            )));
        }
        if l.object_distances.len() != num_points {
            return Err(Error::invalid(format!(
                "sequence {:?}: o_d has {} points, the shard stores {num_points}",
                s.id,
                l.object_distances.len()
            )));
        }
        offsets.push(offsets.last().unwrap() + n as i64);
        for i in 0..n {
            let p = &s.poses[i];
            root.extend(p.root_translation.to_array());
            for m in &p.rotations {
                rot.extend(matrix_to_6d(*m));
            }
            state.push(s.object_states.get(i).copied().unwrap_or(0.0));
            for e in 0..NUM_HAND_EFFECTORS {
                eff.extend(l.effectors[i][e].to_array());
                effc.extend(l.effectors_canonical[i][e].to_array());
            }
            bits.extend(pack_bits(&l.contact[i]));
            loco.push(l.locomotion[i] as u8);
            hand.extend(s.hand_contact[i].map(|b| b as u8));
            foot.extend(s.foot_contact[i].map(|b| b as u8));
            dist.extend(l.hand_part_distance[i].map(|d| d.min(1e3)));
            let m = Mat3::from(l.world_from_part[i].matrix3);
            let t = l.world_from_part[i].translation;
            for row in 0..3 {
                let r = m.row(row);
                wfp.extend([r.x, r.y, r.z, t[row]]);
            }
        }
        od.extend(&l.object_distances);
    }
    let s = records.len();
    let off_bytes: Vec<u8> = offsets.iter().flat_map(|x| x.to_le_bytes()).collect();
    let owned: Vec<(&str, Dtype, Vec<usize>, Vec<u8>)> = vec![
        ("frame_offsets", Dtype::I64, vec![s + 1], off_bytes),
        ("root_translation", Dtype::F32, vec![total, 3], f32_bytes(&root)),
        ("rotations_6d", Dtype::F32, vec![total, NUM_JOINTS, 6], f32_bytes(&rot)),
        ("object_state", Dtype::F32, vec![total], f32_bytes(&state)),
        ("effectors", Dtype::F32, vec![total, NUM_HAND_EFFECTORS, 3], f32_bytes(&eff)),
        ("effectors_canonical", Dtype::F32, vec![total, NUM_HAND_EFFECTORS, 3], f32_bytes(&effc)),
        ("contact_bits", Dtype::U8, vec![total, kb], bits),
        ("locomotion_mask", Dtype::U8, vec![total], loco),
        ("hand_contact", Dtype::U8, vec![total, 2], hand),
        ("foot_contact", Dtype::U8, vec![total, 2], foot),
        ("hand_part_distance", Dtype::F32, vec![total, 2], f32_bytes(&dist)),
        ("world_from_part", Dtype::F32, vec![total, 3, 4], f32_bytes(&wfp)),
        ("object_distances", Dtype::F32, vec![s, num_points], f32_bytes(&od)),
    ];
    let views = owned
        .iter()
        .map(|(name, dt, shape, data)| {
            Ok((
                name.to_string(),
                TensorView::new(*dt, shape.clone(), data)
                    .map_err(|e| Error::invalid(format!("shard tensor {name}: {e}")))?,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    // One metadata entry only: safetensors writes the metadata map in hash order, and the
    // shard bytes must not depend on it (K is read back from `object_distances`' shape).
    let mut info = HashMap::new();
    info.insert("format".to_string(), SHARD_FORMAT.to_string());
    safetensors::serialize(views, Some(info))
        .map_err(|e| Error::invalid(format!("serializing shard: {e}")))
}

/// The per-frame arrays of one stored sequence.
#[derive(Clone, Debug)]
pub struct StoredFrames {
    pub poses: Vec<Pose>,
    pub object_states: Vec<f32>,
    pub hand_contact: Vec<[bool; 2]>,
    pub foot_contact: Vec<[bool; 2]>,
    pub labels: FrameLabels,
}

/// A parsed shard.
pub struct Shard<'a> {
    tensors: SafeTensors<'a>,
    name: String,
    pub offsets: Vec<usize>,
    pub num_points: usize,
}

impl<'a> Shard<'a> {
    pub fn parse(bytes: &'a [u8], name: &str) -> Result<Self> {
        let bad = |m: String| Error::invalid(format!("shard {name}: {m}"));
        let (_, meta) = SafeTensors::read_metadata(bytes)
            .map_err(|e| bad(format!("not a safetensors file ({e})")))?;
        let info = meta.metadata().clone().unwrap_or_default();
        if info.get("format").map(String::as_str) != Some(SHARD_FORMAT) {
            return Err(bad(format!(
                "format tag {:?}, expected {SHARD_FORMAT:?}",
                info.get("format")
            )));
        }
        let tensors = SafeTensors::deserialize(bytes).map_err(|e| bad(format!("{e}")))?;
        let num_points = match tensors.tensor("object_distances").map(|t| t.shape().to_vec()) {
            Ok(shape) if shape.len() == 2 => shape[1],
            _ => return Err(bad("object_distances must be a [S, K] tensor".into())),
        };
        let mut shard = Self { tensors, name: name.to_string(), offsets: Vec::new(), num_points };
        let off = shard.tensor("frame_offsets", Dtype::I64, None)?;
        let offsets: Vec<i64> =
            off.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap())).collect();
        if offsets.first() != Some(&0) || offsets.windows(2).any(|w| w[1] < w[0]) {
            return Err(bad("frame_offsets must start at 0 and not decrease".into()));
        }
        shard.offsets = offsets.iter().map(|&o| o as usize).collect();
        let total = *shard.offsets.last().unwrap();
        let kb = num_points.div_ceil(8);
        for (t, dt, per) in [
            ("root_translation", Dtype::F32, 3),
            ("rotations_6d", Dtype::F32, NUM_JOINTS * 6),
            ("object_state", Dtype::F32, 1),
            ("effectors", Dtype::F32, 36),
            ("effectors_canonical", Dtype::F32, 36),
            ("contact_bits", Dtype::U8, kb),
            ("locomotion_mask", Dtype::U8, 1),
            ("hand_contact", Dtype::U8, 2),
            ("foot_contact", Dtype::U8, 2),
            ("hand_part_distance", Dtype::F32, 2),
            ("world_from_part", Dtype::F32, 12),
        ] {
            // The offsets come from the file: a total past any tensor's size must be an
            // error, not an overflow (found by the fuzzer).
            let elements = total.checked_mul(per).ok_or_else(|| {
                bad(format!("frame_offsets end at {total} frames, more than {t} can hold"))
            })?;
            shard.tensor(t, dt, Some(elements))?;
        }
        let distances = (shard.offsets.len() - 1)
            .checked_mul(num_points)
            .ok_or_else(|| bad(format!("{num_points} basis points is too many")))?;
        shard.tensor("object_distances", Dtype::F32, Some(distances))?;
        Ok(shard)
    }

    pub fn num_sequences(&self) -> usize {
        self.offsets.len() - 1
    }

    fn tensor(&self, name: &str, dtype: Dtype, elements: Option<usize>) -> Result<&'a [u8]> {
        let t = self
            .tensors
            .tensor(name)
            .map_err(|e| Error::invalid(format!("shard {}: tensor {name}: {e}", self.name)))?;
        if t.dtype() != dtype {
            return Err(Error::invalid(format!(
                "shard {}: tensor {name} has dtype {:?}, expected {dtype:?}",
                self.name,
                t.dtype()
            )));
        }
        if let Some(n) = elements {
            let got =
                t.shape().iter().try_fold(1usize, |a, &d| a.checked_mul(d)).unwrap_or(usize::MAX);
            if got != n {
                return Err(Error::invalid(format!(
                    "shard {}: tensor {name} has {got} elements ({:?}), expected {n}",
                    self.name,
                    t.shape()
                )));
            }
        }
        Ok(t.data())
    }

    fn floats(&self, name: &str, range: std::ops::Range<usize>, per: usize) -> Result<Vec<f32>> {
        let d = self.tensor(name, Dtype::F32, None)?;
        let v: Vec<f32> = d[range.start * per * 4..range.end * per * 4]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::invalid(format!(
                "shard {}: tensor {name} has a non-finite value at element {}",
                self.name,
                range.start * per + i
            )));
        }
        Ok(v)
    }

    fn bytes(&self, name: &str, range: std::ops::Range<usize>, per: usize) -> Result<&'a [u8]> {
        let d = self.tensor(name, Dtype::U8, None)?;
        Ok(&d[range.start * per..range.end * per])
    }

    /// Frames of sequence `s`.
    pub fn frames(&self, s: usize) -> Result<StoredFrames> {
        if s >= self.num_sequences() {
            return Err(Error::invalid(format!(
                "shard {}: no sequence {s} (has {})",
                self.name,
                self.num_sequences()
            )));
        }
        let r = self.offsets[s]..self.offsets[s + 1];
        let n = r.len();
        let root = self.floats("root_translation", r.clone(), 3)?;
        let rot = self.floats("rotations_6d", r.clone(), NUM_JOINTS * 6)?;
        let state = self.floats("object_state", r.clone(), 1)?;
        let eff = self.floats("effectors", r.clone(), 36)?;
        let effc = self.floats("effectors_canonical", r.clone(), 36)?;
        let dist = self.floats("hand_part_distance", r.clone(), 2)?;
        let wfp = self.floats("world_from_part", r.clone(), 12)?;
        let kb = self.num_points.div_ceil(8);
        let bits = self.bytes("contact_bits", r.clone(), kb)?;
        let loco = self.bytes("locomotion_mask", r.clone(), 1)?;
        let hand = self.bytes("hand_contact", r.clone(), 2)?;
        let foot = self.bytes("foot_contact", r.clone(), 2)?;
        let od = self.floats("object_distances", s..s + 1, self.num_points)?;
        let v3 = |v: &[f32], i: usize| Vec3::new(v[i * 3], v[i * 3 + 1], v[i * 3 + 2]);
        let poses = (0..n)
            .map(|i| Pose {
                root_translation: v3(&root, i),
                rotations: (0..NUM_JOINTS)
                    .map(|jt| {
                        matrix_from_6d(rot[(i * NUM_JOINTS + jt) * 6..][..6].try_into().unwrap())
                    })
                    .collect(),
            })
            .collect();
        let labels = FrameLabels {
            effectors: (0..n).map(|i| std::array::from_fn(|e| v3(&eff, i * 12 + e))).collect(),
            effectors_canonical: (0..n)
                .map(|i| std::array::from_fn(|e| v3(&effc, i * 12 + e)))
                .collect(),
            contact: (0..n)
                .map(|i| unpack_bits(&bits[i * kb..(i + 1) * kb], self.num_points))
                .collect(),
            locomotion: loco.iter().map(|&b| b == 1).collect(),
            hand_part_distance: (0..n).map(|i| [dist[i * 2], dist[i * 2 + 1]]).collect(),
            world_from_part: (0..n)
                .map(|i| {
                    let w = &wfp[i * 12..(i + 1) * 12];
                    Affine3A::from_mat3_translation(
                        Mat3::from_cols_array(&[
                            w[0], w[4], w[8], w[1], w[5], w[9], w[2], w[6], w[10],
                        ]),
                        Vec3::new(w[3], w[7], w[11]),
                    )
                })
                .collect(),
            object_distances: od,
        };
        Ok(StoredFrames {
            poses,
            object_states: state,
            hand_contact: (0..n).map(|i| [hand[i * 2] == 1, hand[i * 2 + 1] == 1]).collect(),
            foot_contact: (0..n).map(|i| [foot[i * 2] == 1, foot[i * 2 + 1] == 1]).collect(),
            labels,
        })
    }
}

/// Rebuilds a sequence from its manifest entry and stored frames.
pub fn sequence_from(entry: &SequenceEntry, frames: StoredFrames) -> Result<MotionSequence> {
    let object = match (&entry.object, entry.placement) {
        (Some(o), Some(p)) => Some((o.clone(), p)),
        (None, _) => None,
        (Some(_), None) => {
            return Err(Error::invalid(format!(
                "manifest entry {:?}: object without placement",
                entry.id
            )))
        }
    };
    let has_object = object.is_some();
    let seq = MotionSequence {
        id: entry.id.clone(),
        fps: entry.fps,
        poses: frames.poses,
        object,
        object_states: if has_object { frames.object_states } else { Vec::new() },
        text: entry.text.clone(),
        action: entry.action,
        hands: entry.hands,
        hand_contact: frames.hand_contact,
        foot_contact: frames.foot_contact,
        segments: entry.segments.clone(),
        provenance: entry.provenance.clone(),
    };
    if seq.num_frames() != entry.frames {
        return Err(Error::invalid(format!(
            "sequence {:?}: manifest says {} frames, shard has {}",
            entry.id,
            entry.frames,
            seq.num_frames()
        )));
    }
    seq.validate()?;
    Ok(seq)
}
