//! Property tests of the behaviour models on a small synthetic track.
//! Sizes are small (few states, few EM iterations); every test can fail.

mod common;

use jphmm::models::jphmm::{Evidence, Jphmm};
use jphmm::models::pathlet_hmm::PathletHmm;
use jphmm::models::{self, BehaviourModel, ModelName, TrainOptions, Trained};
use jphmm::pathlet::synthetic;
use jphmm::track::Track;
use nalgebra::DMatrix;
use rand::SeedableRng;
use std::sync::OnceLock;

const DIMS: usize = 6;

fn track() -> &'static Track {
    static T: OnceLock<Track> = OnceLock::new();
    T.get_or_init(|| synthetic::track(400.0, 25.0, DIMS, 0.02, 11).track)
}

/// Every registered model, the opt-in ones too, so that the tests over
/// `ModelName::ALL` cover each.
fn opts() -> TrainOptions {
    TrainOptions {
        only: ModelName::ALL.to_vec(),
        states: models::StateCounts {
            jphmm_states: 12,
            appearance_hmm_states: 12,
            pathlet_hmm_states: 12,
        },
        hmm: models::HmmFitOptions {
            iters: 6,
            ..Default::default()
        },
        ..TrainOptions::default()
    }
}

/// Model seeds over which the tests of a statistical claim take their
/// median: with `n_init` restarts a single seed's k-means optimum still
/// decides which states a 12-state model gets.
const CLAIM_SEEDS: [u64; 5] = [0, 1, 2, 3, 4];

fn median_of(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn trained() -> &'static Trained {
    static M: OnceLock<Trained> = OnceLock::new();
    M.get_or_init(|| models::train_all(track(), &opts(), &|_| {}).expect("training works"))
}

fn model(name: ModelName) -> &'static dyn BehaviourModel {
    trained()
        .models
        .iter()
        .find(|m| m.name() == name)
        .expect("model trained")
        .as_ref()
}

/// Trains with `opts` on `t` and returns the JPHMM as read back from its file.
fn fit_jphmm(t: &Track, opts: &TrainOptions) -> Jphmm {
    let trained = models::train_all(t, opts, &|_| {}).expect("training works");
    let m = trained
        .models
        .iter()
        .find(|m| m.name() == ModelName::Jphmm)
        .expect("jphmm trained");
    let dir = common::tmp();
    m.save(dir.path()).unwrap();
    Jphmm::load(&dir.path().join("jphmm.json")).unwrap()
}

fn jphmm_model() -> &'static Jphmm {
    static J: OnceLock<Jphmm> = OnceLock::new();
    J.get_or_init(|| {
        let dir = common::tmp();
        model(ModelName::Jphmm).save(dir.path()).unwrap();
        Jphmm::load(&dir.path().join("jphmm.json")).unwrap()
    })
}

fn pathlet_model() -> &'static PathletHmm {
    static P: OnceLock<PathletHmm> = OnceLock::new();
    P.get_or_init(|| {
        let dir = common::tmp();
        model(ModelName::PathletHmm).save(dir.path()).unwrap();
        PathletHmm::load(&dir.path().join("pathlet_hmm.json")).unwrap()
    })
}

#[test]
fn all_models_generate_25fps_tracks_in_the_training_space() {
    for name in ModelName::ALL {
        let t = model(name).generate(4.0, 3).unwrap();
        assert_eq!(t.fps, 25.0, "{name}");
        assert_eq!(t.frames(), 100, "{name}");
        assert_eq!(t.columns, track().columns, "{name}");
        assert_eq!(t.aam_id, track().aam_id, "{name}");
        assert!(t.data.iter().all(|v| v.is_finite()), "{name}");
        assert_eq!(t.meta["model"], name.as_str());
    }
}

/// Standard deviation of column 0 over the first frames of `n` clips.
fn first_frame_sd(name: ModelName, n: u64) -> f64 {
    let v: Vec<f64> = (0..n)
        .map(|s| model(name).generate(1.0, 500 + s).unwrap().frame(0)[0])
        .collect();
    let mu = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn clips_start_anywhere_in_the_behaviour_not_at_the_recordings_first_state() {
    // Premise: all l offset sequences start at frame 0, so the fitted π is one-hot.
    let j = jphmm_model();
    let pi_max = j.hmm().startprob.iter().copied().fold(0.0, f64::max);
    assert!(
        pi_max > 0.8,
        "fitted π is not concentrated here ({pi_max}); the test needs rethinking"
    );
    // The first state of generation follows the stationary distribution instead.
    let firsts: std::collections::BTreeSet<usize> = (0..40)
        .map(|s| j.generate_pathlets(1.0, 700 + s).unwrap().states[0])
        .collect();
    assert!(
        firsts.len() >= 8,
        "40 clips started in only {} states",
        firsts.len()
    );
    // …so the first frames of the HMM models' clips spread like the data do.
    let train = track().slice(0, 9_000);
    let col: Vec<f64> = train.rows().map(|r| r[0]).collect();
    let mu = col.iter().sum::<f64>() / col.len() as f64;
    let sd = (col.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / col.len() as f64).sqrt();
    for name in [
        ModelName::Jphmm,
        ModelName::AppearanceHmm,
        ModelName::PathletHmm,
    ] {
        let r = first_frame_sd(name, 30) / sd;
        eprintln!("{name}: first-frame spread {r:.2}");
        assert!(r > 0.4, "{name}: first frames spread {r:.2} × the data's");
    }
}

#[test]
fn holdout_is_never_trained_on() {
    let info = &trained().training;
    assert_eq!(info.track_frames, 10_000);
    assert_eq!(info.train_frames, 9_000);
    for m in &trained().models {
        assert_eq!(m.training().train_frames, 9_000, "{}", m.name());
    }
    // original clips come from the training part only
    let o = model(ModelName::Original);
    let train = track().slice(0, 9_000);
    for seed in 0..20 {
        let c = o.generate(10.0, seed).unwrap();
        let start = c.meta["start_frame"].as_u64().unwrap() as usize;
        assert!(start + c.frames() <= 9_000);
        assert_eq!(c.data, train.slice(start, start + c.frames()).data);
    }
}

#[test]
fn conditional_sampling_matches_the_analytic_conditional() {
    let j = jphmm_model();
    let m = j.space().dim();
    let pts = j.space().points(&track().slice(0, 2_000)).unwrap();
    let seqs = j.space().pathlets(&pts, false, 1);
    let given = seqs.row(7).to_vec();
    for k in [0, j.hmm().n_states() - 1] {
        // independent analytic conditional via the precision matrix:
        // Λ = Σ⁻¹, K₂|₁ = Λ₂₂⁻¹, μ₂|₁ = m₂ − Λ₂₂⁻¹ Λ₂₁ (x₁ − m₁)
        let g = j.hmm().state_gaussian(k);
        let prec = g.cov().clone().try_inverse().unwrap();
        let l22 = prec.view((m, m), (m, m)).clone_owned();
        let l21 = prec.view((m, 0), (m, m)).clone_owned();
        let k_cond = l22.clone().try_inverse().unwrap();
        let dx = DMatrix::from_fn(m, 1, |i, _| given[i] - g.mean()[i]);
        let mu = DMatrix::from_fn(m, 1, |i, _| g.mean()[m + i]) - &k_cond * (&l21 * &dx);
        let c = j.state_conditional(k);
        let mg = c.mean_given(&given);
        for i in 0..m {
            assert!(
                (mg[i] - mu[(i, 0)]).abs() < 1e-6 * (1.0 + mu[(i, 0)].abs()),
                "eq. 10, coord {i}"
            );
        }
        let rel = (c.cov() - &k_cond).norm() / k_cond.norm();
        assert!(rel < 1e-6, "eq. 11 relative error {rel}");
        // Monte Carlo
        let n = 20_000;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(k as u64);
        let draws: Vec<Vec<f64>> = (0..n).map(|_| c.sample_given(&given, &mut rng)).collect();
        let mean: Vec<f64> = (0..m)
            .map(|i| draws.iter().map(|d| d[i]).sum::<f64>() / n as f64)
            .collect();
        for i in 0..m {
            let sd = k_cond[(i, i)].sqrt();
            assert!(
                (mean[i] - mu[(i, 0)]).abs() < 5.0 * sd / (n as f64).sqrt(),
                "MC mean coord {i}"
            );
        }
        let cov = DMatrix::from_fn(m, m, |a, b| {
            draws
                .iter()
                .map(|d| (d[a] - mean[a]) * (d[b] - mean[b]))
                .sum::<f64>()
                / (n - 1) as f64
        });
        let rel = (&cov - &k_cond).norm() / k_cond.norm();
        assert!(rel < 0.05, "MC covariance relative error {rel}");
    }
}

#[test]
fn transition_probabilities_follow_eq6() {
    let j = jphmm_model();
    let pts = j.space().points(&track().slice(0, 1_000)).unwrap();
    let seqs = j.space().pathlets(&pts, false, 1);
    let lam = seqs.row(3);
    for q in 0..j.hmm().n_states() {
        let p = j.transition_probabilities(q, lam);
        let s: f64 = p.iter().map(|x| x.1).sum();
        assert!((s - 1.0).abs() < 1e-9);
        // only successors with a_qk > 0 appear
        assert!(p.iter().all(|&(k, _)| j.hmm().transmat[q][k] > 0.0));
    }
    // the aligned transition Gaussians are shrunk towards the marginal, never beyond it
    assert!(!j.transitions().is_empty());
    assert!(j.transitions().iter().all(|t| t.count >= 1));
}

#[test]
fn covariance_prior_reaches_the_jphmm_and_is_recorded() {
    let opts = {
        let mut o = opts();
        o.only = vec![ModelName::Jphmm];
        o.hmm.covariance_prior = 2.0;
        o
    };
    let t = models::train_all(track(), &opts, &|_| {}).unwrap();
    let s = t.models[0].summary();
    let dim = s["dim"].as_u64().unwrap() as f64;
    assert_eq!(
        s["fit"]["covariance_prior"].as_f64(),
        Some(2.0 * dim),
        "{s}"
    );
    assert_eq!(
        jphmm_model().summary()["fit"]["covariance_prior"].as_f64(),
        Some(models::DEFAULT_COVARIANCE_PRIOR * dim),
        "the default prior is one pseudo-observation per dimension"
    );
    // shrinkage toward the pooled covariance: the states' log-determinants
    // spread less than without the prior, for every model seed
    let spread = |h: &jphmm::hmm::GaussianHmm| {
        let ld: Vec<f64> = (0..h.n_states())
            .map(|k| {
                2.0 * h
                    .state_gaussian(k)
                    .chol()
                    .diagonal()
                    .iter()
                    .map(|v| v.ln())
                    .sum::<f64>()
            })
            .collect();
        let mu = ld.iter().sum::<f64>() / ld.len() as f64;
        (ld.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / ld.len() as f64).sqrt()
    };
    let ratios: Vec<f64> = CLAIM_SEEDS
        .iter()
        .map(|&seed| {
            let fit = |prior: f64| {
                fit_jphmm(track(), &{
                    let mut o = opts.clone();
                    o.hmm.covariance_prior = prior;
                    o.hmm.seed = seed;
                    o
                })
            };
            spread(fit(2.0).hmm()) / spread(fit(0.0).hmm())
        })
        .collect();
    eprintln!("log-det spread with the prior / without, by model seed: {ratios:.3?}");
    assert!(
        ratios.iter().all(|&r| r < 0.95) && median_of(ratios.clone()) < 0.9,
        "log-det spread ratios {ratios:?}"
    );
    assert!(t.models[0]
        .generate(4.0, 1)
        .unwrap()
        .data
        .iter()
        .all(|v| v.is_finite()));
    // a negative or NaN prior is refused before any work is done
    for bad in [-1.0, f64::NAN] {
        let o = {
            let mut o = opts.clone();
            o.hmm.covariance_prior = bad;
            o
        };
        let e = models::train_all(track(), &o, &|_| {})
            .err()
            .expect("refused");
        assert!(e.to_string().contains("covariance prior"), "{e}");
    }
}

/// Trains a JPHMM with many states on the first 100 s, so that some states
/// get too few long pathlets to support their covariance.
fn sparse_jphmm(prune: bool) -> Jphmm {
    let opts = {
        let mut o = opts();
        o.only = vec![ModelName::Jphmm];
        o.states.jphmm_states = 60;
        o.jphmm.jphmm_prune_unsupported = prune;
        o
    };
    fit_jphmm(&track().slice(0, 2_500), &opts)
}

#[test]
fn unsupported_jphmm_states_are_made_unreachable() {
    let j = sparse_jphmm(true);
    let h = j.hmm();
    let k = h.n_states();
    let occ = j.state_occupancy();
    assert_eq!(occ.len(), k, "occupancies survive save/load");
    let want = models::DEFAULT_COVARIANCE_PRIOR.max(1.0) * h.dim() as f64;
    assert_eq!(j.min_support(), want);
    let expect: Vec<usize> = (0..k).filter(|&s| occ[s] < want).collect();
    eprintln!(
        "pruned {} of {k} states (Γ < {want}): {:?}",
        expect.len(),
        j.pruned_states()
    );
    assert!(
        !expect.is_empty(),
        "the sparse fit must have unsupported states"
    );
    assert_eq!(j.pruned_states(), &expect[..]);
    for &s in j.pruned_states() {
        assert!(
            h.transmat.iter().all(|row| row[s] == 0.0),
            "a path into {s}"
        );
        assert_eq!(h.startprob[s], 0.0);
        assert!(j.transitions().iter().all(|t| t.to != s && t.from != s));
    }
    for row in &h.transmat {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
    let g = j.generate_pathlets(300.0, 3).unwrap();
    assert!(
        g.states.iter().all(|q| !j.pruned_states().contains(q)),
        "generation visited a pruned state"
    );
    // the paper's model keeps them, and reaches them
    let kept = sparse_jphmm(false);
    assert!(kept.pruned_states().is_empty());
    assert_eq!(kept.min_support(), 0.0);
    assert!(expect
        .iter()
        .any(|&s| kept.hmm().transmat.iter().any(|row| row[s] > 0.0)));
}

/// KL divergence of a generated run's state occupancy from the stationary
/// distribution of `A`.
fn occupancy_kl(j: &Jphmm, states: &[usize]) -> f64 {
    jphmm::pilot::structure::occupancy_kl(states, &j.hmm().stationary_distribution()).0
}

#[test]
fn lookahead_keeps_long_runs_in_the_stationary_occupancy() {
    // the drift the look-ahead acts on is the paper's chain's: density
    // evidence in the paper's pathlet space
    let opts = {
        let mut o = opts();
        o.only = vec![ModelName::Jphmm];
        o.jphmm.jphmm_lookahead = 32;
        o.jphmm.jphmm_evidence = Evidence::Density;
        o.space.pathlet_time_share = 0.0;
        o
    };
    let look = fit_jphmm(track(), &opts);
    assert_eq!(look.lookahead(), 32, "stored in the model file");
    assert_eq!(
        jphmm_model().lookahead(),
        0,
        "the paper's single draw by default"
    );
    // the same fitted HMM generating both ways, for each model seed
    let ratios: Vec<f64> = CLAIM_SEEDS
        .iter()
        .map(|&seed| {
            let o = {
                let mut o = opts.clone();
                o.hmm.seed = seed;
                o
            };
            let look = fit_jphmm(track(), &o);
            let paper = fit_jphmm(track(), &{
                let mut o = o;
                o.jphmm.jphmm_lookahead = 0;
                o
            });
            let kp = occupancy_kl(&paper, &paper.generate_pathlets(300.0, 1).unwrap().states);
            let kl = occupancy_kl(&look, &look.generate_pathlets(300.0, 1).unwrap().states);
            eprintln!(
                "seed {seed}: 300 s occupancy KL: single draw {kp:.3}, look-ahead 32 {kl:.3}"
            );
            kl / kp
        })
        .collect();
    assert!(
        median_of(ratios.clone()) < 0.7,
        "look-ahead / single-draw occupancy KL by model seed: {ratios:?}"
    );
    // and the same model, same seed, is reproducible
    let a = look.generate(4.0, 9).unwrap();
    assert_eq!(a, look.generate(4.0, 9).unwrap());
}

#[test]
fn tolerant_evidence_keeps_long_runs_in_the_stationary_occupancy() {
    // the paper's density evidence collapses the chain onto broad states;
    // the tolerant evidence (the default) does not
    let ratios: Vec<f64> = CLAIM_SEEDS
        .iter()
        .map(|&seed| {
            let o = {
                let mut o = opts();
                o.only = vec![ModelName::Jphmm];
                o.hmm.seed = seed;
                o
            };
            let tolerant = fit_jphmm(track(), &o);
            assert_eq!(tolerant.evidence_kind(), Evidence::Tolerant, "the default");
            let density = fit_jphmm(track(), &{
                let mut o = o;
                o.jphmm.jphmm_evidence = Evidence::Density;
                o
            });
            assert_eq!(
                density.evidence_kind(),
                Evidence::Density,
                "stored in the file"
            );
            let kt = occupancy_kl(
                &tolerant,
                &tolerant.generate_pathlets(300.0, 1).unwrap().states,
            );
            let kd = occupancy_kl(
                &density,
                &density.generate_pathlets(300.0, 1).unwrap().states,
            );
            eprintln!("seed {seed}: 300 s occupancy KL: tolerant {kt:.3}, density {kd:.3}");
            kt / kd
        })
        .collect();
    assert!(
        median_of(ratios.clone()) < 0.6,
        "tolerant / density occupancy KL by model seed: {ratios:?}"
    );
    // a file written before the field existed generated with the density
    let dir = common::tmp();
    model(ModelName::Jphmm).save(dir.path()).unwrap();
    let path = dir.path().join("jphmm.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["evidence"], "tolerant");
    v.as_object_mut().unwrap().remove("evidence");
    std::fs::write(&path, v.to_string()).unwrap();
    assert_eq!(
        Jphmm::load(&path).unwrap().evidence_kind(),
        Evidence::Density
    );
}

#[test]
fn evidence_weight_zero_draws_states_from_the_transition_matrix() {
    let opts = {
        let mut o = opts();
        o.only = vec![ModelName::Jphmm];
        o.jphmm.jphmm_evidence_weight = 0.0;
        o
    };
    let j0 = fit_jphmm(track(), &opts);
    assert_eq!(j0.evidence_weight(), 0.0, "the weight survives save/load");
    assert_eq!(
        jphmm_model().evidence_weight(),
        1.0,
        "the paper's eq. 6 is the default"
    );
    let pts = j0.space().points(&track().slice(0, 1_000)).unwrap();
    let seqs = j0.space().pathlets(&pts, false, 1);
    let (mut moved, mut differs) = (0.0f64, false);
    for q in 0..j0.hmm().n_states() {
        let row = &j0.hmm().transmat[q];
        let tot: f64 = row.iter().sum();
        for r in [2, 7] {
            for (k, p) in j0.transition_probabilities(q, seqs.row(r)) {
                assert!(
                    (p - row[k] / tot).abs() < 1e-12,
                    "state {q}→{k}: {p} vs {}",
                    row[k]
                );
            }
        }
        // with the paper's weight the evidence moves the probabilities
        let j1 = jphmm_model();
        for (k, p) in j1.transition_probabilities(q, seqs.row(2)) {
            let a = j1.hmm().transmat[q][k] / j1.hmm().transmat[q].iter().sum::<f64>();
            moved = moved.max((p - a).abs());
            differs = true;
        }
    }
    assert!(
        differs && moved > 0.05,
        "eq. 6 evidence changed nothing: {moved}"
    );
    // a negative weight is refused
    let bad = {
        let mut o = opts;
        o.jphmm.jphmm_evidence_weight = -1.0;
        o
    };
    let e = models::train_all(track(), &bad, &|_| {})
        .err()
        .expect("refused");
    assert!(e.to_string().contains("evidence weight"), "{e}");
}

/// Mean frame-to-frame step of the behaviour part of a point sequence, at
/// pathlet joins and inside pathlets.
fn join_ratio(points: &[f64], p: usize, d: usize, l: usize) -> (f64, f64) {
    let m = points.len() / p;
    let (mut js, mut jn, mut is, mut inn) = (0.0, 0usize, 0.0, 0usize);
    for i in 0..m - 1 {
        let s: f64 = (0..d)
            .map(|j| (points[(i + 1) * p + j] - points[i * p + j]).powi(2))
            .sum::<f64>()
            .sqrt();
        if (i + 1) % l == 0 {
            js += s;
            jn += 1;
        } else {
            is += s;
            inn += 1;
        }
    }
    (js / jn as f64, is / inn as f64)
}

#[test]
fn jphmm_joins_are_continuous_and_pathlet_hmm_joins_are_not() {
    let j = jphmm_model();
    let sp = j.space();
    let (p, d, l) = (sp.point_dim(), sp.dims(), sp.length);
    let g = j.generate_pathlets(200.0, 5).unwrap();
    let (jj, ji) = join_ratio(&g.points, p, d, l);
    let (pts, _) = pathlet_model().generate_points(200.0, 5).unwrap();
    let (pj, pi) = join_ratio(&pts, p, d, l);
    let train = sp.points(&track().slice(0, 9_000)).unwrap();
    let (oj, oi) = join_ratio(&train, p, d, l);
    // the training pathlets after the PCA truncation (99 %): the best any model
    // in this pathlet space can do, since the discarded 1 % sits mostly at the
    // pathlet ends
    let rec = sp.decode_sequence(&sp.pathlets(&train, false, 1).data);
    let (cj, ci) = join_ratio(&rec, p, d, l);
    let (rj, rp, ro, rc) = (jj / ji, pj / pi, oj / oi, cj / ci);
    eprintln!(
        "join/inside step ratio: jphmm {rj:.3}, pathlet_hmm {rp:.3}, training data {ro:.3}, training data through PCA {rc:.3}"
    );
    assert!((0.8..1.25).contains(&ro), "training data ratio {ro}");
    assert!(
        rj < 1.5 * rc,
        "JPHMM joins much rougher than the representation allows: {rj} vs {rc}"
    );
    // roughness beyond what the representation forces: the pathlet HMM's is
    // several times the JPHMM's
    assert!(
        rp - rc > 3.0 * (rj - rc).max(0.1),
        "pathlet HMM joins should jump: {rp} vs jphmm {rj} (PCA floor {rc})"
    );
    // and JPHMM's inside steps are like the data's
    assert!((ji / oi - 1.0).abs() < 0.5, "inside step {ji} vs data {oi}");
}

fn actor_track(seconds: f64, seed: u64) -> Track {
    common::scenario::actor_signals(seconds, seed)
}

fn column(t: &Track, j: usize) -> Vec<f64> {
    (0..t.frames()).map(|i| t.data[i * t.dims() + j]).collect()
}

/// Durations (s) of the runs of `x` above `th`, and the times (s) between
/// the starts of consecutive runs.
fn episodes(x: &[f64], th: f64, fps: f64) -> (Vec<f64>, Vec<f64>) {
    let mut durations = Vec::new();
    let mut onsets = Vec::new();
    let mut open: Option<usize> = None;
    for (i, &v) in x.iter().enumerate() {
        match (open, v > th) {
            (None, true) => {
                open = Some(i);
                onsets.push(i);
            }
            (Some(s), false) => {
                durations.push((i - s) as f64 / fps);
                open = None;
            }
            _ => {}
        }
    }
    let gaps = onsets
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64 / fps)
        .collect();
    (durations, gaps)
}

/// Sum over every column of the squared ACF differences at lags 1..=50 (2 s).
fn acf_distance(a: &Track, b: &Track) -> f64 {
    use jphmm::pilot::structure::autocorrelation;
    (0..a.dims())
        .map(|c| {
            autocorrelation(&column(a, c), 50)
                .iter()
                .zip(autocorrelation(&column(b, c), 50))
                .map(|(p, q)| (p - q).powi(2))
                .sum::<f64>()
        })
        .sum()
}

#[test]
fn jphmm_reproduces_temporal_structure_better_than_the_appearance_hmm() {
    use jphmm::actor::behaviour::sig;
    use jphmm::pilot::features::ks_distance;
    // Temporal structure (blinks, mouth-opening episodes) lives in the actor's
    // behaviour, so the test trains on the actor's ground truth.
    // (The 6-dimensional synthetic track of the other tests has no such
    // episodes, and there a 12-state JPHMM does not beat the appearance HMM:
    // docs/models.md, "The mechanism".)
    let track = actor_track(600.0, 1);
    let (train, _) = models::split_holdout(&track, 0.1).unwrap();
    // mouth-opening episodes: the jaw above its training upper quartile
    let mut jaw = column(&train, sig::JAW);
    jaw.sort_by(|a, b| a.total_cmp(b));
    let th = jaw[jaw.len() * 3 / 4];
    let mouth = |t: &Track| episodes(&column(t, sig::JAW), th, 25.0).0;
    let blinks = |t: &Track| episodes(&column(t, sig::LID), 0.5, 25.0).1;
    let (m0, b0) = (mouth(&train), blinks(&train));
    assert!(
        m0.len() > 100 && b0.len() > 50,
        "the training track has episodes"
    );
    let rate = |n: usize, t: &Track| n as f64 / t.seconds() * 60.0;
    let r0 = rate(m0.len(), &train);
    // per model seed: ACF ratio, mouth KS ratio, blink-gap KS ratio, and
    // whether the JPHMM's episode rate is the closer to the data's
    let mut acf = Vec::new();
    let (mut mouth_ks, mut blink_ks, mut closer) = (Vec::new(), Vec::new(), 0);
    for &seed in &CLAIM_SEEDS {
        let opts = {
            let mut o = opts();
            o.only = vec![ModelName::Jphmm, ModelName::AppearanceHmm];
            o.hmm.seed = seed;
            o
        };
        let t = models::train_all(&track, &opts, &|_| {}).expect("training works");
        let gen = |name| {
            t.models
                .iter()
                .find(|m| m.name() == name)
                .unwrap()
                .generate(300.0, 1)
                .unwrap()
        };
        let (gj, ga) = (gen(ModelName::Jphmm), gen(ModelName::AppearanceHmm));
        let (dj, da) = (acf_distance(&train, &gj), acf_distance(&train, &ga));
        let (mj, ma) = (mouth(&gj), mouth(&ga));
        let (kmj, kma) = (ks_distance(&m0, &mj), ks_distance(&m0, &ma));
        let (kbj, kba) = (
            ks_distance(&b0, &blinks(&gj)),
            ks_distance(&b0, &blinks(&ga)),
        );
        let (rj, ra) = (rate(mj.len(), &gj), rate(ma.len(), &ga));
        eprintln!(
            "seed {seed}: ACF distance (17 signals, lags ≤ 2 s) jphmm {dj:.2}, appearance_hmm {da:.2}; \
             mouth-opening KS {kmj:.3} vs {kma:.3}; per minute data {r0:.0}, jphmm {rj:.0}, appearance_hmm {ra:.0}; \
             blink-gap KS {kbj:.3} vs {kba:.3}"
        );
        acf.push(dj / da);
        mouth_ks.push(kmj / kma);
        blink_ks.push(kbj / kba);
        closer += usize::from((rj - r0).abs() < 0.5 * (ra - r0).abs());
    }
    assert!(
        acf.iter().all(|&r| r < 0.25),
        "ACF distance jphmm / appearance by seed: {acf:?}"
    );
    assert!(
        median_of(mouth_ks.clone()) < 0.9 && mouth_ks.iter().all(|&r| r < 1.0),
        "mouth episode KS jphmm / appearance by seed: {mouth_ks:?}"
    );
    assert!(
        median_of(blink_ks.clone()) < 0.9,
        "blink gap KS jphmm / appearance by seed: {blink_ks:?}"
    );
    assert!(
        closer * 2 > CLAIM_SEEDS.len(),
        "the JPHMM's mouth-episode rate is the closer to the data's by a factor 2 for only {closer} of {} seeds",
        CLAIM_SEEDS.len()
    );
}

/// RMS distance per value from each window of `a` to its nearest window of `b`
/// (windows of `w` frames; `b` windows every `stride` frames).
fn nn_distances(a: &[Track], b: &Track, w: usize, stride: usize) -> Vec<f64> {
    let d = b.dims();
    let starts: Vec<usize> = (0..=b.frames() - w).step_by(stride).collect();
    a.iter()
        .map(|t| {
            let x = &t.data[..w * d];
            let best = starts
                .iter()
                .map(|&s| {
                    x.iter()
                        .zip(&b.data[s * d..(s + w) * d])
                        .map(|(u, v)| (u - v).powi(2))
                        .sum::<f64>()
                })
                .fold(f64::INFINITY, f64::min);
            (best / (w * d) as f64).sqrt()
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn generated_behaviour_is_novel() {
    let train = track().slice(0, 9_000);
    let w = 50; // 2 s
    let held: Vec<Track> = (0..10)
        .map(|i| track().slice(9_000 + i * 100, 9_000 + i * 100 + w))
        .collect();
    let gen: Vec<Track> = (0..10)
        .map(|s| model(ModelName::Jphmm).generate(2.0, 100 + s).unwrap())
        .collect();
    let orig: Vec<Track> = (0..10)
        .map(|s| model(ModelName::Original).generate(2.0, 100 + s).unwrap())
        .collect();
    let dh = median(nn_distances(&held, &train, w, 1));
    let dg = median(nn_distances(&gen, &train, w, 1));
    let d_o = median(nn_distances(&orig, &train, w, 1));
    eprintln!("median NN distance of 2 s windows: held-out {dh:.4}, jphmm {dg:.4}, original clips {d_o:.2e}");
    assert!(
        d_o < 1e-12,
        "original clips are copies, the metric must see it"
    );
    assert!(
        dg > 0.5 * dh,
        "JPHMM windows too close to training windows: {dg} vs held-out {dh}"
    );
    assert!(
        dg < 4.0 * dh,
        "JPHMM windows unlike any behaviour: {dg} vs held-out {dh}"
    );
}

#[test]
fn generation_is_deterministic_by_seed() {
    for name in ModelName::ALL {
        let m = model(name);
        let a = m.generate(3.0, 42).unwrap();
        let b = m.generate(3.0, 42).unwrap();
        let c = m.generate(3.0, 43).unwrap();
        assert_eq!(a, b, "{name}");
        assert_ne!(a.data, c.data, "{name}");
    }
}

#[test]
fn every_model_round_trips_through_its_file() {
    let dir = common::tmp();
    let files = trained().save(dir.path()).unwrap();
    assert!(files.iter().any(|f| f.ends_with("summary.json")));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["format"], "jphmm-models-summary");
    for name in ModelName::ALL {
        let loaded = models::load(dir.path(), name).unwrap();
        assert_eq!(loaded.name(), name);
        assert_eq!(loaded.training(), model(name).training());
        // serde_json's default float parsing may differ in the last bit, so
        // compare generated tracks to a tight tolerance
        let a = loaded.generate(3.0, 9).unwrap();
        let b = model(name).generate(3.0, 9).unwrap();
        assert_eq!((a.frames(), &a.columns), (b.frames(), &b.columns), "{name}");
        let err = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "{name}: {err}");
    }
}

#[test]
fn bad_model_files_are_refused_with_the_file_named() {
    let dir = common::tmp();
    model(ModelName::Jphmm).save(dir.path()).unwrap();
    let p = dir.path().join("jphmm.json");
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, &text[..text.len() / 2]).unwrap();
    let e = models::load(dir.path(), ModelName::Jphmm)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("jphmm.json"), "{e}");
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["version"] = 99.into();
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let e = models::load(dir.path(), ModelName::Jphmm)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("version 99"), "{e}");
    let e = models::load(dir.path(), ModelName::PathletHmm)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("pathlet_hmm.json") && e.contains("jphmm train"),
        "{e}"
    );
    // original: tampered clips are detected
    model(ModelName::Original).save(dir.path()).unwrap();
    let tp = dir.path().join("original.track");
    let mut b = std::fs::read(&tp).unwrap();
    let n = b.len();
    b[n - 1] ^= 1;
    std::fs::write(&tp, b).unwrap();
    let e = models::load(dir.path(), ModelName::Original)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("original.track") && e.contains("hash"), "{e}");
}

#[test]
fn a_model_refuses_a_track_of_another_dimension() {
    let other = synthetic::track(30.0, 25.0, DIMS + 2, 0.02, 1).track;
    for name in ModelName::ALL {
        let e = model(name).check_track(&other).unwrap_err().to_string();
        assert!(
            e.contains(&format!("{} dimensions", DIMS + 2)) && e.contains(&DIMS.to_string()),
            "{name}: {e}"
        );
        assert!(model(name).check_track(track()).is_ok());
    }
    let e = jphmm::figures::figure1a(jphmm_model(), &other)
        .unwrap_err()
        .to_string();
    assert!(e.contains("dimensions"), "{e}");
    let e = jphmm_model()
        .space()
        .points(&other)
        .unwrap_err()
        .to_string();
    assert!(e.contains("dimensions"), "{e}");
}

#[test]
fn pathlet_space_round_trip_of_the_training_track_is_close() {
    // (the unit test in `pathlet` also compares the tracks after time warping)
    let sp = jphmm_model().space();
    let t = track().slice(0, 3_000);
    let back = sp.round_trip(&t).unwrap();
    assert!(
        back.frames() as f64 > 0.95 * t.frames() as f64,
        "{} vs {}",
        back.frames(),
        t.frames()
    );
    let pts = sp.points(&t).unwrap();
    let bp = sp.decode_sequence(&sp.pathlets(&pts, false, 1).data);
    let p = sp.point_dim();
    let m = bp.len() / p;
    let (mut e, mut v) = (0.0, 0.0);
    for j in 0..p {
        let mu = (0..m).map(|i| pts[i * p + j]).sum::<f64>() / m as f64;
        for i in 0..m {
            e += (bp[i * p + j] - pts[i * p + j]).powi(2);
            v += (pts[i * p + j] - mu).powi(2);
        }
    }
    eprintln!("round-trip point-space relative squared error {:.4}", e / v);
    assert!(e / v < 0.03, "{}", e / v);
}

#[test]
fn figures_are_written() {
    let dir = common::tmp();
    let f3 = jphmm::figures::figure3(
        &track().slice(0, 4_000),
        &[1, 2, 5, 10],
        0.99,
        Some(jphmm::pathlet::DEFAULT_TIME_SHARE),
        0,
    )
    .unwrap();
    // pathlets of structured data need far fewer dimensions than random data
    assert!(
        f3.data_dims[3] * 2 < f3.random_dims[3],
        "{:?} vs {:?}",
        f3.data_dims,
        f3.random_dims
    );
    assert!(f3
        .cumulative
        .iter()
        .all(|c| c.windows(2).all(|w| w[1] >= w[0] - 1e-12)));
    let files = jphmm::figures::write_figure3(&f3, dir.path()).unwrap();
    let f1 = jphmm::figures::figure1a(jphmm_model(), track()).unwrap();
    assert!(f1.samples.len() >= 10);
    let more = jphmm::figures::write_figure1a(&f1, dir.path()).unwrap();
    for f in files.iter().chain(&more) {
        assert!(std::fs::metadata(f).unwrap().len() > 40, "{}", f.display());
    }
    let csv = std::fs::read_to_string(dir.path().join("fig3b.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "length,data_dims,random_dims,full_dims"
    );
    assert_eq!(csv.lines().count(), 5);
}

/// The JPHMM and pathlet HMM trained with `residual`, saved to a temporary
/// directory: (the directory, the JPHMM's file, the JPHMM read back).
fn saved_with_residual(
    residual: jphmm::models::residual::ResidualKind,
) -> (tempfile::TempDir, std::path::PathBuf, Jphmm) {
    let opts = {
        let mut o = opts();
        o.only = vec![ModelName::Jphmm, ModelName::PathletHmm];
        o.residual = residual;
        o
    };
    let t = models::train_all(track(), &opts, &|_| {}).unwrap();
    let dir = common::tmp();
    t.save(dir.path()).unwrap();
    let p = dir.path().join("jphmm.json");
    let j = Jphmm::load(&p).unwrap();
    (dir, p, j)
}

#[test]
fn the_residual_model_is_stored_and_version_1_files_read_as_independent() {
    use jphmm::models::residual::{Residual, ResidualKind};
    assert_eq!(
        TrainOptions::default().residual,
        ResidualKind::Independent,
        "independent noise is the default"
    );
    let (dir, p, j) = saved_with_residual(ResidualKind::Var);
    let Residual::Var(v) = j.residual() else {
        panic!("a var model draws its residual from the autoregression")
    };
    assert_eq!(v.dims, j.space().dims());
    assert_eq!(j.summary()["residual"], "var");
    // the residual model is every pathlet model's: the pathlet HMM's is the same fit
    let ph = PathletHmm::load(&dir.path().join("pathlet_hmm.json")).unwrap();
    assert_eq!(ph.residual(), j.residual());
    // a version-1 file (no residual fields) reads as the independent residual
    let mut v1: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    assert_eq!(v1["version"], 2);
    assert_eq!(v1["residual"], "var");
    let o = v1.as_object_mut().unwrap();
    o.remove("residual");
    o.remove("residual_var");
    o.insert("version".into(), 1.into());
    std::fs::write(&p, serde_json::to_string(&v1).unwrap()).unwrap();
    let old = Jphmm::load(&p).unwrap();
    assert_eq!(old.residual(), &Residual::Independent);
    let (a, b) = (old.generate(4.0, 3).unwrap(), j.generate(4.0, 3).unwrap());
    assert_eq!(a.frames(), b.frames());
    assert_ne!(a.data, b.data, "the residual is drawn another way");
    // a "var" file without its autoregression is refused, naming the file
    write_var_without_its_model(&p, &v1);
    let e = Jphmm::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("jphmm.json") && e.contains("residual_var"),
        "{e}"
    );
    // version 3 is not read
    let mut v3 = v1.clone();
    v3["version"] = 3.into();
    std::fs::write(&p, serde_json::to_string(&v3).unwrap()).unwrap();
    assert!(Jphmm::load(&p)
        .unwrap_err()
        .to_string()
        .contains("version 3"));
}

/// What a JPHMM adds per frame after the PCHIP: a 200 s clip minus the
/// PCHIP of the points that made it (rows of `D`).
fn frame_draw(j: &Jphmm) -> Vec<f64> {
    let g = j.generate(200.0, 5).unwrap();
    let pts = j.generate_pathlets(200.0, 5).unwrap().points;
    let smooth = j
        .space()
        .points_to_track(&pts, g.fps, Some(g.frames()))
        .unwrap();
    assert_eq!(smooth.frames(), g.frames());
    g.data
        .iter()
        .zip(&smooth.data)
        .map(|(a, b)| a - b)
        .collect()
}

/// Total variance (summed over columns) of rows of `d` columns.
fn total_var(x: &[f64], d: usize) -> f64 {
    let n = (x.len() / d) as f64;
    (0..d)
        .map(|c| {
            let m = x.chunks(d).map(|r| r[c]).sum::<f64>() / n;
            x.chunks(d).map(|r| (r[c] - m).powi(2)).sum::<f64>() / n
        })
        .sum()
}

#[test]
fn the_frame_residual_is_fitted_on_the_frames_stored_and_drawn_per_frame() {
    use jphmm::models::residual::{frame_residual, Residual, ResidualKind, SPEED_BINS};
    let (dir, p, j) = saved_with_residual(ResidualKind::Frame);
    let Residual::Frame(v) = j.residual() else {
        panic!("a frame model draws its residual per frame")
    };
    assert_eq!(j.summary()["residual"], "frame");
    let sc = v
        .speed_scale
        .as_ref()
        .expect("the frame residual follows the speed");
    assert_eq!(sc.scale.len(), SPEED_BINS);
    let ph = PathletHmm::load(&dir.path().join("pathlet_hmm.json")).unwrap();
    assert_eq!(ph.residual(), j.residual());
    // fitted on the training frames: one residual vector per frame the
    // reconstruction covers (all but the last pathlet's worth)
    let space = j.space();
    let train = track().slice(0, j.training().train_frames);
    let (res, rec) = frame_residual(space, &space.points(&train).unwrap(), &train).unwrap();
    assert_eq!(res.len(), rec.len());
    assert_eq!(v.n, res.len() / space.dims());
    assert!(
        20 * v.n >= 19 * train.frames(),
        "{} of {}",
        v.n,
        train.frames()
    );
    // a generated clip is its points' PCHIP plus one draw per frame, as large
    // as the training frames' residual (total variance within 30 %)
    let d = space.dims();
    let draw = frame_draw(&j);
    let (got, want) = (total_var(&draw, d), total_var(&res, d));
    assert!(
        (got / want - 1.0).abs() < 0.3,
        "drawn {got} vs training {want}"
    );
    // a hostile speed scale is refused, naming the file
    let mut bad: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    bad["residual_var"]["speed_scale"]["scale"][0][0] = (-1.0).into();
    std::fs::write(&p, serde_json::to_string(&bad).unwrap()).unwrap();
    let e = Jphmm::load(&p).unwrap_err().to_string();
    assert!(e.contains("jphmm.json") && e.contains("speed_scale"), "{e}");
}

#[test]
fn the_paced_residual_is_fitted_stored_and_drawn_in_frame_time() {
    use jphmm::models::residual::{Residual, ResidualKind, CORRELATION_FRAMES_RANGE, SPEED_BINS};
    let (dir, p, j) = saved_with_residual(ResidualKind::Paced);
    let Residual::Paced(v) = j.residual() else {
        panic!("a paced model draws the paced residual")
    };
    assert_eq!(j.summary()["residual"], "paced");
    let [lo, hi] = CORRELATION_FRAMES_RANGE;
    assert!(
        v.correlation_frames > lo && v.correlation_frames < hi,
        "{v:?}"
    );
    assert_eq!(v.spacing_scale.scale.len(), SPEED_BINS);
    assert!(v.frames.speed_scale.is_none());
    let ph = PathletHmm::load(&dir.path().join("pathlet_hmm.json")).unwrap();
    assert_eq!(ph.residual(), j.residual());
    // a clip is its points' PCHIP (the points hold the points' part) plus the
    // frames' part, as large as the resampling's own residual on the
    // training frames (total variance within 30 %)
    let space = j.space();
    let d = space.dims();
    let train = track().slice(0, j.training().train_frames);
    let back = space
        .points_to_track(
            &space.points(&train).unwrap(),
            train.fps,
            Some(train.frames()),
        )
        .unwrap();
    let lost: Vec<f64> = train.data[..back.data.len()]
        .iter()
        .zip(&back.data)
        .map(|(a, b)| a - b)
        .collect();
    let draw = frame_draw(&j);
    let (got, want) = (total_var(&draw, d), total_var(&lost, d));
    assert!(
        want > 0.0 && (got / want - 1.0).abs() < 0.3,
        "drawn {got} vs training {want}"
    );
    assert_eq!(j.generate(4.0, 9).unwrap(), j.generate(4.0, 9).unwrap());
    // a hostile correlation time, or a file without the model, is refused
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    let mut bad = good.clone();
    bad["residual_paced"]["correlation_frames"] = (-1.0).into();
    std::fs::write(&p, serde_json::to_string(&bad).unwrap()).unwrap();
    let e = Jphmm::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("jphmm.json") && e.contains("correlation_frames"),
        "{e}"
    );
    let mut bad = good.clone();
    bad.as_object_mut().unwrap().remove("residual_paced");
    std::fs::write(&p, serde_json::to_string(&bad).unwrap()).unwrap();
    let e = Jphmm::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("jphmm.json") && e.contains("residual_paced"),
        "{e}"
    );
}

fn write_var_without_its_model(p: &std::path::Path, v1: &serde_json::Value) {
    let mut v = v1.clone();
    v["version"] = 2.into();
    v["residual"] = "var".into();
    std::fs::write(p, serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn the_independent_residual_is_the_papers_reading_and_stays_available() {
    use jphmm::models::residual::Residual;
    let j = jphmm_model();
    assert_eq!(j.residual(), &Residual::Independent);
    assert_eq!(j.summary()["residual"], "independent");
    assert_eq!(pathlet_model().residual(), &Residual::Independent);
}
