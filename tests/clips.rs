//! An experiment whose `[source]` lists several clips of one person: one AAM
//! is bootstrapped from every clip's mark-up, each clip is tracked from its
//! own annotated frames, and the track has a segment per clip. Without an
//! oracle the demo asks for each clip's worst frames under the clip's own
//! path and frame numbers.

mod common;

use common::scenario::demo;
use jphmm::actor::ActorVideo;
use jphmm::video::{annotations, VideoSource};
use std::path::{Path, PathBuf};

const SIZE: u32 = 128;
/// Frames of the two clips (different, so that a segment cannot match the wrong clip).
const LENGTHS: [usize; 2] = [160, 130];

/// Clip `k` of the actor: its video `clipK.mkv`, annotation directory
/// `clipK.annotations` (`marked`, clip frame numbers) and truth `clipK.csv`.
fn clip(dir: &Path, a: &ActorVideo, k: usize, marked: &[usize]) {
    let start: usize = LENGTHS[..k].iter().sum();
    let range = start..start + LENGTHS[k];
    common::video::encode_range(a, range.clone(), dir, &dir.join(format!("clip{k}.mkv")));
    let ann = dir.join(format!("clip{k}.annotations"));
    for &f in marked {
        annotations::write_pts(
            &annotations::pts_path(&ann, f),
            &a.landmarks(start + f).unwrap(),
        )
        .unwrap();
    }
    let truth: Vec<Vec<[f64; 2]>> = range.map(|i| a.landmarks(i).unwrap()).collect();
    jphmm::aam::fit::write_landmarks_csv(&dir.join(format!("clip{k}.csv")), &truth).unwrap();
}

/// A small experiment on the two clips with `source_extra` added to `[source]`.
/// Each clip holds out 40 % of its frames, so that each held-out end holds a
/// whole stimulus (the observers never read across a cut).
fn experiment(dir: &Path, name: &str, source_extra: &str) -> PathBuf {
    let p = common::experiment::video_bootstrap(
        dir,
        name,
        &format!("video = [\"clip0.mkv\", \"clip1.mkv\"]\nannotations = [\"clip0.annotations\", \"clip1.annotations\"]\n{source_extra}"),
    );
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("\nholdout = 0.2\n"), "{text}");
    std::fs::write(&p, text.replace("\nholdout = 0.2\n", "\nholdout = 0.4\n")).unwrap();
    p
}

#[test]
fn demo_bootstraps_one_aam_over_two_clips_with_a_segment_each() {
    let t = common::tmp();
    let d = t.path();
    let a = common::video::actor(LENGTHS.iter().sum::<usize>() as f64 / 25.0, SIZE);
    clip(d, &a, 0, &[5, 60, 120]);
    clip(d, &a, 1, &[10, 70, 125]);

    // Without an oracle: one annotate command per clip, with the clip's own
    // video, frame numbers, mark-up directory and annotation directory.
    let exp = experiment(d, "markup", "");
    let err = demo(d, &exp).fails_with("need mark-up").stderr;
    let round0 = jphmm::aam::bootstrap::round_dir(&d.join("work/markup/bootstrap"), 0);
    let mut asked = 0;
    for (k, &len) in LENGTHS.iter().enumerate() {
        let dir = round0.join(format!("clip_{}", k + 1));
        let frames: Vec<usize> = annotations::read_dir(&dir, Some(68), true)
            .unwrap()
            .into_keys()
            .collect();
        assert!(frames.iter().all(|&f| f < len), "{frames:?}");
        for &f in &frames {
            assert!(annotations::png_path(&dir, f).is_file());
        }
        if !frames.is_empty() {
            let video = d.join(format!("clip{k}.mkv"));
            let ann = d.join(format!("clip{k}.annotations"));
            let line = err
                .lines()
                .find(|l| l.contains(&format!("--video {} ", video.display())))
                .unwrap_or_else(|| panic!("no command for clip {k}: {err}"));
            let listed: Vec<usize> = line
                .split("--frames ")
                .nth(1)
                .unwrap()
                .split(' ')
                .next()
                .unwrap()
                .split(',')
                .map(|f| f.parse().unwrap())
                .collect();
            let mut sorted = listed.clone();
            sorted.sort();
            assert_eq!(sorted, frames, "{line}");
            assert!(
                line.contains(&format!("--start {}", dir.display()))
                    && line.ends_with(&format!("--out {}", ann.display())),
                "{line}"
            );
        }
        asked += frames.len();
    }
    assert_eq!(asked, 4, "the round's worst frames: {err}");

    // With an oracle per clip: the whole pipeline, one AAM, a segment per clip.
    let exp = experiment(d, "oracle", r#"oracle = ["clip0.csv", "clip1.csv"]"#);
    demo(d, &exp)
        .ok()
        .has(&["round 0: 6 annotated", "round 1: 10 annotated"]);
    let track = jphmm::track::Track::read(&d.join("work/oracle/track.track")).unwrap();
    assert_eq!(track.segment_lengths(), LENGTHS);
    assert_eq!(track.segments, [0, LENGTHS[0]]);
    // The oracle's mark-up went into the joined copy, under joined frame numbers;
    // the clips' own annotations are unchanged.
    let joined =
        annotations::read_dir(&d.join("work/oracle/bootstrap/annotations"), None, false).unwrap();
    assert_eq!(joined.len(), 10);
    for (k, start) in [(0, 0), (1, LENGTHS[0])] {
        let own =
            annotations::read_dir(&d.join(format!("clip{k}.annotations")), None, false).unwrap();
        assert_eq!(own.len(), 3);
        for (f, l) in own {
            assert_eq!(joined[&(start + f)], l, "clip {k} frame {f}");
        }
    }
}

#[test]
fn each_clip_is_tracked_from_its_own_annotations() {
    // Tracking never crosses into the next clip: a clip without an annotated
    // frame has nothing to start from, even when the clip before it does.
    let t = common::tmp();
    let d = t.path();
    let a = common::video::actor(LENGTHS.iter().sum::<usize>() as f64 / 25.0, SIZE);
    clip(d, &a, 0, &[5, 60, 120]);
    clip(d, &a, 1, &[]);
    std::fs::create_dir_all(d.join("clip1.annotations")).unwrap();
    let exp = experiment(d, "unmarked", "");
    let err = demo(d, &exp).fails_with("clip 2").stderr;
    assert!(
        err.contains(&format!(
            "frames {}..{}",
            LENGTHS[0],
            LENGTHS[0] + LENGTHS[1]
        )) && err.contains("no annotated frame"),
        "{err}"
    );
}

#[test]
fn landmarked_clips_build_one_aam_and_a_track_with_a_segment_each() {
    // `[source]` listing two landmarked videos (actor directories, no
    // annotations): the AAM is built over both, the track projected with a
    // segment per clip.
    let t = common::tmp();
    let d = t.path();
    for (k, (seed, len)) in [(1, LENGTHS[0]), (2, LENGTHS[1])].into_iter().enumerate() {
        ActorVideo::new(jphmm::actor::ActorParams {
            seed,
            seconds: len as f64 / 25.0,
            fps: 25.0,
            width: 96,
            height: 96,
            ..jphmm::actor::ActorParams::default()
        })
        .write(&d.join(format!("actor{k}")))
        .unwrap();
    }
    let exp = experiment(d, "landmarked", "");
    let text = std::fs::read_to_string(&exp).unwrap();
    let i = text.find("[source]").unwrap();
    let j = text.find("[aam]").unwrap();
    let text = format!(
        "{}[source]\nvideo = [\"actor0\", \"actor1\"]\n\n{}",
        &text[..i],
        &text[j..]
    );
    std::fs::write(&exp, text).unwrap();
    demo(d, &exp).ok();
    let track = jphmm::track::Track::read(&d.join("work/landmarked/track.track")).unwrap();
    assert_eq!(track.segment_lengths(), LENGTHS);
}

#[test]
fn a_clip_of_another_size_is_refused_naming_it() {
    let t = common::tmp();
    let d = t.path();
    let a = common::video::actor(LENGTHS.iter().sum::<usize>() as f64 / 25.0, SIZE);
    clip(d, &a, 0, &[5, 60]);
    let b = common::video::actor(2.0, 96);
    common::video::encode_range(&b, 0..40, d, &d.join("clip1.mkv"));
    std::fs::create_dir_all(d.join("clip1.annotations")).unwrap();
    let exp = experiment(d, "sizes", "");
    let err = demo(d, &exp).fails_with("clip 2").stderr;
    assert!(err.contains("clip1.mkv") && err.contains("96×96"), "{err}");
}

#[test]
fn aam_bootstrap_takes_several_videos() {
    let t = common::tmp();
    let d = t.path();
    let a = common::video::actor(LENGTHS.iter().sum::<usize>() as f64 / 25.0, SIZE);
    clip(d, &a, 0, &[5, 60, 120]);
    clip(d, &a, 1, &[10, 70, 125]);
    let p = |name: &str| d.join(name).display().to_string();
    let (v0, v1, a0, a1) = (
        p("clip0.mkv"),
        p("clip1.mkv"),
        p("clip0.annotations"),
        p("clip1.annotations"),
    );
    let bootstrap = |out: &str, extra: &[&str]| {
        common::jphmm(["aam", "bootstrap", "--video", &v0, "--video", &v1])
            .args(["--annotations", &format!("{a0},{a1}"), "--out", &p(out)])
            .args(["--worst", "4", "--max-rounds", "2", "--accept", "0"])
            .args(extra)
    };
    // Without an oracle: one annotate command per clip with worst frames.
    let o = bootstrap("boot", &[]).ok();
    let asked: Vec<&str> = o
        .stdout
        .lines()
        .filter(|l| l.contains("jphmm annotate"))
        .collect();
    assert!(!asked.is_empty(), "{}", o.stdout);
    for l in &asked {
        let k = if l.contains(&v0) { 0 } else { 1 };
        assert!(
            l.contains(&format!("clip_{}", k + 1))
                && l.ends_with(&format!("--out {}", [&a0, &a1][k])),
            "{l}"
        );
    }
    // With an oracle per clip: its mark-up lands in each clip's own directory,
    // and the track has a segment per clip.
    let oracle = format!("{},{}", p("clip0.csv"), p("clip1.csv"));
    bootstrap("boot2", &["--oracle", &oracle]).ok();
    let track = jphmm::track::Track::read(&d.join("boot2/track.track")).unwrap();
    assert_eq!(track.segment_lengths(), LENGTHS);
    let own: usize = [&a0, &a1]
        .iter()
        .map(|dir| {
            annotations::read_dir(Path::new(dir), None, false)
                .unwrap()
                .len()
        })
        .sum();
    assert_eq!(own, 10, "6 marked up, 4 added by the oracle");
    // One annotation directory for two videos is refused, naming the flag.
    bootstrap("boot3", &[])
        .args(["--annotations", &a0])
        .fails_with("--annotations");
}
