//! The diffusion process, apart from the network and the training loss (`train::loss`): noise
//! schedule, DDIM sampling. Long-horizon chaining and conditioning live in [`crate::generate`].
pub mod ddim;
pub mod schedule;

pub use ddim::{ddim_timesteps, Ddim};
pub use schedule::{DiffusionConfig, MaskInit, NoiseSchedule, ARRIVAL_SPEED_M_S};
