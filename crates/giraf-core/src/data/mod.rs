//! The data engine: synthetic locomotion and object interactions for the 52-joint skeleton,
//! contact-based augmentation with CCD IK, the ParaHome loader, per-frame labels, shards and
//! splits. See docs/data.md.
pub mod parahome;
pub mod preview;
pub mod sequence;

pub use sequence::{Action, HandUse, MotionSequence, ObjectSpec, Provenance, Segment, FPS};
pub mod augment;
pub mod corpus;
pub mod gait;
pub mod ik;
pub mod interaction;
pub mod labels;
pub mod limits;
pub mod quality;
pub mod rig;
pub mod shard;
pub mod stats;
pub mod synth;
pub mod text;
pub mod trajectory;
