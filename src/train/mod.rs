//! Training (native only): windows and homogeneous batches from a corpus, the training loop with
//! checkpoints and resume, and the loss-curve plot.
pub mod carry_on;
pub mod checkpoint;
pub mod config;
pub mod dataset;
pub mod ema;
pub mod head_fit;
pub mod init_from;
pub mod intent_fit;
pub mod loss;
pub mod parallel_step;
pub mod plot;
pub mod text_cache;
pub mod text_gap;
pub mod trainer;

pub use config::{ModelShape, TrainConfig};
pub use loss::{x0_loss, FrameCounts, LossMasks, LossWeights};
pub use trainer::{train, TrainHistory, TrainOptions};
