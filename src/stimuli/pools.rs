//! Building stimulus pools (paper section 6.3: "A pool of 46 examples of each
//! type of sequence was used").
//!
//! For every stimulus type of an experiment, `pool.size` behaviour tracks of
//! `stimulus_seconds` are generated, each from its own recorded seed, validated,
//! written under `stimuli/<experiment>/tracks/`, and listed in the
//! [`Manifest`]. A contact sheet per type (`contact_<type>.png`) shows the pool
//! at a glance. Every type, `original` included, is later rendered through the
//! same AAM, so no type is distinguishable by rendering alone.
//!
//! A pool is built in a temporary directory beside the final one and renamed
//! into place, so an interrupted build never leaves a pool that looks valid.
//! Rebuilding a pool that session results refer to (by manifest hash) is
//! refused unless forced, and then the old pool is moved aside to
//! `stimuli/<experiment>.old-<unix-ms>/`, never deleted.

use super::manifest::{Manifest, StimulusEntry, MANIFEST_FILE, MANIFEST_VERSION};
use crate::aam::Aam;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::models::ModelName;
use crate::track::Track;
use image::RgbImage;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Something that can generate stimulus tracks by type name: the trained
/// models (and `original` clips) of a models directory.
pub(crate) trait StimulusGenerator: Sync {
    /// Generates `seconds` of behaviour of stimulus type `model` from `seed`.
    fn generate(&self, model: ModelName, seconds: f64, seed: u64) -> Result<Track>;
    /// SHA-256 identifying the model that generates `model` stimuli.
    fn model_hash(&self, model: ModelName) -> Result<String>;
}

/// Per-type validation numbers of a built pool.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TypeReport {
    /// Stimulus type.
    pub model: ModelName,
    /// Number of stimuli.
    pub stimuli: usize,
    /// Total frames.
    pub frames: usize,
    /// Frames with any behaviour dimension outside the training mean ± 3 s.d.
    /// (data, not an error: the appearance HMM's independent draws do this).
    pub frames_outside_3sd: usize,
}

/// What a pool build did.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PoolReport {
    /// Pool directory.
    pub dir: PathBuf,
    /// Per-type numbers, in the experiment's order.
    pub types: Vec<TypeReport>,
    /// Where an old pool was moved aside to, if one was.
    pub old_pool_kept_at: Option<PathBuf>,
    /// Seconds taken.
    pub seconds: f64,
}

/// Inputs of a pool build.
pub(crate) struct PoolInputs<'a> {
    /// The experiment.
    pub experiment: &'a Experiment,
    /// Generates the tracks.
    pub generator: &'a dyn StimulusGenerator,
    /// The AAM every track is parameterised by (used for contact sheets and recorded in the manifest).
    pub aam: &'a Aam,
    /// Path of the AAM model file (recorded in the manifest).
    pub aam_file: &'a Path,
    /// The training track (its training part gives the ±3 s.d. ranges).
    pub training_track: &'a Track,
    /// Path of the training track (recorded in the manifest).
    pub training_track_file: &'a Path,
    /// Root of the pools (`stimuli/`).
    pub stimuli_root: &'a Path,
    /// Root of the results (`results/`), searched for sessions that used an existing pool.
    pub results_root: &'a Path,
    /// Rebuild even if results refer to the existing pool (which is then kept aside).
    pub force: bool,
}

/// The seed of stimulus `index` of type `model` in a pool with `pool_seed`:
/// the first 8 bytes of SHA-256 over `"<pool_seed>/<model>/<index>"`, so each
/// stimulus can be regenerated alone.
pub(crate) fn stimulus_seed(pool_seed: u64, model: ModelName, index: usize) -> u64 {
    let h = crate::io::sha256_hex(format!("{pool_seed}/{model}/{index}").as_bytes());
    u64::from_str_radix(&h[..16], 16).expect("hex")
}

/// Session sidecars (`*.json` with a `pool_manifest_hash` key) under
/// `results_root/<experiment>*` that name `manifest_hash`.
pub(crate) fn sessions_using(
    results_root: &Path,
    experiment: &str,
    manifest_hash: &str,
) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(results_root) else {
        return found;
    };
    let mut dirs: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n == experiment || n.starts_with(&format!("{experiment}-")))
        })
        .collect();
    while let Some(d) = dirs.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "json") {
                let Ok(text) = std::fs::read_to_string(&p) else {
                    continue;
                };
                let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
                    continue;
                };
                if v.get("pool_manifest_hash").and_then(|h| h.as_str()) == Some(manifest_hash) {
                    found.push(p);
                }
            }
        }
    }
    found.sort();
    found
}

fn now_unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// Per-dimension mean and standard deviation of the training part of a track.
fn training_ranges(track: &Track, holdout: f64) -> (Vec<f64>, Vec<f64>) {
    if track.segment_count() > 1 {
        // the models' split: each clip's training part
        let parts: Vec<_> = crate::models::segment_splits(&track.segment_lengths(), holdout)
            .into_iter()
            .map(|(t, _)| t)
            .collect();
        // the statistics are of frames, not of sequences: one segment
        let mut train = track.gather(&parts);
        train.segments = vec![0];
        return training_ranges(&train, 0.0);
    }
    let n = ((track.frames() as f64) * (1.0 - holdout)).floor().max(1.0) as usize;
    let d = track.dims();
    let mut mean = vec![0.0; d];
    for r in track.rows().take(n) {
        for (m, v) in mean.iter_mut().zip(r) {
            *m += v;
        }
    }
    mean.iter_mut().for_each(|m| *m /= n as f64);
    let mut var = vec![0.0; d];
    for r in track.rows().take(n) {
        for ((s, v), m) in var.iter_mut().zip(r).zip(&mean) {
            *s += (v - m) * (v - m);
        }
    }
    let sd = var.iter().map(|s| (s / n.max(2) as f64).sqrt()).collect();
    (mean, sd)
}

/// Builds (or rebuilds) the pool of an experiment. See the module docs.
pub(crate) fn build_pool(inp: &PoolInputs, progress: &(dyn Fn(u64) + Sync)) -> Result<PoolReport> {
    let t0 = std::time::Instant::now();
    let exp = inp.experiment;
    let dir = exp.pool_dir(inp.stimuli_root);
    let old_in_use = old_pool_in_use(inp, &dir)?;
    check_training_track(inp)?;

    std::fs::create_dir_all(inp.stimuli_root).map_err(|e| Error::io(inp.stimuli_root, e))?;
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{}.building-", exp.name))
        .tempdir_in(inp.stimuli_root)
        .map_err(|e| Error::io(inp.stimuli_root, e))?;
    let tracks_dir = tmp.path().join("tracks");
    std::fs::create_dir_all(&tracks_dir).map_err(|e| Error::io(&tracks_dir, e))?;

    let models = exp.models_needed();
    let size = exp.pool.size as usize;
    let jobs: Vec<(ModelName, usize)> = models
        .iter()
        .flat_map(|&m| (0..size).map(move |i| (m, i)))
        .collect();
    let hashes: Vec<(ModelName, String)> = models
        .iter()
        .map(|&m| Ok((m, inp.generator.model_hash(m)?)))
        .collect::<Result<_>>()?;
    let ranges = training_ranges(inp.training_track, exp.models.holdout);
    let built: Vec<(StimulusEntry, usize)> = jobs
        .par_iter()
        .map(|&(model, i)| {
            let model_hash = hashes
                .iter()
                .find(|(m, _)| *m == model)
                .map(|(_, h)| h.clone())
                .unwrap_or_default();
            let b = generate_stimulus(inp, tmp.path(), model, i, model_hash, &ranges)?;
            progress(1);
            Ok(b)
        })
        .collect::<Result<_>>()?;
    let types = type_reports(&models, &built);
    write_contact_sheets(inp.aam, tmp.path(), &models, &built)?;

    let manifest = Manifest {
        version: MANIFEST_VERSION,
        experiment: exp.name.clone(),
        experiment_hash: exp.hash.clone(),
        aam_id: inp.aam.id().to_string(),
        aam_file: absolute(inp.aam_file),
        software_version: env!("CARGO_PKG_VERSION").to_string(),
        created_unix_ms: now_unix_ms(),
        fps: exp.fps,
        training_track: absolute(inp.training_track_file),
        holdout_fraction: exp.models.holdout,
        stimuli: built.into_iter().map(|(e, _)| e).collect(),
    };
    manifest.write(tmp.path())?;
    let aside = swap_into_place(inp, &dir, tmp.keep(), old_in_use)?;
    Ok(PoolReport {
        dir,
        types,
        old_pool_kept_at: aside,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Whether session results refer to the pool already in `dir` (which is
/// then kept aside when rebuilt); an error when they do and the build is
/// not forced.
fn old_pool_in_use(inp: &PoolInputs, dir: &Path) -> Result<bool> {
    if !dir.join(MANIFEST_FILE).exists() {
        return Ok(false);
    }
    let h = Manifest::hash_file(dir)?;
    let using = sessions_using(inp.results_root, &inp.experiment.name, &h);
    if !using.is_empty() && !inp.force {
        return Err(Error::invalid(format!(
            "{}: {} session(s) used this pool (e.g. {}); regenerating it would lose track of the stimuli they saw. \
             Pass --force to rebuild (the old pool is then kept aside)",
            dir.display(),
            using.len(),
            using[0].display()
        )));
    }
    Ok(!using.is_empty())
}

/// Checks that the training track has the experiment's frame rate and was
/// made by the AAM given.
fn check_training_track(inp: &PoolInputs) -> Result<()> {
    let exp = inp.experiment;
    if inp.training_track.fps != exp.fps {
        return Err(Error::invalid(format!(
            "the training track is at {} fps but experiment {} is at {} fps",
            inp.training_track.fps, exp.name, exp.fps
        )));
    }
    if inp.training_track.aam_id != inp.aam.id() {
        return Err(Error::parse(
            inp.training_track_file,
            "the training track was made by a different AAM than the one given",
        ));
    }
    Ok(())
}

/// Generates stimulus `index` of type `model` from its seed, checks it
/// against the experiment and the training track, and writes it under
/// `dir/tracks/`. Returns its manifest entry and its number of frames
/// outside the training `ranges` (mean, sd) ± 3 s.d.
fn generate_stimulus(
    inp: &PoolInputs,
    dir: &Path,
    model: ModelName,
    index: usize,
    model_hash: String,
    (mean, sd): &(Vec<f64>, Vec<f64>),
) -> Result<(StimulusEntry, usize)> {
    let exp = inp.experiment;
    let frames = exp.stimulus_frames();
    let seed = stimulus_seed(exp.pool.seed, model, index);
    let id = format!("{model}-{index:03}");
    let mut track = inp.generator.generate(model, exp.stimulus_seconds, seed)?;
    if track.frames() != frames {
        return Err(Error::invalid(format!(
            "stimulus {id}: generated {} frames, the experiment needs {frames}",
            track.frames()
        )));
    }
    if track.data.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "stimulus {id}: generated track contains NaN or inf"
        )));
    }
    if track.dims() != inp.training_track.dims() || track.aam_id != inp.aam.id() {
        return Err(Error::invalid(format!(
            "stimulus {id}: generated track does not match the training track's dimensions/AAM"
        )));
    }
    track.meta =
        serde_json::json!({"stimulus": id, "model": model, "seed": seed, "experiment": exp.name});
    let rel = format!("tracks/{id}.track");
    let bytes = track.to_bytes();
    crate::io::write_bytes_atomic(&dir.join(&rel), &bytes)?;
    let outside = track
        .rows()
        .filter(|r| {
            r.iter()
                .zip(mean)
                .zip(sd)
                .any(|((v, m), s)| (v - m).abs() > 3.0 * s)
        })
        .count();
    Ok((
        StimulusEntry {
            id,
            model,
            seed,
            seconds: exp.stimulus_seconds,
            frames,
            track: rel,
            model_hash,
            track_hash: crate::io::sha256_hex(&bytes),
        },
        outside,
    ))
}

/// Per-type numbers of the built stimuli, in the order of `models`.
fn type_reports(models: &[ModelName], built: &[(StimulusEntry, usize)]) -> Vec<TypeReport> {
    models
        .iter()
        .map(|&m| {
            let of: Vec<&(StimulusEntry, usize)> =
                built.iter().filter(|(e, _)| e.model == m).collect();
            TypeReport {
                model: m,
                stimuli: of.len(),
                frames: of.iter().map(|(e, _)| e.frames).sum(),
                frames_outside_3sd: of.iter().map(|(_, o)| o).sum(),
            }
        })
        .collect()
}

/// Writes `dir/contact_<type>.png` for every type: 4 stimuli × 6 frames, at
/// half size, rendered through `aam`.
fn write_contact_sheets(
    aam: &Aam,
    dir: &Path,
    models: &[ModelName],
    built: &[(StimulusEntry, usize)],
) -> Result<()> {
    models.par_iter().try_for_each(|m| -> Result<()> {
        let entries: Vec<&StimulusEntry> = built
            .iter()
            .map(|(e, _)| e)
            .filter(|e| e.model == *m)
            .take(4)
            .collect();
        let tracks = entries
            .iter()
            .map(|e| Track::read(&dir.join(&e.track)))
            .collect::<Result<Vec<_>>>()?;
        let sheet = contact_sheet(aam, &tracks, 6);
        save_png(&sheet, &dir.join(format!("contact_{m}.png")))
    })
}

/// Renames the built pool `built` to `dir`. An old pool there is kept aside
/// (returned) if sessions used it, else removed.
fn swap_into_place(
    inp: &PoolInputs,
    dir: &Path,
    built: PathBuf,
    old_in_use: bool,
) -> Result<Option<PathBuf>> {
    let mut aside = None;
    if dir.exists() {
        if old_in_use {
            let a = inp
                .stimuli_root
                .join(format!("{}.old-{}", inp.experiment.name, now_unix_ms()));
            std::fs::rename(dir, &a).map_err(|e| Error::io(dir, e))?;
            aside = Some(a);
        } else {
            std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
    }
    std::fs::rename(&built, dir).map_err(|e| Error::io(dir, e))?;
    Ok(aside)
}

fn absolute(p: &Path) -> String {
    std::path::absolute(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// Saves an RGB image as PNG, atomically.
pub(crate) fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| Error::invalid(format!("{}: cannot encode PNG: {e}", path.display())))?;
    crate::io::write_bytes_atomic(path, &bytes)
}

/// A grid of half-size frames: one row per track, `per_row` frames evenly
/// spaced over each track, rendered through the AAM.
pub(crate) fn contact_sheet(aam: &Aam, tracks: &[Track], per_row: usize) -> RgbImage {
    let (w, h) = aam.image_size();
    let (tw, th) = (w / 2, h / 2);
    let rows = tracks.len().max(1) as u32;
    let mut sheet =
        RgbImage::from_pixel(tw * per_row as u32, th * rows, image::Rgb([255, 255, 255]));
    let mut frame = RgbImage::new(w, h);
    for (r, t) in tracks.iter().enumerate() {
        for c in 0..per_row {
            let f = if per_row > 1 {
                c * (t.frames() - 1) / (per_row - 1)
            } else {
                0
            };
            aam.render_into(t.frame(f), &mut frame);
            let thumb =
                image::imageops::resize(&frame, tw, th, image::imageops::FilterType::Triangle);
            image::imageops::replace(
                &mut sheet,
                &thumb,
                (c as u32 * tw) as i64,
                (r as u32 * th) as i64,
            );
        }
    }
    sheet
}

/// The trained models of a models directory (`jphmm train`'s output), loaded
/// once, as a [`StimulusGenerator`].
pub(crate) struct ModelsGenerator {
    models: Vec<(ModelName, Box<dyn crate::models::BehaviourModel>, String)>,
}

impl ModelsGenerator {
    /// Loads the models named in `names` from `models_dir` and hashes their files.
    pub fn load(models_dir: &Path, names: &[ModelName]) -> Result<ModelsGenerator> {
        let mut models = Vec::new();
        for &name in names {
            let m = crate::models::load(models_dir, name)?;
            let hash = crate::io::sha256_file(&models_dir.join(name.file_name()))?;
            models.push((name, m, hash));
        }
        Ok(ModelsGenerator { models })
    }
    fn get(
        &self,
        model: ModelName,
    ) -> Result<&(ModelName, Box<dyn crate::models::BehaviourModel>, String)> {
        self.models
            .iter()
            .find(|(n, _, _)| *n == model)
            .ok_or_else(|| Error::invalid(format!("model {model} was not loaded")))
    }
}

impl StimulusGenerator for ModelsGenerator {
    fn generate(&self, model: ModelName, seconds: f64, seed: u64) -> Result<Track> {
        self.get(model)?.1.generate(seconds, seed)
    }
    fn model_hash(&self, model: ModelName) -> Result<String> {
        Ok(self.get(model)?.2.clone())
    }
}

/// Where [`build_pools`] reads its inputs and writes the pool.
#[derive(Debug, Clone, Copy)]
pub struct PoolPaths<'a> {
    /// Models directory (`jphmm train`'s output).
    pub models_dir: &'a Path,
    /// AAM directory or file.
    pub aam: &'a Path,
    /// The training track.
    pub track: &'a Path,
    /// Root of the pools (`stimuli/`).
    pub stimuli_root: &'a Path,
    /// Root of the results, searched for sessions that used an existing pool.
    pub results_root: &'a Path,
}

/// The progress units [`build_pools`] reports: one per stimulus.
pub fn pool_work(exp: &Experiment) -> u64 {
    exp.models_needed().len() as u64 * exp.pool.size as u64
}

/// Loads the models, AAM and training track at `paths` and builds the pool of
/// `exp` ([`build_pool`]); `progress` receives [`pool_work`] units.
pub fn build_pools(
    exp: &Experiment,
    paths: &PoolPaths,
    force: bool,
    progress: crate::progress::Progress,
) -> Result<PoolReport> {
    let model = Aam::load(paths.aam)?;
    let aam_file = crate::aam::format::model_path(paths.aam);
    let training = Track::read(paths.track)?;
    let generator = ModelsGenerator::load(paths.models_dir, &exp.models_needed())?;
    build_pool(
        &PoolInputs {
            experiment: exp,
            generator: &generator,
            aam: &model,
            aam_file: &aam_file,
            training_track: &training,
            training_track_file: paths.track,
            stimuli_root: paths.stimuli_root,
            results_root: paths.results_root,
            force,
        },
        progress,
    )
}
