//! The video-source abstraction: what the Active Appearance Model reads.
//!
//! A [`FrameSource`] is a sequence of RGB frames; a [`VideoSource`] is a
//! frame source whose every frame has a fixed number of landmark points.
//! Three kinds provide a `VideoSource`: the synthetic actor
//! ([`crate::actor`]), imported image sequences with landmark files (this
//! module's [`sequence`]), and video files whose landmarks cover every frame
//! ([`file`]). A video file with landmarks for only some frames is a
//! `FrameSource` plus annotations; [`file::Landmarked`] views it as a
//! `VideoSource` over the annotated frames (to build an AAM) or over fitted
//! landmarks (to project a track). The AAM depends only on this trait, never on
//! where the frames come from, and assumes no particular landmark layout or
//! point count.

use crate::error::{Error, Result};
use image::RgbImage;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub mod annotations;
pub mod clips;
pub mod file;
pub mod sequence;

/// One frame's landmark points, in pixel coordinates with the origin at the
/// top-left corner of the top-left pixel's centre (0-based).
pub type Landmarks = Vec<[f64; 2]>;

/// A sequence of frames: RGB images of one size at one frame rate, with or
/// without landmarks. Everything that reads frames takes this trait; what
/// needs landmarks too takes [`VideoSource`].
pub trait FrameSource: Sync {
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
    /// The image of frame `i` (0-based).
    fn image(&self, i: usize) -> Result<RgbImage>;
    /// A short human-readable description (used in model metadata).
    fn describe(&self) -> String;
    /// True if frame `i` has an image: every frame below [`FrameSource::len`],
    /// unless the source holds only some frames (a directory of frames to
    /// mark up).
    fn has_frame(&self, i: usize) -> bool {
        i < self.len()
    }
    /// The first frame of each clip when the source joins several clips
    /// ([`clips::Clips`]): tracking never carries across a clip's start, and
    /// a projected track has a segment per clip. One clip: `[0]`.
    fn clip_starts(&self) -> Vec<usize> {
        vec![0]
    }
}

/// A sequence of landmarked frames: a [`FrameSource`] whose every frame has
/// the same number of landmark points.
pub trait VideoSource: FrameSource {
    /// Number of landmark points per frame (the same for every frame).
    fn n_points(&self) -> usize;
    /// The landmarks of frame `i` (0-based).
    fn landmarks(&self, i: usize) -> Result<Landmarks>;
}

/// Reads the image file `path` as RGB and checks that it is `size`, the
/// other frames' size; errors name the file.
pub(crate) fn read_image(path: &Path, size: (u32, u32)) -> Result<RgbImage> {
    let img = image::open(path)
        .map_err(|e| Error::parse(path, format!("cannot read image: {e}")))?
        .to_rgb8();
    if img.dimensions() != size {
        return Err(Error::parse(
            path,
            format!(
                "image is {}×{}, but the other frames are {}×{}",
                img.width(),
                img.height(),
                size.0,
                size.1
            ),
        ));
    }
    Ok(img)
}

/// The width and height of the image file `path`, read from its header;
/// errors name the file.
pub fn image_size(path: &Path) -> Result<(u32, u32)> {
    image::image_dimensions(path).map_err(|e| Error::parse(path, format!("cannot read image: {e}")))
}

/// Checks landmarks for some frames against a video of `n_frames` frames of
/// `size`: every frame exists, and every point lies inside the image (pixel
/// centres at whole coordinates, so the image spans −0.5 to `w − 0.5`).
/// `file_of(frame)` is the file the frame's landmarks came from; with
/// `name_frame` (one file holding many frames) messages also name the frame.
pub(crate) fn check_frames_inside(
    map: &BTreeMap<usize, Landmarks>,
    n_frames: usize,
    size: (u32, u32),
    file_of: impl Fn(usize) -> PathBuf,
    name_frame: bool,
) -> Result<()> {
    let (w, h) = (size.0 as f64, size.1 as f64);
    for (&frame, pts) in map {
        let path = file_of(frame);
        if frame >= n_frames {
            return Err(Error::parse(
                &path,
                format!("annotates frame {frame}, but the video has {n_frames} frames (0-based)"),
            ));
        }
        if let Some(k) = pts
            .iter()
            .position(|p| p[0] < -0.5 || p[1] < -0.5 || p[0] > w - 0.5 || p[1] > h - 0.5)
        {
            let at = if name_frame {
                format!("frame {frame}: ")
            } else {
                String::new()
            };
            return Err(Error::parse(
                &path,
                format!(
                    "{at}point {} ({:.1}, {:.1}) lies outside the {}×{} frame",
                    k + 1,
                    pts[k][0],
                    pts[k][1],
                    size.0,
                    size.1
                ),
            ));
        }
    }
    Ok(())
}
