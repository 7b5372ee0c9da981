//! The behaviour track: one behaviour vector per frame (AAM appearance
//! parameters plus scaled head pose), the paper's parameterised sequence
//! (section 4, "a sequence of c vectors, one for each frame").
//!
//! # File format (`.track`, versions 1 and 2)
//!
//! A little-endian binary file, fast to read and write for 90,000 × 60 values:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `JPHMMTRK` |
//! | 4 | format version, `u32` (1 or 2) |
//! | 4 | header length H in bytes, `u32` |
//! | H | UTF-8 JSON header: `{"version":1,"fps":25.0,"frames":N,"dims":D,"columns":[...],"aam_id":"...","meta":{...}}` |
//! | 8·N·D | the values, `f64`, row-major (frame by frame) |
//!
//! In Python: `h = json.loads(b[16:16+H]); x = numpy.frombuffer(b, '<f8', offset=16+H).reshape(N, D)`.
//! `jphmm track export TRACK --csv FILE` writes the same data as CSV: a header
//! row `frame,<columns…>` and one row per frame.
//!
//! # Segments (version 2)
//!
//! A track may hold several clips of one person one after another, its
//! *segments*: version 2 adds `"segments":[0,s1,s2,…]` to the header, the
//! first frame of each segment (strictly increasing, starting at 0, each
//! below `frames`). Nothing is continuous across the start of a segment (a
//! cut): every model treats each segment as its own sequence. A track of one
//! segment is written as version 1 without the field, and a file without it
//! is one segment. In Python: `numpy.split(x, h.get("segments", [0])[1:])`.
//! The CSV export of a track of several segments has a second column,
//! `segment` (0, 1, …), after `frame`.
//!
//! `aam_id` names the AAM whose parameter space the track lives in (the hash
//! of its model file); rendering a track with a different AAM is refused.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::Path;

const MAGIC: &[u8; 8] = b"JPHMMTRK";
/// Track format version of a track of one segment (no `segments` field).
pub(crate) const TRACK_VERSION: u32 = 1;
/// Track format version of a track of several segments (the `segments` field).
pub(crate) const SEGMENTED_TRACK_VERSION: u32 = 2;

/// A behaviour track in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Frames per second.
    pub fps: f64,
    /// Column names, one per dimension (e.g. `c0…c52, pose_tx, …`).
    pub columns: Vec<String>,
    /// Row-major values: `frames() * dims()` numbers.
    pub data: Vec<f64>,
    /// Identifier (hash) of the AAM this track is parameterised by; empty if none.
    pub aam_id: String,
    /// Free-form provenance (source video, model, seed, …).
    pub meta: serde_json::Value,
    /// First frame of each segment (clip): `[0]` for one continuous
    /// sequence; strictly increasing, each below [`Track::frames`] (see
    /// [`Track::set_segments`] and the module docs).
    pub segments: Vec<usize>,
}

#[derive(Serialize, Deserialize)]
struct Header {
    version: u32,
    fps: f64,
    frames: usize,
    dims: usize,
    columns: Vec<String>,
    aam_id: String,
    #[serde(default)]
    meta: serde_json::Value,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    segments: Option<Vec<usize>>,
}

/// Checks a segment list against a track of `frames` frames: why it is
/// invalid, if it is.
fn check_segments(segments: &[usize], frames: usize) -> std::result::Result<(), String> {
    match segments.first() {
        None => return Err("segments: the list is empty (one segment is [0])".into()),
        Some(&s) if s != 0 => {
            return Err(format!(
                "segments: the first segment starts at frame {s}, not 0"
            ))
        }
        _ => {}
    }
    if let Some(w) = segments.windows(2).find(|w| w[1] <= w[0]) {
        return Err(format!(
            "segments: starts must be strictly increasing, got {} then {}",
            w[0], w[1]
        ));
    }
    let last = *segments.last().expect("non-empty");
    if segments.len() > 1 && last >= frames {
        return Err(format!(
            "segments: segment {} starts at frame {last}, past the last frame of a track of {frames}",
            segments.len() - 1
        ));
    }
    Ok(())
}

/// The segment starts (first frames, the first 0) of frames `from..to` of a
/// series of `n` frames cut at `segments`.
pub(crate) fn segments_within(segments: &[usize], from: usize, to: usize) -> Vec<usize> {
    let mut out = vec![0];
    out.extend(
        segments
            .iter()
            .filter(|&&s| s > from && s < to)
            .map(|s| s - from),
    );
    out
}

/// The frame range of each segment of a series of `n` frames cut at
/// `segments` (first frames, the first 0).
pub(crate) fn segment_ranges(segments: &[usize], n: usize) -> Vec<std::ops::Range<usize>> {
    segments
        .iter()
        .enumerate()
        .map(|(k, &s)| s.min(n)..segments.get(k + 1).copied().unwrap_or(n).min(n))
        .collect()
}

impl Track {
    /// A track from row-major data. Panics if `data.len()` is not a multiple of
    /// the column count (a programming error, not a user one).
    pub fn new(fps: f64, columns: Vec<String>, data: Vec<f64>, aam_id: impl Into<String>) -> Self {
        assert!(!columns.is_empty() && data.len() % columns.len() == 0);
        Track {
            fps,
            columns,
            data,
            aam_id: aam_id.into(),
            meta: serde_json::Value::Null,
            segments: vec![0],
        }
    }
    /// Number of dimensions per frame.
    pub fn dims(&self) -> usize {
        self.columns.len()
    }
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.len() / self.dims()
    }
    /// The behaviour vector of frame `i`.
    pub fn frame(&self, i: usize) -> &[f64] {
        let d = self.dims();
        &self.data[i * d..(i + 1) * d]
    }
    /// Iterator over frames.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        self.data.chunks(self.dims())
    }
    /// Duration in seconds.
    pub fn seconds(&self) -> f64 {
        self.frames() as f64 / self.fps
    }
    /// A copy of frames `from..to`, with the segments that fall in it.
    pub fn slice(&self, from: usize, to: usize) -> Track {
        let d = self.dims();
        let segments = segments_within(&self.segments, from, to);
        Track {
            fps: self.fps,
            columns: self.columns.clone(),
            data: self.data[from * d..to * d].to_vec(),
            aam_id: self.aam_id.clone(),
            meta: self.meta.clone(),
            segments,
        }
    }

    /// The frames of `ranges` one after another, each range (and each cut
    /// inside it) a segment; empty ranges are skipped. One range is
    /// [`Track::slice`].
    pub fn gather(&self, ranges: &[std::ops::Range<usize>]) -> Track {
        let ranges: Vec<_> = ranges.iter().filter(|r| !r.is_empty()).collect();
        if ranges.len() == 1 {
            return self.slice(ranges[0].start, ranges[0].end);
        }
        let d = self.dims();
        let mut out = self.slice(0, 0);
        out.segments.clear();
        for r in ranges {
            let part = self.slice(r.start, r.end);
            let at = out.frames();
            out.segments.extend(part.segments.iter().map(|s| s + at));
            out.data
                .extend_from_slice(&self.data[r.start * d..r.end * d]);
        }
        if out.segments.is_empty() {
            out.segments.push(0);
        }
        out
    }

    /// Replaces the segment list (first frames of the segments); refuses an
    /// invalid one (empty, not starting at 0, not strictly increasing, or
    /// past the end).
    pub fn set_segments(&mut self, segments: Vec<usize>) -> Result<()> {
        check_segments(&segments, self.frames()).map_err(Error::invalid)?;
        self.segments = segments;
        Ok(())
    }

    /// Number of segments.
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// The frame range of each segment.
    pub fn segment_ranges(&self) -> Vec<std::ops::Range<usize>> {
        segment_ranges(&self.segments, self.frames())
    }

    /// The number of frames of each segment.
    pub fn segment_lengths(&self) -> Vec<usize> {
        self.segment_ranges().iter().map(|r| r.len()).collect()
    }

    /// Each segment as a track of its own (one segment each).
    pub fn segment_tracks(&self) -> Vec<Track> {
        self.segment_ranges()
            .into_iter()
            .map(|r| self.slice(r.start, r.end))
            .collect()
    }

    /// The segment that frame `i` belongs to.
    pub fn segment_of(&self, i: usize) -> usize {
        self.segments.partition_point(|&s| s <= i).saturating_sub(1)
    }

    /// The tracks one after another, each (and each of its own segments) a
    /// segment of the result; fps, columns and AAM must agree, else the
    /// error names the index of the first track that differs. The result's
    /// meta is `{"segments_of": [meta of each track]}`.
    pub fn concat(tracks: &[Track]) -> std::result::Result<Track, (usize, String)> {
        let first = tracks.first().ok_or((0, "no tracks to join".to_string()))?;
        let mut data = Vec::new();
        let mut segments = Vec::new();
        for (k, t) in tracks.iter().enumerate() {
            if t.columns != first.columns {
                return Err((
                    k,
                    format!(
                        "its {} columns differ from the first track's {} ({}…)",
                        t.dims(),
                        first.dims(),
                        first
                            .columns
                            .iter()
                            .take(3)
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(",")
                    ),
                ));
            }
            if t.aam_id != first.aam_id {
                return Err((
                    k,
                    format!(
                        "it was made by AAM {} but the first track by AAM {}: project every clip with the same AAM",
                        short(&t.aam_id),
                        short(&first.aam_id)
                    ),
                ));
            }
            if (t.fps - first.fps).abs() > 1e-9 * first.fps {
                return Err((
                    k,
                    format!(
                        "its frame rate {} differs from the first track's {}",
                        t.fps, first.fps
                    ),
                ));
            }
            if t.frames() == 0 {
                return Err((k, "it has no frames".to_string()));
            }
            let at = data.len() / first.dims();
            segments.extend(t.segments.iter().map(|s| s + at));
            data.extend_from_slice(&t.data);
        }
        let mut out = Track::new(first.fps, first.columns.clone(), data, first.aam_id.clone());
        out.segments = segments;
        out.meta = serde_json::json!({
            "segments_of": tracks.iter().map(|t| t.meta.clone()).collect::<Vec<_>>()
        });
        Ok(out)
    }

    /// Serialises to the binary format described in the module docs.
    pub(crate) fn to_bytes(&self) -> Vec<u8> {
        let segmented = self.segments.len() > 1;
        let version = if segmented {
            SEGMENTED_TRACK_VERSION
        } else {
            TRACK_VERSION
        };
        let header = Header {
            version,
            fps: self.fps,
            frames: self.frames(),
            dims: self.dims(),
            columns: self.columns.clone(),
            aam_id: self.aam_id.clone(),
            meta: self.meta.clone(),
            segments: segmented.then(|| self.segments.clone()),
        };
        let h = serde_json::to_vec(&header).expect("header serialises");
        let mut out = Vec::with_capacity(16 + h.len() + 8 * self.data.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&(h.len() as u32).to_le_bytes());
        out.extend_from_slice(&h);
        for v in &self.data {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Parses the binary format; `path` is used only in error messages.
    pub(crate) fn from_bytes(bytes: &[u8], path: &Path) -> Result<Track> {
        let bad = |m: &str| Error::parse(path, m.to_string());
        if bytes.len() < 16 || &bytes[..8] != MAGIC {
            return Err(bad("not a jphmm track file (bad magic); tracks are made by `jphmm aam project` or `jphmm generate`"));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if !(TRACK_VERSION..=SEGMENTED_TRACK_VERSION).contains(&version) {
            return Err(bad(&format!("track format version {version} is not supported (this jphmm reads versions {TRACK_VERSION} and {SEGMENTED_TRACK_VERSION})")));
        }
        let hlen = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        if bytes.len() < 16 + hlen {
            return Err(bad("truncated header"));
        }
        let header: Header = serde_json::from_slice(&bytes[16..16 + hlen])
            .map_err(|e| bad(&format!("invalid header: {e}")))?;
        if header.dims == 0 || header.columns.len() != header.dims {
            return Err(bad(
                "header: dims must be positive and match the number of columns",
            ));
        }
        if !(header.fps.is_finite() && header.fps > 0.0) {
            return Err(bad("header: fps must be positive"));
        }
        let n = header.frames * header.dims;
        let body = &bytes[16 + hlen..];
        if body.len() != 8 * n {
            return Err(bad(&format!(
                "truncated or padded: header promises {} frames × {} dims ({} bytes of values), file has {} bytes",
                header.frames, header.dims, 8 * n, body.len()
            )));
        }
        let segments = header.segments.unwrap_or_else(|| vec![0]);
        check_segments(&segments, header.frames).map_err(|e| bad(&e))?;
        let mut data = Vec::with_capacity(n);
        for (i, c) in body.chunks_exact(8).enumerate() {
            let v = f64::from_le_bytes(c.try_into().unwrap());
            if !v.is_finite() {
                return Err(bad(&format!(
                    "value at frame {}, column {} is not finite",
                    i / header.dims,
                    i % header.dims
                )));
            }
            data.push(v);
        }
        Ok(Track {
            fps: header.fps,
            columns: header.columns,
            data,
            aam_id: header.aam_id,
            meta: header.meta,
            segments,
        })
    }

    /// Reads a track file.
    pub fn read(path: &Path) -> Result<Track> {
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut b = Vec::new();
        f.read_to_end(&mut b).map_err(|e| Error::io(path, e))?;
        Track::from_bytes(&b, path)
    }

    /// Writes a track file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::io::write_bytes_atomic(path, &self.to_bytes())
    }

    /// Writes the CSV export: header `frame,<columns>`, one row per frame;
    /// a track of several segments has the column `segment` after `frame`.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let segmented = self.segments.len() > 1;
        crate::io::write_atomic(path, |w| {
            write!(w, "frame")?;
            if segmented {
                write!(w, ",segment")?;
            }
            for c in &self.columns {
                write!(w, ",{c}")?;
            }
            writeln!(w)?;
            let mut seg = 0;
            for (i, r) in self.rows().enumerate() {
                write!(w, "{i}")?;
                if segmented {
                    while seg + 1 < self.segments.len() && self.segments[seg + 1] <= i {
                        seg += 1;
                    }
                    write!(w, ",{seg}")?;
                }
                for v in r {
                    write!(w, ",{v:?}")?;
                }
                writeln!(w)?;
            }
            Ok(())
        })
    }

    /// Errors unless this track was made with the AAM identified by `aam_id`.
    pub fn require_aam(&self, aam_id: &str, path: &Path) -> Result<()> {
        if self.aam_id != aam_id {
            return Err(Error::parse(
                path,
                format!(
                    "track was made by AAM {} but the AAM given is {}: project the video again with this AAM (`jphmm aam project`)",
                    short(&self.aam_id),
                    short(aam_id)
                ),
            ));
        }
        Ok(())
    }
}

/// Reads track files and joins them ([`Track::concat`]): each file's track
/// becomes a segment (or its segments) of the result. An error names the
/// file that cannot be read or does not match the first.
pub fn concat_files(paths: &[std::path::PathBuf]) -> Result<Track> {
    if paths.len() < 2 {
        return Err(Error::invalid(format!(
            "track concat needs at least two tracks, got {}",
            paths.len()
        )));
    }
    let tracks = paths
        .iter()
        .map(|p| Track::read(p))
        .collect::<Result<Vec<_>>>()?;
    let mut out = Track::concat(&tracks).map_err(|(k, m)| Error::parse(&paths[k], m))?;
    out.meta = serde_json::json!({
        "concat": paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "segments_of": tracks.iter().map(|t| t.meta.clone()).collect::<Vec<_>>(),
    });
    Ok(out)
}

fn short(id: &str) -> &str {
    if id.is_empty() {
        "(none)"
    } else {
        &id[..id.len().min(12)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Track {
        let cols = vec!["c0".to_string(), "c1".to_string(), "pose_s".to_string()];
        let data = (0..30).map(|i| i as f64 * 0.5 - 3.0).collect();
        let mut t = Track::new(25.0, cols, data, "abc123");
        t.meta = serde_json::json!({"source": "test"});
        t
    }

    #[test]
    fn round_trip() {
        let t = sample();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.track");
        t.write(&p).unwrap();
        assert_eq!(Track::read(&p).unwrap(), t);
        assert_eq!(t.frames(), 10);
        assert_eq!(t.frame(2), &[0.0, 0.5, 1.0]);
    }

    #[test]
    fn rejects_truncation_and_garbage() {
        let t = sample();
        let b = t.to_bytes();
        let p = Path::new("t.track");
        let e = Track::from_bytes(&b[..b.len() - 3], p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.track: truncated"), "{e}");
        assert!(Track::from_bytes(b"hello world, not a track", p).is_err());
        let mut nan = b.clone();
        let n = nan.len();
        nan[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(Track::from_bytes(&nan, p)
            .unwrap_err()
            .to_string()
            .contains("not finite"));
    }

    #[test]
    fn aam_mismatch_is_refused() {
        let t = sample();
        assert!(t.require_aam("abc123", Path::new("t")).is_ok());
        let e = t
            .require_aam("zzz", Path::new("t"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("project the video again"));
    }

    fn two_segments() -> Track {
        let mut t = sample();
        t.set_segments(vec![0, 4]).unwrap();
        t
    }

    #[test]
    fn segments_round_trip_and_one_segment_stays_version_1() {
        let one = sample();
        assert_eq!(
            u32::from_le_bytes(one.to_bytes()[8..12].try_into().unwrap()),
            1
        );
        assert!(!String::from_utf8_lossy(&one.to_bytes()).contains("segments"));
        let t = two_segments();
        let b = t.to_bytes();
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 2);
        let back = Track::from_bytes(&b, Path::new("t.track")).unwrap();
        assert_eq!(back, t);
        assert_eq!(back.segment_ranges(), vec![0..4, 4..10]);
        assert_eq!(back.segment_lengths(), vec![4, 6]);
        assert_eq!((back.segment_of(3), back.segment_of(4)), (0, 1));
        // a slice keeps the cuts inside it
        assert_eq!(t.slice(2, 8).segments, vec![0, 2]);
        assert_eq!(t.slice(4, 8).segments, vec![0]);
    }

    #[test]
    fn invalid_segment_lists_are_refused_naming_the_file() {
        let t = two_segments();
        let b = t.to_bytes();
        let hlen = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
        let header = std::str::from_utf8(&b[16..16 + hlen]).unwrap().to_string();
        for (bad, why) in [
            ("[4,0]", "first segment starts at frame 4"),
            ("[0,6,4]", "strictly increasing"),
            ("[0,4,4]", "strictly increasing"),
            ("[0,10]", "past the last frame"),
            ("[]", "empty"),
        ] {
            let h = header.replace("[0,4]", bad);
            let mut nb = b[..12].to_vec();
            nb.extend_from_slice(&(h.len() as u32).to_le_bytes());
            nb.extend_from_slice(h.as_bytes());
            nb.extend_from_slice(&b[16 + hlen..]);
            let e = Track::from_bytes(&nb, Path::new("clips.track"))
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("clips.track") && e.contains(why),
                "{bad}: {e}"
            );
            assert_eq!(e.lines().count(), 1);
        }
        assert!(sample().set_segments(vec![0, 3, 2]).is_err());
    }

    #[test]
    fn concat_joins_segments_and_refuses_other_spaces() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, c) = (
            dir.path().join("a.track"),
            dir.path().join("b.track"),
            dir.path().join("c.track"),
        );
        sample().write(&a).unwrap();
        two_segments().write(&b).unwrap();
        let j = concat_files(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(j.segments, vec![0, 10, 14]);
        assert_eq!(j.frames(), 20);
        assert_eq!(j.frame(10), sample().frame(0));
        let mut other = sample();
        other.aam_id = "zzz".into();
        other.write(&c).unwrap();
        let e = concat_files(&[a.clone(), c.clone()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.track") && e.contains("AAM"), "{e}");
        let cols = Track::new(25.0, vec!["x".into()], vec![1.0; 5], "abc123");
        cols.write(&c).unwrap();
        let e = concat_files(&[a.clone(), c.clone()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.track") && e.contains("columns"), "{e}");
        let e = concat_files(&[a.clone(), dir.path().join("missing.track")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.track"), "{e}");
    }

    #[test]
    fn csv_export_of_segments_has_a_segment_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        two_segments().write_csv(&p).unwrap();
        let s = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "frame,segment,c0,c1,pose_s");
        assert!(
            lines[4].starts_with("3,0,") && lines[5].starts_with("4,1,"),
            "{s}"
        );
    }

    #[test]
    fn csv_export() {
        let t = sample();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        t.write_csv(&p).unwrap();
        let s = std::fs::read_to_string(&p).unwrap();
        let mut lines = s.lines();
        assert_eq!(lines.next().unwrap(), "frame,c0,c1,pose_s");
        assert_eq!(lines.next().unwrap(), "0,-3.0,-2.5,-2.0");
        assert_eq!(s.lines().count(), 11);
    }
}
