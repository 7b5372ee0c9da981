//! Small video files made from actor frames with ffmpeg.

use jphmm::video::VideoSource;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The frames of `a` as a lossless video file `dir/talk.mkv` (FFV1).
pub fn lossless_video(dir: &Path, a: &dyn VideoSource) -> PathBuf {
    let png = dir.join("png");
    std::fs::create_dir_all(&png).unwrap();
    for i in 0..a.len() {
        a.image(i)
            .unwrap()
            .save(png.join(format!("{i:06}.png")))
            .unwrap();
    }
    let out = dir.join("talk.mkv");
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-framerate", "25", "-i"])
        .arg(png.join("%06d.png"))
        .args(["-c:v", "ffv1", "-pix_fmt", "bgr0"])
        .arg(&out)
        .output()
        .expect("ffmpeg is needed for these tests: run ./scripts/test, which installs it");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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
