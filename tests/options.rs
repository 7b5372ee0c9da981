//! The training options have one definition: the experiment file's `[models]`
//! keys, `jphmm train`'s flags and experiments/README.md's key table all come
//! from `jphmm::models::TrainOptions`.
//!
//! `JPHMM_WRITE_OPTIONS_TABLE=1 cargo test --release --test options`
//! rewrites the tables of experiments/README.md and docs/models.md from the
//! definitions.

use clap::Parser;
use jphmm::experiment::Experiment;
use jphmm::models::{options_table, ModelName, TrainOptions};
use std::path::{Path, PathBuf};

const BEGIN: &str = "<!-- options-table:begin -->\n";
const END: &str = "<!-- options-table:end -->";

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn quick() -> String {
    std::fs::read_to_string(repo("experiments/quick.toml")).unwrap()
}

fn err(text: &str) -> String {
    Experiment::from_toml_str(text, Path::new("x.toml"))
        .unwrap_err()
        .to_string()
}

/// A `[models]` table with `extra` added first.
fn with_models(extra: &str) -> String {
    quick().replacen("[models]\n", &format!("[models]\n{extra}\n"), 1)
}

/// Checks (or, with `JPHMM_WRITE_OPTIONS_TABLE`, rewrites) the marked
/// region of `file` against `table`.
fn generated_region(file: &str, table: &str) {
    let path = repo(file);
    let text = std::fs::read_to_string(&path).unwrap();
    let i = text.find(BEGIN).expect("the begin marker") + BEGIN.len();
    let j = text[i..].find(END).expect("the end marker") + i;
    if std::env::var_os("JPHMM_WRITE_OPTIONS_TABLE").is_some() {
        let new = format!("{}{table}{}", &text[..i], &text[j..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    assert_eq!(
        text[i..j],
        *table,
        "{file}'s [models] table is out of date: \
         run `JPHMM_WRITE_OPTIONS_TABLE=1 cargo test --release --test options`"
    );
}

#[test]
fn the_key_tables_are_generated_from_the_definitions() {
    let bmvc = Experiment::load(&repo("experiments/bmvc2003.toml")).unwrap();
    let table = options_table(&[("bmvc2003", &bmvc.models)]);
    generated_region("experiments/README.md", &table);
    // every key is in the table, and only keys
    for k in TrainOptions::keys() {
        assert!(
            table.contains(&format!("| `{k}` | `--{}` |", k.replace('_', "-"))),
            "{k}"
        );
    }
    assert_eq!(table.lines().count(), TrainOptions::keys().len() + 2);
    // the reference's table: the paper's values beside the defaults
    let paper = TrainOptions::paper();
    paper.check().unwrap();
    assert_ne!(paper, TrainOptions::default());
    let reference = options_table(&[("the paper", &paper), ("bmvc2003.toml", &bmvc.models)]);
    assert!(
        reference.contains("| `jphmm_evidence` | `--jphmm-evidence` | `tolerant` | `density` |")
    );
    generated_region("docs/models.md", &reference);
}

#[derive(Parser)]
struct Train {
    #[command(flatten)]
    options: TrainOptions,
}

/// The experiment file and the command line read the same options: a file
/// that sets every key to the value of a flag gives the same [`TrainOptions`].
#[test]
fn a_key_and_its_flag_give_the_same_options() {
    let pairs = [
        ("jphmm_states", "5"),
        ("appearance_hmm_states", "6"),
        ("pathlet_hmm_states", "7"),
        ("pathlet_length", "8"),
        ("pathlet_variance", "0.9"),
        ("pathlet_time_share", "0"),
        ("pathlet_max_dims", "0"),
        ("pathlet_variance_weight", "0.5"),
        ("iters", "3"),
        ("tol", "0.5"),
        ("seed", "11"),
        ("n_init", "2"),
        ("covariance_prior", "0.25"),
        ("jphmm_evidence_weight", "0.5"),
        ("jphmm_evidence", "density"),
        ("jphmm_lookahead", "4"),
        ("residual", "paced"),
        ("smoothing_period", "12.5"),
        ("holdout", "0.2"),
        ("jphmm_innovations", "empirical"),
        ("validation", "0.3"),
    ];
    let keys = TrainOptions::keys();
    assert_eq!(
        pairs.len() + 2,
        keys.len(),
        "every key but the switches jphmm_prune_unsupported and calibrate is set"
    );
    let mut args = vec![
        "train".to_string(),
        "--jphmm-prune-unsupported".into(),
        "--calibrate".into(),
    ];
    let mut models = String::from("[models]\njphmm_prune_unsupported = true\ncalibrate = true\n");
    for (k, v) in pairs {
        args.push(format!("--{}", k.replace('_', "-")));
        args.push(v.to_string());
        let toml_value = if v.parse::<f64>().is_ok() {
            v.to_string()
        } else {
            format!("{v:?}")
        };
        models += &format!("{k} = {toml_value}\n");
    }
    let from_flags = Train::try_parse_from(&args).unwrap().options;
    let q = quick();
    let text = format!("{}{models}", &q[..q.find("[models]").unwrap()]);
    let from_file = Experiment::from_toml_str(&text, Path::new("x.toml"))
        .unwrap()
        .models;
    assert_eq!(from_file, from_flags);
    assert_eq!(from_file.space.time_share(), None, "0: the paper's");
    assert_eq!(from_file.space.max_dims(), None, "0: no bound");
    assert_eq!(from_file.hmm.iters, 3);
}

#[test]
fn unknown_and_missing_models_keys_are_named_with_their_line() {
    let text = with_models("jphmm_state = 3");
    let e = err(&text);
    let line = text
        .lines()
        .position(|l| l.starts_with("jphmm_state"))
        .unwrap()
        + 1;
    assert!(
        e.starts_with(&format!("x.toml:{line}:"))
            && e.contains("unknown field `jphmm_state`")
            && e.contains("`jphmm_states`"),
        "{e}"
    );
    // the same spelling at the top level is refused by serde, also with its line
    let e = err(&quick().replacen("fps =", "jphmm_states = 3\nfps =", 1));
    assert!(e.contains("unknown field `jphmm_states`"), "{e}");
    // the keys an experiment must give
    let e = err(&quick().replacen("seed = 7\n", "", 1));
    assert!(e.contains("missing field `seed` in [models]"), "{e}");
    // keys the command line had and the file did not are accepted now
    let x = Experiment::from_toml_str(&with_models("iters = 4\ntol = 0.5"), Path::new("x.toml"))
        .unwrap();
    assert_eq!((x.models.hmm.iters, x.models.hmm.tol), (4, 0.5));
}

#[test]
fn bad_model_names_in_a_file_name_the_file_line_and_the_valid_names() {
    let text = quick().replacen("\"appearance_hmm\"", "\"appearance\"", 1);
    let e = err(&text);
    let line = text
        .lines()
        .position(|l| l.starts_with("comparisons"))
        .unwrap()
        + 1;
    assert!(
        e.starts_with(&format!("x.toml:{line}:"))
            && e.contains("`comparisons`")
            && e.contains("\"appearance\"")
            && e.contains(&ModelName::names()),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    let e = err(&quick().replacen("reference = \"jphmm\"", "reference = \"JPHMM\"", 1));
    assert!(e.contains("`reference`") && e.contains("\"JPHMM\""), "{e}");
}

#[test]
fn option_errors_name_the_key_and_the_flag() {
    let e = err(&with_models("pathlet_time_share = 1.5"));
    assert!(
        e.starts_with("x.toml:")
            && e.contains("`models.pathlet_time_share`")
            && e.contains("`--pathlet-time-share`"),
        "{e}"
    );
    let e = Train::try_parse_from(["train", "--n-init", "0"])
        .unwrap()
        .options
        .check()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`models.n_init`") && e.contains("`--n-init`"),
        "{e}"
    );
}

#[test]
fn a_bad_model_name_in_a_model_file_names_the_file_line_and_the_valid_names() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("jphmm.json");
    std::fs::write(
        &p,
        "{\n\"format\": \"jphmm-behaviour-model\",\n\"version\": 2,\n\"model\": \"jphm\"\n}\n",
    )
    .unwrap();
    let e = jphmm::models::load(dir.path(), ModelName::Jphmm)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("jphmm.json:4") && e.contains("jphm") && e.contains("smoothed_pathlet_hmm"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
}
