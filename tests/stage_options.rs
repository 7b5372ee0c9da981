//! The options of the stages other than training have one definition each:
//! the library's option struct is also the command's flags
//! (`#[command(flatten)]`), its `Default` is the flags' defaults, and its one
//! `check()` names the flag (and the experiment key, where there is one).

mod common;

use clap::Parser;
use common::{jphmm, s};
use std::fmt::Debug;

/// The options of `jphmm <args> --help`, in order: each flag with its value
/// name and its default, e.g. `--iters <ITERS> [default: 20]`.
fn flags(args: &[&str]) -> Vec<String> {
    let help = jphmm(args.iter().chain(&["--help"])).ok().stdout;
    let options = &help[help.find("Options:").expect("an Options: section")..];
    let mut entries: Vec<(String, String)> = Vec::new();
    for line in options.lines().skip(1) {
        let t = line.trim_start();
        // an option's first line (`- value:` lines list possible values)
        if t.starts_with("--") || t.starts_with("-h, ") {
            let spec = t.split("  ").next().unwrap_or(t).trim().to_string();
            entries.push((spec, t.to_string()));
        } else if let Some(e) = entries.last_mut() {
            e.1 += " ";
            e.1 += t;
        }
    }
    entries
        .into_iter()
        .filter(|(spec, _)| spec != "-h, --help")
        .map(|(spec, text)| match text.find("[default: ") {
            Some(i) => format!("{spec} {}", &text[i..=i + text[i..].find(']').unwrap()]),
            None => spec,
        })
        .collect()
}

/// Every flag each command had, with its value name and default, in its
/// order: losing, renaming or re-defaulting one fails here.
#[test]
fn each_stage_keeps_its_flags_and_defaults() {
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["hmm", "fit"],
            &[
                "--data <DATA>",
                "--lengths <LENGTHS>",
                "--states <STATES>",
                "--iters <ITERS> [default: 20]",
                "--tol <TOL> [default: 0.01]",
                "--min-covar <MIN_COVAR> [default: 0.001]",
                "--covariance-prior <COVARIANCE_PRIOR> [default: 0]",
                "--seed <SEED> [default: 0]",
                "--n-init <N_INIT> [default: 5]",
                "--out <OUT>",
                "--json",
            ],
        ),
        (
            &["chain"],
            &[
                "--track <TRACK>",
                "--models <MODELS>",
                "--clips <CLIPS> [default: 20]",
                "--clip-seconds <CLIP_SECONDS> [default: 10]",
                "--seed <SEED> [default: 1]",
                "--draws <DRAWS> [default: 5]",
                "--caps <CAPS>",
                "--json",
                "--plot <PLOT>",
            ],
        ),
        (
            &["aam", "build"],
            &[
                "--video <VIDEO>",
                "--fps <FPS>",
                "--pts-zero-based",
                "--out <OUT>",
                "--frames <FRAMES> [default: 1000]",
                "--variance <VARIANCE> [default: 0.98]",
                "--texture-width <TEXTURE_WIDTH>",
                "--held-out <HELD_OUT> [default: 50]",
                "--json",
            ],
        ),
        (
            &["aam", "fit"],
            &[
                "--aam <AAM>",
                "--video <VIDEO>",
                "--fps <FPS>",
                "--pts-zero-based",
                "--out <OUT>",
                "--init <INIT>",
                "--annotations <ANNOTATIONS>",
                "--landmarks-out <LANDMARKS_OUT>",
                "--errors-out <ERRORS_OUT>",
                "--levels <LEVELS> [default: 2]",
                "--json",
            ],
        ),
        (
            &["aam", "bootstrap"],
            &[
                "--video <VIDEO>",
                "--fps <FPS>",
                "--pts-zero-based",
                "--annotations <ANNOTATIONS>",
                "--out <OUT>",
                "--worst <WORST> [default: 10]",
                "--spacing <SPACING> [default: 25]",
                "--max-rounds <MAX_ROUNDS> [default: 10]",
                "--accept <ACCEPT> [default: 0.03]",
                "--oracle <ORACLE>",
                "--json",
            ],
        ),
        (
            &["bench", "fit"],
            &[
                "--seconds <SECONDS> [default: 60]",
                "--size <SIZE> [default: 256]",
                "--annotated <ANNOTATED> [default: 20]",
                "--levels <LEVELS> [default: 2]",
                "--iterations <ITERATIONS> [default: 20]",
                "--json",
            ],
        ),
        (
            &["bench", "serve"],
            &[
                "--experiment <EXPERIMENT> [default: experiments/quick.toml]",
                "--stimuli <STIMULI> [default: stimuli]",
                "--participants <PARTICIPANTS> [default: 200]",
                "--think-ms <THINK_MS> [default: 100]",
                "--no-kill",
                "--json",
            ],
        ),
        (
            &["pilot"],
            &[
                "--experiment <EXPERIMENT>",
                "--subjects <SUBJECTS>",
                "--observer <OBSERVER> [default: dynamics]",
                "--seed <SEED> [default: 1]",
                "--noise <NOISE> [default: 1]",
                "--out <OUT>",
                "--stimuli <STIMULI> [default: stimuli]",
                "--json",
            ],
        ),
        (
            &["demo"],
            &[
                "--quick",
                "--experiment <EXPERIMENT> [default: experiments/bmvc2003.toml, or quick.toml with --quick]",
                "--rebuild",
                "--force",
                "--pilot-subjects <PILOT_SUBJECTS> [default: the experiment's planned subjects]",
                "--json",
                "--stimuli <STIMULI> [default: stimuli]",
                "--results <RESULTS> [default: results]",
                "--work <WORK> [default: work]",
            ],
        ),
        (
            &["actor"],
            &[
                "--seconds <SECONDS> [default: 3600]",
                "--seed <SEED> [default: 1]",
                "--out <OUT>",
                "--fps <FPS> [default: 25]",
                "--size <SIZE> [default: 256]",
                "--png-frames <FROM..TO>",
                "--gif <FILE>",
                "--gif-frames <FROM..TO>",
                "--true-landmarks <FILE>",
                "--json",
                "--annotations <DIR>",
                "--annotated-frames <ANNOTATED_FRAMES> [default: 20]",
                "--tracker-noise <TRACKER_NOISE> [default: model_based]",
            ],
        ),
        (
            &["analyse"],
            &[
                "--format <FORMAT> [default: text]",
                "--plot <FILE.png>",
                "--include-practice",
                "--by-subject",
                "--skip-bad",
                "--complete-only",
                "--mixed",
                "--side",
                "--plot-effects <FILE.png>",
            ],
        ),
        (
            &["power"],
            &[
                "--experiment <EXPERIMENT>",
                "--from <DIR>",
                "--subjects <SUBJECTS>",
                "--stimuli <STIMULI>",
                "--effect <EFFECT>",
                "--sd-subject <SD_SUBJECT>",
                "--sd-jphmm-stimulus <SD_JPHMM_STIMULUS>",
                "--sd-comparison-stimulus <SD_COMPARISON_STIMULUS>",
                "--simulations <SIMULATIONS> [default: 200]",
                "--alpha <ALPHA> [default: 0.05]",
                "--seed <SEED> [default: 1]",
                "--plot <FILE.png>",
                "--json",
            ],
        ),
    ];
    for (args, want) in cases {
        assert_eq!(flags(args), *want, "jphmm {}", args.join(" "));
    }
}

#[derive(Parser)]
struct Flags<T: clap::Args> {
    #[command(flatten)]
    options: T,
}

/// Parses `args` as the flags of `T`.
fn parse<T: clap::Args>(args: &[&str]) -> T {
    try_parse(args).unwrap()
}

/// Parses `args` as the flags of `T`, or clap's error.
fn try_parse<T: clap::Args>(args: &[&str]) -> Result<T, clap::Error> {
    Flags::<T>::try_parse_from(std::iter::once("x").chain(args.iter().copied())).map(|f| f.options)
}

fn same<T: Debug>(a: T, b: T) {
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

/// A struct's `Default` (what the library and the experiment file use) is
/// its flags' defaults, the fields that are not flags included.
#[test]
fn the_flags_default_to_the_structs_defaults() {
    use jphmm::aam::{bootstrap::BootstrapOptions, fit::SearchOptions, BuildOptions};
    same(parse::<BuildOptions>(&[]), BuildOptions::default());
    same(parse::<SearchOptions>(&[]), SearchOptions::default());
    same(parse::<BootstrapOptions>(&[]), BootstrapOptions::default());
    same(
        parse::<jphmm::chain::ChainOptions>(&[]),
        jphmm::chain::ChainOptions::default(),
    );
    same(
        parse::<jphmm::hmm::FitOptions>(&["--states", "8"]),
        jphmm::hmm::FitOptions::default(),
    );
    let b = parse::<jphmm::aam::fit::BenchOptions>(&[]);
    same(b.search(), SearchOptions::default());
    let b = parse::<jphmm::aam::fit::BenchOptions>(&["--levels", "3", "--iterations", "7"]);
    assert_eq!((b.search().levels, b.search().max_iterations), (3, 7));
    assert_eq!(b.search().tolerance, SearchOptions::default().tolerance);
    use jphmm::actor::{ActorOptions, ActorParams};
    use jphmm::analyse::{mixed::MixedFlags, power::SimulationOptions, AnalyseOptions};
    same(parse::<ActorOptions>(&[]), ActorOptions::default());
    assert_eq!(parse::<ActorOptions>(&[]).params(), ActorParams::default());
    let o = parse::<ActorOptions>(&["--size", "64", "--tracker-noise", "generic"]);
    let p = o.params();
    assert_eq!(
        (p.width, p.height, p.tracker_noise.as_str()),
        (64, 64, "generic")
    );
    same(parse::<AnalyseOptions>(&[]), AnalyseOptions::default());
    same(parse::<MixedFlags>(&[]), MixedFlags::default());
    same(
        parse::<SimulationOptions>(&[]),
        SimulationOptions::default(),
    );
    let o = parse::<SimulationOptions>(&["--subjects", "4,8", "--stimuli", "6"]);
    assert_eq!((o.subjects, o.stimuli), (vec![4, 8], vec![6]));
    // the mixed model is fitted with --mixed or --plot-effects, with --side if given
    assert_eq!(parse::<MixedFlags>(&[]).options(), None);
    let o = parse::<MixedFlags>(&["--mixed", "--side"])
        .options()
        .unwrap();
    assert!(o.side);
    let o = parse::<MixedFlags>(&["--plot-effects", "e.png"]).options();
    assert_eq!(o.map(|o| o.side), Some(false));
    // the flags that need another keep needing it
    let e = try_parse::<AnalyseOptions>(&["--side"]).unwrap_err();
    assert!(e.to_string().contains("--mixed"), "{e}");
    let e = try_parse::<ActorOptions>(&["--annotated-frames", "3"]).unwrap_err();
    assert!(e.to_string().contains("--annotations"), "{e}");
    // the sentinel: no sub-model variance given is 1 − (1 − variance)/4
    let o = parse::<BuildOptions>(&["--variance", "0.96"]);
    assert!((o.sub_variance() - 0.99).abs() < 1e-12);
}

/// An experiment file's `[aam]` and bootstrap `[source]` settings are checked
/// by the same `check()` as the flags: the file's error names the key, the
/// command line's the flag and the key.
#[test]
fn checks_name_the_flag_and_the_key() {
    use jphmm::aam::{bootstrap::BootstrapOptions, BuildOptions};
    let e = parse::<BootstrapOptions>(&["--max-rounds", "0"])
        .check()
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "flag `--max-rounds` (key `source.max_rounds`): needs at least 1 round"
    );
    let e = parse::<BootstrapOptions>(&["--accept=-1"])
        .check()
        .unwrap_err();
    assert_eq!((e.flag, e.key), ("accept", Some("source.accept")));
    let e = parse::<BuildOptions>(&["--variance", "1.5"])
        .check()
        .unwrap_err();
    assert_eq!((e.flag, e.key), ("variance", Some("aam.variance")));
    assert!(parse::<BuildOptions>(&[]).check().is_ok());
    let e = parse::<jphmm::chain::ChainOptions>(&["--caps", "80,0"])
        .check()
        .unwrap_err();
    assert_eq!(e.flag, "caps");
    let e = parse::<jphmm::hmm::FitOptions>(&["--states", "3", "--n-init", "0"])
        .check()
        .unwrap_err();
    assert_eq!(e.flag, "n-init");
    // the command line prints them
    let t = common::tmp();
    let data = t.path().join("d.csv");
    std::fs::write(&data, "1,2\n2,3\n3,1\n").unwrap();
    jphmm(["hmm", "fit", "--data", s(&data), "--states", "0", "--out"])
        .arg(t.path().join("m.json"))
        .refused(&["flag `--states`", "at least 1"]);
    // before any file is read
    jphmm([
        "aam",
        "bootstrap",
        "--video",
        "no-such-video",
        "--worst",
        "0",
    ])
    .args(["--annotations", "a", "--out"])
    .arg(t.path().join("b"))
    .refused(&["flag `--worst` (key `source.worst`)"]);
    jphmm([
        "aam",
        "build",
        "--video",
        "no-such-video",
        "--variance",
        "0",
    ])
    .arg("--out")
    .arg(t.path().join("m"))
    .refused(&["flag `--variance` (key `aam.variance`)"]);
    jphmm(["hmm", "fit", "--data", s(&data), "--states", "2"])
        .args(["--covariance-prior", "-1", "--out"])
        .arg(t.path().join("m.json"))
        .refused(&["flag `--covariance-prior`", "-1"]);
}

/// `jphmm actor`, `jphmm analyse` and `jphmm power`: each `check()` names
/// the flag, and the command line prints it before anything is written.
#[test]
fn actor_analyse_and_power_checks_name_the_flag() {
    use jphmm::actor::ActorOptions;
    use jphmm::analyse::{power::SimulationOptions, AnalyseOptions};
    for (args, flag) in [
        (&["--size", "8"][..], "size"),
        (&["--fps", "0"], "fps"),
        (&["--seconds", "nan"], "seconds"),
        (&["--seconds", "2", "--png-frames", "40..51"], "png-frames"),
        (&["--seconds", "2", "--gif-frames", "0..5"], "gif-frames"),
        (
            &["--seconds", "2", "--gif", "g.gif", "--gif-frames", "0..51"],
            "gif-frames",
        ),
        (
            &[
                "--seconds",
                "2",
                "--annotations",
                "a",
                "--annotated-frames",
                "0",
            ],
            "annotated-frames",
        ),
    ] {
        let e = parse::<ActorOptions>(args).check().unwrap_err();
        assert_eq!(e.flag, flag, "{args:?}: {e}");
        assert!(
            e.to_string().starts_with(&format!("flag `--{flag}`")),
            "{e}"
        );
    }
    assert!(parse::<ActorOptions>(&["--seconds", "2", "--gif", "g.gif"])
        .check()
        .is_ok());
    for (args, flag) in [
        (&["--effect", "1.5"][..], "effect"),
        (&["--effect", "nan"], "effect"),
        (&["--sd-subject=-1"], "sd-subject"),
        (&["--sd-jphmm-stimulus", "inf"], "sd-jphmm-stimulus"),
        (
            &["--sd-comparison-stimulus", "nan"],
            "sd-comparison-stimulus",
        ),
        (&["--subjects", "8,1"], "subjects"),
        (&["--stimuli", "0"], "stimuli"),
        (&["--simulations", "0"], "simulations"),
        (&["--alpha", "1"], "alpha"),
    ] {
        let e = parse::<SimulationOptions>(args).check().unwrap_err();
        assert_eq!(e.flag, flag, "{args:?}: {e}");
    }
    assert!(parse::<SimulationOptions>(&["--effect", "0.54"])
        .check()
        .is_ok());
    let t = common::tmp();
    let e = parse::<AnalyseOptions>(&["--plot-effects", "e.jpg"])
        .check(t.path())
        .unwrap_err();
    assert_eq!(e.flag, "plot-effects");
    let inside = t.path().join("e.png");
    let e = parse::<AnalyseOptions>(&["--plot-effects", s(&inside)])
        .check(t.path())
        .unwrap_err();
    assert!(e.to_string().contains("refusing"), "{e}");
    assert!(parse::<AnalyseOptions>(&["--plot-effects", "e.png"])
        .check(t.path())
        .is_ok());
    // the command line prints them, before anything is written
    let out = t.path().join("actor");
    jphmm(["actor", "--seconds", "2", "--size", "8", "--out", s(&out)])
        .refused(&["flag `--size`", "8x8"]);
    jphmm([
        "actor",
        "--seconds",
        "2",
        "--png-frames",
        "0..60",
        "--out",
        s(&out),
    ])
    .refused(&["flag `--png-frames`", "only 50 frames"]);
    assert!(!out.exists());
    let q = "experiments/quick.toml";
    jphmm(["power", "--experiment", q, "--effect", "0.6"])
        .arg("--sd-jphmm-stimulus=-1")
        .refused(&["flag `--sd-jphmm-stimulus`", "SD must be"]);
    jphmm([
        "power",
        "--experiment",
        q,
        "--effect",
        "0.6",
        "--alpha",
        "0",
    ])
    .refused(&["flag `--alpha`"]);
    let plot = t.path().join("effects.jpg");
    jphmm(["analyse", s(t.path()), "--plot-effects", s(&plot)])
        .refused(&["flag `--plot-effects`", ".png"]);
    jphmm(["analyse", s(t.path()), "--plot", s(&inside)]).refused(&["flag `--plot`", "refusing"]);
}
