//! Small video files made from actor frames with ffmpeg.

use jphmm::video::VideoSource;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `ffmpeg -v error -y ARGS` and asserts that it succeeded.
pub fn ffmpeg(args: &[&str]) {
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg is needed for these tests: run ./scripts/test, which installs it");
    assert!(
        out.status.success(),
        "ffmpeg {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Writes frames `0..n` of `a` as PNGs under `dir` and encodes them
/// losslessly (FFV1, 25 fps) to `out`.
pub fn encode(a: &dyn VideoSource, n: usize, dir: &Path, out: &Path) {
    encode_range(a, 0..n, dir, out)
}

/// Writes frames `range` of `a` as PNGs under `dir` and encodes them
/// losslessly (FFV1, 25 fps) to `out` (its frame 0 is `range.start`).
pub fn encode_range(a: &dyn VideoSource, range: std::ops::Range<usize>, dir: &Path, out: &Path) {
    let frames = dir.join(format!(
        "png_{}",
        out.file_stem().unwrap().to_string_lossy()
    ));
    std::fs::create_dir_all(&frames).unwrap();
    for (j, i) in range.enumerate() {
        a.image(i)
            .unwrap()
            .save(frames.join(format!("{j:06}.png")))
            .unwrap();
    }
    let pattern = frames.join("%06d.png");
    ffmpeg(&[
        "-framerate",
        "25",
        "-i",
        pattern.to_str().unwrap(),
        "-c:v",
        "ffv1",
        "-pix_fmt",
        "bgr0",
        out.to_str().unwrap(),
    ]);
}

/// The frames of `a` as a lossless video file `dir/talk.mkv` (FFV1).
pub fn lossless_video(dir: &Path, a: &dyn VideoSource) -> PathBuf {
    let out = dir.join("talk.mkv");
    encode(a, a.len(), dir, &out);
    out
}

/// The default actor (seed 1, 25 fps) at `size`×`size`, `seconds` long.
pub fn actor(seconds: f64, size: u32) -> jphmm::actor::ActorVideo {
    jphmm::actor::ActorVideo::new(jphmm::actor::ActorParams {
        seed: 1,
        seconds,
        fps: 25.0,
        width: size,
        height: size,
        ..jphmm::actor::ActorParams::default()
    })
}
