//! Reading a session CSV: strictly ([`read_session_csv`]) or row by row, each
//! row with its own result ([`read_session_rows`]).

use super::record::{TrialRecord, COLUMNS, REQUIRED_COLUMNS};
use crate::error::{Error, Result};
use std::collections::HashSet;
use std::path::Path;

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

/// [`read_session_rows`] on the bytes of `path`, already read.
pub(super) fn parse_rows(path: &Path, bytes: &[u8]) -> Result<Vec<ParsedRow>> {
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
            check_onset(&r)?;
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

/// Earliest plausible `onset_unix_ms` of a row whose session id is not a
/// time: 2000-01-01 UTC.
const ONSET_MIN_MS: u64 = 946_684_800_000;
/// Latest plausible `onset_unix_ms`: 2100-01-01 UTC.
const ONSET_MAX_MS: u64 = 4_102_444_800_000;
/// How long before its session's start (the session id's time) an onset may
/// lie, for a browser's clock that is off: one day.
const ONSET_SKEW_MS: u64 = 86_400_000;

/// Start of a session id `YYYYMMDDTHHMMSSZ`, ms since the Unix epoch.
fn session_start_ms(id: &str) -> Option<u64> {
    let b = id.as_bytes();
    if b.len() != 16 || b[8] != b'T' || b[15] != b'Z' {
        return None;
    }
    let n = |r: std::ops::Range<usize>| id.get(r)?.parse::<i64>().ok();
    let (y, m, d) = (n(0..4)?, n(4..6)?, n(6..8)?);
    let (hh, mm, ss) = (n(9..11)?, n(11..13)?, n(13..15)?);
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) {
        return None;
    }
    // Days from the civil date (H. Hinnant's algorithm).
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    u64::try_from(((days * 24 + hh) * 60 + mm) * 60 + ss)
        .ok()
        .map(|s| s * 1000)
}

/// A row's `onset_unix_ms` must be before 2100 and not more than a day
/// before its session started (the session id's time; 2000 for an id that
/// is not a time).
fn check_onset(r: &TrialRecord) -> std::result::Result<(), String> {
    let t = r.onset_unix_ms;
    let (earliest, what) = match session_start_ms(&r.session) {
        Some(s) => (
            s.saturating_sub(ONSET_SKEW_MS),
            "a day before the session started",
        ),
        None => (ONSET_MIN_MS, "2000-01-01"),
    };
    if t < earliest || t >= ONSET_MAX_MS {
        return Err(format!(
            "onset_unix_ms {t} is not a plausible stimulus onset (ms since 1970 from {earliest}, \
             {what}, to {ONSET_MAX_MS}, 2100-01-01)"
        ));
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    #[test]
    fn session_start_inverts_the_session_id() {
        for ms in [0u64, 951_782_400_000, 1_797_160_080_000, 4_102_444_799_000] {
            let id = super::super::session_id(ms);
            assert_eq!(super::session_start_ms(&id), Some(ms / 1000 * 1000), "{id}");
        }
        assert_eq!(super::session_start_ms("s1"), None);
        assert_eq!(super::session_start_ms("20261313T000000Z"), None);
    }
}
