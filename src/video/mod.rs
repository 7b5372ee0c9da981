//! The video-source abstraction: what the Active Appearance Model reads.
//!
//! A [`VideoSource`] is a sequence of frames, each an RGB image with a fixed
//! number of landmark points. Two kinds provide it: the synthetic actor
//! ([`crate::actor`]) and imported image sequences with landmark files
//! (this module's [`sequence`]), and video files whose landmarks cover every
//! frame ([`file`]). A video file with landmarks for only some frames is a
//! [`file::FrameSource`] plus annotations; [`file::Landmarked`] views it as a
//! `VideoSource` over the annotated frames (to build an AAM) or over fitted
//! landmarks (to project a track). The AAM depends only on this trait, never on
//! where the frames come from, and assumes no particular landmark layout or
//! point count.

use crate::error::Result;
use image::RgbImage;

pub mod annotations;
pub mod file;
pub mod sequence;

/// One frame's landmark points, in pixel coordinates with the origin at the
/// top-left corner of the top-left pixel's centre (0-based).
pub type Landmarks = Vec<[f64; 2]>;

/// A sequence of landmarked frames.
pub trait VideoSource: Sync {
    /// Number of frames.
    fn len(&self) -> usize;
    /// True if there are no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frames per second.
    fn fps(&self) -> f64;
    /// Image width and height in pixels (the same for every frame).
    fn size(&self) -> (u32, u32);
    /// Number of landmark points per frame (the same for every frame).
    fn n_points(&self) -> usize;
    /// The landmarks of frame `i` (0-based).
    fn landmarks(&self, i: usize) -> Result<Landmarks>;
    /// The image of frame `i` (0-based).
    fn image(&self, i: usize) -> Result<RgbImage>;
    /// A short human-readable description (used in model metadata).
    fn describe(&self) -> String;
}
