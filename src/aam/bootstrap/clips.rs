//! The bootstrap over several clips of one person: the clips' frames are
//! joined into one source ([`crate::video::clips::Clips`]), so one AAM is
//! built from every clip's mark-up and every clip is tracked from its own
//! annotated frames. This module maps the clips' own files into the join
//! and back:
//!
//! - [`join_annotations`]: each clip's annotation directory, checked against
//!   that clip (errors name the clip's own file), copied into one directory
//!   with the frame numbers offset by the clip's first frame in the join;
//! - [`JoinedOracle`]: each clip's ground truth, looked up by joined frame;
//! - [`split_markup`]: a round's worst frames (written by [`super::run`]
//!   under their joined numbers) copied under each clip's own frame numbers,
//!   one directory per clip, for `jphmm annotate --video CLIP --start DIR`.

use crate::error::{Error, Result};
use crate::video::file::LandmarkLookup;
use crate::video::{annotations, FrameSource, Landmarks};
use std::path::{Path, PathBuf};

/// Frame `i` of a join whose clips start at `starts` as (clip, local frame).
pub fn locate(starts: &[usize], i: usize) -> (usize, usize) {
    let k = starts.partition_point(|&s| s <= i).saturating_sub(1);
    (k, i - starts[k])
}

/// The frame range of each clip of `frames` (by [`FrameSource::clip_starts`]).
pub fn clip_ranges(frames: &dyn FrameSource) -> Vec<std::ops::Range<usize>> {
    let starts = frames.clip_starts();
    let n = frames.len();
    starts
        .iter()
        .enumerate()
        .map(|(k, &s)| s..starts.get(k + 1).copied().unwrap_or(n))
        .collect()
}

/// Checks that `paths` names one file per clip of `frames`; `what` names the list.
fn check_count(frames: &dyn FrameSource, paths: &[PathBuf], what: &str) -> Result<()> {
    let n = frames.clip_starts().len();
    if paths.len() != n {
        return Err(Error::invalid(format!(
            "{} {what} for {n} clips: give one per clip",
            paths.len()
        )));
    }
    Ok(())
}

/// Copies each clip's annotation directory `dirs[k]` into `to` (created),
/// every `.pts` under its frame number plus the clip's first frame in
/// `frames`. Each directory is first read and checked against its own clip
/// (frames exist, points inside the image), so errors name the clip's file.
/// Returns the number of annotated frames of each clip.
pub fn join_annotations(
    frames: &dyn FrameSource,
    dirs: &[PathBuf],
    to: &Path,
) -> Result<Vec<usize>> {
    check_count(frames, dirs, "annotation directories")?;
    std::fs::create_dir_all(to).map_err(|e| Error::io(to, e))?;
    let mut counts = Vec::with_capacity(dirs.len());
    for (dir, range) in dirs.iter().zip(clip_ranges(frames)) {
        let ann = annotations::read_dir(dir, None, false)?;
        annotations::check_against_video(dir, &ann, range.len(), frames.size())?;
        for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
            let p = e.map_err(|e| Error::io(dir, e))?.path();
            if let Some(f) = annotations::frame_of(&p, "pts") {
                let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
                crate::io::write_bytes_atomic(&annotations::pts_path(to, f + range.start), &bytes)?;
            }
        }
        counts.push(ann.len());
    }
    Ok(counts)
}

/// Each clip's ground-truth landmarks (a landmark CSV or an annotation
/// directory per clip), looked up by frame of the join.
pub struct JoinedOracle {
    starts: Vec<usize>,
    lookups: Vec<LandmarkLookup>,
}

impl JoinedOracle {
    /// Reads `paths[k]` for clip `k` of `frames`.
    pub fn read(frames: &dyn FrameSource, paths: &[PathBuf]) -> Result<JoinedOracle> {
        check_count(frames, paths, "oracles")?;
        Ok(JoinedOracle {
            starts: frames.clip_starts(),
            lookups: paths
                .iter()
                .map(|p| LandmarkLookup::read(p))
                .collect::<Result<_>>()?,
        })
    }

    /// The landmarks of frame `i` of the join (an error naming the clip's
    /// file and its own frame number when it has none).
    pub fn get(&self, i: usize) -> Result<Landmarks> {
        let (k, j) = locate(&self.starts, i);
        self.lookups[k].get(j)
    }
}

/// One clip's share of a round's worst frames.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipMarkup {
    /// The clip (0-based).
    pub clip: usize,
    /// Its frames to mark up, the clip's own frame numbers, worst first.
    pub frames: Vec<usize>,
    /// The directory holding them (`NNNNNN.png` and the fitted `NNNNNN.pts`,
    /// under the clip's own frame numbers).
    pub dir: PathBuf,
}

/// Copies the `worst` frames of a round (in `round_dir` under their joined
/// numbers, as [`super::run`] writes them) to `round_dir/clip_K/` (K from 1)
/// under each clip's own frame number. Returns one entry per clip with
/// worst frames, in clip order.
pub fn split_markup(
    frames: &dyn FrameSource,
    round_dir: &Path,
    worst: &[usize],
) -> Result<Vec<ClipMarkup>> {
    let starts = frames.clip_starts();
    let mut out: Vec<ClipMarkup> = Vec::new();
    for k in 0..starts.len() {
        let mine: Vec<(usize, usize)> = worst
            .iter()
            .map(|&f| (f, locate(&starts, f)))
            .filter(|(_, (c, _))| *c == k)
            .map(|(f, (_, j))| (f, j))
            .collect();
        if mine.is_empty() {
            continue;
        }
        let dir = round_dir.join(format!("clip_{}", k + 1));
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        for &(f, j) in &mine {
            for (from, to) in [
                (
                    annotations::png_path(round_dir, f),
                    annotations::png_path(&dir, j),
                ),
                (
                    annotations::pts_path(round_dir, f),
                    annotations::pts_path(&dir, j),
                ),
            ] {
                let bytes = std::fs::read(&from).map_err(|e| Error::io(&from, e))?;
                crate::io::write_bytes_atomic(&to, &bytes)?;
            }
        }
        out.push(ClipMarkup {
            clip: k,
            frames: mine.iter().map(|&(_, j)| j).collect(),
            dir,
        });
    }
    Ok(out)
}

/// Copies the frames annotated in the joined directory `joined` (an
/// oracle's mark-up, under joined frame numbers) that clip `k`'s own
/// directory `dirs[k]` lacks into it, under the clip's frame numbers: the
/// clips' directories then hold every frame the loop was given. Returns the
/// number of frames copied.
pub fn write_back(frames: &dyn FrameSource, joined: &Path, dirs: &[PathBuf]) -> Result<usize> {
    check_count(frames, dirs, "annotation directories")?;
    let starts = frames.clip_starts();
    let mut copied = 0;
    let mut entries: Vec<(usize, PathBuf)> = Vec::new();
    for e in std::fs::read_dir(joined).map_err(|e| Error::io(joined, e))? {
        let p = e.map_err(|e| Error::io(joined, e))?.path();
        if let Some(f) = annotations::frame_of(&p, "pts") {
            entries.push((f, p));
        }
    }
    entries.sort();
    for (f, p) in entries {
        if f >= frames.len() {
            continue;
        }
        let (k, j) = locate(&starts, f);
        let own = annotations::read_dir(&dirs[k], None, true)?;
        if own.contains_key(&j) {
            continue;
        }
        let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
        crate::io::write_bytes_atomic(&annotations::pts_path(&dirs[k], j), &bytes)?;
        copied += 1;
    }
    Ok(copied)
}
