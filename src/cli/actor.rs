//! `jphmm actor`: synthesise the default talking-head actor.

use anyhow::Context;
use jphmm::actor::{ActorOptions, ActorVideo, FrameRange};
use jphmm::video::FrameSource;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Synthesise the actor: writes DIR/actor.json, landmarks.csv, events.csv and
/// signals.csv; optionally PNG frames and a GIF preview.
#[derive(Debug, clap::Args)]
pub struct ActorArgs {
    /// The actor and its extra outputs.
    #[command(flatten)]
    pub actor: ActorOptions,
    /// Output directory.
    // in --help after --seed (see `ActorOptions`)
    #[arg(long, display_order = 2)]
    pub out: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long, display_order = 9)]
    pub json: bool,
}

/// Runs `jphmm actor`.
pub fn run(args: ActorArgs) -> anyhow::Result<()> {
    let opts = &args.actor;
    opts.check()?;
    let actor = ActorVideo::new(opts.params());
    let n = actor.len();
    let gif_range = opts.gif_range(n);

    let pb = super::progress(n as u64, "landmarks");
    actor.write_with_progress(&args.out, &|k| pb.inc(k))?;
    pb.finish_and_clear();

    if let Some(path) = &opts.true_landmarks {
        let truth = (0..n)
            .map(|i| Ok(actor.face(i)?.lm.to_vec()))
            .collect::<jphmm::Result<Vec<_>>>()?;
        jphmm::aam::fit::write_landmarks_csv(path, &truth)?;
    }
    if let Some(dir) = &opts.annotations {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", dir.display()))?;
        for f in opts.annotated(n) {
            let lm = actor.face(f)?.lm.to_vec();
            jphmm::video::annotations::write_pts(
                &jphmm::video::annotations::pts_path(dir, f),
                &lm,
            )?;
        }
    }
    let mut pngs = 0;
    if let Some(r) = opts.png_frames {
        pngs = write_pngs(&actor, r, &args.out.join("frames"))?;
    }
    if let (Some(path), Some(r)) = (&opts.gif, gif_range) {
        write_gif(&actor, r, path)?;
    }

    let s = actor.summary();
    if args.json {
        let mut v = serde_json::to_value(&s)?;
        let o = v.as_object_mut().expect("summary is an object");
        o.insert("seed".into(), opts.seed.into());
        o.insert("width".into(), opts.size.into());
        o.insert("height".into(), opts.size.into());
        o.insert("events".into(), actor.events().len().into());
        o.insert("out".into(), args.out.display().to_string().into());
        o.insert("png_frames".into(), pngs.into());
        o.insert(
            "gif".into(),
            opts.gif.as_ref().map(|p| p.display().to_string()).into(),
        );
        super::print_json(&v);
    } else {
        println!(
            "actor: {} frames ({:.1} s at {} fps, {}x{}) written to {}",
            s.frames,
            s.seconds,
            s.fps,
            opts.size,
            opts.size,
            args.out.display()
        );
        println!(
            "  speaking {:.0}%, listening {:.0}%, pauses {:.0}%, laughing {:.0}% ({} turns)",
            100.0 * s.speaking_fraction,
            100.0 * s.listening_fraction,
            100.0 * s.pause_fraction,
            100.0 * s.laughing_fraction,
            s.turns
        );
        println!(
            "  {:.1} blinks/min, {:.2} syllables/s in speech, {:.1} nods/min, {:.1} gaze shifts/min",
            s.blinks_per_min, s.syllable_rate_hz, s.nods_per_min, s.gaze_shifts_per_min
        );
        if pngs > 0 {
            println!(
                "  {pngs} PNG frames in {}",
                args.out.join("frames").display()
            );
        }
        if let Some(p) = &opts.gif {
            println!("  GIF preview {}", p.display());
        }
    }
    Ok(())
}

/// Renders frames `r` to `dir/frame_NNNNNN.png` (in parallel); returns how many.
pub fn write_pngs(actor: &ActorVideo, r: FrameRange, dir: &Path) -> anyhow::Result<usize> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create directory", dir.display()))?;
    let pb = super::progress((r.to - r.from) as u64, "png frames");
    (r.from..r.to)
        .into_par_iter()
        .try_for_each(|i| -> anyhow::Result<()> {
            let img = actor.image(i)?;
            let path = dir.join(format!("frame_{i:06}.png"));
            let mut bytes = Vec::new();
            img.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .with_context(|| format!("{}: cannot encode PNG", path.display()))?;
            jphmm::io::write_bytes_atomic(&path, &bytes)?;
            pb.inc(1);
            Ok(())
        })?;
    pb.finish_and_clear();
    Ok(r.to - r.from)
}

/// Writes frames `r` as an animated GIF at the actor's frame rate (the frame
/// delays of [`jphmm::gif`]).
pub fn write_gif(actor: &ActorVideo, r: FrameRange, path: &Path) -> anyhow::Result<()> {
    let pb = super::progress((r.to - r.from) as u64, "gif");
    let frames: Vec<image::RgbImage> = (r.from..r.to)
        .into_par_iter()
        .map(|i| {
            let im = actor.image(i);
            pb.inc(1);
            im
        })
        .collect::<jphmm::Result<_>>()?;
    jphmm::gif::write_gif(path, &frames, actor.fps())?;
    pb.finish_and_clear();
    Ok(())
}
