//! `jphmm analyse DIR`: the paper's Table 1 (and the extras) from session results.

use jphmm::analyse::{self, format};
use std::path::PathBuf;

/// Output format of `jphmm analyse`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned plain text: Table 1, its footnote, the extras below.
    Text,
    /// The same as markdown tables.
    Markdown,
    /// One CSV row per comparison, full precision (notes on stderr).
    Csv,
    /// LaTeX `tabular`s, notes as `%` comments.
    Latex,
    /// A JSON list, one object per comparison, full precision (notes on stderr).
    Json,
}

/// Arguments of `jphmm analyse`.
#[derive(Debug, clap::Args)]
pub struct AnalyseArgs {
    /// Results directory: every `*.csv` session file in it or below it is read (never written).
    pub dir: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Also draw % JPHMM per comparison with 95% intervals to this PNG file (outside DIR).
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// What is analysed.
    #[command(flatten)]
    pub options: analyse::AnalyseOptions,
    /// Add the per-subject table (and per-subject rows to csv/json).
    // in --help between --include-practice (2) and --skip-bad (also 3, after it by name)
    #[arg(long, display_order = 3)]
    pub by_subject: bool,
}

/// Runs `jphmm analyse`.
pub fn run(args: AnalyseArgs) -> anyhow::Result<()> {
    if let Some(p) = &args.plot {
        analyse::plot::check_path(Some(&args.dir), p, "plot")?;
    }
    args.options.check(&args.dir)?;
    let a = analyse::analyse_dir_with(&args.dir, &args.options)?;
    let out = match args.format {
        Format::Text => format::text(&a, args.by_subject),
        Format::Markdown => format::markdown(&a, args.by_subject),
        Format::Latex => format::latex(&a, args.by_subject),
        Format::Csv => format::csv(&a, args.by_subject),
        Format::Json => format::json(&a, args.by_subject),
    };
    if matches!(args.format, Format::Csv | Format::Json) {
        for n in format::notes(&a) {
            eprintln!("{n}");
        }
    }
    print!("{out}");
    if let Some(p) = &args.plot {
        analyse::plot::write_png(&a, p)?;
        eprintln!("wrote {}", p.display());
    }
    if let Some(p) = &args.options.mixed.plot_effects {
        analyse::plot::write_effects_png(&a, p)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
