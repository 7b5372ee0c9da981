//! Video files (`.mp4`, `.webm`, `.mkv`, `.avi`, anything ffmpeg decodes) as
//! frame sources, and the landmarks that may sit beside them.
//!
//! **Decoding.** The frame size and rate come from `ffprobe` (the first video
//! stream's `width`, `height` and `avg_frame_rate`, falling back to
//! `r_frame_rate`); `ffprobe` also lists every decoded frame's size, so that a
//! size change mid-video is an error naming the first frame that differs
//! (container formats such as MPEG-TS allow it; a raw RGB stream cannot
//! represent it). The frames are then piped from an `ffmpeg` subprocess as raw
//! `rgb24` (`-f rawvideo -pix_fmt rgb24 -fps_mode passthrough`, one output
//! frame per decoded frame) into an unnamed temporary file, which is read by
//! offset (`frame i` is the `3·w·h` bytes at `i·3·w·h`).
//!
//! Decoding once to a raw file, rather than seeking with ffmpeg, is chosen
//! because fitting and the bootstrap read every frame several times (once per
//! round) and in parallel, while seeking in compressed video is only
//! frame-exact when ffmpeg decodes from the previous key frame, costing up to
//! a group of pictures per access; reading a raw frame by offset costs one
//! `pread` and is safe from many threads. The price is disk space:
//! `3·w·h` bytes per frame (192 KiB at 256×256, 2.9 GB for ten minutes at
//! 25 fps), released when the source is dropped.
//!
//! **Landmarks beside a file** `talk.mp4` (both optional, at most one):
//! - `talk.annotations/`: an annotation directory ([`super::annotations`]:
//!   one 1-based iBUG `.pts` per annotated frame, named by the 0-based frame
//!   number);
//! - `talk.landmarks.csv`: a landmark CSV `frame,x0,y0,x1,y1,…` (0-based
//!   pixel coordinates, the actor's `landmarks.csv` format) whose `frame`
//!   column lists the annotated frames in increasing order — every frame, or
//!   only some ([`parse_sparse_csv`]).
//!
//! A video with landmarks for every frame is a full [`VideoSource`]; one with
//! landmarks for some frames is a [`FrameSource`] plus annotations, and
//! [`Landmarked`] is the [`VideoSource`] view over the annotated frames (what
//! `aam build` reads) or over fitted landmarks (what `aam project` reads after
//! `aam fit`).

use super::{annotations, FrameSource, Landmarks, VideoSource};
use crate::error::{Error, Result};
use image::RgbImage;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// File extensions treated as video files (case-insensitive); any other
/// regular file given as `--video` is also tried with ffmpeg.
pub const VIDEO_EXTENSIONS: [&str; 7] = ["mp4", "webm", "mkv", "avi", "mov", "ts", "y4m"];

/// Every frame of a source decoded once and held in memory (`3·w·h` bytes
/// per frame), for loops that read the whole video many times.
pub struct InMemory {
    frames: Vec<RgbImage>,
    fps: f64,
    size: (u32, u32),
    what: String,
    clip_starts: Vec<usize>,
}

impl InMemory {
    /// Frames that [`InMemory::hold_if_modest`] keeps in memory: at most 4 GiB.
    pub(crate) const MODEST_BYTES: u64 = 4 << 30;

    /// `src` decoded into memory if that takes at most
    /// [`InMemory::MODEST_BYTES`], else `src` itself: for work that reads
    /// every frame several times.
    pub fn hold_if_modest(src: Box<dyn FrameSource>) -> Result<Box<dyn FrameSource>> {
        Ok(if InMemory::bytes_for(src.as_ref()) <= Self::MODEST_BYTES {
            Box::new(InMemory::load(src.as_ref())?)
        } else {
            src
        })
    }

    /// Decodes every frame of `src` (in parallel).
    pub fn load(src: &dyn FrameSource) -> Result<InMemory> {
        use rayon::prelude::*;
        let frames = (0..src.len())
            .into_par_iter()
            .map(|i| src.image(i))
            .collect::<Result<Vec<_>>>()?;
        Ok(InMemory {
            frames,
            fps: src.fps(),
            size: src.size(),
            what: src.describe(),
            clip_starts: src.clip_starts(),
        })
    }
    /// Bytes `load` would hold for `src`.
    pub(crate) fn bytes_for(src: &dyn FrameSource) -> u64 {
        let (w, h) = src.size();
        3 * w as u64 * h as u64 * src.len() as u64
    }
}

impl FrameSource for InMemory {
    fn len(&self) -> usize {
        self.frames.len()
    }
    fn fps(&self) -> f64 {
        self.fps
    }
    fn size(&self) -> (u32, u32) {
        self.size
    }
    fn image(&self, i: usize) -> Result<RgbImage> {
        self.frames
            .get(i)
            .cloned()
            .ok_or_else(|| Error::invalid(format!("{}: frame {i} is out of range", self.what)))
    }
    fn describe(&self) -> String {
        self.what.clone()
    }
    fn clip_starts(&self) -> Vec<usize> {
        self.clip_starts.clone()
    }
}

/// True if `path` names a regular file (a video file rather than a directory).
pub fn is_video_file(path: &Path) -> bool {
    path.is_file()
}

/// The install hint shown when ffmpeg or ffprobe cannot be run.
pub(crate) const INSTALL_HINT: &str =
    "install ffmpeg (`apt-get install ffmpeg`, or run ./scripts/test)";

/// `ffprobe -show_entries ENTRIES -of FORMAT` on the first video stream of `path`.
fn ffprobe_video(path: &Path, entries: &str, format: &str) -> Result<Vec<u8>> {
    let p = path.to_string_lossy();
    run_tool(
        "ffprobe",
        &[
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            entries,
            "-of",
            format,
            &p,
        ],
        path,
    )
}

fn run_tool(tool: &str, args: &[&str], path: &Path) -> Result<Vec<u8>> {
    let out = Command::new(tool)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| {
            Error::invalid(format!(
                "{}: cannot run {tool} ({e}); {INSTALL_HINT}",
                path.display()
            ))
        })?;
    if !out.status.success() {
        let msg = String::from_utf8_lossy(&out.stderr);
        let first = msg.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
        return Err(Error::parse(
            path,
            format!("{tool} cannot read this video: {}", first.trim()),
        ));
    }
    Ok(out.stdout)
}

fn parse_rate(s: &str) -> Option<f64> {
    let (n, d) = s.split_once('/').unwrap_or((s, "1"));
    let (n, d): (f64, f64) = (n.trim().parse().ok()?, d.trim().parse().ok()?);
    let r = n / d;
    (r.is_finite() && r > 0.0).then_some(r)
}

/// A decoded video file (see the module docs).
pub struct VideoFile {
    path: PathBuf,
    fps: f64,
    size: (u32, u32),
    n: usize,
    raw: std::fs::File,
}

impl std::fmt::Debug for VideoFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoFile")
            .field("path", &self.path)
            .field("fps", &self.fps)
            .field("size", &self.size)
            .field("frames", &self.n)
            .finish()
    }
}

impl VideoFile {
    /// Probes and decodes `path`. `fps` overrides the container's frame rate.
    pub fn open(path: &Path, fps: Option<f64>) -> Result<VideoFile> {
        if !path.is_file() {
            return Err(Error::io(
                path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such video file"),
            ));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        if super::sequence::IMAGE_EXTENSIONS.contains(&ext.as_str()) {
            return Err(not_video(path));
        }
        let ((w, h), rate) = probe_stream(path, fps)?;
        let n = count_frames(path, (w, h))?;
        let raw = decode_raw(path, (w, h), n)?;
        Ok(VideoFile {
            path: path.to_path_buf(),
            fps: rate,
            size: (w, h),
            n,
            raw,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The error for an image given where a video file is expected.
fn not_video(path: &Path) -> Error {
    Error::parse(
        path,
        "is an image, not a video: give a video file (.mp4, .webm, …), or the directory of an image sequence",
    )
}

/// The first video stream's frame size and rate (`fps` if given, else
/// ffprobe's `avg_frame_rate`, then `r_frame_rate`); an image is refused.
fn probe_stream(path: &Path, fps: Option<f64>) -> Result<((u32, u32), f64)> {
    let stream = ffprobe_video(
        path,
        "stream=width,height,avg_frame_rate,r_frame_rate:format=format_name",
        "default=noprint_wrappers=1",
    )?;
    let text = String::from_utf8_lossy(&stream);
    let field = |k: &str| {
        text.lines().find_map(|l| {
            l.strip_prefix(&format!("{k}="))
                .map(|v| v.trim().to_string())
        })
    };
    // ffmpeg reads a single image as a one-frame video (image2, png_pipe, …).
    if field("format_name").is_some_and(|f| f == "image2" || f.ends_with("_pipe")) {
        return Err(not_video(path));
    }
    let (w, h) = match (
        field("width").and_then(|v| v.parse::<u32>().ok()),
        field("height").and_then(|v| v.parse::<u32>().ok()),
    ) {
        (Some(w), Some(h)) if w > 0 && h > 0 => (w, h),
        _ => {
            return Err(Error::parse(
                path,
                "ffprobe finds no video stream with a frame size",
            ))
        }
    };
    let rate = match fps {
        Some(f) if f.is_finite() && f > 0.0 => f,
        Some(f) => return Err(Error::invalid(format!("--fps must be positive, got {f}"))),
        None => field("avg_frame_rate")
            .and_then(|r| parse_rate(&r))
            .or_else(|| field("r_frame_rate").and_then(|r| parse_rate(&r)))
            .ok_or_else(|| Error::parse(path, "ffprobe reports no frame rate; give --fps"))?,
    };
    Ok(((w, h), rate))
}

/// The number of decoded frames, every one of `size`: a change mid-video is
/// an error naming the first frame that differs.
fn count_frames(path: &Path, (w, h): (u32, u32)) -> Result<usize> {
    let frames = ffprobe_video(path, "frame=width,height", "csv=p=0")?;
    let mut n = 0usize;
    for line in String::from_utf8_lossy(&frames).lines() {
        let line = line.trim().trim_end_matches(',');
        if line.is_empty() {
            continue;
        }
        let (fw, fh) = line.split_once(',').unwrap_or((line, ""));
        let (fw, fh): (u32, u32) = match (fw.trim().parse(), fh.trim().parse()) {
            (Ok(a), Ok(b)) => (a, b),
            _ => {
                return Err(Error::parse(
                    path,
                    format!("ffprobe lists frame {n} with an unreadable size {line:?}"),
                ))
            }
        };
        if (fw, fh) != (w, h) {
            return Err(Error::parse(
                path,
                format!(
                    "frame {n} is {fw}×{fh} but the video starts at {w}×{h}: the frame size changes mid-video"
                ),
            ));
        }
        n += 1;
    }
    if n == 0 {
        return Err(Error::parse(path, "the video has no decodable frames"));
    }
    Ok(n)
}

/// Decodes the `n` frames of `size` with ffmpeg into an unnamed temporary
/// file of raw `rgb24` frames (see the module docs).
fn decode_raw(path: &Path, (w, h): (u32, u32), n: usize) -> Result<std::fs::File> {
    let p = path.to_string_lossy();
    let mut raw = tempfile::tempfile().map_err(|e| Error::io(std::env::temp_dir(), e))?;
    let mut child = Command::new("ffmpeg")
        .args([
            "-v",
            "error",
            "-nostdin",
            "-i",
            &p,
            "-map",
            "0:v:0",
            "-fps_mode",
            "passthrough",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            Error::invalid(format!(
                "{}: cannot run ffmpeg ({e}); {INSTALL_HINT}",
                path.display()
            ))
        })?;
    let mut stdout = child.stdout.take().expect("piped stdout");
    let mut stderr = child.stderr.take().expect("piped stderr");
    let err_thread = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let mut buf = vec![0u8; 1 << 20];
    let mut total: u64 = 0;
    loop {
        let k = stdout.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if k == 0 {
            break;
        }
        raw.write_all(&buf[..k])
            .map_err(|e| Error::io(std::env::temp_dir(), e))?;
        total += k as u64;
    }
    let status = child.wait().map_err(|e| Error::io(path, e))?;
    let msg = err_thread.join().unwrap_or_default();
    if !status.success() {
        let first = msg.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
        return Err(Error::parse(
            path,
            format!("ffmpeg cannot decode this video: {}", first.trim()),
        ));
    }
    let fb = 3 * w as u64 * h as u64;
    if total != fb * n as u64 {
        return Err(Error::parse(
            path,
            format!(
                "ffmpeg decoded {} bytes, not {n} frames of {w}×{h} RGB ({} bytes): the stream is damaged",
                total,
                fb * n as u64
            ),
        ));
    }
    Ok(raw)
}

impl FrameSource for VideoFile {
    fn len(&self) -> usize {
        self.n
    }
    fn fps(&self) -> f64 {
        self.fps
    }
    fn size(&self) -> (u32, u32) {
        self.size
    }
    fn image(&self, i: usize) -> Result<RgbImage> {
        use std::os::unix::fs::FileExt;
        if i >= self.n {
            return Err(Error::invalid(format!(
                "{}: frame {i} is out of range: the video has {} frames",
                self.path.display(),
                self.n
            )));
        }
        let (w, h) = self.size;
        let fb = 3 * w as usize * h as usize;
        let mut buf = vec![0u8; fb];
        self.raw
            .read_exact_at(&mut buf, (i * fb) as u64)
            .map_err(|e| Error::io(&self.path, e))?;
        Ok(RgbImage::from_raw(w, h, buf).expect("buffer of w·h·3 bytes"))
    }
    fn describe(&self) -> String {
        format!(
            "video file {} ({} frames at {} fps, {}x{})",
            self.path.display(),
            self.n,
            self.fps,
            self.size.0,
            self.size.1
        )
    }
}

/// Parses a landmark CSV `frame,x0,y0,…` whose `frame` column lists some
/// frames (whole numbers, strictly increasing), 0-based pixel coordinates.
pub(crate) fn parse_sparse_csv(text: &str, path: &Path) -> Result<BTreeMap<usize, Landmarks>> {
    Ok(parse_sparse_csv_rows(text, path, FrameOrder::Increasing)?
        .into_iter()
        .map(|(f, (pts, _))| (f, pts))
        .collect())
}

/// The order the rows of a sparse landmark CSV must list their frames in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FrameOrder {
    /// Strictly increasing, as a tracker writes them (a video's landmarks).
    Increasing,
    /// Any order, each frame once (hand corrections, written in the order they
    /// were made).
    Any,
}

/// Parses a landmark CSV `frame,x0,y0,x1,y1,…` (at least 3 points) whose rows
/// are some frames, in `order`; returns each frame's landmarks (0-based
/// pixels) and the 1-based line it came from. Errors name the file and line.
pub(crate) fn parse_sparse_csv_rows(
    text: &str,
    path: &Path,
    order: FrameOrder,
) -> Result<BTreeMap<usize, (Landmarks, usize)>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, head) = lines
        .next()
        .ok_or_else(|| Error::parse(path, "file is empty: expected a header row"))?;
    let cols: Vec<&str> = head.split(',').map(str::trim).collect();
    if cols.first() != Some(&"frame") || cols.len() < 7 || (cols.len() - 1) % 2 != 0 {
        return Err(Error::at_line(
            path,
            1,
            "header must be frame,x0,y0,x1,y1,… with at least 3 points",
        ));
    }
    let np = (cols.len() - 1) / 2;
    for i in 0..np {
        if cols[1 + 2 * i] != format!("x{i}") || cols[2 + 2 * i] != format!("y{i}") {
            return Err(Error::at_line(
                path,
                1,
                format!(
                    "header columns {} and {} should be x{i},y{i}",
                    2 + 2 * i,
                    3 + 2 * i
                ),
            ));
        }
    }
    let mut out = BTreeMap::new();
    let mut last: Option<usize> = None;
    for (i, l) in lines {
        let ln = i + 1;
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(Error::at_line(
                path,
                ln,
                format!(
                    "expected {} fields (as in the header), found {}",
                    cols.len(),
                    f.len()
                ),
            ));
        }
        let frame: usize = f[0].parse().map_err(|_| {
            Error::at_line(path, ln, format!("frame is not a whole number: {:?}", f[0]))
        })?;
        if order == FrameOrder::Increasing && last.is_some_and(|p| frame <= p) {
            return Err(Error::at_line(
                path,
                ln,
                format!(
                    "frame {frame} is not after the previous row's frame (frames must increase)"
                ),
            ));
        }
        last = Some(frame);
        let mut pts = Vec::with_capacity(np);
        for k in 0..np {
            let mut xy = [0.0; 2];
            for (a, v) in xy.iter_mut().enumerate() {
                let c = 1 + 2 * k + a;
                *v = f[c]
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        Error::at_line(
                            path,
                            ln,
                            format!(
                                "column {} ({}) is not a finite number: {:?}",
                                c + 1,
                                cols[c],
                                f[c]
                            ),
                        )
                    })?;
            }
            pts.push(xy);
        }
        if out.insert(frame, (pts, ln)).is_some() {
            return Err(Error::at_line(
                path,
                ln,
                format!("frame {frame} appears twice"),
            ));
        }
    }
    if out.is_empty() {
        return Err(Error::parse(path, "no data rows after the header"));
    }
    Ok(out)
}

/// Landmarks of some frames read from a file ([`read_landmarks`]), looked up
/// by frame; a missing frame is an error naming the file.
pub struct LandmarkLookup {
    path: PathBuf,
    map: BTreeMap<usize, Landmarks>,
}

impl LandmarkLookup {
    /// Reads `path` (see [`read_landmarks`]).
    pub fn read(path: &Path) -> Result<LandmarkLookup> {
        Ok(LandmarkLookup {
            path: path.to_path_buf(),
            map: read_landmarks(path)?,
        })
    }

    /// The landmarks of `frame`.
    pub fn get(&self, frame: usize) -> Result<Landmarks> {
        self.map
            .get(&frame)
            .cloned()
            .ok_or_else(|| Error::parse(&self.path, format!("has no landmarks for frame {frame}")))
    }
}

/// Reads landmarks for some frames from `path`: an annotation directory of
/// `.pts` ([`annotations::read_dir`]) or a (sparse) landmark CSV.
pub fn read_landmarks(path: &Path) -> Result<BTreeMap<usize, Landmarks>> {
    let map = if path.is_dir() {
        annotations::read_dir(path, None, false)?
    } else {
        parse_sparse_csv(&crate::io::read_to_string(path)?, path)?
    };
    // One point count throughout.
    if let Some((&f0, first)) = map.iter().next() {
        if let Some((&f, l)) = map.iter().find(|(_, l)| l.len() != first.len()) {
            let at = if path.is_dir() {
                annotations::pts_path(path, f)
            } else {
                path.to_path_buf()
            };
            return Err(Error::parse(
                at,
                format!(
                    "frame {f} has {} points but frame {f0} has {}",
                    l.len(),
                    first.len()
                ),
            ));
        }
    }
    Ok(map)
}

/// Checks annotations against a video: every frame exists and every point
/// lies inside the image (naming the file and frame).
pub fn check_landmarks(
    path: &Path,
    map: &BTreeMap<usize, Landmarks>,
    n_frames: usize,
    size: (u32, u32),
) -> Result<()> {
    if path.is_dir() {
        return annotations::check_against_video(path, map, n_frames, size);
    }
    super::check_frames_inside(map, n_frames, size, |_| path.to_path_buf(), true)
}

/// Where landmarks beside a video file may sit: `(talk.annotations/, talk.landmarks.csv)`.
pub fn beside_paths(video: &Path) -> (PathBuf, PathBuf) {
    let stem = video
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = video.parent().unwrap_or(Path::new(""));
    (
        dir.join(format!("{stem}.annotations")),
        dir.join(format!("{stem}.landmarks.csv")),
    )
}

/// The landmarks beside `video`, if any: (their path, landmarks by frame).
pub fn landmarks_beside(video: &Path) -> Result<Option<(PathBuf, BTreeMap<usize, Landmarks>)>> {
    let (d, c) = beside_paths(video);
    match (d.is_dir(), c.is_file()) {
        (true, true) => Err(Error::invalid(format!(
            "{}: both {} and {} hold landmarks for it; keep one",
            video.display(),
            d.display(),
            c.display()
        ))),
        (true, false) => Ok(Some((d.clone(), read_landmarks(&d)?))),
        (false, true) => Ok(Some((c.clone(), read_landmarks(&c)?))),
        (false, false) => Ok(None),
    }
}

/// A [`VideoSource`] view: the frames `index` of `frames`, with `landmarks`
/// (one per listed frame). Over every frame with tracked landmarks it is a
/// whole landmarked video; over the annotated frames it is what an AAM is
/// built from.
///
/// `F` is anything that dereferences to a frame source: the source itself
/// borrowed (`&dyn FrameSource`, `&ActorVideo`) or owned (`Box<VideoFile>`).
pub struct Landmarked<F>
where
    F: Deref + Sync,
    F::Target: FrameSource,
{
    frames: F,
    index: Vec<usize>,
    landmarks: Vec<Landmarks>,
    n_points: usize,
    note: String,
}

impl<F> Landmarked<F>
where
    F: Deref + Sync,
    F::Target: FrameSource,
{
    /// The view over the frames in `map` (which must be non-empty, with one
    /// point count, and frames inside the video).
    pub fn new(frames: F, map: &BTreeMap<usize, Landmarks>, note: &str) -> Result<Self> {
        let n_points = map.values().next().map_or(0, |l| l.len());
        if let Some((&f, _)) = map
            .iter()
            .find(|(&f, l)| l.len() != n_points || f >= frames.len())
        {
            return Err(Error::invalid(format!(
                "{}: landmarks for frame {f} do not fit the video ({} frames, {n_points} points)",
                frames.describe(),
                frames.len()
            )));
        }
        Ok(Landmarked {
            index: map.keys().copied().collect(),
            landmarks: map.values().cloned().collect(),
            frames,
            n_points,
            note: note.to_string(),
        })
    }
    /// The view over every frame, `landmarks[i]` for frame `i`.
    pub fn all(frames: F, landmarks: Vec<Landmarks>, note: &str) -> Result<Self> {
        let map: BTreeMap<usize, Landmarks> = landmarks.into_iter().enumerate().collect();
        if map.len() != frames.len() {
            return Err(Error::invalid(format!(
                "{}: {} landmark sets for {} frames",
                frames.describe(),
                map.len(),
                frames.len()
            )));
        }
        Self::new(frames, &map, note)
    }
    /// True if every frame of the underlying video has landmarks.
    pub fn is_complete(&self) -> bool {
        self.index.len() == self.frames.len()
    }
    /// The underlying frame index of view frame `i`.
    pub fn frame_index(&self, i: usize) -> usize {
        self.index[i]
    }
}

impl<F> FrameSource for Landmarked<F>
where
    F: Deref + Sync,
    F::Target: FrameSource,
{
    fn len(&self) -> usize {
        self.index.len()
    }
    fn fps(&self) -> f64 {
        self.frames.fps()
    }
    fn size(&self) -> (u32, u32) {
        self.frames.size()
    }
    fn image(&self, i: usize) -> Result<RgbImage> {
        match self.index.get(i) {
            Some(&f) => self.frames.image(f),
            None => Err(Error::invalid(format!(
                "{}: frame {i} is out of range",
                self.describe()
            ))),
        }
    }
    fn describe(&self) -> String {
        if self.is_complete() {
            format!("{} with {}", self.frames.describe(), self.note)
        } else {
            format!(
                "{} frames of {} annotated in {}",
                self.index.len(),
                self.frames.describe(),
                self.note
            )
        }
    }
    /// The view frames where the underlying clips start (a clip with no
    /// frame in the view has none).
    fn clip_starts(&self) -> Vec<usize> {
        let mut out: Vec<usize> = Vec::new();
        for s in self.frames.clip_starts() {
            let i = self.index.partition_point(|&f| f < s);
            if i < self.index.len() && out.last() != Some(&i) {
                out.push(i);
            }
        }
        if out.first() != Some(&0) {
            out.insert(0, 0);
        }
        out
    }
}

impl<F> VideoSource for Landmarked<F>
where
    F: Deref + Sync,
    F::Target: FrameSource,
{
    fn n_points(&self) -> usize {
        self.n_points
    }
    fn landmarks(&self, i: usize) -> Result<Landmarks> {
        self.landmarks.get(i).cloned().ok_or_else(|| {
            Error::invalid(format!("{}: frame {i} is out of range", self.describe()))
        })
    }
}

/// Opens a video file with the landmarks beside it (see the module docs) as
/// a [`VideoSource`]: every frame when the landmarks cover them all, else the
/// annotated frames only.
pub fn open_landmarked(path: &Path, fps: Option<f64>) -> Result<Landmarked<Box<VideoFile>>> {
    let video = VideoFile::open(path, fps)?;
    let (lp, map) = landmarks_beside(path)?.ok_or_else(|| {
        let (d, c) = beside_paths(path);
        Error::invalid(format!(
            "{}: no landmarks beside the video (looked for {} and {}); mark up frames with `jphmm annotate` and fit the rest with `jphmm aam fit`",
            path.display(),
            d.display(),
            c.display()
        ))
    })?;
    if map.is_empty() {
        return Err(Error::parse(&lp, "holds no annotated frames"));
    }
    check_landmarks(&lp, &map, video.len(), video.size())?;
    let note = lp.display().to_string();
    Landmarked::new(Box::new(video), &map, &note)
}
