//! `jphmm session`: run a subject through a timed forced-choice session in a
//! window (see `docs/session.md`).

use crate::aam::Aam;
use crate::experiment::Experiment;
use crate::session::logic::{Phase, Session, Setup};
use crate::session::player::FrameRenderer;
use crate::session::ui::SessionApp;
use anyhow::Context;
use std::path::PathBuf;
use std::sync::Arc;

/// Arguments of `jphmm session`.
#[derive(Debug, clap::Args)]
pub struct SessionArgs {
    /// The experiment file, e.g. `experiments/bmvc2003.toml`.
    #[arg(long)]
    pub experiment: PathBuf,
    /// Subject id (letters, digits and the like; no path characters).
    #[arg(long)]
    pub subject: String,
    /// Continue the subject's interrupted session at its next trial.
    #[arg(long)]
    pub resume: bool,
    /// Open the window fullscreen.
    #[arg(long)]
    pub fullscreen: bool,
    /// Results root; files go to `<DIR>/<experiment>/`.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
    /// Stimuli root; the pool is `<DIR>/<experiment>/`.
    #[arg(long, default_value = "stimuli")]
    pub stimuli: PathBuf,
}

/// Checks every input (experiment, pool, AAM, subject id, results directory,
/// the session to resume), then opens the session window.
pub fn run(args: SessionArgs) -> anyhow::Result<()> {
    let experiment = Experiment::load(&args.experiment)?;
    let setup = Setup::new(
        experiment,
        &args.stimuli,
        &args.results,
        &args.subject,
        args.resume,
    )?;
    let aam_path = setup.pool.manifest.aam_path(&setup.pool.dir);
    let aam = Aam::load(&aam_path)
        .with_context(|| format!("loading the pool's AAM {}", aam_path.display()))?;
    if aam.id() != setup.pool.manifest.aam_id {
        anyhow::bail!(
            "{}: this AAM is not the one the pool was made with (manifest aam_id {}); rebuild the pool",
            aam_path.display(),
            setup.pool.manifest.aam_id
        );
    }
    let renderer: Arc<dyn FrameRenderer> = Arc::new(aam);
    let session = Session::new(setup, renderer, true);
    let mut viewport = egui::ViewportBuilder::default()
        .with_title("jphmm session")
        .with_inner_size([1280.0, 800.0]);
    if args.fullscreen {
        viewport = viewport.with_fullscreen(true);
    }
    let options = eframe::NativeOptions {
        viewport,
        ..Default::default()
    };
    // The app is handed to eframe; a shared slot gets it back after the window closes.
    let slot: Arc<std::sync::Mutex<Option<SessionSummary>>> = Arc::default();
    let out = slot.clone();
    eframe::run_native(
        "jphmm session",
        options,
        Box::new(move |_cc| {
            Ok(Box::new(Reporting {
                app: SessionApp::new(session),
                out,
            }))
        }),
    )
    .map_err(|e| anyhow::anyhow!("cannot open the session window: {e}"))?;
    let summary = slot.lock().ok().and_then(|mut s| s.take());
    match summary {
        Some(s) => {
            for line in &s.log {
                eprintln!("{line}");
            }
            match (&s.csv, s.completed) {
                (Some(csv), true) => println!("session complete: {} ({} trials)", csv.display(), s.done),
                (Some(csv), false) => println!(
                    "session interrupted after {} of {} trials: {}\ncontinue it with: jphmm session --experiment {} --subject {} --resume",
                    s.done,
                    s.total,
                    csv.display(),
                    args.experiment.display(),
                    args.subject
                ),
                (None, _) => println!("window closed before the session started; nothing was recorded"),
            }
        }
        None => println!("window closed"),
    }
    Ok(())
}

struct SessionSummary {
    csv: Option<PathBuf>,
    completed: bool,
    done: usize,
    total: usize,
    log: Vec<String>,
}

/// Wraps the app to hand its summary back when the window closes.
struct Reporting {
    app: SessionApp,
    out: Arc<std::sync::Mutex<Option<SessionSummary>>>,
}

impl Reporting {
    fn summarise(&self) {
        let s = self.app.session();
        if let Ok(mut o) = self.out.lock() {
            *o = Some(SessionSummary {
                csv: s.paths().map(|(c, _)| c.to_path_buf()),
                completed: *s.phase() == Phase::End,
                done: s.next_trial(),
                total: s.total_trials(),
                log: s.log().to_vec(),
            });
        }
    }
}

impl eframe::App for Reporting {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.app.ui(ui);
        self.summarise();
    }
}
