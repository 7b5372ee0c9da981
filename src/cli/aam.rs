//! `jphmm aam build|project|render|export` and `jphmm track export`.

use anyhow::Context;
use clap::Subcommand;
use jphmm::aam::{Aam, BuildOptions};
use jphmm::track::Track;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Active Appearance Model commands.
#[derive(Debug, clap::Args)]
pub struct AamArgs {
    #[command(subcommand)]
    cmd: AamCmd,
}

#[derive(Debug, Subcommand)]
enum AamCmd {
    /// Build an AAM from a landmarked video (actor or image-sequence directory).
    Build(BuildArgs),
    /// Project every frame of a video to a behaviour vector (a track).
    Project(ProjectArgs),
    /// Render frames from a behaviour track (PNG frames and/or a GIF).
    Render(RenderArgs),
    /// Export a model's matrices as CSV files plus header.json (for Python/R).
    Export(ExportArgs),
    /// Fit the AAM to every frame of a video (AAM search), writing a track.
    Fit(FitArgs),
    /// Bootstrapped tracking: build, fit, mark up the worst frames, repeat.
    Bootstrap(BootstrapArgs),
}

#[derive(Debug, clap::Args)]
struct FitArgs {
    /// Model directory (or aam.aam file).
    #[arg(long)]
    aam: PathBuf,
    #[command(flatten)]
    video: VideoArgs,
    /// Output track file (as `aam project` writes it).
    #[arg(long)]
    out: PathBuf,
    /// Starting points for the first frame: a 1-based iBUG .pts file or a
    /// landmark CSV (its first row).
    #[arg(long)]
    init: Option<PathBuf>,
    /// Annotated frames (an annotation directory or a sparse landmark CSV);
    /// default: the landmarks beside a video file.
    #[arg(long)]
    annotations: Option<PathBuf>,
    /// Also write the fitted landmarks (CSV frame,x0,y0,…; 0-based).
    #[arg(long)]
    landmarks_out: Option<PathBuf>,
    /// Per-frame matching error CSV (default: OUT with extension .fit.csv).
    #[arg(long)]
    errors_out: Option<PathBuf>,
    /// The search.
    #[command(flatten)]
    search: jphmm::aam::fit::SearchOptions,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct BootstrapArgs {
    /// Video: an actor directory, an image sequence with landmarks, or a video
    /// file; several clips of one person (repeat `--video`, or a comma list)
    /// make one AAM, each clip tracked on its own.
    #[arg(long, required = true, value_delimiter = ',')]
    video: Vec<PathBuf>,
    /// Frame rate of an image sequence (else read from video.json).
    #[arg(long)]
    fps: Option<f64>,
    /// `.pts` coordinates are 0-based (default: 1-based, the iBUG/Matlab
    /// convention; overrides `pts_one_based` in video.json).
    #[arg(long)]
    pts_zero_based: bool,
    /// Annotation directory (1-based .pts named by 0-based frame number), one
    /// per `--video`; the oracle, if given, adds its mark-up here.
    #[arg(long, required = true, value_delimiter = ',')]
    annotations: Vec<PathBuf>,
    /// Output directory (rounds.csv, round_N/, aam/, track.track, landmarks.csv).
    #[arg(long)]
    out: PathBuf,
    /// The rounds.
    #[command(flatten)]
    options: jphmm::aam::bootstrap::BootstrapOptions,
    /// Ground-truth landmarks (landmark CSV or annotation directory) acting as
    /// the annotator, one per `--video`.
    #[arg(long, value_delimiter = ',')]
    oracle: Vec<PathBuf>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

/// The frames of `--video` without landmarks, plus the annotations beside a
/// video file and (for landmarked directories) frame 0's landmarks.
type Opened = (
    Box<dyn jphmm::video::FrameSource>,
    Option<(
        PathBuf,
        std::collections::BTreeMap<usize, jphmm::video::Landmarks>,
    )>,
    Option<jphmm::video::Landmarks>,
);

fn open_frames(v: &VideoArgs) -> jphmm::Result<Opened> {
    use jphmm::video::{file, FrameSource};
    if file::is_video_file(&v.video) {
        let f = file::VideoFile::open(&v.video, v.fps)?;
        let beside = file::landmarks_beside(&v.video)?;
        if let Some((p, m)) = &beside {
            file::check_landmarks(p, m, f.len(), f.size())?;
        }
        Ok((Box::new(f), beside, None))
    } else {
        let src = v.open()?;
        let l0 = src.landmarks(0).ok();
        Ok((src, None, l0))
    }
}

fn fit(a: FitArgs) -> anyhow::Result<()> {
    use jphmm::aam::fit::Fitter;
    use jphmm::video::file;
    let aam = Aam::load(&a.aam)?;
    let (frames, beside, l0) = open_frames(&a.video)?;
    let anchors = match &a.annotations {
        Some(p) => {
            let m = file::read_landmarks(p)?;
            file::check_landmarks(p, &m, frames.len(), frames.size())?;
            Some((p.clone(), m))
        }
        None => beside,
    };
    let init = match &a.init {
        Some(p) => {
            let pts = if p.extension().is_some_and(|e| e == "pts") {
                jphmm::video::annotations::read_pts(p)?
            } else {
                file::read_landmarks(p)?
                    .into_values()
                    .next()
                    .ok_or_else(|| jphmm::Error::parse(p, "no landmark rows"))?
            };
            Some((p.clone(), pts))
        }
        None => None,
    };
    let fitter = Fitter::new(&aam, &a.search)?;
    let mut map = std::collections::BTreeMap::new();
    if let Some((p, m)) = &anchors {
        for (&f, l) in m {
            fitter
                .check_start(l, frames.size(), &format!("{} (frame {f})", p.display()))
                .map_err(anyhow::Error::msg)?;
        }
        map = m.clone();
    }
    let start: Option<jphmm::video::Landmarks> = match &init {
        Some((p, pts)) => {
            fitter
                .check_start(pts, frames.size(), &p.display().to_string())
                .map_err(anyhow::Error::msg)?;
            Some(pts.clone())
        }
        None if map.is_empty() => Some(l0.ok_or_else(|| {
            anyhow::anyhow!(
                "{}: no annotated frames and no --init: nothing to start the search from",
                a.video.video.display()
            )
        })?),
        None => None,
    };
    let t0 = Instant::now();
    let pb = super::progress(frames.len() as u64, "aam fit");
    let vf = fitter.fit_video(frames.as_ref(), &map, start.as_deref(), &|n| pb.inc(n))?;
    pb.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let lms = vf.landmarks();
    let view = file::Landmarked::all(frames.as_ref(), lms.clone(), "fitted landmarks")?;
    let track = aam.project(&view, &|_| {})?;
    let errors_out = a
        .errors_out
        .clone()
        .unwrap_or_else(|| a.out.with_extension("fit.csv"));
    vf.write_errors_csv(&errors_out)?;
    if let Some(p) = &a.landmarks_out {
        jphmm::aam::fit::write_landmarks_csv(p, &lms)?;
    }
    track.write(&a.out)?;
    let e: Vec<f64> = vf.frames.iter().map(|f| f.error).collect();
    let conv = vf.frames.iter().filter(|f| f.converged).count();
    let summary = serde_json::json!({
        "frames": track.frames(), "dims": track.dims(), "aam_id": track.aam_id,
        "annotated": map.len(), "lost": vf.lost(), "restarted": vf.restarted(), "converged": conv,
        "median_error": jphmm::stats::median(&e),
        "max_error": e.iter().copied().fold(0.0, f64::max),
        "seconds": secs, "out": a.out.display().to_string(),
        "errors": errors_out.display().to_string(),
    });
    if a.json {
        super::print_json(&summary);
    } else {
        println!(
            "fitted {} frames ({} annotated) in {secs:.1} s: median matching error {:.4}, {} converged, {} lost",
            track.frames(),
            map.len(),
            jphmm::stats::median(&e),
            conv,
            vf.lost()
        );
        println!(
            "  track: {}; errors: {}",
            a.out.display(),
            errors_out.display()
        );
    }
    Ok(())
}

fn bootstrap(a: BootstrapArgs) -> anyhow::Result<()> {
    use jphmm::aam::bootstrap::{self, clips, Outcome};
    a.options.check()?;
    // One annotation directory (and oracle, if any) per video.
    let n = a.video.len();
    for (flag, given) in [
        ("--annotations", a.annotations.len()),
        ("--oracle", a.oracle.len()),
    ] {
        if given != n && !(flag == "--oracle" && given == 0) {
            anyhow::bail!("{flag}: {given} given for {n} --video: give one per video");
        }
    }
    let clip_args = |v: &PathBuf| VideoArgs {
        video: v.clone(),
        fps: a.fps,
        pts_zero_based: a.pts_zero_based,
    };
    let frames = match a.video.as_slice() {
        [v] => open_frames(&clip_args(v))?.0,
        vs => {
            let parts = vs
                .iter()
                .map(|v| Ok(open_frames(&clip_args(v))?.0))
                .collect::<jphmm::Result<Vec<_>>>()?;
            Box::new(jphmm::video::clips::Clips::new(parts)?)
        }
    };
    // Every round reads every frame: hold them in memory when that is modest.
    let frames = jphmm::video::file::InMemory::hold_if_modest(frames)?;
    // Several clips: their annotations joined into OUT/annotations.
    let joined = a.out.join("annotations");
    let annotations_dir = match a.annotations.as_slice() {
        [one] => one.clone(),
        dirs => {
            if joined.exists() {
                std::fs::remove_dir_all(&joined).map_err(|e| jphmm::Error::io(&joined, e))?;
            }
            clips::join_annotations(frames.as_ref(), dirs, &joined)?;
            joined.clone()
        }
    };
    let lookup = match a.oracle.as_slice() {
        [] => None,
        os => Some(clips::JoinedOracle::read(frames.as_ref(), os)?),
    };
    let oracle_fn = lookup.as_ref().map(|l| move |f: usize| l.get(f));
    type Oracle<'o> = &'o (dyn Fn(usize) -> jphmm::Result<jphmm::video::Landmarks> + Sync);
    let oracle: Option<Oracle> = oracle_fn.as_ref().map(|f| f as Oracle);
    let opts = &a.options;
    let json = a.json;
    let report = bootstrap::run(
        frames.as_ref(),
        &annotations_dir,
        &a.out,
        opts,
        oracle,
        &|r| {
            if !json {
                let pe = r.point_error.map_or(String::new(), |p| {
                    format!(
                        "; point error median {:.2} %, p99 {:.2} %, max {:.2} %",
                        100.0 * p[0],
                        100.0 * p[1],
                        100.0 * p[2]
                    )
                });
                println!(
                    "round {}: {} annotated frames, matching error median {:.4}, worst-{} {:.4} (max {:.4}), {} lost, {} restarted{pe} ({:.0} s)",
                    r.round, r.annotated, r.median_error, r.worst_frames.len(), r.worst_error, r.max_error, r.lost, r.restarted, r.seconds
                );
            }
        },
        &|_| {},
    )?;
    if a.annotations.len() > 1 {
        // The oracle's mark-up, into each clip's own directory (as with one video).
        clips::write_back(frames.as_ref(), &joined, &a.annotations)?;
    }
    // The bootstrap command again, as given (the program's own path, absolute paths).
    let rerun = {
        let mut args: Vec<String> = std::env::args().collect();
        if let Ok(exe) = std::env::current_exe() {
            args[0] = exe.display().to_string();
        }
        args.iter()
            .map(|a| jphmm::session::shell_quote(a))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let command = |video: &Path, frames: &[usize], start: &Path, to: &Path| {
        let fr: Vec<String> = frames.iter().map(|f| f.to_string()).collect();
        format!(
            "jphmm annotate --video {} --frames {} --start {} --out {}",
            video.display(),
            fr.join(","),
            start.display(),
            to.display()
        )
    };
    let next = match &report.outcome {
        Outcome::NeedsMarkup(dir) => {
            let last = report.rounds.last().expect("a round");
            Some(match (a.video.as_slice(), a.annotations.as_slice()) {
                ([v], [to]) => command(v, &last.worst_frames, dir, to),
                // One command per clip, with the clip's own files and frame numbers.
                _ => clips::split_markup(frames.as_ref(), dir, &last.worst_frames)?
                    .iter()
                    .map(|m| command(&a.video[m.clip], &m.frames, &m.dir, &a.annotations[m.clip]))
                    .collect::<Vec<_>>()
                    .join("\n  "),
            })
        }
        _ => None,
    };
    if json {
        super::print_json(&serde_json::json!({
            "rounds": report.rounds, "outcome": format!("{:?}", report.outcome),
            "next": next, "then": next.as_ref().map(|_| &rerun), "out": a.out.display().to_string(),
        }));
    } else {
        match &report.outcome {
            Outcome::Accepted => {
                println!("accepted: the worst frames' error is below {}", opts.accept)
            }
            Outcome::MaxRounds => println!("stopped after {} rounds", report.rounds.len()),
            Outcome::NeedsMarkup(_) => {}
        }
        if let Some(cmd) = &next {
            println!(
                "mark up the worst frames:\n  {cmd}\nthen run this bootstrap again, which continues from them:\n  {}",
                rerun
            );
        }
        println!(
            "model {}/aam, track {}/track.track, rounds {}/rounds.csv",
            a.out.display(),
            a.out.display(),
            a.out.display()
        );
    }
    Ok(())
}

/// The `--video` options shared by the commands that read a video.
#[derive(Debug, clap::Args)]
struct VideoArgs {
    /// Video: an actor directory, an image sequence with landmarks, or a video
    /// file (.mp4, .webm, .mkv, .avi, …) with landmarks beside it
    /// (NAME.annotations/ or NAME.landmarks.csv).
    #[arg(long)]
    video: PathBuf,
    /// Frame rate of an image sequence (else read from video.json).
    #[arg(long)]
    fps: Option<f64>,
    /// `.pts` coordinates are 0-based (default: 1-based, the iBUG/Matlab
    /// convention; overrides `pts_one_based` in video.json).
    #[arg(long)]
    pts_zero_based: bool,
}

impl VideoArgs {
    fn open(&self) -> jphmm::Result<Box<dyn jphmm::video::VideoSource>> {
        super::open_video(&self.video, self.fps, self.pts_zero_based.then_some(false))
    }
}

#[derive(Debug, clap::Args)]
struct BuildArgs {
    #[command(flatten)]
    video: VideoArgs,
    /// Output model directory (gets aam.aam and build.json).
    #[arg(long)]
    out: PathBuf,
    /// The model.
    #[command(flatten)]
    options: BuildOptions,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct ProjectArgs {
    /// Model directory (or aam.aam file).
    #[arg(long)]
    aam: PathBuf,
    #[command(flatten)]
    video: VideoArgs,
    /// Output track file.
    #[arg(long)]
    out: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct RenderArgs {
    /// Model directory (or aam.aam file).
    #[arg(long)]
    aam: PathBuf,
    /// Behaviour track made with this model.
    #[arg(long)]
    track: PathBuf,
    /// Output directory for PNG frames (frame_000000.png, …).
    #[arg(long)]
    out: Option<PathBuf>,
    /// First frame (0-based, inclusive).
    #[arg(long, default_value_t = 0)]
    from: usize,
    /// Last frame (exclusive; default: the end of the track).
    #[arg(long)]
    to: Option<usize>,
    /// Also write an animated GIF of the frames.
    #[arg(long)]
    gif: Option<PathBuf>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct ExportArgs {
    /// Model directory (or aam.aam file).
    #[arg(long)]
    aam: PathBuf,
    /// Output directory for the CSV files.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `jphmm aam …`.
pub fn run(args: AamArgs) -> anyhow::Result<()> {
    match args.cmd {
        AamCmd::Build(a) => build(a),
        AamCmd::Project(a) => project(a),
        AamCmd::Render(a) => render(a),
        AamCmd::Fit(a) => fit(a),
        AamCmd::Bootstrap(a) => bootstrap(a),
        AamCmd::Export(a) => {
            let aam = Aam::load(&a.aam)?;
            jphmm::aam::format::export(&aam, &a.out)?;
            println!("exported AAM {} to {}", &aam.id()[..12], a.out.display());
            Ok(())
        }
    }
}

fn build(a: BuildArgs) -> anyhow::Result<()> {
    a.options.check()?;
    let video = a.video.open()?;
    let opts = &a.options;
    let pb = super::progress(opts.work(video.as_ref()), "aam build");
    let (aam, report) = Aam::build(video.as_ref(), opts, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    aam.save(&a.out)?;
    let mut summary = serde_json::to_value(&report)?;
    summary["aam_id"] = aam.id().into();
    summary["model"] = jphmm::aam::format::model_path(&a.out)
        .display()
        .to_string()
        .into();
    jphmm::io::write_json(&a.out.join("build.json"), &summary)?;
    if a.json {
        super::print_json(&summary);
    } else {
        println!(
            "AAM {} built from {} frames of {}",
            &aam.id()[..12],
            report.build_frames,
            video.describe()
        );
        println!(
            "  {} appearance modes ({:.1} % of the variance; {} shape, {} texture modes), {} texels ({}×{} reference)",
            report.modes,
            100.0 * report.variance_retained,
            report.shape_modes,
            report.texture_modes,
            report.texels,
            report.reference_size.0,
            report.reference_size.1
        );
        match report.reconstruction_psnr_db {
            Some(p) => println!(
                "  reconstruction PSNR on {} held-out frames: {p:.2} dB (face), {:.2} dB (whole image)",
                report.held_out_frames,
                report.reconstruction_psnr_full_db.unwrap_or(f64::NAN)
            ),
            None => println!("  no held-out frames (every frame was used to build)"),
        }
        println!(
            "  built in {:.1} s; written to {}",
            report.build_seconds,
            a.out.display()
        );
    }
    Ok(())
}

fn project(a: ProjectArgs) -> anyhow::Result<()> {
    let aam = Aam::load(&a.aam)?;
    let video: Box<dyn jphmm::video::VideoSource> =
        if jphmm::video::file::is_video_file(&a.video.video) {
            let v = jphmm::video::file::open_landmarked(&a.video.video, a.video.fps)?;
            if !v.is_complete() {
                anyhow::bail!(
                    "{}: landmarks cover {} of its frames only; track it with `jphmm aam fit`",
                    a.video.video.display(),
                    jphmm::video::FrameSource::len(&v)
                );
            }
            Box::new(v)
        } else {
            a.video.open()?
        };
    let t0 = Instant::now();
    let pb = super::progress(video.len() as u64, "aam project");
    let track = aam.project(video.as_ref(), &|n| pb.inc(n))?;
    pb.finish_and_clear();
    track.write(&a.out)?;
    let secs = t0.elapsed().as_secs_f64();
    if a.json {
        super::print_json(&serde_json::json!({
            "frames": track.frames(), "dims": track.dims(), "fps": track.fps,
            "aam_id": track.aam_id, "seconds": secs, "out": a.out.display().to_string(),
        }));
    } else {
        println!(
            "projected {} frames to {} dims in {secs:.1} s: {}",
            track.frames(),
            track.dims(),
            a.out.display()
        );
    }
    Ok(())
}

fn render(a: RenderArgs) -> anyhow::Result<()> {
    if a.out.is_none() && a.gif.is_none() {
        anyhow::bail!("nothing to write: give --out DIR and/or --gif FILE");
    }
    let aam = Aam::load(&a.aam)?;
    let track = Track::read(&a.track)?;
    track.require_aam(aam.id(), &a.track)?;
    if track.dims() != aam.behaviour_dims() {
        return Err(jphmm::Error::parse(
            &a.track,
            format!(
                "has {} dims but the AAM's behaviour vectors have {}",
                track.dims(),
                aam.behaviour_dims()
            ),
        )
        .into());
    }
    let to = a.to.unwrap_or(track.frames());
    if a.from >= to || to > track.frames() {
        anyhow::bail!(
            "--from {} --to {to} is not a range of the track's {} frames",
            a.from,
            track.frames()
        );
    }
    let pb = super::progress((to - a.from) as u64, "aam render");
    let frames: Vec<image::RgbImage> = (a.from..to)
        .into_par_iter()
        .map(|i| {
            let img = aam.render(track.frame(i));
            pb.inc(1);
            img
        })
        .collect();
    pb.finish_and_clear();
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create directory", dir.display()))?;
        frames
            .par_iter()
            .enumerate()
            .try_for_each(|(k, img)| -> jphmm::Result<()> {
                let p = dir.join(format!("frame_{:06}.png", a.from + k));
                write_png(&p, img)
            })?;
    }
    if let Some(g) = &a.gif {
        write_gif(g, &frames, track.fps)?;
    }
    if a.json {
        super::print_json(&serde_json::json!({
            "frames": frames.len(), "from": a.from, "to": to,
            "out": a.out.as_ref().map(|p| p.display().to_string()),
            "gif": a.gif.as_ref().map(|p| p.display().to_string()),
        }));
    } else {
        println!("rendered frames {}..{to}", a.from);
    }
    Ok(())
}

pub use jphmm::plot::write_png;

/// Writes an animated GIF atomically (looping; the frame delays of [`jphmm::gif`]).
pub fn write_gif(path: &Path, frames: &[image::RgbImage], fps: f64) -> jphmm::Result<()> {
    jphmm::gif::write_gif(path, frames, fps)
}

/// Behaviour-track commands.
#[derive(Debug, clap::Args)]
pub struct TrackArgs {
    #[command(subcommand)]
    cmd: TrackCmd,
}

#[derive(Debug, Subcommand)]
enum TrackCmd {
    /// Export a track to CSV: a header row `frame,<columns…>`, one row per
    /// frame (a track of several segments has `frame,segment,<columns…>`).
    Export {
        /// The track file.
        track: PathBuf,
        /// Output CSV file.
        #[arg(long)]
        csv: PathBuf,
    },
    /// Join tracks of clips of one person (same AAM and columns) into one
    /// track of several segments, one per clip (cuts are never crossed).
    Concat {
        /// The track files, in order.
        #[arg(required = true, num_args = 2..)]
        tracks: Vec<PathBuf>,
        /// Output track file.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Runs `jphmm track …`.
pub fn run_track(args: TrackArgs) -> anyhow::Result<()> {
    match args.cmd {
        TrackCmd::Export { track, csv } => {
            let t = Track::read(&track)?;
            t.write_csv(&csv)?;
            println!(
                "wrote {} frames × {} columns ({} segment(s)) to {}",
                t.frames(),
                t.dims(),
                t.segment_count(),
                csv.display()
            );
            Ok(())
        }
        TrackCmd::Concat { tracks, out } => {
            let t = jphmm::track::concat_files(&tracks)?;
            t.write(&out)?;
            println!(
                "wrote {} frames in {} segments ({:?} frames) to {}",
                t.frames(),
                t.segment_count(),
                t.segment_lengths(),
                out.display()
            );
            Ok(())
        }
    }
}
