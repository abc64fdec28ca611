//! Evaluation of generated motion. [`success`]: does a sample reach the object, touch the part and
//! move it the way the prompt asked (the model issue's acceptance check; the fuller metric suite
//! is issue #7). [`physical`]: penetration, contact distance and jitter with exact geometry (the
//! DNO issue's before/after measure). [`metrics`]: issue #7's metric maths (docs/metrics.md).
pub mod metrics;
pub mod physical;
pub mod success;
