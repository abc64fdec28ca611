//! The procedural catalog: drawer (chest of drawers), microwave (on a counter), refrigerator,
//! washing machine, closet (two-door wardrobe). Real sizes in metres, y up, front +z, standing
//! on y = 0 around the origin.
//!
//! Every mesh is a union of closed, outward-wound (CCW) pieces — cuboids, cuboids with a front
//! pocket (cabinet cavities, the drawer's open-top tray), polygonal prisms — so every edge is
//! shared by exactly two triangles and inside/outside and SDFs are well defined. Pieces may touch
//! but never overlap. Handles are real geometry: a bar on two standoffs, appended last to the
//! mesh they belong to (see [`Part::handle_triangles`]).
use std::f32::consts::PI;

use glam::Vec3;

use super::articulated::{ArticulatedObject, Part, Placement};
use super::joint::{ArticulationJoint, JointKind};
use crate::error::{Error, Result};
use crate::geometry::TriMesh;

/// The five catalog categories. The first four are GIRAF's training objects, the closet is the
/// unseen generalisation case. Everything about a category except its geometry is its row of
/// [`CATEGORIES`]; its geometry is its arm of [`ArticulatedObject::from_catalog`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ObjectCategory {
    Drawer,
    Microwave,
    Refrigerator,
    WashingMachine,
    Closet,
}

/// How another dataset's object label names a category (compared after dropping everything
/// but ASCII letters and digits, lower-cased).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelMatch {
    /// The label contains this.
    Contains(&'static str),
    /// The label starts with this ("washer", but not "dishwasher").
    Prefix(&'static str),
}

/// One category's description: what the CLI, the page, the prompt writer, the evaluation and
/// the dataset readers know of it.
#[derive(Clone, Copy, Debug)]
pub struct CategoryInfo {
    pub category: ObjectCategory,
    /// Machine name: file names, CLI arguments, share links, the corpus manifest.
    pub name: &'static str,
    /// For people (the page's object list).
    pub label: &'static str,
    /// The joint of its movable part(s).
    pub joint_kind: JointKind,
    /// Never in the training split: the generalisation case of the evaluation.
    pub held_out: bool,
    /// Noun phrases the prompt writer picks from (their order is part of the corpus' seeds).
    pub phrases: &'static [&'static str],
    /// How dataset labels (ParaHome's object names) name it.
    pub labels: &'static [LabelMatch],
    /// Default shape: width, height, depth, handle height (metres), maximum opening (radians
    /// for doors, metres for the drawer), stand height (metres); see [`CatalogParams`].
    defaults: [f32; 6],
}

const DEG: f32 = PI / 180.0;

/// Every category, in [`ObjectCategory`]'s order (tested).
pub const CATEGORIES: [CategoryInfo; 5] = [
    CategoryInfo {
        category: ObjectCategory::Drawer,
        name: "drawer",
        label: "drawer",
        joint_kind: JointKind::Prismatic,
        held_out: false,
        phrases: &[
            "the drawer",
            "the top drawer",
            "a drawer",
            "the dresser drawer",
            "the chest of drawers",
        ],
        labels: &[LabelMatch::Contains("drawer")],
        defaults: [0.8, 0.9, 0.55, 0.72, 0.45, 0.0],
    },
    CategoryInfo {
        category: ObjectCategory::Microwave,
        name: "microwave",
        label: "microwave",
        joint_kind: JointKind::Revolute,
        held_out: false,
        phrases: &["the microwave", "the microwave oven", "the microwave door", "the oven"],
        labels: &[LabelMatch::Contains("microwave")],
        defaults: [0.5, 0.3, 0.4, 1.05, 100.0 * DEG, 0.9],
    },
    CategoryInfo {
        category: ObjectCategory::Refrigerator,
        name: "refrigerator",
        label: "refrigerator",
        joint_kind: JointKind::Revolute,
        held_out: false,
        phrases: &[
            "the refrigerator",
            "the fridge",
            "the fridge door",
            "the refrigerator door",
            "the icebox",
        ],
        labels: &[
            LabelMatch::Contains("refrigerator"),
            LabelMatch::Contains("fridge"),
            LabelMatch::Contains("freezer"),
        ],
        defaults: [0.7, 1.8, 0.7, 1.1, 110.0 * DEG, 0.0],
    },
    CategoryInfo {
        category: ObjectCategory::WashingMachine,
        name: "washing_machine",
        label: "washing machine",
        joint_kind: JointKind::Revolute,
        held_out: false,
        phrases: &[
            "the washing machine",
            "the washer",
            "the washing machine door",
            "the laundry machine",
            "the front loader",
        ],
        labels: &[LabelMatch::Contains("washingmachine"), LabelMatch::Prefix("washer")],
        defaults: [0.6, 0.85, 0.6, 0.42, 100.0 * DEG, 0.0],
    },
    CategoryInfo {
        category: ObjectCategory::Closet,
        name: "closet",
        label: "closet",
        joint_kind: JointKind::Revolute,
        held_out: true,
        phrases: &["the closet", "the wardrobe", "the closet door"],
        labels: &[LabelMatch::Contains("closet"), LabelMatch::Contains("wardrobe")],
        defaults: [1.0, 2.0, 0.6, 1.1, 100.0 * DEG, 0.0],
    },
];

impl ObjectCategory {
    pub fn all() -> [ObjectCategory; 5] {
        CATEGORIES.map(|c| c.category)
    }

    /// Its row of [`CATEGORIES`].
    pub const fn info(self) -> &'static CategoryInfo {
        &CATEGORIES[self as usize]
    }

    /// `"drawer"`, `"microwave"`, `"refrigerator"`, `"washing_machine"`, `"closet"`.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// Parses a category name; unknown names get an error listing the valid ones.
    pub fn from_name(name: &str) -> Result<Self> {
        Self::all().into_iter().find(|c| c.name() == name).ok_or_else(|| {
            let valid: Vec<_> = Self::all().iter().map(|c| c.name()).collect();
            Error::invalid(format!("unknown object category {name:?}; valid: {}", valid.join(", ")))
        })
    }

    /// The joint kind of the category's movable part(s).
    pub fn joint_kind(self) -> JointKind {
        self.info().joint_kind
    }

    /// The category a dataset's object label names, if any. A label naming two categories is
    /// read as an English compound, whose last noun is the thing: "fridge drawer" is a drawer.
    pub fn from_dataset_label(label: &str) -> Option<Self> {
        let n: String = label
            .chars()
            .filter(|c| c.is_ascii_alphanumeric())
            .collect::<String>()
            .to_ascii_lowercase();
        let mut best: Option<(usize, ObjectCategory)> = None;
        for info in &CATEGORIES {
            for m in info.labels {
                let end = match *m {
                    LabelMatch::Contains(s) => n.rfind(s).map(|i| i + s.len()),
                    LabelMatch::Prefix(s) => n.starts_with(s).then_some(s.len()),
                };
                if let Some(end) = end {
                    if best.is_none_or(|(e, _)| end > e) {
                        best = Some((end, info.category));
                    }
                }
            }
        }
        best.map(|(_, c)| c)
    }

    /// The names and alternative names [`ObjectCategory::from_dataset_label`] knows, for error
    /// messages: "refrigerator (fridge, freezer), …".
    pub fn dataset_label_summary() -> String {
        let word = |m: &LabelMatch| match *m {
            LabelMatch::Contains(s) | LabelMatch::Prefix(s) => s,
        };
        CATEGORIES
            .iter()
            .map(|c| {
                let others: Vec<&str> =
                    c.labels.iter().map(word).filter(|w| *w != c.name.replace('_', "")).collect();
                if others.is_empty() {
                    c.label.to_string()
                } else {
                    format!("{} ({})", c.label, others.join(", "))
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl std::str::FromStr for ObjectCategory {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::from_name(s)
    }
}

impl std::fmt::Display for ObjectCategory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Shape parameters of a catalog object, exposed for augmentation. All lengths in metres before
/// `scale` is applied; [`CatalogParams::default_for`] gives each category's defaults.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CatalogParams {
    /// Body width along x (microwave: the oven, not its counter).
    pub width: f32,
    /// Body height along y (microwave: the oven alone, standing on the counter).
    pub height: f32,
    /// Body depth along z.
    pub depth: f32,
    /// Uniform scale baked into the geometry, pivots and prismatic limits.
    pub scale: f32,
    /// Height above the floor of the movable part's handle centre (drawer: of the drawer front's
    /// centre; washing machine: of the round door's centre).
    pub handle_height: f32,
    /// Upper joint limit: radians for doors, metres of travel for the drawer.
    pub max_opening: f32,
    /// Microwave only: height of the counter it stands on (ignored by the others).
    pub stand_height: f32,
}

impl CatalogParams {
    pub fn default_for(category: ObjectCategory) -> Self {
        let [width, height, depth, handle_height, max_opening, stand_height] =
            category.info().defaults;
        Self { width, height, depth, scale: 1.0, handle_height, max_opening, stand_height }
    }

    fn validate(&self, category: ObjectCategory) -> Result<()> {
        let bad = |msg: String| {
            Err(Error::invalid(format!("{} params {self:?}: {msg}", category.name())))
        };
        let all = [
            self.width,
            self.height,
            self.depth,
            self.scale,
            self.handle_height,
            self.max_opening,
            self.stand_height,
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return bad("all values must be finite".into());
        }
        for (name, v, lo, hi) in [
            ("width", self.width, 0.2, 4.0),
            ("height", self.height, 0.2, 4.0),
            ("depth", self.depth, 0.2, 4.0),
            ("scale", self.scale, 0.05, 20.0),
        ] {
            if !(lo..=hi).contains(&v) {
                return bad(format!("{name} must lie in [{lo}, {hi}]"));
            }
        }
        match category.joint_kind() {
            JointKind::Revolute if !(self.max_opening > 0.0 && self.max_opening <= PI) => {
                bad("max_opening must lie in (0, pi] radians".into())
            }
            JointKind::Prismatic
                if !(self.max_opening > 0.0 && self.max_opening <= self.depth - 0.05) =>
            {
                bad("max_opening (drawer travel) must lie in (0, depth - 0.05] metres".into())
            }
            _ => Ok(()),
        }
    }
}

/// Builds meshes from closed pieces, tracking where the handle triangles start.
#[derive(Default)]
struct Builder {
    mesh: TriMesh,
}

impl Builder {
    fn add(&mut self, piece: TriMesh) -> &mut Self {
        self.mesh.append(&piece);
        self
    }
}

/// A closed cuboid `[lo, hi]`, outward CCW.
pub fn cuboid(lo: Vec3, hi: Vec3) -> TriMesh {
    let positions = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    let mut t = Vec::new();
    for q in [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]] {
        quad(&mut t, q);
    }
    TriMesh::new(positions, t)
}

fn quad(t: &mut Vec<[u32; 3]>, [a, b, c, d]: [u32; 4]) {
    t.push([a, b, c]);
    t.push([a, c, d]);
}

/// A closed cuboid `[lo, hi]` with a rectangular pocket cut into its +z face: opening
/// `[hole_lo, hole_hi]` (x, y, strictly inside the face), `pocket_depth` deep (< the depth).
pub fn pocket_box(
    lo: Vec3,
    hi: Vec3,
    hole_lo: [f32; 2],
    hole_hi: [f32; 2],
    pocket_depth: f32,
) -> TriMesh {
    let mut m = cuboid(lo, hi);
    m.triangles.truncate(10); // drop the +z face
    let zb = hi.z - pocket_depth;
    for z in [hi.z, zb] {
        for j in 0..2 {
            for i in 0..2 {
                let x = if i == 0 { hole_lo[0] } else { hole_hi[0] };
                let y = if j == 0 { hole_lo[1] } else { hole_hi[1] };
                m.positions.push(Vec3::new(x, y, z));
            }
        }
    }
    // Outer front corners 4 (x0y0), 5 (x1y0), 6 (x0y1), 7 (x1y1); rim 8..12, pocket back 12..16.
    let t = &mut m.triangles;
    for q in [[4, 5, 9, 8], [5, 7, 11, 9], [7, 6, 10, 11], [6, 4, 8, 10]] {
        quad(t, q); // front frame
    }
    for q in [[12, 8, 9, 13], [14, 15, 11, 10], [12, 14, 10, 8], [13, 9, 11, 15], [12, 13, 15, 14]]
    {
        quad(t, q); // pocket floor, ceiling, left, right, back (facing into the cavity)
    }
    m
}

/// A closed `sides`-gon prism along z: circumradius `radius` around `center` (x, y), z in [z0, z1].
pub fn prism_z(center: [f32; 2], radius: f32, sides: u32, z0: f32, z1: f32) -> TriMesh {
    let n = sides.max(3);
    let mut positions = Vec::with_capacity(2 * n as usize);
    for z in [z0, z1] {
        for i in 0..n {
            let a = 2.0 * PI * i as f32 / n as f32;
            positions.push(Vec3::new(
                center[0] + radius * a.cos(),
                center[1] + radius * a.sin(),
                z,
            ));
        }
    }
    let mut t = Vec::new();
    for i in 1..n - 1 {
        t.push([n, n + i, n + i + 1]); // front cap, CCW from +z
        t.push([0, i + 1, i]); // back cap
    }
    for i in 0..n {
        let j = (i + 1) % n;
        quad(&mut t, [i, j, n + j, n + i]);
    }
    TriMesh::new(positions, t)
}

/// A bar handle standing off a front surface at z = `surface_z`: two square standoffs and a bar,
/// centred at (x, y), `length` long, vertical (`vertical`) or horizontal.
fn bar_handle(x: f32, y: f32, surface_z: f32, length: f32, vertical: bool) -> TriMesh {
    let (standoff, bar, gap) = (0.018, 0.022, 0.035);
    let along = if vertical { Vec3::Y } else { Vec3::X };
    let across = if vertical { Vec3::X } else { Vec3::Y };
    let c = Vec3::new(x, y, 0.0);
    let mut m = TriMesh::default();
    for s in [-1.0, 1.0] {
        let mid = c + along * s * (length * 0.5 - 0.03);
        let half = (along + across) * standoff * 0.5;
        let lo = mid - half;
        let hi = mid + half;
        m.append(&cuboid(lo.with_z(surface_z), hi.with_z(surface_z + gap)));
    }
    let half = along * length * 0.5 + across * bar * 0.5;
    m.append(&cuboid((c - half).with_z(surface_z + gap), (c + half).with_z(surface_z + gap + bar)));
    m
}

fn revolute(pivot: Vec3, axis: Vec3, max: f32) -> ArticulationJoint {
    ArticulationJoint { kind: JointKind::Revolute, axis, pivot, limits: (0.0, max) }
}

/// A hinged door panel over the front face at z = `front_z`, spanning x in `x` and y in `y`,
/// `thickness` thick, hinged on its left (`hinge_left`) or right edge so it swings out toward
/// +z by up to `max` rad; with a vertical bar handle `handle_len` long near the free edge at
/// `handle_y`.
struct Door {
    x: (f32, f32),
    y: (f32, f32),
    front_z: f32,
    thickness: f32,
    hinge_left: bool,
    handle_y: f32,
    handle_len: f32,
    max: f32,
}

fn door(name: &str, d: Door) -> Part {
    let Door {
        x: (x0, x1),
        y: (y0, y1),
        front_z,
        thickness,
        hinge_left,
        handle_y,
        handle_len,
        max,
    } = d;
    let panel = cuboid(Vec3::new(x0, y0, front_z), Vec3::new(x1, y1, front_z + thickness));
    let hx = if hinge_left { x1 - 0.05 } else { x0 + 0.05 };
    let handle = bar_handle(hx, handle_y, front_z + thickness, handle_len, true);
    let (px, axis) = if hinge_left { (x0, -Vec3::Y) } else { (x1, Vec3::Y) };
    part(name, panel, handle, revolute(Vec3::new(px, 0.0, front_z), axis, max))
}

fn part(name: &str, body: TriMesh, handle: TriMesh, joint: ArticulationJoint) -> Part {
    let handle_triangles = handle.triangles.len();
    let mut mesh = body;
    mesh.append(&handle);
    Part { name: name.into(), mesh, handle_triangles, joint }
}

fn check_range(category: ObjectCategory, what: &str, v: f32, lo: f32, hi: f32) -> Result<()> {
    if v < lo || v > hi {
        return Err(Error::invalid(format!(
            "{}: {what} {v} must lie in [{lo:.3}, {hi:.3}] for this size",
            category.name()
        )));
    }
    Ok(())
}

impl ArticulatedObject {
    /// Builds a catalog object from `params` (see [`CatalogParams::default_for`]).
    pub fn from_catalog(category: ObjectCategory, params: &CatalogParams) -> Result<Self> {
        params.validate(category)?;
        let p = params;
        let (w, h, d) = (p.width, p.height, p.depth);
        let (hw, fz) = (w * 0.5, d * 0.5);
        let mut base = Builder::default();
        let mut base_handles = TriMesh::default();
        let parts = match category {
            ObjectCategory::Drawer => {
                let hh = p.handle_height;
                let half_front = 0.1;
                check_range(
                    category,
                    "handle_height",
                    hh,
                    half_front + 0.05,
                    h - half_front - 0.03,
                )?;
                let (cav_lo, cav_hi) = ([-hw + 0.035, hh - 0.09], [hw - 0.035, hh + 0.09]);
                base.add(pocket_box(
                    Vec3::new(-hw, 0.0, -fz),
                    Vec3::new(hw, h, fz),
                    cav_lo,
                    cav_hi,
                    d - 0.03,
                ));
                // Static drawer fronts below the movable one.
                let mut top = hh - half_front - 0.03;
                while top - 0.2 >= 0.04 {
                    base.add(cuboid(
                        Vec3::new(-hw + 0.02, top - 0.2, fz),
                        Vec3::new(hw - 0.02, top, fz + 0.02),
                    ));
                    base_handles.append(&bar_handle(0.0, top - 0.1, fz + 0.02, 0.3, false));
                    top -= 0.23;
                }
                // The movable drawer: an open-top tray behind a front panel.
                let tray_depth = d - 0.05;
                let (tx0, tx1, ty0, ty1, tz0, tz1) =
                    (-hw + 0.04, hw - 0.04, hh - 0.085, hh + 0.07, fz - tray_depth, fz);
                // Built open toward local +z, then mapped local (x, y, z) -> world (x, z, -y).
                let local = pocket_box(
                    Vec3::new(tx0, -tz1, ty0),
                    Vec3::new(tx1, -tz0, ty1),
                    [tx0 + 0.015, -tz1 + 0.015],
                    [tx1 - 0.015, -tz0 - 0.015],
                    ty1 - ty0 - 0.015,
                );
                let mut drawer = local.transformed(|v| Vec3::new(v.x, v.z, -v.y));
                drawer.append(&cuboid(
                    Vec3::new(-hw + 0.02, hh - half_front, fz),
                    Vec3::new(hw - 0.02, hh + half_front, fz + 0.02),
                ));
                let handle = bar_handle(0.0, hh, fz + 0.02, 0.3, false);
                let joint = ArticulationJoint {
                    kind: JointKind::Prismatic,
                    axis: Vec3::Z,
                    pivot: Vec3::new(0.0, hh, fz),
                    limits: (0.0, p.max_opening.min(tray_depth)),
                };
                vec![part("part", drawer, handle, joint)]
            }
            ObjectCategory::Microwave => {
                let sh = p.stand_height;
                check_range(category, "stand_height", sh, 0.3, 2.0)?;
                let (cw, cd) = (w + 0.2, d + 0.2);
                base.add(cuboid(
                    Vec3::new(-cw * 0.5, 0.0, -cd * 0.5),
                    Vec3::new(cw * 0.5, sh, cd * 0.5),
                ));
                let front = cd * 0.5 - 0.03;
                let panel = 0.13_f32.min(w * 0.3);
                let (dx0, dx1, dy0, dy1) = (-hw + 0.005, hw - panel, sh + 0.01, sh + h - 0.01);
                base.add(pocket_box(
                    Vec3::new(-hw, sh, front - d),
                    Vec3::new(hw, sh + h, front),
                    [dx0 + 0.025, dy0 + 0.02],
                    [dx1 - 0.02, dy1 - 0.02],
                    d - 0.05,
                ));
                // Control-panel buttons.
                for k in 0..3 {
                    let y = sh + h * (0.7 - 0.2 * k as f32);
                    let x = hw - panel * 0.5;
                    base.add(cuboid(
                        Vec3::new(x - 0.025, y - 0.012, front),
                        Vec3::new(x + 0.025, y + 0.012, front + 0.006),
                    ));
                }
                let handle_len = (h * 0.6).min(dy1 - dy0 - 0.02);
                check_range(
                    category,
                    "handle_height",
                    p.handle_height,
                    dy0 + handle_len * 0.5,
                    dy1 - handle_len * 0.5,
                )?;
                vec![door(
                    "part",
                    Door {
                        x: (dx0, dx1),
                        y: (dy0, dy1),
                        front_z: front,
                        thickness: 0.03,
                        hinge_left: true,
                        handle_y: p.handle_height,
                        handle_len,
                        max: p.max_opening,
                    },
                )]
            }
            ObjectCategory::Refrigerator => {
                base.add(pocket_box(
                    Vec3::new(-hw, 0.0, -fz),
                    Vec3::new(hw, h, fz),
                    [-hw + 0.04, 0.1],
                    [hw - 0.04, h - 0.04],
                    d - 0.06,
                ));
                let (y0, y1) = (0.03, h - 0.005);
                let len = 0.5_f32.min((y1 - y0) * 0.5);
                check_range(
                    category,
                    "handle_height",
                    p.handle_height,
                    y0 + len * 0.5,
                    y1 - len * 0.5,
                )?;
                vec![door(
                    "part",
                    Door {
                        x: (-hw, hw),
                        y: (y0, y1),
                        front_z: fz,
                        thickness: 0.05,
                        hinge_left: false,
                        handle_y: p.handle_height,
                        handle_len: len,
                        max: p.max_opening,
                    },
                )]
            }
            ObjectCategory::WashingMachine => {
                // The drum: a square pocket behind the round door, so a hand can reach in.
                let r_door = (w * 0.34).min(0.3);
                let hole = r_door * 0.7;
                let hc_ = p.handle_height;
                base.add(pocket_box(
                    Vec3::new(-hw, 0.0, -fz),
                    Vec3::new(hw, h, fz),
                    [-hole, hc_ - hole],
                    [hole, hc_ + hole],
                    d * 0.75,
                ));
                // Control panel strip and knob at the top front.
                base.add(cuboid(
                    Vec3::new(-hw + 0.03, h - 0.12, fz),
                    Vec3::new(hw - 0.03, h - 0.03, fz + 0.01),
                ));
                base.add(prism_z([hw - 0.12, h - 0.075], 0.03, 16, fz + 0.01, fz + 0.035));
                let r = (w * 0.34).min(0.3);
                let hc = p.handle_height;
                check_range(category, "handle_height (door centre)", hc, r + 0.04, h - 0.13 - r)?;
                let thickness = 0.06;
                let ring = prism_z([0.0, hc], r, 32, fz, fz + thickness);
                let handle = bar_handle(r - 0.05, hc, fz + thickness, 0.16, true);
                let joint = revolute(Vec3::new(-r, 0.0, fz), -Vec3::Y, p.max_opening);
                vec![part("part", ring, handle, joint)]
            }
            ObjectCategory::Closet => {
                base.add(pocket_box(
                    Vec3::new(-hw, 0.0, -fz),
                    Vec3::new(hw, h, fz),
                    [-hw + 0.03, 0.08],
                    [hw - 0.03, h - 0.03],
                    d - 0.04,
                ));
                let (y0, y1) = (0.04, h - 0.005);
                let len = 0.3_f32.min((y1 - y0) * 0.5);
                check_range(
                    category,
                    "handle_height",
                    p.handle_height,
                    y0 + len * 0.5,
                    y1 - len * 0.5,
                )?;
                let t = 0.025;
                vec![
                    door(
                        "part_1",
                        Door {
                            x: (-hw, -0.003),
                            y: (y0, y1),
                            front_z: fz,
                            thickness: t,
                            hinge_left: true,
                            handle_y: p.handle_height,
                            handle_len: len,
                            max: p.max_opening,
                        },
                    ),
                    door(
                        "part_2",
                        Door {
                            x: (0.003, hw),
                            y: (y0, y1),
                            front_z: fz,
                            thickness: t,
                            hinge_left: false,
                            handle_y: p.handle_height,
                            handle_len: len,
                            max: p.max_opening,
                        },
                    ),
                ]
            }
        };
        let base_handle_triangles = base_handles.triangles.len();
        base.add(base_handles);
        let s = p.scale;
        let parts = parts
            .into_iter()
            .map(|mut part| {
                part.mesh = part.mesh.transformed(|v| v * s);
                part.joint.pivot *= s;
                if part.joint.kind == JointKind::Prismatic {
                    part.joint.limits = (part.joint.limits.0 * s, part.joint.limits.1 * s);
                }
                part
            })
            .collect();
        let obj = ArticulatedObject {
            name: category.name().into(),
            category: category.name().into(),
            base: base.mesh.transformed(|v| v * s),
            base_handle_triangles,
            parts,
            primary_part: 0,
            placement: Placement::default(),
        };
        obj.validate()?;
        Ok(obj)
    }

    /// A catalog object with its default parameters.
    pub fn catalog(category: ObjectCategory) -> Self {
        Self::from_catalog(category, &CatalogParams::default_for(category))
            .expect("catalog defaults are valid (checked by tests)")
    }

    /// The catalog category, if `category` names one.
    pub fn catalog_category(&self) -> Option<ObjectCategory> {
        ObjectCategory::from_name(&self.category).ok()
    }
}

/// Checks that `mesh` is closed and consistently oriented: every directed edge (a, b) occurs
/// exactly once and its twin (b, a) exactly once, so every edge is shared by exactly two
/// triangles. Also checks each connected piece encloses positive volume (outward winding).
pub fn check_closed(mesh: &TriMesh, what: &str) -> Result<()> {
    use std::collections::HashMap;
    mesh.validate(what)?;
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        let twin = directed.get(&(b, a)).copied().unwrap_or(0);
        if n != 1 || twin != 1 {
            return Err(Error::invalid(format!(
                "{what}: edge ({a}, {b}) is used {n} times and its twin {twin} times (need 1 and 1)"
            )));
        }
    }
    // Connected pieces (union-find over vertices) and their signed volumes.
    let mut parent: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    fn find(p: &mut [u32], mut i: u32) -> u32 {
        while p[i as usize] != i {
            p[i as usize] = p[p[i as usize] as usize];
            i = p[i as usize];
        }
        i
    }
    for t in &mesh.triangles {
        let r = find(&mut parent, t[0]);
        for &v in &t[1..] {
            let rv = find(&mut parent, v);
            parent[rv as usize] = r;
        }
    }
    let mut volume: HashMap<u32, f64> = HashMap::new();
    for (i, t) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = mesh.triangle(i);
        let v = f64::from(a.dot(b.cross(c))) / 6.0;
        *volume.entry(find(&mut parent, t[0])).or_default() += v;
    }
    if let Some((_, v)) = volume.iter().find(|(_, &v)| v <= 0.0) {
        return Err(Error::invalid(format!(
            "{what}: a closed piece has non-positive volume {v} (inward winding)"
        )));
    }
    Ok(())
}
