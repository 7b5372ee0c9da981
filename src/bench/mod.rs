//! The speed benchmarks behind `jphmm bench …`, whose numbers are in
//! docs/measurements.md: one module per pipeline stage, each returning a
//! result struct that the command line prints.
//!
//! * [`actor`] — actor rendering and landmark speed.
//! * [`aam`] — AAM build, render and projection speed, reconstruction PSNR.
//! * [`hmm`] — Gaussian HMM EM iteration speed on the paper's workloads.
//! * [`models`] — behaviour-model training and generation speed.
//! * [`pools`] — stimulus pool generation speed.
//!
//! AAM fitting and online sessions have theirs beside their code:
//! [`crate::aam::fit::bench`] and [`crate::serve::bench`].
//!
//! Every figure is a median over repeated runs. A "median" here is the
//! upper median `v[n/2]` of the sorted runs (a run that was measured), except
//! where a module says otherwise.

pub mod aam;
pub mod actor;
pub mod hmm;
pub mod models;
pub mod pools;

/// The upper median `v[n/2]` of the sorted values; NaN for none.
pub use crate::stats::upper_median;
