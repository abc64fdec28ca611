//! Evaluation of generated motion. [`success`]: does a sample reach the object, touch the part and
//! move it the way the prompt asked (the model issue's acceptance check; the fuller metric suite
//! is issue #7).
pub mod success;
