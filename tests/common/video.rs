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
