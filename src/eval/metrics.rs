//! The metric maths of the paper's evaluation, as pure functions on plain arrays so
//! the evaluator, the baselines and the tests can call them without a model. Units follow the
//! crate: positions and distances come in metres and are reported in centimetres. The exact
//! definitions, thresholds and zero-denominator conventions are in docs/metrics.md.
//!
//! - reconstruction against the paired ground truth: [`mpjpe_cm`], [`mpvpe_cm`],
//!   [`hand_error_cm`], [`object_error_cm`];
//! - contact, following CHOIS: [`contact_labels`], [`contact_counts`] ([`ContactCounts`]:
//!   precision, recall, accuracy, F1), [`contact_distance_cm`];
//! - penetration: [`penetration`] aggregates per-frame depths exactly as
//!   [`physical::measure`](super::physical::measure) does, which computes those depths with exact
//!   geometry (`Penetration::from(&PhysicalReport)` wraps its report);
//! - over evaluator embeddings, following Guo et al. 2022: [`r_precision`],
//!   [`multimodal_distance`] (reported as the T2M score), [`fid`], [`diversity`]; FID's matrix
//!   square roots use [`symmetric_eigen`] (nalgebra's, f64).
use glam::Vec3;
use serde::Serialize;

use super::physical::{PhysicalReport, PENETRATION_THRESHOLD_M};
use crate::error::{Error, Result};
use crate::object::{ArticulatedObject, ObjectState};
use crate::rng::SplitMix64;
use crate::skeleton::joints::{LEFT_WRIST, NUM_BODY_JOINTS, NUM_JOINTS, RIGHT_WRIST};

const CM_PER_M: f64 = 100.0;

/// A hand and the part are in contact when the hand's nearest effector is closer than this to
/// the part's surface (CHOIS's 5 cm; strict `<` as in CHOIS).
pub const CONTACT_THRESHOLD_M: f32 = 0.05;
/// Guo et al.'s R-precision batch: each text is ranked against 32 motions.
pub const R_PRECISION_BATCH: usize = 32;
/// R-precision is reported at top-1, top-2 and top-3.
pub const R_PRECISION_TOP_K: usize = 3;
/// Guo et al.'s diversity: mean distance over 300 random pairs.
pub const DIVERSITY_PAIRS: usize = 300;
/// Each part triangle is split into this² equal sub-triangles whose centroids sample the surface
/// for [`object_error_cm`] (exact for displacements linear over a sub-triangle, such as a flat
/// door's distance to its hinge; 16 points per triangle keep it cheap).
pub const OBJECT_QUADRATURE_LEVEL: usize = 4;

/// Number of hand joints: both wrists and the 30 finger joints.
pub const NUM_HAND_JOINTS: usize = 2 + NUM_JOINTS - NUM_BODY_JOINTS;

/// GIRAF indices of the hand joints [`hand_error_cm`] measures: left wrist, right wrist, then the
/// 30 finger joints (fingertip sites are not joints and are not included).
pub const HAND_JOINTS: [usize; NUM_HAND_JOINTS] = {
    let mut idx = [0usize; NUM_HAND_JOINTS];
    idx[0] = LEFT_WRIST;
    idx[1] = RIGHT_WRIST;
    let mut i = 2;
    while i < NUM_HAND_JOINTS {
        idx[i] = NUM_BODY_JOINTS + i - 2;
        i += 1;
    }
    idx
};

// ---------------------------------------------------------------- reconstruction

/// Checks paired per-frame point sets: same non-zero frame count, same non-zero point count in
/// every frame on both sides, all finite. `what` names the metric in the error.
fn check_paired_points<F: AsRef<[Vec3]>>(pred: &[F], gt: &[F], what: &str) -> Result<()> {
    if pred.is_empty() || pred.len() != gt.len() {
        return Err(Error::invalid(format!(
            "{what}: {} predicted frames vs {} ground-truth frames (need the same, > 0)",
            pred.len(),
            gt.len()
        )));
    }
    for (t, (p, g)) in pred.iter().zip(gt).enumerate() {
        let (p, g) = (p.as_ref(), g.as_ref());
        if p.is_empty() || p.len() != g.len() {
            return Err(Error::invalid(format!(
                "{what}: frame {t} has {} predicted vs {} ground-truth points (need the same, > 0)",
                p.len(),
                g.len()
            )));
        }
        if let Some(j) = p.iter().zip(g).position(|(a, b)| !a.is_finite() || !b.is_finite()) {
            return Err(Error::invalid(format!(
                "{what}: frame {t} point {j} is not finite (predicted {}, ground truth {})",
                p[j], g[j]
            )));
        }
    }
    Ok(())
}

/// Mean Euclidean distance over frames × points, cm.
fn mean_point_error_cm<F: AsRef<[Vec3]>>(pred: &[F], gt: &[F], what: &str) -> Result<f32> {
    check_paired_points(pred, gt, what)?;
    let (mut sum, mut n) = (0.0f64, 0usize);
    for (p, g) in pred.iter().zip(gt) {
        for (a, b) in p.as_ref().iter().zip(g.as_ref()) {
            sum += a.distance(*b) as f64;
            n += 1;
        }
    }
    Ok((sum / n as f64 * CM_PER_M) as f32)
}

/// MPJPE: mean over frames × joints of the Euclidean distance between predicted and ground-truth
/// *global* joint positions (no root or Procrustes alignment: the task fixes the world frame),
/// in cm. Inputs are per-frame joint positions in metres, e.g. `forward_kinematics(..).positions()`.
pub fn mpjpe_cm<F: AsRef<[Vec3]>>(pred: &[F], gt: &[F]) -> Result<f32> {
    mean_point_error_cm(pred, gt, "MPJPE")
}

/// MPVPE: the same as [`mpjpe_cm`] over body-mesh vertices (e.g. `Body::posed_vertices`), cm.
pub fn mpvpe_cm<F: AsRef<[Vec3]>>(pred: &[F], gt: &[F]) -> Result<f32> {
    mean_point_error_cm(pred, gt, "MPVPE")
}

/// Hand error: [`mpjpe_cm`] restricted to the 32 [`HAND_JOINTS`] (both wrists and all 30 finger
/// joints), on global positions, cm. Frames must hold all [`NUM_JOINTS`] joints in GIRAF order.
pub fn hand_error_cm<F: AsRef<[Vec3]>>(pred: &[F], gt: &[F]) -> Result<f32> {
    let hands = |frames: &[F], side: &str| -> Result<Vec<Vec<Vec3>>> {
        frames
            .iter()
            .enumerate()
            .map(|(t, f)| {
                let f = f.as_ref();
                if f.len() != NUM_JOINTS {
                    return Err(Error::invalid(format!("hand error: {side} frame {t} has {} joints, need {NUM_JOINTS} in GIRAF order", f.len())));
                }
                Ok(HAND_JOINTS.iter().map(|&j| f[j]).collect())
            })
            .collect()
    };
    mean_point_error_cm(&hands(pred, "predicted")?, &hands(gt, "ground-truth")?, "hand error")
}

/// Area-weighted surface samples of a mesh: the centroids of [`OBJECT_QUADRATURE_LEVEL`]² equal
/// sub-triangles per triangle, each weighted by its area.
fn surface_quadrature(mesh: &crate::geometry::TriMesh) -> (Vec<Vec3>, Vec<f64>) {
    let n = OBJECT_QUADRATURE_LEVEL;
    let (mut points, mut weights) = (Vec::new(), Vec::new());
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let (e1, e2) = (b - a, c - a);
        let w = (e1.cross(e2).length() * 0.5) as f64 / (n * n) as f64;
        // Barycentric offsets of the upward (i + j < n) and downward (i + j < n - 1) sub-triangle
        // centroids, in units of 1/n.
        for i in 0..n {
            for j in 0..n - i {
                let up = (i as f32 + 1.0 / 3.0, j as f32 + 1.0 / 3.0);
                let down = (i + j + 1 < n).then_some((i as f32 + 2.0 / 3.0, j as f32 + 2.0 / 3.0));
                for (u, v) in std::iter::once(up).chain(down) {
                    points.push(a + e1 * (u / n as f32) + e2 * (v / n as f32));
                    weights.push(w);
                }
            }
        }
    }
    (points, weights)
}

/// Object error: per frame, the area-weighted mean over the primary part's surface of the
/// distance between where a surface point is under the predicted joint value and where it is
/// under the ground-truth value (both through the object's placement, so in world metres),
/// averaged over frames, in cm. It turns the joint-state error into one distance for every
/// joint kind: a drawer's error is `|Δs|`, a door's `2 sin(|Δθ|/2) · r̄` with `r̄` the mean
/// distance of the door's surface from the hinge axis (both times the placement scale).
/// `pred_states`/`gt_states` are per-frame joint values (radians or metres, like
/// `MotionSequence::object_states`); they are used as given, not clamped.
pub fn object_error_cm(
    object: &ArticulatedObject,
    pred_states: &[f32],
    gt_states: &[f32],
) -> Result<f32> {
    object.validate()?;
    if pred_states.is_empty() || pred_states.len() != gt_states.len() {
        return Err(Error::invalid(format!(
            "object error: {} predicted vs {} ground-truth object states (need the same, > 0)",
            pred_states.len(),
            gt_states.len()
        )));
    }
    if let Some(t) =
        pred_states.iter().zip(gt_states).position(|(p, g)| !p.is_finite() || !g.is_finite())
    {
        return Err(Error::invalid(format!(
            "object error: frame {t} state is not finite (predicted {}, ground truth {})",
            pred_states[t], gt_states[t]
        )));
    }
    let (points, weights) = surface_quadrature(&object.primary().mesh);
    let area: f64 = weights.iter().sum();
    if area <= 0.0 {
        return Err(Error::invalid(format!(
            "object error: object {:?}'s primary part has zero surface area",
            object.name
        )));
    }
    let kind = object.primary().joint.kind;
    let mut sum = 0.0f64;
    for (&p, &g) in pred_states.iter().zip(gt_states) {
        let tp =
            object.world_from_part(object.primary_part, &ObjectState::from_joint_value(kind, p));
        let tg =
            object.world_from_part(object.primary_part, &ObjectState::from_joint_value(kind, g));
        let frame: f64 = points
            .iter()
            .zip(&weights)
            .map(|(&x, &w)| tp.transform_point3(x).distance(tg.transform_point3(x)) as f64 * w)
            .sum();
        sum += frame / area;
    }
    Ok((sum / pred_states.len() as f64 * CM_PER_M) as f32)
}

// ---------------------------------------------------------------- contact

/// Which units the contact confusion counts and the contact distance average over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactUnit {
    /// Each (frame, hand) pair separately: using the wrong hand is a false positive *and* a
    /// false negative. GIRAF's default, because its prompts name the hand.
    HandFrame,
    /// Each frame, in contact when either hand is (CHOIS's own definition).
    Frame,
}

/// Per frame, [left, right]: in contact when the hand's distance to the part (metres, e.g.
/// `FrameLabels::hand_part_distance`) is `< threshold_m` (use [`CONTACT_THRESHOLD_M`]). An
/// infinite distance (no object) is no contact; NaN is an error.
pub fn contact_labels(hand_distance_m: &[[f32; 2]], threshold_m: f32) -> Result<Vec<[bool; 2]>> {
    if !(threshold_m.is_finite() && threshold_m > 0.0) {
        return Err(Error::invalid(format!(
            "contact labels: threshold {threshold_m} m must be finite and > 0"
        )));
    }
    if let Some(t) = hand_distance_m.iter().position(|d| d.iter().any(|x| x.is_nan() || *x < 0.0)) {
        return Err(Error::invalid(format!(
            "contact labels: frame {t} hand distances {:?} m are NaN or negative",
            hand_distance_m[t]
        )));
    }
    Ok(hand_distance_m.iter().map(|d| d.map(|x| x < threshold_m)).collect())
}

/// The contact confusion matrix of one sequence (or, summed with [`ContactCounts::merge`], of
/// many: pooled counts avoid the per-sequence zero-denominator conventions below).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct ContactCounts {
    pub true_positive: usize,
    pub false_positive: usize,
    pub true_negative: usize,
    pub false_negative: usize,
}

fn ratio(num: usize, den: usize) -> f32 {
    // CHOIS's convention: a zero denominator scores 0 (not NaN, which would poison means).
    if den == 0 {
        0.0
    } else {
        num as f32 / den as f32
    }
}

impl ContactCounts {
    pub fn total(&self) -> usize {
        self.true_positive + self.false_positive + self.true_negative + self.false_negative
    }
    /// TP / (TP + FP); 0 when nothing is predicted in contact.
    pub fn precision(&self) -> f32 {
        ratio(self.true_positive, self.true_positive + self.false_positive)
    }
    /// TP / (TP + FN); 0 when the ground truth has no contact.
    pub fn recall(&self) -> f32 {
        ratio(self.true_positive, self.true_positive + self.false_negative)
    }
    /// (TP + TN) / all; 0 for no units.
    pub fn accuracy(&self) -> f32 {
        ratio(self.true_positive + self.true_negative, self.total())
    }
    /// 2PR / (P + R); 0 when P + R = 0.
    pub fn f1(&self) -> f32 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
    pub fn merge(&mut self, other: &ContactCounts) {
        self.true_positive += other.true_positive;
        self.false_positive += other.false_positive;
        self.true_negative += other.true_negative;
        self.false_negative += other.false_negative;
    }
}

/// The confusion counts of predicted vs ground-truth per-frame [left, right] contacts (from
/// [`contact_labels`]), over `unit`s.
pub fn contact_counts(
    pred: &[[bool; 2]],
    gt: &[[bool; 2]],
    unit: ContactUnit,
) -> Result<ContactCounts> {
    if pred.is_empty() || pred.len() != gt.len() {
        return Err(Error::invalid(format!(
            "contact counts: {} predicted vs {} ground-truth frames (need the same, > 0)",
            pred.len(),
            gt.len()
        )));
    }
    let mut c = ContactCounts::default();
    let mut count = |p: bool, g: bool| match (p, g) {
        (true, true) => c.true_positive += 1,
        (true, false) => c.false_positive += 1,
        (false, false) => c.true_negative += 1,
        (false, true) => c.false_negative += 1,
    };
    for (p, g) in pred.iter().zip(gt) {
        match unit {
            ContactUnit::HandFrame => (0..2).for_each(|h| count(p[h], g[h])),
            ContactUnit::Frame => count(p[0] || p[1], g[0] || g[1]),
        }
    }
    Ok(c)
}

/// Contact distance (CHOIS): the mean predicted hand-to-part distance over the units where the
/// ground truth is in contact, cm. `HandFrame`: the hand's own distance on each (frame, hand)
/// the ground truth has in contact; `Frame`: the nearer hand's distance on each frame where
/// either ground-truth hand is in contact. `None` when the ground truth never touches (CHOIS
/// writes 0 there, which would read as perfect contact). Unlike
/// [`PhysicalReport::contact_distance_cm`], which needs no ground truth (frames where the part
/// moves), this one is paired with the ground truth.
pub fn contact_distance_cm(
    pred_distance_m: &[[f32; 2]],
    gt_contact: &[[bool; 2]],
    unit: ContactUnit,
) -> Result<Option<f32>> {
    if pred_distance_m.is_empty() || pred_distance_m.len() != gt_contact.len() {
        return Err(Error::invalid(format!("contact distance: {} predicted distances vs {} ground-truth contact frames (need the same, > 0)", pred_distance_m.len(), gt_contact.len())));
    }
    let mut used: Vec<f64> = Vec::new();
    for (t, (d, g)) in pred_distance_m.iter().zip(gt_contact).enumerate() {
        // (distance, which hand for the error message); `Frame` takes the nearer hand.
        let picked: Vec<(f32, &str)> = match unit {
            ContactUnit::Frame if g[0] || g[1] => vec![(
                if d.iter().any(|x| x.is_nan()) { f32::NAN } else { d[0].min(d[1]) },
                "nearer hand",
            )],
            ContactUnit::Frame => vec![],
            ContactUnit::HandFrame => (0..2)
                .filter(|&h| g[h])
                .map(|h| (d[h], ["hand 0 (left)", "hand 1 (right)"][h]))
                .collect(),
        };
        for (x, which) in picked {
            if !x.is_finite() || x < 0.0 {
                return Err(Error::invalid(format!("contact distance: frame {t} {which} distance {x} m is not a finite distance (no object?)")));
            }
            used.push(x as f64);
        }
    }
    Ok((!used.is_empty()).then(|| (used.iter().sum::<f64>() / used.len() as f64 * CM_PER_M) as f32))
}

// ---------------------------------------------------------------- penetration

/// Penetration of one clip.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Penetration {
    pub frames: usize,
    /// Mean over frames of the deepest body vertex's depth inside the object (0 when none is
    /// inside), cm.
    pub distance_cm: f32,
    /// Fraction of frames whose deepest vertex is deeper than [`PENETRATION_THRESHOLD_M`] (5 mm).
    pub frequency: f32,
}

/// Penetration distance and frequency from per-frame deepest-vertex depths (metres, ≥ 0): the
/// same aggregation as [`physical::measure`](super::physical::measure), which computes the depths
/// with exact geometry (full skinned mesh, winding number, exact surface distance to base and
/// part); this entry point exists for depths measured elsewhere (e.g. an SDF).
pub fn penetration(depth_m: &[f32]) -> Result<Penetration> {
    if depth_m.is_empty() {
        return Err(Error::invalid("penetration: no frames"));
    }
    if let Some(t) = depth_m.iter().position(|d| !d.is_finite() || *d < 0.0) {
        return Err(Error::invalid(format!(
            "penetration: frame {t} depth {} m must be finite and ≥ 0",
            depth_m[t]
        )));
    }
    let sum: f64 = depth_m.iter().map(|&d| d as f64).sum();
    let deep = depth_m.iter().filter(|&&d| d > PENETRATION_THRESHOLD_M).count();
    Ok(Penetration {
        frames: depth_m.len(),
        distance_cm: (sum / depth_m.len() as f64 * CM_PER_M) as f32,
        frequency: deep as f32 / depth_m.len() as f32,
    })
}

impl From<&PhysicalReport> for Penetration {
    fn from(r: &PhysicalReport) -> Self {
        Self {
            frames: r.frames_measured,
            distance_cm: r.penetration_depth_cm,
            frequency: r.penetration_frequency,
        }
    }
}

// ---------------------------------------------------------------- embeddings

/// Checks a set of embedding rows (non-empty, one non-zero dimension, finite); returns the dim.
fn check_rows<T: AsRef<[f32]>>(rows: &[T], what: &str) -> Result<usize> {
    let Some(first) = rows.first() else {
        return Err(Error::invalid(format!("{what}: no embeddings")));
    };
    let dim = first.as_ref().len();
    if dim == 0 {
        return Err(Error::invalid(format!("{what}: embeddings have dimension 0")));
    }
    for (i, r) in rows.iter().enumerate() {
        let r = r.as_ref();
        if r.len() != dim {
            return Err(Error::invalid(format!(
                "{what}: embedding {i} has dimension {} but embedding 0 has {dim}",
                r.len()
            )));
        }
        if let Some(k) = r.iter().position(|x| !x.is_finite()) {
            return Err(Error::invalid(format!("{what}: embedding {i} component {k} is {}", r[k])));
        }
    }
    Ok(dim)
}

/// Checks matched text/motion embeddings: same count, same dimension.
fn check_pairs<T: AsRef<[f32]>>(text: &[T], motion: &[T], what: &str) -> Result<()> {
    let (dt, dm) = (
        check_rows(text, &format!("{what} (text)"))?,
        check_rows(motion, &format!("{what} (motion)"))?,
    );
    if text.len() != motion.len() || dt != dm {
        return Err(Error::invalid(format!("{what}: {} text embeddings of dim {dt} vs {} motion embeddings of dim {dm} (need matched pairs)", text.len(), motion.len())));
    }
    Ok(())
}

pub(crate) fn euclidean(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>().sqrt()
}

/// R-precision (Guo et al. 2022): pairs `(text[i], motion[i])` are cut, in the given order, into
/// batches of `batch` (use [`R_PRECISION_BATCH`]); a trailing incomplete batch is dropped. In
/// each batch every text ranks the batch's motions by Euclidean distance (ties: lower index
/// first); entry `k-1` of the result is the fraction of texts whose own motion is among the `k`
/// nearest, for `k = 1..=top_k` (use [`R_PRECISION_TOP_K`]). Chance is `k / batch`.
pub fn r_precision<T: AsRef<[f32]>>(
    text: &[T],
    motion: &[T],
    batch: usize,
    top_k: usize,
) -> Result<Vec<f32>> {
    check_pairs(text, motion, "R-precision")?;
    if batch == 0 || top_k == 0 || top_k > batch {
        return Err(Error::invalid(format!(
            "R-precision: need 0 < top_k ({top_k}) <= batch ({batch})"
        )));
    }
    let batches = text.len() / batch;
    if batches == 0 {
        return Err(Error::invalid(format!(
            "R-precision: {} pairs do not fill one batch of {batch}",
            text.len()
        )));
    }
    let mut hits = vec![0usize; top_k];
    for b in 0..batches {
        let range = b * batch..(b + 1) * batch;
        for i in range.clone() {
            let d: Vec<f64> =
                range.clone().map(|j| euclidean(text[i].as_ref(), motion[j].as_ref())).collect();
            let own = i - b * batch;
            // Rank of the own motion: those strictly closer, plus ties with a lower index.
            let rank = (0..batch).filter(|&j| d[j] < d[own] || (d[j] == d[own] && j < own)).count();
            for (k, h) in hits.iter_mut().enumerate() {
                *h += (rank <= k) as usize;
            }
        }
    }
    let n = (batches * batch) as f32;
    Ok(hits.into_iter().map(|h| h as f32 / n).collect())
}

/// Multimodal distance (Guo et al.'s "MM Dist"), which we report as the T2M score: the mean
/// Euclidean distance between each text embedding and its own motion's embedding, over all
/// pairs (no batching). Lower is better.
pub fn multimodal_distance<T: AsRef<[f32]>>(text: &[T], motion: &[T]) -> Result<f32> {
    check_pairs(text, motion, "multimodal distance")?;
    let sum: f64 = text.iter().zip(motion).map(|(t, m)| euclidean(t.as_ref(), m.as_ref())).sum();
    Ok((sum / text.len() as f64) as f32)
}

/// Mean and unbiased (n − 1) covariance of rows, f64, covariance row-major d × d.
fn mean_covariance<T: AsRef<[f32]>>(rows: &[T], dim: usize) -> (Vec<f64>, Vec<f64>) {
    let n = rows.len() as f64;
    let mut mean = vec![0.0f64; dim];
    for r in rows {
        mean.iter_mut().zip(r.as_ref()).for_each(|(m, &x)| *m += x as f64 / n);
    }
    let mut cov = vec![0.0f64; dim * dim];
    let mut c = vec![0.0f64; dim];
    for r in rows {
        c.iter_mut().zip(r.as_ref()).zip(&mean).for_each(|((c, &x), m)| *c = x as f64 - m);
        for i in 0..dim {
            for j in i..dim {
                cov[i * dim + j] += c[i] * c[j];
            }
        }
    }
    for i in 0..dim {
        for j in i..dim {
            let v = cov[i * dim + j] / (n - 1.0);
            cov[i * dim + j] = v;
            cov[j * dim + i] = v;
        }
    }
    (mean, cov)
}

/// Row-major n × n product.
fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0f64; n * n];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i * n + k];
            if aik != 0.0 {
                out[i * n..(i + 1) * n]
                    .iter_mut()
                    .zip(&b[k * n..(k + 1) * n])
                    .for_each(|(o, &bkj)| *o += aik * bkj);
            }
        }
    }
    out
}

/// Fréchet inception distance between two embedding sets (each ≥ 2 rows of one dimension):
/// `|μ₁ − μ₂|² + tr S₁ + tr S₂ − 2 tr √(√S₁ S₂ √S₁)`, with unbiased (n − 1) covariances as
/// `numpy.cov`. √S₁ comes from [`symmetric_eigen`] of S₁ (negative rounding eigenvalues
/// clamped to 0), the trace term is Σ √μᵢ over the eigenvalues μᵢ of the symmetric PSD
/// `√S₁ S₂ √S₁` (which has the same eigenvalues as S₁S₂). Computed in f64; a result below 0
/// by rounding is clamped to 0.
pub fn fid<T: AsRef<[f32]>>(a: &[T], b: &[T]) -> Result<f64> {
    let (da, db) = (check_rows(a, "FID (first set)")?, check_rows(b, "FID (second set)")?);
    if da != db {
        return Err(Error::invalid(format!("FID: embedding dimensions differ ({da} vs {db})")));
    }
    if a.len() < 2 || b.len() < 2 {
        return Err(Error::invalid(format!(
            "FID: need at least 2 embeddings per set for a covariance, got {} and {}",
            a.len(),
            b.len()
        )));
    }
    let d = da;
    let (m1, s1) = mean_covariance(a, d);
    let (m2, s2) = mean_covariance(b, d);
    let e1 = symmetric_eigen(&s1, d)?;
    // √S₁ = V diag(√λ) Vᵀ.
    let mut sqrt_s1 = vec![0.0f64; d * d];
    for (k, &l) in e1.values.iter().enumerate() {
        let r = l.max(0.0).sqrt();
        for i in 0..d {
            let vik = e1.vectors[i * d + k] * r;
            for j in 0..d {
                sqrt_s1[i * d + j] += vik * e1.vectors[j * d + k];
            }
        }
    }
    let mut m = matmul(&matmul(&sqrt_s1, &s2, d), &sqrt_s1, d);
    // Symmetrise away the rounding asymmetry before the symmetric solver.
    for i in 0..d {
        for j in i + 1..d {
            let v = 0.5 * (m[i * d + j] + m[j * d + i]);
            m[i * d + j] = v;
            m[j * d + i] = v;
        }
    }
    let tr_sqrt: f64 = symmetric_eigen(&m, d)?.values.iter().map(|&l| l.max(0.0).sqrt()).sum();
    let mean_term: f64 = m1.iter().zip(&m2).map(|(x, y)| (x - y).powi(2)).sum();
    let trace = |s: &[f64]| (0..d).map(|i| s[i * d + i]).sum::<f64>();
    Ok((mean_term + trace(&s1) + trace(&s2) - 2.0 * tr_sqrt).max(0.0))
}

/// `count` distinct indices below `n` (partial Fisher–Yates), `count <= n`.
fn distinct_indices(rng: &mut SplitMix64, n: usize, count: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..count {
        let j = i + rng.below((n - i) as u64) as usize;
        idx.swap(i, j);
    }
    idx.truncate(count);
    idx
}

/// Diversity (Guo et al. 2022): draw two lists of `pairs` distinct indices (use
/// [`DIVERSITY_PAIRS`]) from a [`SplitMix64`] seeded with `seed` (first list, then second),
/// pair them position by position (a pair may repeat an index, as in Guo et al.) and return the
/// mean Euclidean distance. Needs at least `pairs` embeddings.
pub fn diversity<T: AsRef<[f32]>>(embeddings: &[T], pairs: usize, seed: u64) -> Result<f32> {
    check_rows(embeddings, "diversity")?;
    if pairs == 0 || embeddings.len() < pairs {
        return Err(Error::invalid(format!("diversity: {} embeddings cannot give {pairs} pairs of distinct draws (need ≥ pairs > 0)", embeddings.len())));
    }
    let mut rng = SplitMix64::new(seed);
    let first = distinct_indices(&mut rng, embeddings.len(), pairs);
    let second = distinct_indices(&mut rng, embeddings.len(), pairs);
    let sum: f64 = first
        .iter()
        .zip(&second)
        .map(|(&i, &j)| euclidean(embeddings[i].as_ref(), embeddings[j].as_ref()))
        .sum();
    Ok((sum / pairs as f64) as f32)
}

// ---------------------------------------------------------------- linear algebra

/// Eigen-decomposition of a real symmetric matrix: `A = V diag(values) Vᵀ`.
#[derive(Clone, Debug)]
pub struct SymmetricEigen {
    /// Eigenvalues, ascending.
    pub values: Vec<f64>,
    /// Row-major n × n; column k is the unit eigenvector of `values[k]`.
    pub vectors: Vec<f64>,
}

/// Eigen-decomposition of a row-major n × n symmetric matrix (f64), by nalgebra's
/// `SymmetricEigen` (Householder tridiagonalisation + implicit QR). It replaced our cyclic
/// Jacobi solver: on FID-sized covariances it is 21× faster at n = 512 (0.11 against 2.37 s),
/// its eigenvalues agree with Jacobi's to 2.5e-15 and it rebuilds A = V Λ Vᵀ to 4e-16 against
/// 3e-14 (`scripts/bench/eigen`, docs/ecosystem.md). Errors on a wrong size, non-finite or
/// non-symmetric input.
pub fn symmetric_eigen(a: &[f64], n: usize) -> Result<SymmetricEigen> {
    check_symmetric(a, n)?;
    let e = nalgebra::SymmetricEigen::new(nalgebra::DMatrix::from_row_slice(n, n, a));
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| e.eigenvalues[i].total_cmp(&e.eigenvalues[j]));
    let values = order.iter().map(|&k| e.eigenvalues[k]).collect();
    let mut vectors = vec![0.0f64; n * n];
    for (col, &k) in order.iter().enumerate() {
        (0..n).for_each(|i| vectors[i * n + col] = e.eigenvectors[(i, k)]);
    }
    Ok(SymmetricEigen { values, vectors })
}

/// The checks both solvers make; returns the Frobenius norm.
fn check_symmetric(a: &[f64], n: usize) -> Result<f64> {
    if n == 0 || a.len() != n * n {
        return Err(Error::invalid(format!(
            "symmetric eigen: {} entries is not an n × n matrix with n = {n} > 0",
            a.len()
        )));
    }
    if let Some(i) = a.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(format!(
            "symmetric eigen: entry ({}, {}) is {}",
            i / n,
            i % n,
            a[i]
        )));
    }
    let norm = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    for i in 0..n {
        for j in i + 1..n {
            if (a[i * n + j] - a[j * n + i]).abs() > 1e-9 * norm.max(f64::MIN_POSITIVE) {
                return Err(Error::invalid(format!(
                    "symmetric eigen: matrix is not symmetric at ({i}, {j}): {} vs {}",
                    a[i * n + j],
                    a[j * n + i]
                )));
            }
        }
    }
    Ok(norm)
}

/// The cyclic Jacobi solver [`symmetric_eigen`] used before nalgebra's, kept as its independent
/// reference (the tests compare the two; `scripts/bench/eigen` times them). A row-major n × n
/// symmetric matrix (f64): sweeps of
/// plane rotations zeroing each off-diagonal entry until the off-diagonal norm is below 1e-12 of
/// the Frobenius norm (quadratic convergence: ~10 sweeps). Jacobi is slower than QR for large n
/// but simple, always converges, and gives accurate small eigenvalues — what a covariance's
/// square root needs. Errors on a wrong size, non-finite or non-symmetric input.
pub fn symmetric_eigen_jacobi(a: &[f64], n: usize) -> Result<SymmetricEigen> {
    const MAX_SWEEPS: usize = 64;
    const REL_TOL: f64 = 1e-12;
    let norm = check_symmetric(a, n)?;
    // The working copy's rows are `ld` apart, `ld` odd: mirroring a rotated row into its column
    // writes one entry per row, and with a power-of-two stride (n = 512 evaluator embeddings)
    // those all land in one cache set (measured: 5× slower at n = 512 than at n = 500).
    let ld = n | 1;
    let mut m = vec![0.0f64; n * ld];
    (0..n).for_each(|i| m[i * ld..i * ld + n].copy_from_slice(&a[i * n..(i + 1) * n]));
    // Vᵀ, so that it too is only ever rotated row by row (contiguous).
    let mut vt = vec![0.0f64; n * n];
    (0..n).for_each(|i| vt[i * n + i] = 1.0);
    let off = |m: &[f64]| {
        (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .map(|(i, j)| m[i * ld + j].powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut converged = off(&m) <= REL_TOL * norm;
    for _ in 0..MAX_SWEEPS {
        if converged {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[p * ld + q];
                if apq == 0.0 {
                    continue;
                }
                // The rotation angle that zeroes (p, q); t = tan θ, the smaller root for stability.
                let (app, aqq) = (m[p * ld + p], m[q * ld + q]);
                let theta = (aqq - app) / (2.0 * apq);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // Jᵀ A J: rows p, q rotate (that is also columns p, q by symmetry, mirrored
                // below); the 2 × 2 block gets its closed form.
                rotate_rows(&mut m, ld, n, p, q, c, s);
                for k in (0..n).filter(|&k| k != p && k != q) {
                    m[k * ld + p] = m[p * ld + k];
                    m[k * ld + q] = m[q * ld + k];
                }
                m[p * ld + p] = app - t * apq;
                m[q * ld + q] = aqq + t * apq;
                m[p * ld + q] = 0.0;
                m[q * ld + p] = 0.0;
                rotate_rows(&mut vt, n, n, p, q, c, s);
            }
        }
        converged = off(&m) <= REL_TOL * norm;
    }
    if !converged {
        return Err(Error::invalid(format!(
            "symmetric eigen: Jacobi did not converge in {MAX_SWEEPS} sweeps (n = {n})"
        )));
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| m[i * ld + i].total_cmp(&m[j * ld + j]));
    let values = order.iter().map(|&k| m[k * ld + k]).collect();
    let mut vectors = vec![0.0f64; n * n];
    for (col, &k) in order.iter().enumerate() {
        (0..n).for_each(|i| vectors[i * n + col] = vt[k * n + i]);
    }
    Ok(SymmetricEigen { values, vectors })
}

/// Rows p < q (first `n` entries; rows `ld` apart) of a row-major buffer ← the plane rotation
/// [[c, −s], [s, c]] of them.
fn rotate_rows(buf: &mut [f64], ld: usize, n: usize, p: usize, q: usize, c: f64, s: f64) {
    let (head, tail) = buf.split_at_mut(q * ld);
    for (a, b) in head[p * ld..p * ld + n].iter_mut().zip(&mut tail[..n]) {
        let (x, y) = (*a, *b);
        *a = c * x - s * y;
        *b = s * x + c * y;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::TriMesh;
    use crate::object::{ArticulationJoint, JointKind, Part, Placement};

    fn frames(points: &[Vec3], n: usize) -> Vec<Vec<Vec3>> {
        vec![points.to_vec(); n]
    }

    fn gaussian_rows(rng: &mut SplitMix64, n: usize, dim: usize) -> Vec<Vec<f32>> {
        (0..n).map(|_| (0..dim).map(|_| rng.normal()).collect()).collect()
    }

    /// A constant 3-4-0 cm offset of every joint is an MPJPE (and MPVPE) of exactly 5 cm.
    #[test]
    fn mpjpe_of_a_constant_offset_is_the_offset() {
        let gt = frames(
            &(0..NUM_JOINTS).map(|j| Vec3::new(j as f32 * 0.1, 1.0, -0.3)).collect::<Vec<_>>(),
            4,
        );
        let pred: Vec<Vec<Vec3>> = gt
            .iter()
            .map(|f| f.iter().map(|p| *p + Vec3::new(0.03, 0.04, 0.0)).collect())
            .collect();
        assert!((mpjpe_cm(&pred, &gt).unwrap() - 5.0).abs() < 1e-4);
        assert!((mpvpe_cm(&pred, &gt).unwrap() - 5.0).abs() < 1e-4);
        assert_eq!(mpjpe_cm(&gt, &gt).unwrap(), 0.0);
    }

    /// Shifting only the 32 hand joints by 2 cm: hand error 2 cm, MPJPE 2 · 32/52 cm.
    #[test]
    fn hand_error_sees_only_hand_joints() {
        assert_eq!(HAND_JOINTS[..3], [20, 21, 22]);
        assert_eq!(HAND_JOINTS[NUM_HAND_JOINTS - 1], NUM_JOINTS - 1);
        let gt = frames(&vec![Vec3::ZERO; NUM_JOINTS], 3);
        let mut pred = gt.clone();
        for f in &mut pred {
            HAND_JOINTS.iter().for_each(|&j| f[j].y += 0.02);
        }
        assert!((hand_error_cm(&pred, &gt).unwrap() - 2.0).abs() < 1e-4);
        assert!((mpjpe_cm(&pred, &gt).unwrap() - 2.0 * 32.0 / 52.0).abs() < 1e-4);
        let short = frames(&vec![Vec3::ZERO; 22], 3);
        assert!(hand_error_cm(&short, &short).unwrap_err().to_string().contains("22 joints"));
    }

    #[test]
    fn reconstruction_rejects_bad_input() {
        let a = frames(&[Vec3::ZERO; 3], 2);
        assert!(mpjpe_cm(&a, &a[..1]).unwrap_err().to_string().contains("frames"));
        assert!(mpjpe_cm::<Vec<Vec3>>(&[], &[]).is_err());
        let fewer = frames(&[Vec3::ZERO; 2], 2);
        assert!(mpjpe_cm(&a, &fewer).unwrap_err().to_string().contains("frame 0"));
        let mut nan = a.clone();
        nan[1][2].x = f32::NAN;
        assert!(mpvpe_cm(&nan, &a).unwrap_err().to_string().contains("frame 1 point 2"));
    }

    /// A one-panel "door" (unit square in x–y, hinged on the y axis through the origin): its
    /// surface's mean distance from the hinge is 0.5 m, so a 90° error moves it on average
    /// 2 sin 45° · 0.5 m = 70.71 cm; at placement scale 2 (a 2 m door), twice that. A
    /// prismatic part moves every point by the state error.
    #[test]
    fn object_error_is_the_parts_mean_displacement() {
        let panel = TriMesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let door = |kind, scale| ArticulatedObject {
            name: "panel".into(),
            category: "test".into(),
            base: panel.clone(),
            base_handle_triangles: 0,
            parts: vec![Part {
                name: "part".into(),
                mesh: panel.clone(),
                handle_triangles: 0,
                joint: ArticulationJoint {
                    kind,
                    axis: Vec3::Y,
                    pivot: Vec3::ZERO,
                    limits: (0.0, 2.0),
                },
            }],
            primary_part: 0,
            placement: Placement { position_xz: [3.0, -1.0], yaw_rad: 0.7, scale },
        };
        let quarter = std::f32::consts::FRAC_PI_2;
        let expected = 2.0 * (quarter / 2.0).sin() * 0.5 * 100.0;
        let e =
            object_error_cm(&door(JointKind::Revolute, 1.0), &[quarter, 0.3], &[0.0, 0.3]).unwrap();
        assert!((e - expected / 2.0).abs() < 1e-3, "{e} vs {}", expected / 2.0);
        let e2 =
            object_error_cm(&door(JointKind::Revolute, 2.0), &[1.0 + quarter], &[1.0]).unwrap();
        assert!((e2 - 2.0 * expected).abs() < 1e-3, "{e2}");
        let slide =
            object_error_cm(&door(JointKind::Prismatic, 1.0), &[0.05, 0.2], &[0.15, 0.2]).unwrap();
        assert!((slide - 5.0).abs() < 1e-3, "{slide}");
        let drawer = ArticulatedObject::catalog(crate::object::ObjectCategory::Drawer);
        assert!((object_error_cm(&drawer, &[0.1], &[0.0]).unwrap() - 10.0).abs() < 1e-3);
        assert!(object_error_cm(&drawer, &[0.1], &[]).is_err());
        assert!(object_error_cm(&drawer, &[f32::NAN], &[0.0])
            .unwrap_err()
            .to_string()
            .contains("frame 0"));
    }

    /// 6 frames × 2 hands, counted by hand: per hand-frame TP 3, FP 2, TN 4, FN 3 → P = 3/5,
    /// R = 1/2, F1 = 6/11, accuracy 7/12. Per frame (either hand) every frame agrees (TP 5,
    /// TN 1, F1 = 1): the wrong-hand contacts of frames 2 and 4 are invisible there.
    #[test]
    fn contact_scores_match_hand_counts() {
        let d = [
            [0.01, 0.2],
            [0.049, 0.05],
            [f32::INFINITY, 0.0],
            [0.3, 0.3],
            [0.02, 0.5],
            [0.5, 0.04],
        ];
        let pred = contact_labels(&d, CONTACT_THRESHOLD_M).unwrap();
        assert_eq!(
            pred,
            vec![
                [true, false],
                [true, false],
                [false, true],
                [false, false],
                [true, false],
                [false, true]
            ]
        );
        let gt = [
            [true, false],
            [true, true],
            [true, false],
            [false, false],
            [false, true],
            [false, true],
        ];
        let c = contact_counts(&pred, &gt, ContactUnit::HandFrame).unwrap();
        assert_eq!(
            c,
            ContactCounts {
                true_positive: 3,
                false_positive: 2,
                true_negative: 4,
                false_negative: 3
            }
        );
        assert!((c.precision() - 0.6).abs() < 1e-6 && (c.recall() - 0.5).abs() < 1e-6);
        assert!((c.f1() - 6.0 / 11.0).abs() < 1e-6 && (c.accuracy() - 7.0 / 12.0).abs() < 1e-6);
        let f = contact_counts(&pred, &gt, ContactUnit::Frame).unwrap();
        assert_eq!(
            f,
            ContactCounts {
                true_positive: 5,
                false_positive: 0,
                true_negative: 1,
                false_negative: 0
            }
        );
        assert_eq!((f.precision(), f.recall(), f.f1(), f.accuracy()), (1.0, 1.0, 1.0, 1.0));
        let mut pooled = c;
        pooled.merge(&f);
        assert_eq!(pooled.total(), 18);
        // Zero denominators score 0 (CHOIS), never NaN.
        let none =
            contact_counts(&[[false, false]], &[[false, false]], ContactUnit::HandFrame).unwrap();
        assert_eq!(
            (none.precision(), none.recall(), none.f1(), none.accuracy()),
            (0.0, 0.0, 0.0, 1.0)
        );
        assert!(contact_counts(&pred, &gt[..2], ContactUnit::Frame).is_err());
        assert!(contact_labels(&[[f32::NAN, 0.0]], 0.05).is_err());
        assert!(contact_labels(&d, 0.0).is_err());
    }

    /// Contact distance averages the predicted distance over the ground truth's contacts only.
    #[test]
    fn contact_distance_averages_over_ground_truth_contacts() {
        let pred = [[0.01, 0.2], [0.03, 0.07], [0.5, f32::INFINITY]];
        let gt = [[true, false], [true, true], [false, false]];
        // Hand-frame: (1 + 3 + 7) / 3 cm; frame: (min(1, 20) + min(3, 7)) / 2 cm.
        let hf = contact_distance_cm(&pred, &gt, ContactUnit::HandFrame).unwrap().unwrap();
        assert!((hf - 11.0 / 3.0).abs() < 1e-4, "{hf}");
        let fr = contact_distance_cm(&pred, &gt, ContactUnit::Frame).unwrap().unwrap();
        assert!((fr - 2.0).abs() < 1e-4, "{fr}");
        assert_eq!(
            contact_distance_cm(&pred, &[[false; 2]; 3], ContactUnit::HandFrame).unwrap(),
            None
        );
        assert!(contact_distance_cm(&pred, &[[false, true]; 3], ContactUnit::HandFrame)
            .unwrap_err()
            .to_string()
            .contains("frame 2 hand 1"));
    }

    /// Depths 0, 2 mm, 1 cm, 3 cm: mean 1.05 cm, two of four deeper than 5 mm.
    #[test]
    fn penetration_distance_and_frequency() {
        let p = penetration(&[0.0, 0.002, 0.01, 0.03]).unwrap();
        assert_eq!(p.frames, 4);
        assert!((p.distance_cm - 1.05).abs() < 1e-5 && p.frequency == 0.5, "{p:?}");
        assert!(penetration(&[]).is_err());
        assert!(penetration(&[0.0, -0.01]).unwrap_err().to_string().contains("frame 1"));
        let r = PhysicalReport {
            frames_measured: 7,
            penetration_depth_cm: 0.4,
            penetration_frequency: 0.25,
            ..Default::default()
        };
        assert_eq!(
            Penetration::from(&r),
            Penetration { frames: 7, distance_cm: 0.4, frequency: 0.25 }
        );
    }

    /// Batch 3 in 1-D: text 0 ranks its own motion 1st, text 1 3rd, text 2 2nd; a trailing
    /// fourth pair is dropped. Identical embeddings retrieve perfectly; independent random ones
    /// score about k/32.
    #[test]
    fn r_precision_hand_case_perfect_and_chance() {
        let text = vec![vec![0.0f32], vec![10.0], vec![20.0], vec![5.0]];
        let motion = vec![vec![0.0f32], vec![21.0], vec![9.0], vec![100.0]];
        let r = r_precision(&text, &motion, 3, 3).unwrap();
        assert_eq!(r, vec![1.0 / 3.0, 2.0 / 3.0, 1.0]);
        let mut rng = SplitMix64::new(11);
        let emb = gaussian_rows(&mut rng, 320, 8);
        assert_eq!(
            r_precision(&emb, &emb, R_PRECISION_BATCH, R_PRECISION_TOP_K).unwrap(),
            vec![1.0; 3]
        );
        let text = gaussian_rows(&mut rng, 32 * 150, 8);
        let motion = gaussian_rows(&mut rng, 32 * 150, 8);
        let r = r_precision(&text, &motion, R_PRECISION_BATCH, R_PRECISION_TOP_K).unwrap();
        for (k, &x) in r.iter().enumerate() {
            let chance = (k + 1) as f32 / 32.0;
            assert!((x - chance).abs() < 0.015, "top-{}: {x} vs chance {chance}", k + 1);
        }
        assert!(r_precision(&text[..31], &motion[..31], 32, 3)
            .unwrap_err()
            .to_string()
            .contains("batch"));
        assert!(r_precision(&text, &motion[1..], 32, 3).is_err());
        assert!(r_precision(&text, &motion, 2, 3).is_err());
    }

    /// Pairs 3-4-5 apart and 0 apart: mean 2.5.
    #[test]
    fn multimodal_distance_hand_case() {
        let text = [vec![0.0f32, 0.0], vec![1.0, 1.0]];
        let motion = [vec![3.0f32, 4.0], vec![1.0, 1.0]];
        assert!((multimodal_distance(&text, &motion).unwrap() - 2.5).abs() < 1e-6);
        assert!(multimodal_distance(&text, &[vec![1.0f32, 0.0, 0.0], vec![0.0, 0.0, 0.0]]).is_err());
        assert!(multimodal_distance(&[vec![f32::NAN]], &[vec![0.0f32]])
            .unwrap_err()
            .to_string()
            .contains("component 0"));
    }

    /// The 1-2-1 matrix has eigenvalues 2 − √2, 2, 2 + √2; V is orthonormal and A V = V Λ.
    #[test]
    fn symmetric_eigen_of_a_known_matrix() {
        let a = [2.0, -1.0, 0.0, -1.0, 2.0, -1.0, 0.0, -1.0, 2.0];
        let e = symmetric_eigen(&a, 3).unwrap();
        let s = 2f64.sqrt();
        for (got, want) in e.values.iter().zip([2.0 - s, 2.0, 2.0 + s]) {
            assert!((got - want).abs() < 1e-12, "{:?}", e.values);
        }
        for k in 0..3 {
            for i in 0..3 {
                let av: f64 = (0..3).map(|j| a[i * 3 + j] * e.vectors[j * 3 + k]).sum();
                assert!((av - e.values[k] * e.vectors[i * 3 + k]).abs() < 1e-12);
            }
            for l in 0..3 {
                let dot: f64 = (0..3).map(|i| e.vectors[i * 3 + k] * e.vectors[i * 3 + l]).sum();
                assert!((dot - (k == l) as u8 as f64).abs() < 1e-12);
            }
        }
        assert_eq!(symmetric_eigen(&[4.0], 1).unwrap().values, vec![4.0]);
        assert!(symmetric_eigen(&[1.0, 2.0, 3.0, 1.0], 2)
            .unwrap_err()
            .to_string()
            .contains("not symmetric"));
        assert!(symmetric_eigen(&[1.0, 2.0, 3.0], 2).is_err());
        assert!(symmetric_eigen(&[f64::NAN], 1).is_err());
        assert!(symmetric_eigen_jacobi(&[f64::NAN], 1).is_err());
        let j = symmetric_eigen_jacobi(&a, 3).unwrap();
        for (got, want) in j.values.iter().zip(&e.values) {
            assert!((got - want).abs() < 1e-12);
        }
    }

    /// At evaluator sizes: a 128-D sample covariance is rebuilt from V Λ Vᵀ, the FID of a set
    /// with itself stays ≈ 0, and nalgebra's eigenvalues equal the Jacobi reference's.
    #[test]
    fn symmetric_eigen_on_a_large_covariance_matches_jacobi() {
        let mut rng = SplitMix64::new(9);
        let x: Vec<Vec<f32>> = gaussian_rows(&mut rng, 300, 128)
            .into_iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(i, v)| v * (1.0 + i as f32 * 0.05) + 0.3 * r[0])
                    .collect()
            })
            .collect();
        let (_, s) = mean_covariance(&x, 128);
        let e = symmetric_eigen(&s, 128).unwrap();
        let scale = s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..128 {
            for j in 0..128 {
                let r: f64 = (0..128)
                    .map(|k| e.vectors[i * 128 + k] * e.values[k] * e.vectors[j * 128 + k])
                    .sum();
                assert!((r - s[i * 128 + j]).abs() < 1e-9 * scale, "({i}, {j})");
            }
        }
        assert!(fid(&x, &x).unwrap() < 1e-6);
        let reference = symmetric_eigen_jacobi(&s, 128).unwrap();
        for (a, b) in e.values.iter().zip(&reference.values) {
            assert!((a - b).abs() < 1e-10 * scale, "{a} vs {b}");
        }
    }

    /// FID: 0 for identical sets; the 1-D closed form (m₁ − m₂)² + v₁ + v₂ − 2√(v₁v₂); for
    /// diagonal covariances |Δμ|² + Σ(σ₁ᵢ − σ₂ᵢ)²; invariant to rotating both sets; and, for
    /// general 2 × 2 covariances, tr √(S₁S₂) = √(tr S₁S₂ + 2√(det S₁ det S₂)).
    #[test]
    fn fid_matches_closed_forms() {
        let mut rng = SplitMix64::new(3);
        let x = gaussian_rows(&mut rng, 200, 6);
        assert!(fid(&x, &x).unwrap() < 1e-8);
        // {m − s, m − s, m + s, m + s}: mean m, unbiased variance 4s²/3.
        let set = |m: f32, s: f32| vec![vec![m - s], vec![m - s], vec![m + s], vec![m + s]];
        let (v1, v2) = (4.0 / 3.0 * 0.25, 4.0 / 3.0 * 4.0);
        let want = (1.0f64 - 4.0).powi(2) + v1 + v2 - 2.0 * (v1 * v2).sqrt();
        assert!((fid(&set(1.0, 0.5), &set(4.0, 2.0)).unwrap() - want).abs() < 1e-9);
        // {μ ± a e₁, μ ± b e₂, μ ± c e₃}: diagonal covariance 2a²/5, 2b²/5, 2c²/5.
        let cross = |mu: [f32; 3], abc: [f32; 3]| -> Vec<Vec<f32>> {
            (0..6)
                .map(|i| {
                    let mut p = mu.to_vec();
                    p[i / 2] += if i % 2 == 0 { abc[i / 2] } else { -abc[i / 2] };
                    p
                })
                .collect()
        };
        let (mu1, abc1, mu2, abc2) =
            ([0.0f32, 1.0, 2.0], [1.0f32, 2.0, 0.5], [1.0f32, -1.0, 2.0], [3.0f32, 0.5, 0.5]);
        let sd = |a: f32| (2.0 * (a as f64).powi(2) / 5.0).sqrt();
        let want: f64 = (0..3)
            .map(|i| ((mu1[i] - mu2[i]) as f64).powi(2) + (sd(abc1[i]) - sd(abc2[i])).powi(2))
            .sum();
        let (a, b) = (cross(mu1, abc1), cross(mu2, abc2));
        assert!((fid(&a, &b).unwrap() - want).abs() < 1e-9, "{} vs {want}", fid(&a, &b).unwrap());
        let rot = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 0.7);
        let rotate = |s: &[Vec<f32>]| -> Vec<Vec<f32>> {
            s.iter()
                .map(|p| rot.mul_vec3(Vec3::new(p[0], p[1], p[2])).to_array().to_vec())
                .collect()
        };
        assert!((fid(&rotate(&a), &rotate(&b)).unwrap() - want).abs() < 1e-4);
        // General (correlated) 2-D sets against the 2 × 2 closed form.
        let p = gaussian_rows(&mut rng, 50, 2);
        let q: Vec<Vec<f32>> = gaussian_rows(&mut rng, 60, 2)
            .into_iter()
            .map(|r| vec![2.0 * r[0] + 1.0, 0.5 * r[0] + r[1] - 3.0])
            .collect();
        let ((mp, sp), (mq, sq)) = (mean_covariance(&p, 2), mean_covariance(&q, 2));
        let det = |s: &[f64]| s[0] * s[3] - s[1] * s[2];
        let tr_prod: f64 = (0..2)
            .flat_map(|i| (0..2).map(move |j| (i, j)))
            .map(|(i, j)| sp[i * 2 + j] * sq[j * 2 + i])
            .sum();
        let want =
            (mp[0] - mq[0]).powi(2) + (mp[1] - mq[1]).powi(2) + sp[0] + sp[3] + sq[0] + sq[3]
                - 2.0 * (tr_prod + 2.0 * (det(&sp) * det(&sq)).sqrt()).sqrt();
        assert!((fid(&p, &q).unwrap() - want).abs() < 1e-9);
        assert!(fid(&x[..1], &x).is_err());
        assert!(fid(&x, &set(0.0, 1.0)).unwrap_err().to_string().contains("dimensions"));
    }

    /// Identical embeddings have no diversity; for standard normals in 16-D the expected pair
    /// distance is √2 · E[χ₁₆] = √2 · √2 Γ(8.5)/Γ(8) ≈ 5.569 (300 pairs: σ ≈ 0.05); the seed
    /// fixes the draw.
    #[test]
    fn diversity_known_cases() {
        assert_eq!(diversity(&vec![vec![1.0f32, 2.0]; 300], DIVERSITY_PAIRS, 0).unwrap(), 0.0);
        let mut rng = SplitMix64::new(5);
        let x = gaussian_rows(&mut rng, 1000, 16);
        let d = diversity(&x, DIVERSITY_PAIRS, 42).unwrap();
        assert!((d - 5.569).abs() < 0.2, "{d}");
        assert_eq!(d, diversity(&x, DIVERSITY_PAIRS, 42).unwrap());
        assert_ne!(d, diversity(&x, DIVERSITY_PAIRS, 43).unwrap());
        let doubled: Vec<Vec<f32>> =
            x.iter().map(|r| r.iter().map(|v| 2.0 * v).collect()).collect();
        assert!((diversity(&doubled, DIVERSITY_PAIRS, 42).unwrap() - 2.0 * d).abs() < 1e-4);
        assert!(diversity(&x[..299], DIVERSITY_PAIRS, 0).unwrap_err().to_string().contains("299"));
    }
}
