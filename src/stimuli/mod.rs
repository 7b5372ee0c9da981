//! Stimulus pools (paper section 6.3: "a pool of 46 examples of each type of
//! sequence"): generated behaviour tracks, one directory per experiment under
//! `stimuli/<experiment>/`, described by a [`manifest::Manifest`].
//!
//! - [`layout`] — where an experiment's intermediate outputs live (`work/<experiment>/`);
//! - [`manifest`] — the pool's `manifest.json`;
//! - [`pools`] — building a pool, validation and contact sheets;
//! - [`export`] — GIF, PNG-frame and MP4 export of one stimulus.

pub mod export;
pub mod layout;
pub mod manifest;
pub mod pools;
