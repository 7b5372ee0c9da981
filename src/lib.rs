//! # jphmm — generative models of talking-head behaviour
//!
//! A reproduction of *Modelling talking head behaviour* (BMVC 2003): the Joint
//! Pathlet HMM, its three baselines, and the forced-choice psychophysics
//! experiment that compares them.
//!
//! The modules follow the pipeline, top to bottom; each imports only from the
//! modules above it:
//!
//! 1. [`video`] — the video-source abstraction, and imported image sequences.
//! 2. [`actor`] — the synthetic talking-head actor, the embedded default video.
//! 3. [`track`] — the behaviour track, one parameter vector per frame (a file
//!    format; it depends on no stage).
//! 4. [`aam`] — the Active Appearance Model: shape, texture and combined models;
//!    projection of frames to parameters (a [`track::Track`]); rendering of
//!    parameters to frames.
//! 5. [`hmm`] — the Gaussian HMM engine (Baum–Welch, Viterbi, conditional Gaussians).
//! 6. [`pathlet`] — pathlet space (section 5.1).
//! 7. [`models`] — `jphmm`, `appearance_hmm`, `pathlet_hmm`,
//!    `smoothed_pathlet_hmm` and `original`.
//! 8. [`figures`] — the paper's figures.
//! 9. [`experiment`] — experiment protocol files.
//! 10. [`stimuli`] — stimulus pools.
//! 11. [`results`] — the session results schema, shared by session, pilot and analysis.
//! 12. [`session`] — the timed side-by-side forced-choice harness.
//!     Beside it, [`annotate`]: the mark-up tool, correcting frames' landmarks by hand.
//! 13. [`serve`] — online sessions: the same session in participants' browsers.
//! 14. [`pilot`] — simulated observers.
//! 15. [`analyse`] — Table 1 and its statistics.
//! 16. [`demo`] — every stage above on one experiment file, with a stage cache.
//!
//! [`bench`] holds the speed benchmarks behind `jphmm bench`; [`cli`] holds
//! the command-line front end; [`error`], [`gif`], [`io`],
//! [`linalg`], [`progress`] and [`stats`] are shared helpers.

pub mod error;
pub mod gif;
pub mod io;
pub mod linalg;
pub mod progress;
pub mod stats;

pub mod aam;
pub mod actor;
pub mod analyse;
pub mod annotate;
pub mod bench;
pub mod demo;
pub mod experiment;
pub mod figures;
pub mod hmm;
pub mod models;
pub mod pathlet;
pub mod pilot;
pub mod results;
pub mod serve;
pub mod session;
pub mod stimuli;
pub mod track;
pub mod video;

pub mod cli;

pub use error::{Error, Result};
