//! The per-frame motion vector the denoiser generates, as named ranges (no magic slices).
//!
//! ```text
//! root_translation   3        canonical frame, metres
//! rotations_6d       52 × 6   root rotation (canonical) + local joint rotations, PyTorch3D 6D
//! effectors          12 × 3   wrist + fingertip sites, canonical frame, metres
//! object_state       1        hinge angle (rad) or drawer travel (m) of the movable part
//! locomotion         1        +1 when every joint is > 0.5 m from the object, else −1
//! hand_distances     12 × M   dynamic BPS: distance from each of M basis points to each effector
//! contacts           M        dynamic BPS contact label, +1 in contact, −1 not
//! ```
//!
//! The first five groups are the *body* channels; the last two are the *object-centric*
//! channels that FiLM stands in for on locomotion frames. M (`bps_motion_points`) is a
//! farthest-point subset of the corpus's K basis points: all K would make a frame
//! 12·1024 + 1024 wide, and the full-K field is still given once per sequence as the o_d
//! condition.
use serde::{Deserialize, Serialize};

use crate::skeleton::joints::{NUM_HAND_EFFECTORS, NUM_JOINTS};

/// One named group of channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channels {
    pub offset: usize,
    pub len: usize,
}

impl Channels {
    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.len
    }
    pub fn end(&self) -> usize {
        self.offset + self.len
    }
}

/// The group names, in storage order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Group {
    RootTranslation,
    Rotations6d,
    Effectors,
    ObjectState,
    Locomotion,
    HandDistances,
    Contacts,
}

impl Group {
    pub const ALL: [Group; 7] = [
        Group::RootTranslation,
        Group::Rotations6d,
        Group::Effectors,
        Group::ObjectState,
        Group::Locomotion,
        Group::HandDistances,
        Group::Contacts,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Group::RootTranslation => "root_translation",
            Group::Rotations6d => "rotations_6d",
            Group::Effectors => "effectors",
            Group::ObjectState => "object_state",
            Group::Locomotion => "locomotion",
            Group::HandDistances => "hand_distances",
            Group::Contacts => "contacts",
        }
    }

    /// Object-centric groups have no target on locomotion frames.
    pub fn is_object_centric(self) -> bool {
        matches!(self, Group::HandDistances | Group::Contacts)
    }

    /// Groups whose frame-to-frame change is motion (the velocity loss): the body's pose and
    /// the object's state, not the flags or the derived distances.
    pub fn is_kinematic(self) -> bool {
        matches!(
            self,
            Group::RootTranslation | Group::Rotations6d | Group::Effectors | Group::ObjectState
        )
    }
}

/// The motion layout for a given number of per-frame basis points.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MotionLayout {
    pub bps_motion_points: usize,
    pub root_translation: Channels,
    pub rotations_6d: Channels,
    pub effectors: Channels,
    pub object_state: Channels,
    pub locomotion: Channels,
    pub hand_distances: Channels,
    pub contacts: Channels,
}

impl MotionLayout {
    pub fn new(bps_motion_points: usize) -> Self {
        let mut off = 0;
        let mut next = |len: usize| {
            let c = Channels { offset: off, len };
            off += len;
            c
        };
        Self {
            bps_motion_points,
            root_translation: next(3),
            rotations_6d: next(NUM_JOINTS * 6),
            effectors: next(NUM_HAND_EFFECTORS * 3),
            object_state: next(1),
            locomotion: next(1),
            hand_distances: next(NUM_HAND_EFFECTORS * bps_motion_points),
            contacts: next(bps_motion_points),
        }
    }

    /// Width of the pose: root translation, 6D rotations and effectors, the first channels.
    pub fn pose_channels(&self) -> usize {
        let end = self.group(Group::Effectors).end();
        debug_assert_eq!(self.group(Group::RootTranslation).offset, 0);
        end
    }

    pub fn group(&self, g: Group) -> Channels {
        match g {
            Group::RootTranslation => self.root_translation,
            Group::Rotations6d => self.rotations_6d,
            Group::Effectors => self.effectors,
            Group::ObjectState => self.object_state,
            Group::Locomotion => self.locomotion,
            Group::HandDistances => self.hand_distances,
            Group::Contacts => self.contacts,
        }
    }

    /// Total channels per frame.
    pub fn width(&self) -> usize {
        self.contacts.end()
    }

    /// Channels `0..body_width()` are the body groups, the rest object-centric.
    pub fn body_width(&self) -> usize {
        self.locomotion.end()
    }

    pub fn object_width(&self) -> usize {
        self.width() - self.body_width()
    }

    /// Index of the distance between basis point `m` (of the M subset) and effector `e`.
    pub fn hand_distance_channel(&self, effector: usize, m: usize) -> usize {
        self.hand_distances.offset + effector * self.bps_motion_points + m
    }

    /// `(name, offset, len)` rows, for the config and docs.
    pub fn describe(&self) -> Vec<(String, usize, usize)> {
        Group::ALL
            .iter()
            .map(|g| (g.name().to_string(), self.group(*g).offset, self.group(*g).len))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_tile_the_frame_without_gaps() {
        let l = MotionLayout::new(32);
        let mut off = 0;
        for g in Group::ALL {
            assert_eq!(l.group(g).offset, off, "{}", g.name());
            off += l.group(g).len;
        }
        assert_eq!(off, l.width());
        assert_eq!(l.width(), 3 + 312 + 36 + 1 + 1 + 12 * 32 + 32);
        assert_eq!(l.body_width(), 353);
        // Groups before the object-centric ones are the body; the body starts with the
        // corpus statistics' layout (data::stats::feature_layout) so those rows line up.
        for f in crate::data::stats::feature_layout() {
            let g = Group::ALL.iter().find(|g| g.name() == f.name).unwrap();
            assert_eq!((l.group(*g).offset, l.group(*g).len), (f.offset, f.len));
            assert!(!g.is_object_centric());
        }
        assert_eq!(l.hand_distance_channel(1, 0), l.hand_distances.offset + 32);
    }
}
