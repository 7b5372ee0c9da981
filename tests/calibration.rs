//! Generation settings chosen by `jphmm train --calibrate` on a validation
//! split of the training frames, and the JPHMM's empirical innovations.

mod common;

use common::{jphmm, s};
use jphmm::models::calibrate::{calibrate, candidates_for, CANDIDATES};
use jphmm::models::innovations::Innovations;
use jphmm::models::residual::ResidualKind;
use jphmm::models::{train_all, ModelName, TrainOptions};
use jphmm::track::Track;

fn actor_track(seconds: f64, seed: u64) -> Track {
    common::scenario::actor_signals(seconds, seed)
}

fn small() -> TrainOptions {
    let mut o = TrainOptions::default();
    o.states.jphmm_states = 3;
    o.states.appearance_hmm_states = 3;
    o.states.pathlet_hmm_states = 3;
    o.space.pathlet_max_dims = 8;
    o.hmm.iters = 5;
    o.holdout = 0.2;
    o.calibrate = true;
    o
}

#[test]
fn calibration_scores_every_candidate_and_never_reads_the_held_out_frames() {
    let track = actor_track(80.0, 5);
    let opts = small();
    let (chosen, full) = calibrate(&track, &opts, &|_| {}).unwrap();
    let full = full.expect("a record");
    assert!(full.states.is_empty(), "no auto counts");
    // 80 s, 20 % held out, 20 % of the rest validated on
    assert_eq!(full.validation_frames + full.fit_frames, 1600);
    assert_eq!(full.validation_frames, 320);
    let record = full.settings.expect("settings calibrated");
    assert_eq!(record.candidates.len(), CANDIDATES.len());
    for c in &record.candidates {
        assert!(c.velocity_ks > 0.0 && c.velocity_ks <= 1.0, "{c:?}");
        assert!(c.acceleration_ks > 0.0 && c.acceleration_ks <= 1.0, "{c:?}");
        assert!((c.score - c.velocity_ks - c.acceleration_ks).abs() < 1e-12);
    }
    assert!(
        record.margin > 0.0 && record.margin < 0.2,
        "{}",
        record.margin
    );
    let c = record.choice();
    assert_eq!(chosen.residual, c.residual);
    assert_eq!(chosen.jphmm.jphmm_innovations, c.innovations);
    if record.chosen != 0 {
        assert!(c.score < record.candidates[0].score - record.margin);
    }

    // scrambling the held-out frames changes nothing
    let mut other = track.clone();
    let d = other.dims();
    let from = 1600 * d;
    for (i, v) in other.data[from..].iter_mut().enumerate() {
        *v = ((i * 7919) % 101) as f64 * 3.0;
    }
    let again = calibrate(&other, &opts, &|_| {})
        .unwrap()
        .1
        .unwrap()
        .settings
        .unwrap();
    assert_eq!(again.chosen, record.chosen);
    for (a, b) in again.candidates.iter().zip(&record.candidates) {
        assert_eq!(a.score, b.score);
    }
    // the validation frames do matter
    let mut v = track.clone();
    for x in v.data[1280 * d..from].iter_mut() {
        *x *= 3.0;
    }
    let moved = calibrate(&v, &opts, &|_| {})
        .unwrap()
        .1
        .unwrap()
        .settings
        .unwrap();
    assert_ne!(moved.candidates[0].score, record.candidates[0].score);
}

#[test]
fn the_configured_settings_are_the_baseline_calibration_must_beat() {
    let mut opts = small();
    assert_eq!(candidates_for(&opts).to_vec(), CANDIDATES.to_vec());
    opts.residual = ResidualKind::Paced;
    opts.jphmm.jphmm_innovations = Innovations::Empirical;
    let order = candidates_for(&opts);
    assert_eq!(order[0], (ResidualKind::Paced, Innovations::Empirical));
    assert_eq!(order.len(), CANDIDATES.len());
    for c in CANDIDATES {
        assert_eq!(order.iter().filter(|&&o| o == c).count(), 1, "{c:?}");
    }
    let track = actor_track(80.0, 5);
    let record = calibrate(&track, &opts, &|_| {})
        .unwrap()
        .1
        .unwrap()
        .settings
        .unwrap();
    let first = &record.candidates[0];
    assert_eq!(
        (first.residual, first.innovations),
        (ResidualKind::Paced, Innovations::Empirical)
    );
    let c = record.choice();
    if record.chosen != 0 {
        assert!(c.score < first.score - record.margin);
    }
}

#[test]
fn trained_models_use_the_choice_and_the_summary_records_it() {
    let track = actor_track(80.0, 5);
    let mut opts = small();
    opts.only = vec![ModelName::Jphmm];
    let trained = train_all(&track, &opts, &|_| {}).unwrap();
    let rec = trained.calibration.as_ref().expect("calibrated");
    let rec = rec.settings.as_ref().expect("settings");
    let summary = trained.summary();
    let cal = &summary["calibration"]["settings"];
    assert_eq!(
        cal["candidates"].as_array().unwrap().len(),
        CANDIDATES.len()
    );
    assert_eq!(cal["chosen"], rec.chosen);
    let jp = &summary["models"]["jphmm"];
    assert_eq!(jp["residual"], rec.choice().residual.as_str());
    assert_eq!(jp["innovations"], rec.choice().innovations.as_str());
    // without --calibrate there is no record
    opts.calibrate = false;
    let plain = train_all(&track, &opts, &|_| {}).unwrap();
    assert!(plain.summary()["calibration"].is_null());
}

#[test]
fn empirical_innovations_are_stored_generated_and_reloaded() {
    let dir = common::tmp();
    let tp = dir.path().join("actor.track");
    actor_track(60.0, 2).write(&tp).unwrap();
    let md = dir.path().join("models");
    let base = [
        "train",
        "--track",
        s(&tp),
        "--out",
        s(&md),
        "--only",
        "jphmm",
        "--jphmm-states",
        "3",
        "--pathlet-max-dims",
        "8",
        "--iters",
        "5",
        "--jphmm-innovations",
        "empirical",
        "--json",
    ];
    let v = jphmm(base).ok().json();
    assert_eq!(v["models"]["jphmm"]["innovations"], "empirical", "{v}");
    let file = std::fs::read_to_string(md.join("jphmm.json")).unwrap();
    assert!(file.contains("\"radial\""));
    let m = jphmm::models::jphmm::Jphmm::load(&md.join("jphmm.json")).unwrap();
    assert_eq!(m.innovations(), Innovations::Empirical);
    use jphmm::models::BehaviourModel;
    let a = m.generate(10.0, 4).unwrap();
    let b = m.generate(10.0, 4).unwrap();
    assert_eq!(a.data, b.data, "deterministic for a seed");
    assert!(a.data.iter().all(|x| x.is_finite()));

    // a damaged law is refused with a message, not a panic
    let bad = file.replacen("\"quantiles\":[", "\"quantiles\":[1e9,", 1);
    let bp = dir.path().join("bad.json");
    std::fs::write(&bp, bad).unwrap();
    let e = jphmm::models::jphmm::Jphmm::load(&bp)
        .unwrap_err()
        .to_string();
    assert!(e.contains("radial law"), "{e}");

    // the paper's innovations leave no law in the file
    let md2 = dir.path().join("plain");
    let mut args = base.to_vec();
    args[4] = s(&md2);
    args[14] = "gaussian";
    jphmm(args).ok();
    let plain = std::fs::read_to_string(md2.join("jphmm.json")).unwrap();
    assert!(!plain.contains("\"radial\""));
    jphmm([
        "train",
        "--track",
        s(&tp),
        "--out",
        s(&md2),
        "--jphmm-innovations",
        "laplace",
    ])
    .fails_with("laplace");
    jphmm([
        "train",
        "--track",
        s(&tp),
        "--out",
        s(&md2),
        "--validation",
        "0.9",
    ])
    .fails_with("--validation");
}

#[test]
fn auto_state_counts_are_chosen_by_validation_likelihood() {
    let track = actor_track(80.0, 5);
    let mut opts = small();
    opts.calibrate = false;
    opts.states.jphmm_states = jphmm::models::options::AUTO_STATES;
    opts.states.pathlet_hmm_states = jphmm::models::options::AUTO_STATES;
    let trained = train_all(&track, &opts, &|_| {}).unwrap();
    let cal = trained.calibration.as_ref().expect("a record");
    assert!(cal.settings.is_none());
    let keys: Vec<&str> = cal.states.iter().map(|c| c.key).collect();
    assert_eq!(keys, ["jphmm_states", "pathlet_hmm_states"]);
    let summary = trained.summary();
    for c in &cal.states {
        assert!(c.candidates.len() >= 2, "{c:?}");
        let best = c
            .candidates
            .iter()
            .max_by(|a, b| {
                a.validation_log_likelihood
                    .total_cmp(&b.validation_log_likelihood)
            })
            .unwrap();
        assert_eq!(best.states, c.chosen);
        assert!(c
            .candidates
            .iter()
            .all(|k| k.validation_log_likelihood.is_finite()));
        let name = if c.key == "jphmm_states" {
            "jphmm"
        } else {
            "pathlet_hmm"
        };
        assert_eq!(summary["models"][name]["states"], c.chosen, "{summary}");
    }
    assert_eq!(
        summary["models"]["smoothed_pathlet_hmm"]["states"],
        summary["models"]["pathlet_hmm"]["states"]
    );
    assert_eq!(summary["models"]["appearance_hmm"]["states"], 3, "not auto");

    // `auto` on the command line and in a file; 0 is refused
    let dir = common::tmp();
    let tp = dir.path().join("actor.track");
    track.write(&tp).unwrap();
    let md = dir.path().join("m");
    let v = jphmm([
        "train",
        "--track",
        s(&tp),
        "--out",
        s(&md),
        "--only",
        "jphmm",
        "--jphmm-states",
        "auto",
        "--pathlet-max-dims",
        "8",
        "--iters",
        "5",
        "--json",
    ])
    .ok()
    .json();
    let st = &v["calibration"]["states"][0];
    assert_eq!(st["key"], "jphmm_states");
    assert_eq!(v["models"]["jphmm"]["states"], st["chosen"]);
    jphmm([
        "train",
        "--track",
        s(&tp),
        "--out",
        s(&md),
        "--jphmm-states",
        "0",
    ])
    .fails_with("at least 1, or auto");
    jphmm([
        "train",
        "--track",
        s(&tp),
        "--out",
        s(&md),
        "--jphmm-states",
        "many",
    ])
    .fails_with("auto");
}

#[test]
fn calibration_validates_on_the_end_of_every_clip() {
    let a = actor_track(50.0, 5);
    let b = actor_track(40.0, 6);
    let mut t = a.clone();
    t.data.extend_from_slice(&b.data);
    t.set_segments(vec![0, a.frames()]).unwrap();
    let mut opts = small();
    opts.calibrate = false;
    opts.states.jphmm_states = jphmm::models::options::AUTO_STATES;
    let (_, rec) = calibrate(&t, &opts, &|_| {}).unwrap();
    let rec = rec.unwrap();
    // each clip: 20 % held out, then 20 % of the rest validated on
    let per = |n: usize| {
        let train = n - (n as f64 * 0.2).round() as usize;
        (train as f64 * 0.2).round() as usize
    };
    assert_eq!(rec.validation_frames, per(a.frames()) + per(b.frames()));
    assert_eq!(rec.states.len(), 1);
}
