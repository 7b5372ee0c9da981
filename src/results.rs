//! The session results schema, shared by `session` (which writes it), `pilot`
//! (which simulates it) and `analyse` (which reads it).
//!
//! # Files
//!
//! A session produces two files under the results directory (see
//! [`session_paths`]):
//!
//! * `results/<experiment>/<subject>_<session>.csv` — one row per trial, in the
//!   column order of [`COLUMNS`], with a header line. Rows are appended and
//!   fsynced the moment a trial ends ([`ResultsWriter`]), so a crash loses at
//!   most the trial in progress; a torn last line left by a crash is detected
//!   and dropped on `--resume` ([`ResultsWriter::open_append`]).
//! * `results/<experiment>/<subject>_<session>.json` — the session's metadata
//!   ([`SessionMeta`]), written atomically.
//!
//! `<session>` is the session's start time in UTC, `YYYYMMDDTHHMMSSZ`
//! ([`session_id`]). The schema version is [`RESULTS_VERSION`]; it is stored
//! in the JSON sidecar. The CSV is plain RFC 4180 (fields quoted when needed),
//! readable with `pandas.read_csv` or R's `read.csv`.
//!
//! # Row values
//!
//! | column | values |
//! |---|---|
//! | `experiment`, `subject`, `session` | non-empty identifiers, the same on every row of a file |
//! | `block` | `practice`, or the block number `1`, `2`, … |
//! | `trial` | 1-based index within the session, counting practice trials; unique within the session |
//! | `comparison` | the non-JPHMM model: `original`, `appearance_hmm`, `pathlet_hmm`, `smoothed_pathlet_hmm` |
//! | `left_stimulus`, `right_stimulus` | stimulus ids (non-empty) |
//! | `left_model`, `right_model` | `jphmm` on one side, the `comparison` model on the other |
//! | `jphmm_side` | `left` or `right`: the side whose model is `jphmm` |
//! | `response` | `left`, `right`, or `none` (timeout) |
//! | `chose_jphmm` | `1` if `response == jphmm_side`, `0` otherwise, empty on timeout |
//! | `rt_ms` | response time in ms from the response window's onset (finite, ≥ 0); empty on timeout |
//! | `onset_unix_ms` | wall-clock time of the stimulus onset, ms since the Unix epoch |
//! | `frames_shown`, `frames_dropped` | playback frame counts (shown + dropped = the stimulus frames) |
//! | `playback_ms` | measured playback duration in ms (optional column: older files stop at `frames_dropped`) |
//!
//! Extra columns after the seventeen are tolerated by the reader (and
//! ignored), so later versions may add columns at the end.

use crate::error::{Error, Result};
use crate::stimuli::manifest::MODEL_NAMES;
use std::collections::{BTreeMap, HashSet};
use std::fmt;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Version of the results schema, recorded in every [`SessionMeta`].
pub const RESULTS_VERSION: u32 = 1;

/// Number of required leading columns; files written before `playback_ms`
/// existed have exactly these and are still read.
pub const REQUIRED_COLUMNS: usize = 17;

/// The CSV columns, in order. The first [`REQUIRED_COLUMNS`] are required;
/// `playback_ms` (the measured playback duration) may be absent in older files.
pub const COLUMNS: [&str; 18] = [
    "experiment",
    "subject",
    "session",
    "block",
    "trial",
    "comparison",
    "left_stimulus",
    "right_stimulus",
    "left_model",
    "right_model",
    "jphmm_side",
    "response",
    "chose_jphmm",
    "rt_ms",
    "onset_unix_ms",
    "frames_shown",
    "frames_dropped",
    "playback_ms",
];

/// The name of the model whose preference Table 1 measures.
pub const JPHMM: &str = "jphmm";

/// The four comparison models, in the row order of the paper's Table 1.
pub const COMPARISONS: [&str; 4] = [
    "original",
    "appearance_hmm",
    "pathlet_hmm",
    "smoothed_pathlet_hmm",
];

/// The block a trial belongs to: `practice` or a recorded block `1`, `2`, ….
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Block {
    /// A practice trial (recorded, excluded from the analysis).
    Practice,
    /// Recorded block number (1-based).
    Number(u32),
}

impl fmt::Display for Block {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Block::Practice => f.write_str("practice"),
            Block::Number(n) => write!(f, "{n}"),
        }
    }
}

impl FromStr for Block {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s == "practice" {
            return Ok(Block::Practice);
        }
        match s.parse::<u32>() {
            Ok(n) if n >= 1 && !s.starts_with('+') => Ok(Block::Number(n)),
            _ => Err(format!(
                "block {s:?} is neither \"practice\" nor a block number 1, 2, …"
            )),
        }
    }
}

/// A side of the screen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The left stimulus.
    Left,
    /// The right stimulus.
    Right,
}

impl Side {
    /// `"left"` or `"right"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
    /// The other side.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Side {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "left" => Ok(Side::Left),
            "right" => Ok(Side::Right),
            _ => Err(format!("side {s:?} is neither \"left\" nor \"right\"")),
        }
    }
}

/// One trial: one row of a session CSV.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialRecord {
    /// Experiment name (from the experiment file).
    pub experiment: String,
    /// Subject id (see [`validate_subject_id`]).
    pub subject: String,
    /// Session id: its start time, `YYYYMMDDTHHMMSSZ` ([`session_id`]).
    pub session: String,
    /// Practice or recorded block number.
    pub block: Block,
    /// 1-based index within the session, counting practice trials too.
    pub trial: u32,
    /// The other model: `original` | `appearance_hmm` | `pathlet_hmm` | `smoothed_pathlet_hmm`.
    pub comparison: String,
    /// Stimulus id shown on the left.
    pub left_stimulus: String,
    /// Stimulus id shown on the right.
    pub right_stimulus: String,
    /// Model of the left stimulus.
    pub left_model: String,
    /// Model of the right stimulus.
    pub right_model: String,
    /// The side showing the JPHMM stimulus.
    pub jphmm_side: Side,
    /// The subject's choice; `None` on timeout (`"none"` in the CSV).
    pub response: Option<Side>,
    /// Whether the subject chose the JPHMM stimulus; `None` on timeout.
    pub chose_jphmm: Option<bool>,
    /// Response time in ms from the response window's onset; `None` on timeout.
    pub rt_ms: Option<f64>,
    /// Wall-clock stimulus onset, ms since the Unix epoch.
    pub onset_unix_ms: u64,
    /// Frames presented during playback.
    pub frames_shown: u32,
    /// Frames presented late or dropped during playback.
    pub frames_dropped: u32,
    /// Measured playback duration in ms (first frame's onset to the end of the last);
    /// `None` in files that predate the column or when not measured.
    pub playback_ms: Option<f64>,
}

fn check_id(what: &str, s: &str) -> std::result::Result<(), String> {
    if s.is_empty() {
        return Err(format!("{what} is empty"));
    }
    if s.chars().any(char::is_control) {
        return Err(format!("{what} {s:?} contains control characters"));
    }
    Ok(())
}

impl TrialRecord {
    /// Whether this is a practice trial.
    pub fn is_practice(&self) -> bool {
        self.block == Block::Practice
    }

    /// Whether the subject did not respond in time.
    pub fn is_timeout(&self) -> bool {
        self.response.is_none()
    }

    /// Checks the row's internal consistency: known model names, `jphmm` on
    /// `jphmm_side` and the comparison model on the other side, `chose_jphmm`
    /// equal to `response == jphmm_side` (empty exactly on timeout), `rt_ms`
    /// finite and non-negative (empty exactly on timeout), `trial ≥ 1`.
    /// Returns what is wrong, in words.
    pub fn validate(&self) -> std::result::Result<(), String> {
        check_id("experiment", &self.experiment)?;
        check_id("subject", &self.subject)?;
        check_id("session", &self.session)?;
        check_id("left_stimulus", &self.left_stimulus)?;
        check_id("right_stimulus", &self.right_stimulus)?;
        if self.trial == 0 {
            return Err("trial is 0; trials are numbered from 1".into());
        }
        if !COMPARISONS.contains(&self.comparison.as_str()) {
            return Err(format!(
                "unknown comparison {:?}: expected one of {}",
                self.comparison,
                COMPARISONS.join(", ")
            ));
        }
        for (col, m) in [
            ("left_model", &self.left_model),
            ("right_model", &self.right_model),
        ] {
            if !MODEL_NAMES.contains(&m.as_str()) {
                return Err(format!(
                    "unknown {col} {m:?}: expected one of {}",
                    MODEL_NAMES.join(", ")
                ));
            }
        }
        let (jm, om) = match self.jphmm_side {
            Side::Left => (&self.left_model, &self.right_model),
            Side::Right => (&self.right_model, &self.left_model),
        };
        if jm != JPHMM {
            return Err(format!(
                "jphmm_side is {} but the {} model is {jm:?}, not \"jphmm\"",
                self.jphmm_side, self.jphmm_side
            ));
        }
        if *om != self.comparison {
            return Err(format!(
                "comparison is {:?} but the {} model is {om:?}",
                self.comparison,
                self.jphmm_side.other()
            ));
        }
        match (self.response, self.chose_jphmm) {
            (None, None) => {}
            (None, Some(c)) => {
                return Err(format!(
                    "response is none (timeout) but chose_jphmm is {}, not empty",
                    c as u8
                ))
            }
            (Some(r), None) => return Err(format!("response is {r} but chose_jphmm is empty")),
            (Some(r), Some(c)) => {
                let expect = r == self.jphmm_side;
                if c != expect {
                    return Err(format!(
                        "chose_jphmm is {} but response is {r} and jphmm_side is {}, so it must be {}",
                        c as u8, self.jphmm_side, expect as u8
                    ));
                }
            }
        }
        match (self.response, self.rt_ms) {
            (None, None) => {}
            (None, Some(_)) => {
                return Err("response is none (timeout) but rt_ms is not empty".into())
            }
            (Some(r), None) => return Err(format!("response is {r} but rt_ms is empty")),
            (Some(_), Some(t)) => {
                if !t.is_finite() || t < 0.0 {
                    return Err(format!("rt_ms is {t}; expected a finite number ≥ 0"));
                }
            }
        }
        Ok(())
    }

    /// The row's fields as CSV strings, in [`COLUMNS`] order.
    pub fn to_fields(&self) -> [String; 18] {
        [
            self.experiment.clone(),
            self.subject.clone(),
            self.session.clone(),
            self.block.to_string(),
            self.trial.to_string(),
            self.comparison.clone(),
            self.left_stimulus.clone(),
            self.right_stimulus.clone(),
            self.left_model.clone(),
            self.right_model.clone(),
            self.jphmm_side.to_string(),
            self.response.map_or("none", Side::as_str).to_string(),
            self.chose_jphmm
                .map_or(String::new(), |c| (c as u8).to_string()),
            // `{}` on f64 prints the shortest string that parses back exactly.
            self.rt_ms.map_or(String::new(), |t| format!("{t}")),
            self.onset_unix_ms.to_string(),
            self.frames_shown.to_string(),
            self.frames_dropped.to_string(),
            self.playback_ms.map_or(String::new(), |t| format!("{t}")),
        ]
    }

    /// Parses a row from its fields (at least 17, in [`COLUMNS`] order) and
    /// validates it ([`TrialRecord::validate`]). Errors say which column is wrong.
    pub fn from_fields<'a>(
        fields: impl IntoIterator<Item = &'a str>,
    ) -> std::result::Result<TrialRecord, String> {
        let f: Vec<&str> = fields.into_iter().collect();
        if f.len() < REQUIRED_COLUMNS {
            return Err(format!(
                "expected {} fields, found {}",
                REQUIRED_COLUMNS,
                f.len()
            ));
        }
        let playback_ms = match f.get(17).map(|s| s.trim()) {
            None | Some("") => None,
            Some(s) => match s.parse::<f64>() {
                Ok(t) if t.is_finite() && t >= 0.0 => Some(t),
                _ => return Err(format!("playback_ms {s:?} is not a finite number ≥ 0")),
            },
        };
        fn num<T: FromStr>(col: &str, s: &str) -> std::result::Result<T, String> {
            s.parse::<T>()
                .map_err(|_| format!("{col} {s:?} is not a non-negative integer"))
        }
        let response = match f[11] {
            "none" => None,
            s => Some(
                s.parse::<Side>()
                    .map_err(|e| format!("response: {e} (or \"none\")"))?,
            ),
        };
        let chose_jphmm = match f[12] {
            "" => None,
            "1" => Some(true),
            "0" => Some(false),
            s => return Err(format!("chose_jphmm {s:?} is not 1, 0 or empty")),
        };
        let rt_ms = match f[13] {
            "" => None,
            s => Some(
                s.parse::<f64>()
                    .map_err(|_| format!("rt_ms {s:?} is not a number"))?,
            ),
        };
        let r = TrialRecord {
            experiment: f[0].to_string(),
            subject: f[1].to_string(),
            session: f[2].to_string(),
            block: f[3].parse().map_err(|e: String| format!("block: {e}"))?,
            trial: num("trial", f[4])?,
            comparison: f[5].to_string(),
            left_stimulus: f[6].to_string(),
            right_stimulus: f[7].to_string(),
            left_model: f[8].to_string(),
            right_model: f[9].to_string(),
            jphmm_side: f[10]
                .parse()
                .map_err(|e: String| format!("jphmm_side: {e}"))?,
            response,
            chose_jphmm,
            rt_ms,
            onset_unix_ms: num("onset_unix_ms", f[14])?,
            frames_shown: num("frames_shown", f[15])?,
            frames_dropped: num("frames_dropped", f[16])?,
            playback_ms,
        };
        r.validate()?;
        Ok(r)
    }
}

/// One data row of a session CSV as read by [`read_session_rows`]: its
/// 1-based line number and either the record or what is wrong with it.
#[derive(Debug)]
pub struct ParsedRow {
    /// 1-based line number of the row in the file (the header is line 1).
    pub line: usize,
    /// The record, or the row's error (naming file and line).
    pub record: Result<TrialRecord>,
}

fn check_header(path: &Path, header: &csv::StringRecord) -> Result<()> {
    for (i, want) in COLUMNS.iter().enumerate() {
        if i >= REQUIRED_COLUMNS && header.get(i).is_none() {
            break; // optional trailing column absent (an older file)
        }
        match header.get(i) {
            Some(got) if got == *want => {}
            Some(got) => {
                let msg = if header.iter().any(|h| h == *want) {
                    format!(
                        "column {} is {got:?}, expected {want:?} (columns must be in the order {})",
                        i + 1,
                        COLUMNS.join(",")
                    )
                } else {
                    format!("missing column {want:?} (found {got:?} at position {}); expected columns {}", i + 1, COLUMNS.join(","))
                };
                return Err(Error::at_line(path, 1, msg));
            }
            None => {
                return Err(Error::at_line(
                    path,
                    1,
                    format!(
                        "missing column {want:?}: the header has {} columns, expected {}",
                        header.len(),
                        COLUMNS.join(",")
                    ),
                ))
            }
        }
    }
    Ok(())
}

fn reader_for(bytes: &[u8]) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(bytes)
}

/// Reads a session CSV leniently: file-level problems (unreadable, empty, bad
/// header) are errors, while each data row comes back with its own result, so
/// a caller can exclude bad rows instead of failing (`analyse --skip-bad`).
///
/// Besides the per-row checks of [`TrialRecord::validate`], a row is an error
/// when its `experiment`, `subject` or `session` differs from the file's first
/// good row, or when it repeats an earlier row's `trial` number.
pub fn read_session_rows(path: &Path) -> Result<Vec<ParsedRow>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_rows(path, &bytes)
}

fn parse_rows(path: &Path, bytes: &[u8]) -> Result<Vec<ParsedRow>> {
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(Error::parse(
            path,
            "file is empty: expected a header line and one row per trial",
        ));
    }
    let mut rdr = reader_for(bytes);
    let header = rdr
        .headers()
        .map_err(|e| Error::at_line(path, 1, format!("cannot read the header: {e}")))?
        .clone();
    check_header(path, &header)?;
    let mut out = Vec::new();
    let mut ident: Option<(String, String, String)> = None;
    let mut trials: HashSet<u32> = HashSet::new();
    let mut rec = csv::StringRecord::new();
    loop {
        let line_hint = rdr.position().line() as usize;
        match rdr.read_record(&mut rec) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let line = e.position().map_or(line_hint, |p| p.line() as usize);
                out.push(ParsedRow {
                    line,
                    record: Err(Error::at_line(path, line, format!("malformed CSV: {e}"))),
                });
                // A CSV syntax error (e.g. invalid UTF-8) is local to the record.
                continue;
            }
        }
        let line = rec.position().map_or(line_hint, |p| p.line() as usize);
        let parsed = TrialRecord::from_fields(rec.iter()).and_then(|r| {
            let id = (r.experiment.clone(), r.subject.clone(), r.session.clone());
            match &ident {
                None => ident = Some(id),
                Some(first) if *first != id => {
                    return Err(format!(
                        "experiment/subject/session {}/{}/{} differ from the file's first row ({}/{}/{})",
                        id.0, id.1, id.2, first.0, first.1, first.2
                    ))
                }
                _ => {}
            }
            if !trials.insert(r.trial) {
                return Err(format!("duplicated trial {} (an earlier row has the same trial number)", r.trial));
            }
            Ok(r)
        });
        out.push(ParsedRow {
            line,
            record: parsed.map_err(|m| Error::at_line(path, line, m)),
        });
    }
    // A bad last line without a newline is most likely torn by a crash: say so.
    if !bytes.ends_with(b"\n") {
        if let Some(ParsedRow {
            record: Err(Error::Parse { msg, .. }),
            ..
        }) = out.last_mut()
        {
            msg.push_str(
                "; it is the file's unterminated last line, probably torn by a crash \
                 (`jphmm session --resume` drops it)",
            );
        }
    }
    Ok(out)
}

/// Reads a session CSV strictly: the header must list [`COLUMNS`] in order and
/// every row must be valid ([`read_session_rows`]); the first problem is an
/// error naming `file:line`.
pub fn read_session_csv(path: &Path) -> Result<Vec<TrialRecord>> {
    read_session_rows(path)?
        .into_iter()
        .map(|r| r.record)
        .collect()
}

fn header_line() -> Vec<u8> {
    let mut v = COLUMNS.join(",").into_bytes();
    v.push(b'\n');
    v
}

fn csv_line(r: &TrialRecord) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    w.write_record(r.to_fields())
        .expect("writing to a Vec cannot fail");
    w.into_inner().expect("flushing a Vec cannot fail")
}

/// Syncs a directory so that a newly created file's entry is durable (Unix).
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Appends rows to a session CSV, writing the header first; each append is
/// flushed and fsynced, so a crash loses at most the row being written.
#[derive(Debug)]
pub struct ResultsWriter {
    path: PathBuf,
    file: std::fs::File,
    torn: Option<String>,
}

impl ResultsWriter {
    /// Creates `path` (and its parent directory) and writes the header.
    /// Refuses if the file already exists: results are never overwritten.
    pub fn create_new(path: &Path) -> Result<ResultsWriter> {
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    Error::parse(path, "results file already exists; it is never overwritten (use --resume to continue it)")
                } else {
                    Error::io(path, e)
                }
            })?;
        file.write_all(&header_line())
            .map_err(|e| Error::io(path, e))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        sync_dir(dir);
        Ok(ResultsWriter {
            path: path.to_path_buf(),
            file,
            torn: None,
        })
    }

    /// Opens an existing session CSV to continue it (`session --resume`):
    /// validates the header and every complete row (strictly, as
    /// [`read_session_csv`]) and returns them. A torn last line — bytes after
    /// the last newline, left by a crash mid-write — is truncated away and
    /// reported by [`ResultsWriter::dropped_torn_line`]. A file holding only a
    /// torn header is reset to a fresh header.
    pub fn open_append(path: &Path) -> Result<(ResultsWriter, Vec<TrialRecord>)> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let torn = (complete < bytes.len())
            .then(|| String::from_utf8_lossy(&bytes[complete..]).into_owned());
        let header = header_line();
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        let records = if complete == 0 {
            // No complete line: at most a torn header. Anything else is not ours.
            if !header.starts_with(&bytes) {
                return Err(Error::at_line(
                    path,
                    1,
                    "not a session results file: the header is wrong",
                ));
            }
            file.set_len(0).map_err(|e| Error::io(path, e))?;
            file.write_all(&header).map_err(|e| Error::io(path, e))?;
            Vec::new()
        } else {
            let rows = parse_rows(path, &bytes[..complete])?;
            let recs = rows
                .into_iter()
                .map(|r| r.record)
                .collect::<Result<Vec<_>>>()?;
            if torn.is_some() {
                file.set_len(complete as u64)
                    .map_err(|e| Error::io(path, e))?;
            }
            recs
        };
        file.seek(std::io::SeekFrom::End(0))
            .map_err(|e| Error::io(path, e))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        Ok((
            ResultsWriter {
                path: path.to_path_buf(),
                file,
                torn,
            },
            records,
        ))
    }

    /// The torn last line that [`ResultsWriter::open_append`] dropped, if any
    /// (the caller should log it: that trial is re-run).
    pub fn dropped_torn_line(&self) -> Option<&str> {
        self.torn.as_deref()
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Validates `r` ([`TrialRecord::validate`]) and appends it as one line,
    /// flushed and fsynced before returning.
    pub fn append(&mut self, r: &TrialRecord) -> Result<()> {
        r.validate().map_err(|m| {
            Error::invalid(format!(
                "refusing to write an invalid trial row to {}: {m}",
                self.path.display()
            ))
        })?;
        self.file
            .write_all(&csv_line(r))
            .map_err(|e| Error::io(&self.path, e))?;
        self.file.flush().map_err(|e| Error::io(&self.path, e))?;
        self.file
            .sync_data()
            .map_err(|e| Error::io(&self.path, e))?;
        Ok(())
    }
}

/// How a session was run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionMode {
    /// In the desktop window (`jphmm session`).
    #[default]
    Desktop,
    /// In a participant's browser (`jphmm serve`).
    Online,
}

/// What an online session records about the participant's browser.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct OnlineInfo {
    /// The browser's user agent string.
    pub user_agent: String,
    /// Refresh rate measured with requestAnimationFrame, Hz.
    pub refresh_hz: Option<f64>,
    /// Browser window (viewport) width, CSS pixels.
    pub window_width: u32,
    /// Browser window (viewport) height, CSS pixels.
    pub window_height: u32,
    /// Whether the page was fullscreen when the session (last) started.
    pub fullscreen: bool,
    /// Prolific `STUDY_ID`, when given.
    pub study_id: Option<String>,
    /// Prolific `SESSION_ID`, when given.
    pub prolific_session_id: Option<String>,
    /// Trial indices during whose playback the tab was hidden.
    pub hidden_trials: Vec<usize>,
}

/// A session's metadata: the JSON sidecar next to its CSV.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct SessionMeta {
    /// Schema version, [`RESULTS_VERSION`].
    pub version: u32,
    /// Experiment name.
    pub experiment: String,
    /// Subject id.
    pub subject: String,
    /// Session id (start time, `YYYYMMDDTHHMMSSZ`).
    pub session: String,
    /// Free subject fields entered on the start screen (age, notes, …).
    pub fields: BTreeMap<String, String>,
    /// SHA-256 of the experiment file.
    pub experiment_hash: String,
    /// SHA-256 of the pool manifest.
    pub pool_manifest_hash: String,
    /// Seed of the subject's schedule (reconstructs it exactly).
    pub schedule_seed: u64,
    /// jphmm version that ran the session.
    pub software_version: String,
    /// Display width in pixels, when known.
    pub display_width: Option<u32>,
    /// Display height in pixels, when known.
    pub display_height: Option<u32>,
    /// Measured display refresh rate, Hz.
    pub measured_refresh_hz: Option<f64>,
    /// Session start, ms since the Unix epoch.
    pub started_unix_ms: u64,
    /// Session end, ms since the Unix epoch (`None` while running or if interrupted).
    pub ended_unix_ms: Option<u64>,
    /// Whether every planned trial was run.
    pub completed: bool,
    /// Number of trials in the schedule, practice included.
    pub trials_planned: u32,
    /// Whether the responses came from a simulated observer (`pilot`).
    pub simulated: bool,
    /// The simulated observer's name, when `simulated`.
    pub observer: Option<String>,
    /// Desktop or online (absent in older sidecars: desktop).
    #[serde(default)]
    pub mode: SessionMode,
    /// The participant's browser, for an online session.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub online: Option<OnlineInfo>,
}

impl SessionMeta {
    /// Reads a sidecar, checking its version and ids.
    pub fn read(path: &Path) -> Result<SessionMeta> {
        let m: SessionMeta = crate::io::read_json(path)?;
        if m.version != RESULTS_VERSION {
            return Err(Error::parse(
                path,
                format!("results schema version {} is not supported (this jphmm reads version {RESULTS_VERSION})", m.version),
            ));
        }
        validate_subject_id(&m.subject).map_err(|e| Error::parse(path, e.to_string()))?;
        Ok(m)
    }

    /// Writes the sidecar atomically (pretty JSON).
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::io::write_json(path, self)
    }
}

/// The CSV and JSON paths of a session:
/// `results/<experiment>/<subject>_<session>.csv` and `.json`.
pub fn session_paths(
    results_dir: &Path,
    experiment: &str,
    subject: &str,
    session: &str,
) -> (PathBuf, PathBuf) {
    let dir = results_dir.join(experiment);
    (
        dir.join(format!("{subject}_{session}.csv")),
        dir.join(format!("{subject}_{session}.json")),
    )
}

/// Checks that a subject id is safe as part of a file name: not empty, at most
/// 100 characters, no path separators (`/`, `\`), no `..`, no leading `.`, no
/// control characters and none of `<>:"|?*`.
pub fn validate_subject_id(id: &str) -> Result<()> {
    let bad = |why: &str| Err(Error::invalid(format!("invalid subject id {id:?}: {why}")));
    if id.trim().is_empty() {
        return bad("it is empty");
    }
    if id.chars().count() > 100 {
        return bad("it is longer than 100 characters");
    }
    if id.contains('/') || id.contains('\\') {
        return bad("it contains a path separator");
    }
    if id.contains("..") {
        return bad("it contains \"..\"");
    }
    if id.starts_with('.') {
        return bad("it starts with '.'");
    }
    if id.chars().any(char::is_control) {
        return bad("it contains control characters");
    }
    if id.chars().any(|c| "<>:\"|?*".contains(c)) {
        return bad("it contains one of <>:\"|?*");
    }
    Ok(())
}

/// The session id for a start time: UTC `YYYYMMDDTHHMMSSZ`, e.g.
/// `20261213T110800Z` for 2026-12-13 11:08:00 UTC.
pub fn session_id(unix_ms: u64) -> String {
    let secs = unix_ms / 1000;
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn rec(trial: u32, jside: Side, resp: Option<Side>) -> TrialRecord {
        let (lm, rm) = match jside {
            Side::Left => ("jphmm", "pathlet_hmm"),
            Side::Right => ("pathlet_hmm", "jphmm"),
        };
        TrialRecord {
            experiment: "paper".into(),
            subject: "s01".into(),
            session: "20261213T110800Z".into(),
            block: if trial <= 3 {
                Block::Practice
            } else {
                Block::Number(1)
            },
            trial,
            comparison: "pathlet_hmm".into(),
            left_stimulus: format!("{lm}_007"),
            right_stimulus: format!("{rm}, \"quoted\"_003"),
            left_model: lm.into(),
            right_model: rm.into(),
            jphmm_side: jside,
            response: resp,
            chose_jphmm: resp.map(|r| r == jside),
            rt_ms: resp.map(|_| 812.25 + f64::from(trial)),
            onset_unix_ms: 1_797_160_080_000 + u64::from(trial) * 16_000,
            frames_shown: 250,
            frames_dropped: 1,
            playback_ms: Some(2040.5),
        }
    }

    #[test]
    fn write_read_round_trip_with_quoting() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("paper/s01_x.csv");
        let mut w = ResultsWriter::create_new(&p).unwrap();
        let rows = vec![
            rec(1, Side::Left, Some(Side::Left)),
            rec(2, Side::Right, None),
            rec(4, Side::Right, Some(Side::Left)),
        ];
        for r in &rows {
            w.append(r).unwrap();
        }
        drop(w);
        assert_eq!(read_session_csv(&p).unwrap(), rows);
        let e = ResultsWriter::create_new(&p).unwrap_err().to_string();
        assert!(e.contains("already exists"), "{e}");
    }

    #[test]
    fn resume_drops_torn_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        let mut w = ResultsWriter::create_new(&p).unwrap();
        w.append(&rec(1, Side::Left, Some(Side::Right))).unwrap();
        drop(w);
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"paper,s01,2026").unwrap();
        drop(f);
        let (mut w, got) = ResultsWriter::open_append(&p).unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(w.dropped_torn_line(), Some("paper,s01,2026"));
        w.append(&rec(2, Side::Left, None)).unwrap();
        drop(w);
        let all = read_session_csv(&p).unwrap();
        assert_eq!(
            all,
            vec![
                rec(1, Side::Left, Some(Side::Right)),
                rec(2, Side::Left, None)
            ]
        );
        // A reader names a torn line as such.
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"paper,s01").unwrap();
        drop(f);
        let e = read_session_csv(&p).unwrap_err().to_string();
        assert!(
            e.contains("s.csv:4: expected 17 fields, found 2") && e.contains("torn by a crash"),
            "{e}"
        );
        // A torn header only.
        std::fs::write(&p, b"experiment,subj").unwrap();
        let (_, got) = ResultsWriter::open_append(&p).unwrap();
        assert!(got.is_empty());
        assert_eq!(std::fs::read(&p).unwrap(), header_line());
    }

    #[test]
    fn invalid_rows_are_refused() {
        let mut r = rec(5, Side::Left, Some(Side::Left));
        r.chose_jphmm = Some(false);
        assert!(r.validate().unwrap_err().contains("must be 1"));
        let mut r = rec(5, Side::Left, Some(Side::Left));
        r.left_model = "pathlet_hmm".into();
        assert!(r.validate().unwrap_err().contains("not \"jphmm\""));
        let mut r = rec(5, Side::Left, None);
        r.rt_ms = Some(3.0);
        assert!(r.validate().is_err());
        let mut r = rec(5, Side::Left, Some(Side::Left));
        r.rt_ms = Some(f64::NAN);
        assert!(r.validate().is_err());
    }

    #[test]
    fn subject_ids_and_paths() {
        for bad in ["", " ", "../x", "a/b", "a\\b", ".hidden", "a\nb", "a:b"] {
            assert!(validate_subject_id(bad).is_err(), "{bad:?}");
        }
        for good in ["s01", "Subject 7", "anna-b_2"] {
            validate_subject_id(good).unwrap();
        }
        let (c, j) = session_paths(Path::new("results"), "paper", "s01", "20261213T110800Z");
        assert_eq!(c, Path::new("results/paper/s01_20261213T110800Z.csv"));
        assert_eq!(j, Path::new("results/paper/s01_20261213T110800Z.json"));
        assert_eq!(session_id(1_797_160_080_000), "20261213T110800Z");
        assert_eq!(session_id(0), "19700101T000000Z");
        assert_eq!(session_id(951_782_400_000), "20000229T000000Z");
    }

    #[test]
    fn meta_round_trip_and_version() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.json");
        let mut m = SessionMeta {
            version: RESULTS_VERSION,
            experiment: "paper".into(),
            subject: "s01".into(),
            session: "20261213T110800Z".into(),
            fields: BTreeMap::from([("age".into(), "31".into())]),
            experiment_hash: "ab".into(),
            pool_manifest_hash: "cd".into(),
            schedule_seed: 42,
            software_version: "0.1.0".into(),
            display_width: Some(1920),
            display_height: None,
            measured_refresh_hz: Some(59.94),
            started_unix_ms: 1,
            ended_unix_ms: None,
            completed: false,
            trials_planned: 43,
            simulated: false,
            observer: None,
            mode: SessionMode::Desktop,
            online: None,
        };
        m.write(&p).unwrap();
        assert_eq!(SessionMeta::read(&p).unwrap(), m);
        m.version = 99;
        m.write(&p).unwrap();
        assert!(SessionMeta::read(&p)
            .unwrap_err()
            .to_string()
            .contains("version 99"));
    }
}
