//! Writing a session CSV crash-safely: the header on creation, then one
//! fsynced line per trial ([`ResultsWriter`]).

use super::read::parse_rows;
use super::record::{TrialRecord, COLUMNS};
use crate::error::{Error, Result};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// The header line of a session CSV, `\n`-terminated.
pub(super) fn header_line() -> Vec<u8> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::{read_session_csv, test_row as rec, Side};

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
}
