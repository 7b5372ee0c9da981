//! The video-texture baseline from the command line: `jphmm train --only
//! video_texture` on a small actor track, then `jphmm generate`.

mod common;

use common::{jphmm, s};
use jphmm::experiment::Experiment;
use jphmm::models::ModelName;
use jphmm::track::Track;
use std::path::Path;

fn actor_track(seconds: f64, seed: u64) -> Track {
    common::scenario::actor_signals(seconds, seed)
}

#[test]
fn train_and_generate_from_the_command_line() {
    let dir = common::tmp();
    let tp = dir.path().join("actor.track");
    let track = actor_track(90.0, 3);
    track.write(&tp).unwrap();
    let md = dir.path().join("models");
    let v = jphmm([
        "train",
        "--track",
        s(&tp),
        "--out",
        s(&md),
        "--only",
        "video_texture",
        "--json",
    ])
    .ok()
    .json();
    let m = &v["models"]["video_texture"];
    assert_eq!(m["frames"], 2025, "{v}");
    assert!(m["jumps"].as_u64().unwrap() > 0, "{v}");
    assert!(md.join("video_texture.json").is_file());
    assert!(md.join("video_texture.track").is_file());
    assert!(!md.join("jphmm.json").exists());

    let gen = |seed: &str, name: &str| {
        let p = dir.path().join(name);
        jphmm([
            "generate",
            "--models",
            s(&md),
            "--model",
            "video_texture",
            "--seconds",
            "120",
            "--seed",
            seed,
            "--out",
            s(&p),
        ])
        .ok();
        Track::read(&p).unwrap()
    };
    let a = gen("4", "a.track");
    // longer than the 81 s of training footage: it had to jump
    assert_eq!(a.frames(), 3000);
    assert_eq!(a.columns, track.columns);
    assert!(a.meta["jumps"].as_u64().unwrap() > 0, "{}", a.meta);
    assert_eq!(a.meta["model"], "video_texture");
    assert_eq!(a, gen("4", "b.track"));
    assert_ne!(a.data, gen("5", "c.track").data);

    // a damaged side file is refused, naming it
    std::fs::write(md.join("video_texture.track"), b"JPHMMTRK").unwrap();
    jphmm([
        "generate",
        "--models",
        s(&md),
        "--model",
        "video_texture",
        "--out",
        s(&dir.path().join("d.track")),
    ])
    .refused(&["video_texture.track"]);
}

/// `bmvc2003_plus.toml` is `bmvc2003.toml` plus the video-texture
/// comparison, which it alone trains.
#[test]
fn bmvc2003_plus_is_bmvc2003_with_the_video_texture() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
    let read = |f: &str| -> toml::Table {
        toml::from_str(&std::fs::read_to_string(dir.join(f)).unwrap()).unwrap()
    };
    let (mut b, mut p) = (read("bmvc2003.toml"), read("bmvc2003_plus.toml"));
    let mut want = b["comparisons"].as_array().unwrap().clone();
    want.push("video_texture".into());
    assert_eq!(p["comparisons"].as_array().unwrap(), &want);
    for k in ["name", "description", "comparisons"] {
        b.remove(k);
        p.remove(k);
    }
    assert_eq!(b, p);
    let plus = Experiment::load(&dir.join("bmvc2003_plus.toml")).unwrap();
    let mut only = ModelName::paper_models();
    only.push(ModelName::VideoTexture);
    assert_eq!(plus.train_options().only, only);
    assert!(!ModelName::paper_models().contains(&ModelName::VideoTexture));
    let paper = Experiment::load(&dir.join("bmvc2003.toml")).unwrap();
    assert_eq!(paper.train_options().only, ModelName::paper_models());
}
