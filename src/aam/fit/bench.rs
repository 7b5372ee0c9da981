//! `jphmm bench fit`: the fitter on the default actor, against its true
//! geometry.

use super::{point_error, Fitter, SearchOptions};
use crate::aam::{Aam, BuildOptions};
use crate::error::{Error, Result};
use crate::stats::{median, quantile};
use std::collections::BTreeMap;

/// Options of [`bench`] (also `jphmm bench fit`'s flags).
#[derive(Debug, Clone, clap::Args)]
pub struct BenchOptions {
    /// Length of the actor video (s).
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Image size (square).
    #[arg(long, default_value_t = 256)]
    pub size: u32,
    /// Annotated frames the AAM is built from.
    ///
    /// Spread evenly over the video.
    #[arg(long, default_value_t = 20, long_help = None)]
    pub annotated: usize,
    /// Pyramid levels.
    #[arg(long, default_value_t = SearchOptions::default().levels)]
    pub levels: usize,
    /// Iterations per level at most.
    #[arg(long, default_value_t = SearchOptions::default().max_iterations)]
    pub iterations: usize,
}

impl BenchOptions {
    /// The search fitted with: [`SearchOptions`]'s defaults but for
    /// `levels` and `iterations`.
    pub fn search(&self) -> SearchOptions {
        SearchOptions {
            levels: self.levels,
            max_iterations: self.iterations,
            ..SearchOptions::default()
        }
    }
}

/// What [`bench`] measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchReport {
    /// Frames fitted (annotated frames excluded from the errors).
    pub frames: usize,
    /// Annotated frames.
    pub annotated: usize,
    /// Shape modes and pyramid levels of the fitter.
    pub shape_modes: usize,
    /// Pyramid levels.
    pub levels: usize,
    /// Point error (fraction of inter-ocular distance) vs the true geometry: median.
    pub point_error_median: f64,
    /// 99th percentile.
    pub point_error_p99: f64,
    /// Largest.
    pub point_error_max: f64,
    /// Frames above 10 %.
    pub frames_above_10pct: usize,
    /// Lost frames.
    pub lost: usize,
    /// Frames whose search was restarted after an error jump.
    pub restarted: usize,
    /// Frames per second of fitting alone (frames already decoded in memory), wall clock.
    pub fit_fps: f64,
    /// Frames per CPU-second of fitting (process CPU time; on a shared
    /// machine this, times the cores, is the throughput an idle machine gives).
    pub fit_frames_per_cpu_second: f64,
    /// Median matching error.
    pub matching_error_median: f64,
}

/// `jphmm bench fit`: an AAM from `annotated` frames of the default actor
/// (their jittered landmarks, as an annotator would mark them), fitted to
/// every frame; point errors against the actor's true geometry.
pub fn bench(o: &BenchOptions) -> Result<BenchReport> {
    use crate::actor::{ActorParams, ActorVideo};
    use crate::video::{FrameSource, VideoSource};
    let params = ActorParams {
        seed: 1,
        seconds: o.seconds,
        fps: 25.0,
        width: o.size,
        height: o.size,
        ..ActorParams::default()
    };
    params.validate().map_err(Error::invalid)?;
    let actor = ActorVideo::new(params);
    let n = actor.len();
    let k = o.annotated.clamp(2, n);
    let mut anchors = BTreeMap::new();
    for i in 0..k {
        let f = ((2 * i + 1) * n) / (2 * k);
        anchors.insert(f, actor.landmarks(f)?);
    }
    let view = crate::video::file::Landmarked::new(&actor, &anchors, "annotations")?;
    let (aam, _) = Aam::build(
        &view,
        &BuildOptions {
            frames: k,
            held_out: 0,
            ..Default::default()
        },
        &|_| {},
    )?;
    let fitter = Fitter::new(&aam, &o.search())?;
    let cached = crate::video::file::InMemory::load(&actor)?;
    let t0 = std::time::Instant::now();
    let c0 = cpu_seconds();
    let fit = fitter.fit_video(&cached, &anchors, None, &|_| {})?;
    let secs = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - c0;
    let errs: Vec<f64> = (0..n)
        .filter(|i| !anchors.contains_key(i))
        .map(|i| Ok(point_error(&fit.frames[i].landmarks, &actor.face(i)?.lm)))
        .collect::<Result<_>>()?;
    let me: Vec<f64> = fit.frames.iter().map(|f| f.error).collect();
    Ok(BenchReport {
        frames: n,
        annotated: k,
        shape_modes: fitter.n_shape_modes(),
        levels: fitter.n_levels(),
        point_error_median: median(&errs),
        point_error_p99: quantile(&errs, 0.99),
        point_error_max: errs.iter().copied().fold(0.0, f64::max),
        frames_above_10pct: errs.iter().filter(|&&e| e > 0.10).count(),
        lost: fit.lost(),
        restarted: fit.restarted(),
        fit_fps: n as f64 / secs,
        fit_frames_per_cpu_second: n as f64 / cpu.max(1e-9),
        matching_error_median: median(&me),
    })
}

/// CPU time (user + system) used by this process so far, in seconds (Linux
/// `/proc/self/stat`; 0 elsewhere).
pub fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = s.rsplit_once(')').map_or("", |r| r.1);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}
