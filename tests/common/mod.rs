//! Helpers shared by the test crates (each includes them with `mod common;`):
//! running the `jphmm` binary, the session fixtures in [`session`], and small
//! video files in [`video`].
#![allow(dead_code)]

pub mod experiment;
pub mod session;
pub mod video;

use std::process::{Command, Output};

/// The `jphmm` binary under test, with progress bars hidden
/// (`JPHMM_NO_PROGRESS=1`); add arguments, a directory or environment.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_jphmm"));
    c.env("JPHMM_NO_PROGRESS", "1");
    c
}

/// Runs `jphmm ARGS` and returns its output.
pub fn jphmm(args: &[&str]) -> Output {
    bin().args(args).output().expect("runs the jphmm binary")
}

/// Runs `jphmm ARGS`: whether it succeeded, its stdout and its stderr.
pub fn run(args: &[&str]) -> (bool, String, String) {
    let o = jphmm(args);
    (o.status.success(), stdout(&o), stderr(&o))
}

/// Runs `jphmm ARGS`, asserts that it succeeded and returns its stdout.
#[track_caller]
pub fn ok(args: &[&str]) -> String {
    let o = jphmm(args);
    assert!(
        o.status.success(),
        "jphmm {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout(&o)
}

/// Asserts that a run succeeded (printing both streams if not) and returns its stdout.
#[track_caller]
pub fn ok_output(out: &Output) -> String {
    let stdout = stdout(out);
    assert!(
        out.status.success(),
        "jphmm failed\nstdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// A run's stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A run's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
