//! The synthetic talking-head actor: the embedded default video.
//!
//! Nobody who installs jphmm has the paper's hour of tracked video, so the
//! crate ships a deterministic synthetic actor of any length. [`ActorVideo::new`]
//! simulates the whole behaviour timeline up front ([`behaviour`]: a
//! conversational turn process, syllables, emphasis, nods, smiles, blinks,
//! gaze, head pose, all moving with second-order dynamics); frames are
//! rendered on demand ([`head`] projects the 3D face to the 68 iBUG landmarks,
//! [`render`] paints it), so a 90,000-frame actor needs no image storage.
//! The landmarks carry a little tracker-like jitter; images and landmarks of
//! frame `i` depend only on the seed and `i`.
//!
//! # Files (`jphmm actor --out DIR`)
//!
//! * `actor.json` (format `"jphmm-actor"`, version 1): `seed`, `seconds`, `fps`,
//!   `width`, `height`, `n_frames`, `n_points` (68), `landmark_layout`
//!   (`"ibug68"`), `coordinates`. It is all [`ActorVideo::open`] needs: the
//!   frames are re-synthesised from it.
//! * `landmarks.csv`: header `frame,x0,y0,…,x67,y67`, one row per frame, pixel
//!   coordinates with the origin at the centre of the top-left pixel (0-based),
//!   quantised to 1/1000 pixel and printed exactly (what
//!   [`VideoSource::landmarks`] returns).
//! * `events.csv`: the ground-truth behaviour, see [`events`].
//! * `signals.csv`: header `frame,jaw,round,…,log_scale`, the continuous
//!   behaviour signals of [`behaviour::sig`] at each frame (ground truth for
//!   analysis; not read back).

pub mod behaviour;
pub mod events;
pub mod head;
pub mod io;
pub mod options;
pub mod render;

use crate::error::{Error, Result};
use crate::video::{FrameSource, Landmarks, VideoSource};
use behaviour::{Timeline, N_SIGNALS};
pub use events::{Event, EventKind};
use image::RgbImage;
pub use options::{ActorOptions, FrameRange};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::path::Path;

/// Parameters of a synthetic actor.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActorParams {
    /// Random seed: everything is deterministic given the seed.
    pub seed: u64,
    /// Length in seconds.
    pub seconds: f64,
    /// Frames per second (default 25).
    pub fps: f64,
    /// Image width in pixels (default 256).
    pub width: u32,
    /// Image height in pixels (default 256).
    pub height: u32,
    /// The kind of tracker error on the landmarks (default
    /// [`TrackerNoise::ModelBased`]). Omitted from serialisations when it
    /// is the default, so default actors keep their files and cache keys.
    #[serde(default, skip_serializing_if = "TrackerNoise::is_default")]
    pub tracker_noise: TrackerNoise,
}

/// The tracker error added to the actor's true landmarks.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum TrackerNoise {
    /// A model-based tracker's error (an AAM or ASM fits a shape model): a
    /// Gaussian translation shared by each facial feature plus a little
    /// independent per-point noise ([`jitter_sd`], [`jitter_group`]).
    #[default]
    #[value(name = "model_based")]
    ModelBased,
    /// A generic 68-point landmark detector's error, independent per point
    /// and per frame with heavy tails: each point's 2-D error is bivariate
    /// Student-t with [`GENERIC_NU`] degrees of freedom, scaled so that the
    /// mean point-to-point error is [`GENERIC_MEAN_ERROR`] of the frame's
    /// inter-pupil distance (see [`generic_scale`]).
    #[value(name = "generic")]
    Generic,
}

impl TrackerNoise {
    /// Whether this is the default ([`TrackerNoise::ModelBased`]).
    pub fn is_default(&self) -> bool {
        *self == TrackerNoise::ModelBased
    }

    /// The snake_case name used in files and on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            TrackerNoise::ModelBased => "model_based",
            TrackerNoise::Generic => "generic",
        }
    }
}

/// Degrees of freedom of the generic tracker's Student-t point error: the
/// smallest integer for which the kurtosis is finite (excess kurtosis
/// `6/(ν−4) = 6`), so that its heavy tails are measurable.
pub const GENERIC_NU: f64 = 5.0;

/// Mean point-to-point error of the generic tracker as a fraction of the
/// inter-pupil distance (eye centres): 6.40 %, the error of the ensemble of
/// regression trees (Kazemi & Sullivan, "One millisecond face alignment with
/// an ensemble of regression trees", CVPR 2014 — the method of dlib's
/// 68-point shape predictor) on the 300-W full test set (Sagonas et al.,
/// "300 Faces in-the-Wild Challenge", ICCV-W 2013), as tabulated with the
/// same normalisation by Zhu et al., "Face alignment by coarse-to-fine shape
/// searching", CVPR 2015, table 2.
pub const GENERIC_MEAN_ERROR: f64 = 0.064;

/// Scale `s` of the generic tracker's bivariate Student-t error for a face
/// with inter-pupil distance `ipd` pixels.
///
/// The error is `e = s · z · √(ν/w)` with `z ~ N(0, I₂)` and `w ~ χ²_ν`, so
/// `E‖e‖ = s · E‖z‖ · E√(ν/w) = s · √(π/2) · √(ν/2) Γ((ν−1)/2) / Γ(ν/2)`,
/// which for ν = 5 (Γ(2) = 1, Γ(5/2) = ¾√π) is `s · √5 / 1.5`. Setting
/// `E‖e‖ = GENERIC_MEAN_ERROR · ipd` gives `s`. Its RMS is
/// `√(E‖e‖²) = s √(2ν/(ν−2))`.
pub fn generic_scale(ipd: f64) -> f64 {
    GENERIC_MEAN_ERROR * ipd * 1.5 / 5f64.sqrt()
}

/// Inter-pupil distance of 68 iBUG landmarks: the distance between the
/// centres (means) of the two eyes' six points, 36–41 and 42–47.
pub fn inter_pupil_distance(lm: &[[f64; 2]]) -> f64 {
    let centre = |r: std::ops::Range<usize>| {
        let n = r.len() as f64;
        r.fold([0.0, 0.0], |c, p| {
            [c[0] + lm[p][0] / n, c[1] + lm[p][1] / n]
        })
    };
    let (a, b) = (centre(36..42), centre(42..48));
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl Default for ActorParams {
    fn default() -> Self {
        ActorParams {
            seed: 1,
            seconds: 3600.0,
            fps: 25.0,
            width: 256,
            height: 256,
            tracker_noise: TrackerNoise::ModelBased,
        }
    }
}

/// Longest actor accepted (a day), to keep memory bounded.
pub(crate) const MAX_SECONDS: f64 = 86_400.0;

impl ActorParams {
    /// Checks the parameters, describing what is wrong.
    pub fn validate(&self) -> std::result::Result<(), String> {
        self.problem().map_or(Ok(()), |(_, m)| Err(m))
    }

    /// What is wrong, if anything, with the field concerned (`seconds`,
    /// `fps` or `size` for either side).
    pub(crate) fn problem(&self) -> Option<(&'static str, String)> {
        if !(self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= MAX_SECONDS) {
            return Some((
                "seconds",
                format!(
                    "seconds must be in (0, {MAX_SECONDS}], got {}",
                    self.seconds
                ),
            ));
        }
        if !(self.fps.is_finite() && self.fps >= 1.0 && self.fps <= 240.0) {
            return Some(("fps", format!("fps must be in [1, 240], got {}", self.fps)));
        }
        if !(32..=4096).contains(&self.width) || !(32..=4096).contains(&self.height) {
            return Some((
                "size",
                format!(
                    "image size must be 32..=4096 pixels a side, got {}x{}",
                    self.width, self.height
                ),
            ));
        }
        if (self.seconds * self.fps).round() < 1.0 {
            return Some(("seconds", "the actor must have at least one frame".into()));
        }
        None
    }

    /// Number of frames, `round(seconds · fps)`.
    pub(crate) fn n_frames(&self) -> usize {
        (self.seconds * self.fps).round() as usize
    }
}

/// The synthetic actor as a video source.
pub struct ActorVideo {
    params: ActorParams,
    timeline: Timeline,
    background: Vec<[f32; 3]>,
}

impl std::fmt::Debug for ActorVideo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ActorVideo")
            .field("params", &self.params)
            .field("frames", &self.timeline.signals.len())
            .field("events", &self.timeline.events.len())
            .finish()
    }
}

impl ActorVideo {
    /// Simulates the behaviour timeline (cheap: no frames are rendered).
    ///
    /// # Panics
    /// If the parameters are invalid (see [`ActorParams::validate`]); callers
    /// taking user input validate first.
    pub fn new(params: ActorParams) -> ActorVideo {
        if let Err(e) = params.validate() {
            panic!("invalid actor parameters: {e}");
        }
        let timeline = behaviour::simulate(params.seed, params.seconds, params.fps);
        let background = render::background(params.width, params.height);
        ActorVideo {
            params,
            timeline,
            background,
        }
    }

    /// Reopens an actor directory from its `actor.json` (the frames are re-synthesised).
    pub fn open(dir: &Path) -> Result<ActorVideo> {
        let params = io::read_actor_json(&dir.join(io::ACTOR_JSON))?;
        Ok(ActorVideo::new(params))
    }

    /// Writes `actor.json`, `landmarks.csv`, `events.csv` and `signals.csv` to `dir` (atomically).
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.write_with_progress(dir, &|_| {})
    }

    /// As [`ActorVideo::write`], calling `progress(n)` as each batch of `n` frames is written.
    pub fn write_with_progress(&self, dir: &Path, progress: &(dyn Fn(u64) + Sync)) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        io::write_landmarks(self, &dir.join(io::LANDMARKS_CSV), progress)?;
        io::write_signals(self, &dir.join(io::SIGNALS_CSV))?;
        crate::io::write_atomic(&dir.join(io::EVENTS_CSV), |w| {
            events::write_csv(w, &self.timeline.events, self.params.fps)
        })?;
        // actor.json last: a directory with it is complete.
        io::write_actor_json(&self.params, &dir.join(io::ACTOR_JSON))
    }

    /// The parameters.
    pub fn params(&self) -> &ActorParams {
        &self.params
    }

    /// Ground-truth behaviour events, sorted by start time.
    pub fn events(&self) -> &[Event] {
        &self.timeline.events
    }

    /// The continuous behaviour signals of every frame (see [`behaviour::sig`]).
    pub fn signals(&self) -> &[[f64; N_SIGNALS]] {
        &self.timeline.signals
    }

    /// The rendering geometry of frame `i` (true landmarks, no jitter).
    pub fn face(&self, i: usize) -> Result<head::Face> {
        let s = self
            .timeline
            .signals
            .get(i)
            .ok_or_else(|| self.out_of_range(i))?;
        Ok(head::face(s, self.params.width, self.params.height))
    }

    fn out_of_range(&self, i: usize) -> Error {
        Error::invalid(format!(
            "frame {i} is out of range: the actor has {} frames",
            self.timeline.signals.len()
        ))
    }

    /// Summary statistics of the ground truth.
    pub fn summary(&self) -> Summary {
        Summary::of(self)
    }
}

/// Tracker-like landmark jitter, standard deviations in pixels at 256 pixels:
/// `(group translation, per point)`. A real tracker fits a shape model, so
/// its errors are correlated within a facial feature (a whole eye or the
/// mouth shifts by a fraction of a pixel) with only a little independent
/// per-point noise; it is least certain on the jaw line.
fn jitter_sd(point: usize) -> (f64, f64) {
    if point < 17 {
        (0.35, 0.1)
    } else {
        (0.15, 0.05)
    }
}

/// The facial feature (iBUG 68 layout) a landmark belongs to: jaw, brows,
/// nose, eyes, mouth — the groups that share a jitter translation.
fn jitter_group(point: usize) -> usize {
    match point {
        0..=16 => 0,
        17..=21 => 1,
        22..=26 => 2,
        27..=35 => 3,
        36..=41 => 4,
        42..=47 => 5,
        _ => 6,
    }
}

impl FrameSource for ActorVideo {
    fn len(&self) -> usize {
        self.timeline.signals.len()
    }
    fn fps(&self) -> f64 {
        self.params.fps
    }
    fn size(&self) -> (u32, u32) {
        (self.params.width, self.params.height)
    }
    fn image(&self, i: usize) -> Result<RgbImage> {
        let f = self.face(i)?;
        Ok(render::render(
            &f,
            &self.background,
            self.params.width,
            self.params.height,
        ))
    }
    fn describe(&self) -> String {
        format!(
            "jphmm synthetic actor (seed {}, {} s at {} fps, {}x{})",
            self.params.seed,
            self.params.seconds,
            self.params.fps,
            self.params.width,
            self.params.height
        )
    }
}

impl VideoSource for ActorVideo {
    fn n_points(&self) -> usize {
        head::N_POINTS
    }
    /// True landmarks plus tracker noise (seeded by seed and frame; see
    /// [`TrackerNoise`]), quantised to 1/1000 pixel.
    fn landmarks(&self, i: usize) -> Result<Landmarks> {
        let f = self.face(i)?;
        let mut rng = ChaCha8Rng::seed_from_u64(self.params.seed ^ 0x6a09_e667_f3bc_c908);
        rng.set_stream(i as u64);
        if self.params.tracker_noise == TrackerNoise::Generic {
            return Ok(generic_noise(&f.lm, &mut rng));
        }
        let k = self.params.width.min(self.params.height) as f64 / 256.0;
        let mut shift = [[0.0f64; 2]; 7];
        for s in shift.iter_mut() {
            s[0] = StandardNormal.sample(&mut rng);
            s[1] = StandardNormal.sample(&mut rng);
        }
        Ok(f.lm
            .iter()
            .enumerate()
            .map(|(p, xy)| {
                let (sg, sp) = jitter_sd(p);
                let g = shift[jitter_group(p)];
                let jx: f64 = StandardNormal.sample(&mut rng);
                let jy: f64 = StandardNormal.sample(&mut rng);
                [
                    quantise(xy[0] + k * (sg * g[0] + sp * jx)),
                    quantise(xy[1] + k * (sg * g[1] + sp * jy)),
                ]
            })
            .collect())
    }
}

/// The generic tracker's landmarks: each true point plus its own bivariate
/// Student-t error (ν = [`GENERIC_NU`], scale [`generic_scale`] of the
/// frame's true inter-pupil distance), quantised to 1/1000 pixel.
fn generic_noise(lm: &[[f64; 2]], rng: &mut ChaCha8Rng) -> Landmarks {
    let s = generic_scale(inter_pupil_distance(lm));
    let chi2 = rand_distr::ChiSquared::new(GENERIC_NU).expect("ν > 0");
    lm.iter()
        .map(|xy| {
            let zx: f64 = StandardNormal.sample(rng);
            let zy: f64 = StandardNormal.sample(rng);
            let w: f64 = chi2.sample(rng);
            let t = s * (GENERIC_NU / w.max(1e-300)).sqrt();
            [quantise(xy[0] + t * zx), quantise(xy[1] + t * zy)]
        })
        .collect()
}

fn quantise(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// Summary statistics of an actor's ground-truth behaviour.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    /// Number of frames.
    pub frames: usize,
    /// Length in seconds.
    pub seconds: f64,
    /// Frames per second.
    pub fps: f64,
    /// Fraction of time in speaking turns.
    pub speaking_fraction: f64,
    /// Fraction of time in listening turns.
    pub listening_fraction: f64,
    /// Fraction of time in thinking pauses.
    pub pause_fraction: f64,
    /// Fraction of time laughing.
    pub laughing_fraction: f64,
    /// Number of turn-process episodes.
    pub turns: usize,
    /// Mean speaking-turn duration, seconds.
    pub mean_speaking_turn_s: f64,
    /// Blinks per minute.
    pub blinks_per_min: f64,
    /// Syllables per second of phrase time (articulation rate).
    pub syllable_rate_hz: f64,
    /// Nods per minute.
    pub nods_per_min: f64,
    /// Emphasised syllables per minute.
    pub emphasis_per_min: f64,
    /// Brow raises per minute.
    pub brow_raises_per_min: f64,
    /// Smiles (including laughs) per minute.
    pub smiles_per_min: f64,
    /// Gaze shifts per minute.
    pub gaze_shifts_per_min: f64,
}

impl Summary {
    fn of(a: &ActorVideo) -> Summary {
        let secs = a.timeline.signals.len() as f64 / a.params.fps;
        let ev = a.events();
        let total = |k: EventKind| {
            ev.iter()
                .filter(|e| e.kind == k)
                .map(Event::duration)
                .sum::<f64>()
                + 0.0
        };
        let count = |k: EventKind| ev.iter().filter(|e| e.kind == k).count();
        let per_min = |k: EventKind| count(k) as f64 / secs * 60.0;
        let speaking = total(EventKind::Speaking);
        let n_speaking = count(EventKind::Speaking);
        let phrase_time = total(EventKind::Phrase);
        Summary {
            frames: a.timeline.signals.len(),
            seconds: secs,
            fps: a.params.fps,
            speaking_fraction: speaking / secs,
            listening_fraction: total(EventKind::Listening) / secs,
            pause_fraction: total(EventKind::Pause) / secs,
            laughing_fraction: total(EventKind::Laughing) / secs,
            turns: ev.iter().filter(|e| e.kind.is_turn()).count(),
            mean_speaking_turn_s: if n_speaking > 0 {
                speaking / n_speaking as f64
            } else {
                0.0
            },
            blinks_per_min: per_min(EventKind::Blink),
            syllable_rate_hz: if phrase_time > 0.0 {
                count(EventKind::Syllable) as f64 / phrase_time
            } else {
                0.0
            },
            nods_per_min: per_min(EventKind::Nod),
            emphasis_per_min: per_min(EventKind::Emphasis),
            brow_raises_per_min: per_min(EventKind::BrowRaise),
            smiles_per_min: per_min(EventKind::Smile),
            gaze_shifts_per_min: per_min(EventKind::GazeShift),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(seed: u64, seconds: f64) -> ActorVideo {
        ActorVideo::new(ActorParams {
            seed,
            seconds,
            fps: 25.0,
            width: 128,
            height: 128,
            ..ActorParams::default()
        })
    }

    #[test]
    fn frames_are_deterministic_and_in_range() {
        let a = small(5, 4.0);
        let b = small(5, 4.0);
        assert_eq!(a.len(), 100);
        assert_eq!(a.image(37).unwrap(), b.image(37).unwrap());
        assert_eq!(a.landmarks(37).unwrap(), b.landmarks(37).unwrap());
        assert!(a.image(100).is_err() && a.landmarks(100).is_err());
        let e = a.landmarks(100).unwrap_err().to_string();
        assert!(e.contains("out of range"), "{e}");
    }

    #[test]
    fn invalid_params_are_described() {
        let d = ActorParams::default();
        let p = ActorParams { fps: 0.0, ..d };
        assert!(p.validate().unwrap_err().contains("fps"));
        let p = ActorParams { width: 8, ..d };
        assert!(p.validate().unwrap_err().contains("size"));
        let p = ActorParams {
            seconds: f64::NAN,
            ..d
        };
        assert!(p.validate().unwrap_err().contains("seconds"));
    }
}
