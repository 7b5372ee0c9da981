//! Several clips of one person as one frame source: [`Clips`] joins frame
//! sources (or landmarked videos) of one frame size and rate, one after
//! another. Frame `i` of the join is local frame `i − start(k)` of clip `k`
//! ([`Clips::locate`]); [`FrameSource::clip_starts`] gives the clips' first
//! frames, so that tracking restarts at each clip's first frame and the
//! projected track has one segment per clip ([`crate::track`]).

use super::{FrameSource, Landmarks, VideoSource};
use crate::error::{Error, Result};
use image::RgbImage;

/// Clips joined one after another (see the module docs).
pub struct Clips<S: FrameSource + ?Sized> {
    parts: Vec<Box<S>>,
    starts: Vec<usize>,
    len: usize,
}

impl<S: FrameSource + ?Sized> Clips<S> {
    /// Joins `parts`: at least one, each with frames, all of the first
    /// one's frame size and rate (errors name the clip).
    pub fn new(parts: Vec<Box<S>>) -> Result<Clips<S>> {
        let first = parts
            .first()
            .ok_or_else(|| Error::invalid("no clips to join"))?;
        let (size, fps) = (first.size(), first.fps());
        let mut starts = Vec::with_capacity(parts.len());
        let mut len = 0;
        for (k, p) in parts.iter().enumerate() {
            if p.is_empty() {
                return Err(Error::invalid(format!(
                    "clip {} ({}) has no frames",
                    k + 1,
                    p.describe()
                )));
            }
            if p.size() != size {
                return Err(Error::invalid(format!(
                    "clip {} ({}) is {}×{}, but clip 1 ({}) is {}×{}: the clips of one AAM share a frame size",
                    k + 1,
                    p.describe(),
                    p.size().0,
                    p.size().1,
                    first.describe(),
                    size.0,
                    size.1
                )));
            }
            if (p.fps() - fps).abs() > 1e-6 * fps.abs().max(1.0) {
                return Err(Error::invalid(format!(
                    "clip {} ({}) is at {} fps, but clip 1 ({}) is at {fps} fps",
                    k + 1,
                    p.describe(),
                    p.fps(),
                    first.describe()
                )));
            }
            starts.push(len);
            len += p.len();
        }
        Ok(Clips { parts, starts, len })
    }

    /// Number of clips.
    pub fn count(&self) -> usize {
        self.parts.len()
    }

    /// Clip `k`.
    pub fn clip(&self, k: usize) -> &S {
        &self.parts[k]
    }

    /// The first frame of clip `k` in the join.
    pub fn start(&self, k: usize) -> usize {
        self.starts[k]
    }

    /// Frame `i` of the join as (clip, frame of that clip); `None` past the end.
    pub fn locate(&self, i: usize) -> Option<(usize, usize)> {
        if i >= self.len {
            return None;
        }
        let k = self.starts.partition_point(|&s| s <= i) - 1;
        Some((k, i - self.starts[k]))
    }

    fn located(&self, i: usize) -> Result<(usize, usize)> {
        self.locate(i).ok_or_else(|| {
            Error::invalid(format!(
                "{}: frame {i} is out of range ({} frames)",
                self.describe(),
                self.len
            ))
        })
    }
}

impl<S: FrameSource + ?Sized> FrameSource for Clips<S> {
    fn len(&self) -> usize {
        self.len
    }
    fn fps(&self) -> f64 {
        self.parts[0].fps()
    }
    fn size(&self) -> (u32, u32) {
        self.parts[0].size()
    }
    fn image(&self, i: usize) -> Result<RgbImage> {
        let (k, j) = self.located(i)?;
        self.parts[k].image(j)
    }
    fn describe(&self) -> String {
        let names: Vec<String> = self.parts.iter().map(|p| p.describe()).collect();
        format!("{} clips ({})", self.parts.len(), names.join(" + "))
    }
    fn has_frame(&self, i: usize) -> bool {
        self.locate(i)
            .is_some_and(|(k, j)| self.parts[k].has_frame(j))
    }
    fn clip_starts(&self) -> Vec<usize> {
        self.starts.clone()
    }
}

impl<S: VideoSource + ?Sized> VideoSource for Clips<S> {
    /// The first clip's point count; [`Clips::new_landmarked`] checks that every clip has it.
    fn n_points(&self) -> usize {
        self.parts[0].n_points()
    }
    fn landmarks(&self, i: usize) -> Result<Landmarks> {
        let (k, j) = self.located(i)?;
        self.parts[k].landmarks(j)
    }
}

impl<S: VideoSource + ?Sized> Clips<S> {
    /// Joins landmarked clips ([`Clips::new`]), which must also share a point count.
    pub fn new_landmarked(parts: Vec<Box<S>>) -> Result<Clips<S>> {
        let c = Clips::new(parts)?;
        let np = c.parts[0].n_points();
        if let Some((k, p)) = c.parts.iter().enumerate().find(|(_, p)| p.n_points() != np) {
            return Err(Error::invalid(format!(
                "clip {} ({}) has {} landmarks per frame, but clip 1 ({}) has {np}",
                k + 1,
                p.describe(),
                p.n_points(),
                c.parts[0].describe()
            )));
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Flat(usize, (u32, u32), u8);
    impl FrameSource for Flat {
        fn len(&self) -> usize {
            self.0
        }
        fn fps(&self) -> f64 {
            25.0
        }
        fn size(&self) -> (u32, u32) {
            self.1
        }
        fn image(&self, i: usize) -> Result<RgbImage> {
            if i >= self.0 {
                return Err(Error::invalid("out of range"));
            }
            Ok(RgbImage::from_pixel(
                self.1 .0,
                self.1 .1,
                image::Rgb([self.2, i as u8, 0]),
            ))
        }
        fn describe(&self) -> String {
            format!("flat{}", self.2)
        }
    }

    #[test]
    fn frames_map_to_their_clip_and_local_frame() {
        let parts: Vec<Box<dyn FrameSource>> =
            vec![Box::new(Flat(3, (4, 4), 1)), Box::new(Flat(2, (4, 4), 2))];
        let c = Clips::new(parts).unwrap();
        assert_eq!(c.len(), 5);
        assert_eq!(c.clip_starts(), vec![0, 3]);
        assert_eq!(c.locate(2), Some((0, 2)));
        assert_eq!(c.locate(3), Some((1, 0)));
        assert_eq!(c.locate(5), None);
        assert_eq!(c.image(4).unwrap().get_pixel(0, 0).0, [2, 1, 0]);
        assert!(c.image(5).is_err());
        let bad: Vec<Box<dyn FrameSource>> =
            vec![Box::new(Flat(3, (4, 4), 1)), Box::new(Flat(2, (4, 5), 2))];
        let e = Clips::new(bad).err().unwrap().to_string();
        assert!(e.contains("clip 2 (flat2)") && e.contains("4×5"), "{e}");
        // A view over some frames keeps the clips' starts, in view frames.
        let map: std::collections::BTreeMap<usize, Landmarks> = [1, 2, 4]
            .into_iter()
            .map(|f| (f, vec![[1.0, 1.0]]))
            .collect();
        let view = crate::video::file::Landmarked::new(&c, &map, "test").unwrap();
        assert_eq!(view.clip_starts(), vec![0, 2]);
        let map: std::collections::BTreeMap<usize, Landmarks> =
            [3, 4].into_iter().map(|f| (f, vec![[1.0, 1.0]])).collect();
        let view = crate::video::file::Landmarked::new(&c, &map, "test").unwrap();
        assert_eq!(view.clip_starts(), vec![0], "one clip in the view");
        let empty: Vec<Box<dyn FrameSource>> =
            vec![Box::new(Flat(3, (4, 4), 1)), Box::new(Flat(0, (4, 4), 2))];
        let e = Clips::new(empty).err().unwrap().to_string();
        assert!(e.contains("clip 2") && e.contains("no frames"), "{e}");
    }
}
