//! The data engine: synthetic locomotion and object interactions for the 52-joint skeleton,
//! contact-based augmentation with CCD IK, the ParaHome loader, per-frame labels, shards and
//! splits. See docs/data.md.
pub mod parahome;
pub mod preview;
pub mod sequence;

pub use sequence::{Action, HandUse, MotionSequence, ObjectSpec, Provenance, Segment, FPS};
pub mod limits;
pub mod rig;
pub mod ik;
pub mod trajectory;
pub mod gait;
pub mod interaction;
pub mod text;
pub mod synth;
pub mod labels;
pub mod shard;
pub mod augment;
pub mod quality;
pub mod corpus;
pub mod stats;
