//! Scenarios several test crates build: synthetic behaviour tracks, actor
//! clips as video files with some frames annotated, and an AAM built on them.

use super::{jphmm, s};
use jphmm::actor::ActorVideo;
use jphmm::video::annotations;
use jphmm::video::file;
use jphmm::video::VideoSource;
use std::path::{Path, PathBuf};

/// The actor's ground-truth behaviour signals (`jphmm::actor::behaviour`) as
/// a track: the shipped talking head's blinks, mouth movements and head
/// turns, without the rendering and AAM in between.
pub fn actor_signals(seconds: f64, seed: u64) -> jphmm::track::Track {
    use jphmm::actor::behaviour::{simulate, N_SIGNALS};
    let tl = simulate(seed, seconds, 25.0);
    let data = tl.signals.iter().flat_map(|r| r.iter().copied()).collect();
    let columns = (0..N_SIGNALS).map(|i| format!("signal_{i}")).collect();
    jphmm::track::Track::new(25.0, columns, data, "actor-signals")
}

/// Writes a synthetic pathlet track (`seconds` at 25 fps, `dims` components,
/// noise 0.02, `seed`) to `path` and returns the path.
pub fn synthetic_track(path: PathBuf, seconds: f64, dims: usize, seed: u64) -> PathBuf {
    jphmm::pathlet::synthetic::track(seconds, 25.0, dims, 0.02, seed)
        .track
        .write(&path)
        .unwrap();
    path
}

/// Writes the actor's true landmarks of `frames` as `.pts` files into `dir`.
pub fn annotate(dir: &Path, a: &ActorVideo, frames: &[usize]) {
    for &f in frames {
        annotations::write_pts(&annotations::pts_path(dir, f), &a.landmarks(f).unwrap()).unwrap();
    }
}

/// An actor clip as a lossless video file with its annotation directory.
pub struct Clip {
    /// The actor the frames come from (its landmarks are the truth).
    pub actor: ActorVideo,
    /// The video file, `dir/talk.mkv`.
    pub video: PathBuf,
    /// The annotation directory beside the video (`talk.annotations`).
    pub annotations: PathBuf,
}

/// The default actor (seed 1) `seconds` long at `size`×`size` as `dir/talk.mkv`,
/// with the true landmarks of `marked` frames in the annotation directory beside it.
pub fn clip(dir: &Path, seconds: f64, size: u32, marked: &[usize]) -> Clip {
    let actor = super::video::actor(seconds, size);
    let video = super::video::lossless_video(dir, &actor);
    let (annotations, _) = file::beside_paths(&video);
    annotate(&annotations, &actor, marked);
    Clip {
        actor,
        video,
        annotations,
    }
}

/// `jphmm aam build --video VIDEO --out OUT`, to add to and run.
pub fn aam_build_cmd(video: &Path, out: &Path) -> super::Jphmm {
    jphmm(["aam", "build", "--video", s(video), "--out", s(out)])
}

/// Runs `jphmm aam build --video VIDEO --out OUT EXTRA…`, asserts success and
/// returns OUT.
#[track_caller]
pub fn aam_build(video: &Path, out: PathBuf, extra: &[&str]) -> PathBuf {
    aam_build_cmd(video, &out).args(extra).ok();
    out
}

/// `jphmm aam fit --aam AAM --video VIDEO --out OUT`, to add to and run.
pub fn aam_fit(aam: &Path, video: &Path, out: &Path) -> super::Jphmm {
    jphmm(["aam", "fit", "--aam", s(aam), "--video", s(video)]).args(["--out", s(out)])
}

/// `jphmm demo --json` of the experiment file `exp` with one pilot subject,
/// its stimuli, results and work directories under `dir`.
pub fn demo(dir: &Path, exp: &Path) -> super::Jphmm {
    jphmm(["demo", "--json", "--pilot-subjects", "1", "--experiment"])
        .arg(exp)
        .arg("--stimuli")
        .arg(dir.join("stimuli"))
        .arg("--results")
        .arg(dir.join("results"))
        .arg("--work")
        .arg(dir.join("work"))
}

/// Runs `jphmm aam project --aam AAM --video VIDEO --out OUT EXTRA…`, asserts
/// success and returns OUT.
#[track_caller]
pub fn aam_project(aam: &Path, video: &Path, out: PathBuf, extra: &[&str]) -> PathBuf {
    jphmm(["aam", "project", "--aam", s(aam), "--video", s(video)])
        .args(["--out", s(&out)])
        .args(extra)
        .ok();
    out
}
