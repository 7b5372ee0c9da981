//! The demo on a video file with a few annotated frames: `[source]` names the
//! video and an annotation directory, and the AAM and track are bootstrapped
//! (paper section 6.1). With an oracle the whole pipeline runs; without one
//! the demo stops with the `jphmm annotate` command for the worst frames.

mod common;

use common::scenario::{self, demo, Clip};
use jphmm::video::annotations;
use jphmm::video::{FrameSource, VideoSource};
use std::path::{Path, PathBuf};

const SIZE: u32 = 128;
const SECONDS: f64 = 12.0;

/// A small experiment on `talk.mkv` with `source_extra` added to `[source]`.
fn experiment(dir: &Path, name: &str, source_extra: &str) -> PathBuf {
    common::experiment::video_bootstrap(
        dir,
        name,
        &format!("video = \"talk.mkv\"\nannotations = \"talk.annotations\"\n{source_extra}"),
    )
}

fn annotated(dir: &Path) -> usize {
    annotations::read_dir(dir, Some(68), false).unwrap().len()
}

#[test]
fn demo_bootstraps_a_video_with_annotations() {
    let t = common::tmp();
    let d = t.path();
    let Clip {
        actor: a,
        annotations: ann,
        ..
    } = scenario::clip(d, SECONDS, SIZE, &[]);
    let n = a.len();
    let marked: Vec<usize> = (0..6).map(|k| k * n / 6 + 3).collect();
    scenario::annotate(&ann, &a, &marked);
    let all: Vec<Vec<[f64; 2]>> = (0..n).map(|i| a.landmarks(i).unwrap()).collect();
    jphmm::aam::fit::write_landmarks_csv(&d.join("truth.csv"), &all).unwrap();

    // Without an oracle: the demo stops after round 0 with the annotate command.
    let exp = experiment(d, "markup", "");
    let err = demo(d, &exp).fails_with("need mark-up").stderr;
    let cmd = format!(
        "jphmm annotate --video {} --frames ",
        d.join("talk.mkv").display()
    );
    assert!(err.contains(&cmd), "{err}");
    assert!(
        err.contains(&format!("--out {}", ann.display())) && err.contains("round_0"),
        "{err}"
    );
    let round0 = jphmm::aam::bootstrap::round_dir(&d.join("work/markup/bootstrap"), 0);
    assert_eq!(
        annotated(&round0),
        4,
        "the worst frames, written for mark-up"
    );
    assert!(!d.join("work/markup/track.track").exists());

    // With an oracle: two rounds, then the whole pipeline on the bootstrapped track.
    let exp = experiment(d, "oracle", r#"oracle = "truth.csv""#);
    let o = demo(d, &exp)
        .ok()
        .has(&["round 0: 6 annotated", "round 1: 10 annotated"]);
    let v = o.json();
    let names: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["aam", "track", "models", "figures", "pools", "pilot"]
    );
    let track = jphmm::track::Track::read(&d.join("work/oracle/track.track")).unwrap();
    assert_eq!(track.frames(), n);
    assert!(d.join("work/oracle/bootstrap/rounds.csv").is_file());
    assert!(d.join("stimuli/oracle/manifest.json").is_file());
    // The oracle marks up a copy: the source's annotations are unchanged.
    assert_eq!(annotated(&ann), 6);

    // A second run is up to date; a new annotation redoes the bootstrap.
    let v = demo(d, &exp).ok().json();
    assert!(v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .all(|s| s["skipped"] == true));
    scenario::annotate(&ann, &a, &[1]);
    demo(d, &exp).ok().has(&["round 0: 7 annotated"]);
}
