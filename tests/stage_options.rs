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
    Flags::<T>::try_parse_from(std::iter::once("x").chain(args.iter().copied()))
        .unwrap()
        .options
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
