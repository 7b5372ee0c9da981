//! Stimulus pools (paper section 6.3: "a pool of 46 examples of each type of
//! sequence"): generated behaviour tracks, one directory per experiment under
//! `stimuli/<experiment>/`, described by a [`manifest::Manifest`].

pub mod manifest;
