//! Progress reporting: the one callback shape every long stage reports
//! through.
//!
//! A stage calls its [`Progress`] with the number of work items it has just
//! finished (frames sampled, frames projected, EM iterations, subjects,
//! runs), from any thread. The stage also says in advance how many items it
//! will report in all (e.g. [`crate::aam::BuildOptions::work`],
//! [`crate::models::TrainOptions::work`]), so a caller can draw a bar of
//! known length; the command line draws it with `cli::progress`.

/// Progress callback: called with the number of work items just finished.
/// Pass [`NONE`] (or `&|_| {}`) to ignore.
pub type Progress<'a> = &'a (dyn Fn(u64) + Sync);

/// A [`Progress`] that ignores every report.
pub const NONE: Progress<'static> = &|_| {};
