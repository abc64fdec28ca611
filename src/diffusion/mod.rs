//! The diffusion process, apart from the network: noise schedule, the x0 training objective,
//! DDIM sampling. Long-horizon chaining and conditioning live in [`crate::generate`].
pub mod ddim;
pub mod loss;
pub mod schedule;

pub use ddim::{ddim_timesteps, Ddim};
pub use loss::{x0_loss, FrameCounts, LossMasks, LossWeights};
pub use schedule::{DiffusionConfig, NoiseSchedule};
