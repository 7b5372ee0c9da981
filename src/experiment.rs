//! Experiment protocol files (`experiments/*.toml`): everything about an
//! experiment — the protocol of the paper's section 6.3, the data source and
//! the model options — lives in one TOML file, so that nothing about an
//! experiment is hard-coded.
//!
//! Section 6.3 of the paper: "For each comparison both sequences were played
//! simultaneously for 10 seconds. The subject then had 5 seconds to choose the
//! most realistic sequence […] 3 practice comparisons, 2 minute break for
//! questions, first batch of 20 recorded comparisons, 2 minute rest, second batch
//! of 20 recorded comparisons. A pool of 46 examples of each type of sequence was
//! used". `experiments/bmvc2003.toml` holds exactly that protocol;
//! `experiments/quick.toml` is a short version for tests and quick looks.
//! Every key is documented in `experiments/README.md`.
//!
//! ```toml
//! name = "bmvc2003"
//! fps = 25.0
//! stimulus_seconds = 10.0
//! response_seconds = 5.0
//! neutral_seconds = 1.0
//! reference = "jphmm"
//! comparisons = ["original", "appearance_hmm", "pathlet_hmm", "smoothed_pathlet_hmm"]
//! practice_trials = 3
//! break_seconds = 120.0
//! blocks = [20, 20]
//! rest_seconds = 120.0
//! subjects = 20
//! instructions = "…"
//!
//! [pool]
//! size = 46
//! seed = 2003
//!
//! [source]
//! actor_seed = 1
//! actor_seconds = 3600.0
//!
//! [aam]
//! frames = 400
//! variance = 0.98
//!
//! [models]
//! jphmm_states = 80
//! appearance_hmm_states = 300
//! pathlet_hmm_states = 200
//! pathlet_length = 10
//! pathlet_variance = 0.99
//! holdout = 0.1
//! seed = 7
//! ```
//!
//! Unknown keys are errors naming the key and its line (serde
//! `deny_unknown_fields`, and for `[models]`, whose groups serde flattens,
//! a check against [`TrainOptions::keys`]); impossible values (negative times, a pool smaller
//! than a session needs when repeats are disallowed, unknown model names, …)
//! are errors naming the key. The experiment's identity is the SHA-256 of the
//! file's bytes ([`Experiment::hash`]); a stimulus pool records it, and a
//! session refuses a pool built for a different file.

use crate::error::{Error, Result};
use crate::models::{ModelName, TrainOptions};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

fn default_neutral() -> f64 {
    1.0
}
fn default_break_message() -> String {
    "Break for questions".to_string()
}

/// A parsed and validated experiment file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Experiment name: letters, digits, `_` and `-`; names the pool directory
    /// `stimuli/<name>/` and the results directory `results/<name>/`.
    pub name: String,
    /// Free-text description (optional).
    #[serde(default)]
    pub description: String,
    /// Frame rate of every stimulus and of playback, frames per second (paper: 25).
    pub fps: f64,
    /// Duration of each stimulus, seconds (paper: 10).
    pub stimulus_seconds: f64,
    /// Time the subject has to respond after playback ends, seconds (paper: 5).
    pub response_seconds: f64,
    /// Neutral (blank) interval before each trial's playback, seconds (default 1).
    #[serde(default = "default_neutral")]
    pub neutral_seconds: f64,
    /// The reference model shown in every trial; must be `jphmm` (the results
    /// schema records `jphmm_side`).
    pub reference: ModelName,
    /// The comparison types, drawn with equal probability for each trial.
    pub comparisons: Vec<ModelName>,
    /// Number of practice comparisons (recorded as `practice`, excluded from analysis; paper: 3).
    pub practice_trials: u32,
    /// Break after the practice trials, seconds (paper: 120, "for questions").
    pub break_seconds: f64,
    /// Text shown during the break after practice (default "Break for questions").
    #[serde(default = "default_break_message")]
    pub break_message: String,
    /// Number of recorded trials in each block (paper: `[20, 20]`).
    pub blocks: Vec<u32>,
    /// Rest between blocks, seconds (paper: 120).
    pub rest_seconds: f64,
    /// Number of subjects planned (paper: 20).
    pub subjects: u32,
    /// The written instructions shown to the subject before the practice trials.
    pub instructions: String,
    /// The stimulus pool.
    pub pool: PoolOptions,
    /// Where the training behaviour comes from.
    pub source: SourceOptions,
    /// Active Appearance Model options.
    pub aam: AamOptions,
    /// Model training options (`[models]`: each key is the [`TrainOptions`]
    /// field of the same name, and the `jphmm train` flag of the same
    /// spelling; a key left out has the flag's default; every model is
    /// trained).
    pub models: TrainOptions,
    /// Options of online sessions (`jphmm serve`); absent: the defaults of [`OnlineOptions`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub online: Option<OnlineOptions>,
    /// Path the experiment was read from (not a key of the file).
    #[serde(skip)]
    pub path: PathBuf,
    /// SHA-256 of the file's bytes (not a key of the file).
    #[serde(skip)]
    pub hash: String,
}

/// `[pool]`: the stimulus pool of each type.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoolOptions {
    /// Stimuli per type (paper: 46).
    pub size: u32,
    /// Seed from which every stimulus's own seed is derived.
    pub seed: u64,
    /// Whether a session may show a stimulus twice once its type's pool is
    /// exhausted (default false: then `size` must cover a whole session).
    #[serde(default)]
    pub allow_repeats: bool,
}

/// `[source]`: the training data — the synthetic actor, or a video directory.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SourceOptions {
    /// Seed of the synthetic actor (used when `video` is absent).
    #[serde(default)]
    pub actor_seed: Option<u64>,
    /// Length of the synthetic actor's video, seconds (paper: about an hour).
    #[serde(default)]
    pub actor_seconds: Option<f64>,
    /// The synthetic actor's tracker noise (`"model_based"`, the default, or
    /// `"generic"`; see [`crate::actor::TrackerNoise`]); only with the actor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracker_noise: Option<crate::actor::TrackerNoise>,
    /// A video directory (actor dir or image sequence with landmarks) or
    /// video file instead of the synthetic actor, or a list of them: clips
    /// of one person, one after another, each its own segment of the track;
    /// relative paths are relative to the experiment file.
    #[serde(default)]
    pub video: Option<PathList>,
    /// An annotation directory (1-based `.pts` named by 0-based frame number)
    /// for `video` (a list of them, one per clip, with a list of videos): the
    /// AAM is then bootstrapped from these frames
    /// ([`crate::aam::bootstrap`]) instead of built from landmarks of every
    /// frame; relative to the experiment file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub annotations: Option<PathList>,
    /// Bootstrap: frames marked up per round (default 10, the paper's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst: Option<u32>,
    /// Bootstrap: rounds at most (default 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_rounds: Option<u32>,
    /// Bootstrap: stop when the worst frame's matching error is below this (default 0.03).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accept: Option<f64>,
    /// Bootstrap: ground-truth landmarks (a landmark CSV or annotation
    /// directory) that mark up the worst frames instead of a person (a list,
    /// one per clip, with a list of videos); relative to the experiment file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<PathList>,
}

/// One path, or a list of paths (one per clip): the `video`,
/// `annotations` and `oracle` keys of `[source]`. One path is written (and
/// serialised, so stage keys are those of a plain path) as a string, several
/// as a list.
#[derive(Debug, Clone, PartialEq)]
pub struct PathList(Vec<PathBuf>);

impl PathList {
    /// The list of `paths`; `None` when it is empty.
    pub fn new(paths: Vec<PathBuf>) -> Option<PathList> {
        (!paths.is_empty()).then_some(PathList(paths))
    }
    /// One path.
    pub fn one(path: impl Into<PathBuf>) -> PathList {
        PathList(vec![path.into()])
    }
    /// The paths, one per clip.
    pub fn paths(&self) -> &[PathBuf] {
        &self.0
    }
    /// Number of paths (at least 1).
    pub fn len(&self) -> usize {
        self.0.len()
    }
    /// Always false: a list holds at least one path.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// The path when there is exactly one.
    pub fn single(&self) -> Option<&Path> {
        match self.0.as_slice() {
            [p] => Some(p),
            _ => None,
        }
    }
    /// The first path.
    pub fn first(&self) -> &Path {
        &self.0[0]
    }
    /// Every path resolved against `base` (absolute paths are kept).
    pub fn resolved(&self, base: &Path) -> PathList {
        PathList(
            self.0
                .iter()
                .map(|p| {
                    if p.is_absolute() {
                        p.clone()
                    } else {
                        base.join(p)
                    }
                })
                .collect(),
        )
    }
}

impl Serialize for PathList {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self.single() {
            Some(p) => p.serialize(s),
            None => self.0.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for PathList {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = PathList;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a path or a non-empty list of paths")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<PathList, E> {
                Ok(PathList::one(v))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<PathList, A::Error> {
                let mut v = Vec::new();
                while let Some(p) = seq.next_element::<String>()? {
                    v.push(PathBuf::from(p));
                }
                PathList::new(v).ok_or_else(|| {
                    serde::de::Error::invalid_length(0, &"a non-empty list of paths")
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// The bootstrap of a `[source]` that names a video with annotations, its
/// paths resolved against the experiment file's directory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BootstrapSource {
    /// The video (a file, or an image-sequence directory), or one per clip.
    pub video: PathList,
    /// The annotation directory, or one per clip.
    pub annotations: PathList,
    /// Frames marked up per round.
    pub worst: u32,
    /// Rounds at most.
    pub max_rounds: u32,
    /// Acceptable worst-frame matching error.
    pub accept: f64,
    /// Ground-truth landmarks marking up the worst frames, if any (one per clip).
    pub oracle: Option<PathList>,
}

impl BootstrapSource {
    /// The options of [`crate::aam::bootstrap::run`]: these settings, the
    /// AAM's `variance`, and the defaults for the rest.
    pub fn options(&self, variance: f64) -> crate::aam::bootstrap::BootstrapOptions {
        crate::aam::bootstrap::BootstrapOptions {
            worst: self.worst as usize,
            max_rounds: self.max_rounds as usize,
            accept: self.accept,
            variance,
            ..Default::default()
        }
    }
}

/// `[aam]`: the Active Appearance Model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AamOptions {
    /// Number of frames (sampled evenly over the video) the AAM is built from.
    pub frames: u32,
    /// Fraction of the total model variance retained (paper: 0.98, 53 dimensions).
    pub variance: f64,
}

impl AamOptions {
    /// The options of [`crate::aam::Aam::build`]: these two, and the
    /// defaults for the rest.
    pub fn build_options(&self) -> crate::aam::BuildOptions {
        crate::aam::BuildOptions {
            frames: self.frames as usize,
            variance: self.variance,
            ..Default::default()
        }
    }
}

/// `[online]`: what an online session (`jphmm serve`) adds to the protocol.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct OnlineOptions {
    /// Consent text shown before the instructions; the participant must agree
    /// to continue (empty: no consent page).
    #[serde(default)]
    pub consent: String,
    /// Where the closing page sends the participant (e.g. Prolific's
    /// `https://app.prolific.com/submissions/complete?cc=CODE`); `http(s)://` only.
    #[serde(default)]
    pub completion_url: Option<String>,
    /// Completion code shown on the closing page.
    #[serde(default)]
    pub completion_code: Option<String>,
    /// Smallest usable browser window width, CSS pixels (default: what both
    /// stimuli side by side need).
    #[serde(default)]
    pub min_window_width: Option<u32>,
    /// Smallest usable browser window height, CSS pixels (default: what the
    /// stimuli need).
    #[serde(default)]
    pub min_window_height: Option<u32>,
}

impl OnlineOptions {
    /// Checks the values; errors name the key.
    fn validate(&self, e: &Experiment) -> Result<()> {
        if let Some(u) = &self.completion_url {
            let ok = (u.starts_with("https://") || u.starts_with("http://"))
                && !u.chars().any(|c| {
                    c.is_control() || c.is_whitespace() || c == '"' || c == '<' || c == '>'
                });
            if !ok {
                return Err(e.bad(
                    "online.completion_url",
                    format!("{u:?} must be an http:// or https:// URL without spaces, quotes or angle brackets"),
                ));
            }
        }
        if let Some(c) = &self.completion_code {
            if c.trim().is_empty() || c.chars().any(char::is_control) {
                return Err(e.bad(
                    "online.completion_code",
                    format!("{c:?} must be non-empty printable text"),
                ));
            }
        }
        for (key, v) in [
            ("online.min_window_width", self.min_window_width),
            ("online.min_window_height", self.min_window_height),
        ] {
            if v.is_some_and(|v| !(100..=10_000).contains(&v)) {
                return Err(e.bad(
                    key,
                    format!("{} must be between 100 and 10000 pixels", v.unwrap_or(0)),
                ));
            }
        }
        Ok(())
    }
}

/// Where an experiment's training data comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum DataSource {
    /// The embedded synthetic actor.
    Actor {
        /// Actor seed.
        seed: u64,
        /// Video length, seconds.
        seconds: f64,
    },
    /// A video directory or file (absolute, or relative to the current
    /// directory), or several: clips of one person, one after another.
    Video(PathList),
}

impl Experiment {
    /// Reads and validates an experiment file.
    pub fn load(path: &Path) -> Result<Experiment> {
        let text = crate::io::read_to_string(path)?;
        Experiment::from_toml_str(&text, path)
    }

    /// Parses and validates experiment TOML; `path` is recorded and used in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Experiment> {
        let table: toml::Table = toml::from_str(text).map_err(|e| toml_error(&e, text, path))?;
        check_keys(&table, text, path)?;
        let mut e: Experiment = toml::from_str(text).map_err(|e| toml_error(&e, text, path))?;
        e.path = path.to_path_buf();
        e.hash = crate::io::sha256_hex(text.as_bytes());
        e.validate()?;
        Ok(e)
    }

    fn bad(&self, key: &str, msg: impl std::fmt::Display) -> Error {
        Error::parse(&self.path, format!("key `{key}`: {msg}"))
    }

    /// Checks every value, one concern at a time; errors name the key.
    pub fn validate(&self) -> Result<()> {
        self.check_protocol()?;
        self.check_models_compared()?;
        self.check_pool()?;
        self.check_source()?;
        self.check_aam()?;
        self.models
            .check()
            .map_err(|e| Error::parse(&self.path, e.to_string()))?;
        if let Some(o) = &self.online {
            o.validate(self)?;
        }
        Ok(())
    }

    fn positive(&self, key: &str, v: f64) -> Result<()> {
        if !(v.is_finite() && v > 0.0) {
            return Err(self.bad(key, format!("{v} must be a positive number")));
        }
        Ok(())
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<()> {
        if !(v.is_finite() && v >= 0.0) {
            return Err(self.bad(key, format!("{v} must be zero or positive")));
        }
        Ok(())
    }

    /// The name, the times, the blocks, the subjects and the instructions.
    fn check_protocol(&self) -> Result<()> {
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            || self.name.starts_with('-')
        {
            return Err(self.bad(
                "name",
                format!(
                    "{:?} must be non-empty letters, digits, `_` or `-`",
                    self.name
                ),
            ));
        }
        self.positive("fps", self.fps)?;
        if self.fps > 240.0 {
            return Err(self.bad(
                "fps",
                format!("{} is above 240 frames per second", self.fps),
            ));
        }
        self.positive("stimulus_seconds", self.stimulus_seconds)?;
        self.positive("response_seconds", self.response_seconds)?;
        self.non_negative("neutral_seconds", self.neutral_seconds)?;
        self.non_negative("break_seconds", self.break_seconds)?;
        self.non_negative("rest_seconds", self.rest_seconds)?;
        let frames = self.stimulus_seconds * self.fps;
        if (frames - frames.round()).abs() > 1e-6 {
            return Err(self.bad(
                "stimulus_seconds",
                format!(
                    "{} s at {} fps is {frames} frames, not a whole number",
                    self.stimulus_seconds, self.fps
                ),
            ));
        }
        if self.blocks.is_empty() {
            return Err(self.bad("blocks", "must list at least one block"));
        }
        if let Some(i) = self.blocks.iter().position(|&b| b == 0) {
            return Err(self.bad("blocks", format!("block {} has no trials", i + 1)));
        }
        if self.subjects == 0 {
            return Err(self.bad("subjects", "must be at least 1"));
        }
        if self.instructions.trim().is_empty() {
            return Err(self.bad("instructions", "the written instructions are empty"));
        }
        Ok(())
    }

    /// The reference and the comparisons (their names are checked by
    /// [`check_keys`] before the file is parsed).
    fn check_models_compared(&self) -> Result<()> {
        if self.reference != ModelName::REFERENCE {
            return Err(self.bad(
                "reference",
                format!(
                    "{:?}: the reference must be \"{}\" (results record the JPHMM's side, `jphmm_side`)",
                    self.reference.as_str(),
                    ModelName::REFERENCE
                ),
            ));
        }
        if self.comparisons.is_empty() {
            return Err(self.bad("comparisons", "must list at least one comparison type"));
        }
        for (i, c) in self.comparisons.iter().enumerate() {
            if *c == self.reference {
                return Err(self.bad(
                    "comparisons",
                    format!("{:?} is the reference model", c.as_str()),
                ));
            }
            if self.comparisons[..i].contains(c) {
                return Err(self.bad("comparisons", format!("{:?} is listed twice", c.as_str())));
            }
        }
        Ok(())
    }

    /// `[pool]`: a size, and enough stimuli for a session without repeats.
    fn check_pool(&self) -> Result<()> {
        if self.pool.size == 0 {
            return Err(self.bad("pool.size", "must be at least 1"));
        }
        let need = self.total_trials();
        if !self.pool.allow_repeats && (self.pool.size as u64) < need as u64 {
            return Err(self.bad(
                "pool.size",
                format!(
                    "{} stimuli per type cannot cover a session of {need} trials without repeats \
                     (every trial shows the reference, and any comparison type may be drawn for every trial); \
                     raise `pool.size` to {need} or set `pool.allow_repeats = true`",
                    self.pool.size
                ),
            ));
        }
        Ok(())
    }

    /// `[source]`: the actor or a video, and the bootstrap settings.
    fn check_source(&self) -> Result<()> {
        match (
            &self.source.video,
            self.source.actor_seed,
            self.source.actor_seconds,
        ) {
            (Some(_), None, None) => {}
            (Some(_), _, _) => {
                return Err(self.bad(
                    "source.video",
                    "give either `video` or `actor_seed`/`actor_seconds`, not both",
                ))
            }
            (None, None, _) => {
                return Err(self.bad("source.actor_seed", "missing (or give `source.video`)"))
            }
            (None, _, None) => {
                return Err(self.bad("source.actor_seconds", "missing (or give `source.video`)"))
            }
            (None, Some(_), Some(s)) => self.positive("source.actor_seconds", s)?,
        }
        let s = &self.source;
        if s.tracker_noise.is_some() && s.video.is_some() {
            return Err(self.bad(
                "source.tracker_noise",
                "applies to the synthetic actor only, not to `source.video`",
            ));
        }
        if s.annotations.is_some() && s.video.is_none() {
            return Err(self.bad("source.annotations", "needs `source.video`"));
        }
        if s.annotations.is_none() {
            for (key, set) in [
                ("source.worst", s.worst.is_some()),
                ("source.max_rounds", s.max_rounds.is_some()),
                ("source.accept", s.accept.is_some()),
                ("source.oracle", s.oracle.is_some()),
            ] {
                if set {
                    return Err(
                        self.bad(key, "is a bootstrap setting: it needs `source.annotations`")
                    );
                }
            }
        }
        if let Some(b) = self.bootstrap_source() {
            if let Err(e) = b.options(self.aam.variance).check() {
                return Err(self.bad(e.key.unwrap_or(e.flag), e.message));
            }
        }
        Ok(())
    }

    /// `[aam]`: frames and a variance fraction.
    fn check_aam(&self) -> Result<()> {
        if let Err(e) = self.aam.build_options().check() {
            return Err(self.bad(e.key.unwrap_or(e.flag), e.message));
        }
        Ok(())
    }

    /// Frames per stimulus: `stimulus_seconds × fps`.
    pub fn stimulus_frames(&self) -> usize {
        (self.stimulus_seconds * self.fps).round() as usize
    }

    /// Recorded (non-practice) trials per session: the sum of `blocks`.
    pub fn recorded_trials(&self) -> u32 {
        self.blocks.iter().sum()
    }

    /// All trials of a session, practice included.
    pub fn total_trials(&self) -> u32 {
        self.practice_trials + self.recorded_trials()
    }

    /// The training options of the `[models]` table, building the paper's
    /// models ([`ModelName::paper_models`]) and any other model the
    /// comparisons name (such as `video_texture`).
    pub fn train_options(&self) -> TrainOptions {
        let mut o = self.models.clone();
        o.only = ModelName::paper_models();
        for m in self.models_needed() {
            if !o.only.contains(&m) {
                o.only.push(m);
            }
        }
        o
    }

    /// Every model a pool for this experiment must contain: the reference, then the comparisons.
    pub(crate) fn models_needed(&self) -> Vec<ModelName> {
        std::iter::once(self.reference)
            .chain(self.comparisons.iter().copied())
            .collect()
    }

    /// The pool directory under a stimuli root: `<root>/<name>`.
    pub fn pool_dir(&self, stimuli_root: &Path) -> PathBuf {
        stimuli_root.join(&self.name)
    }

    /// The results directory under a results root: `<root>/<name>`.
    pub fn results_dir(&self, results_root: &Path) -> PathBuf {
        results_root.join(&self.name)
    }

    /// The bootstrap settings when `[source]` names a video with annotations
    /// (paths resolved against the experiment file's directory).
    pub fn bootstrap_source(&self) -> Option<BootstrapSource> {
        let s = &self.source;
        let base = self.path.parent().unwrap_or(Path::new(""));
        let resolve = |p: &PathList| p.resolved(base);
        let d = crate::aam::bootstrap::BootstrapOptions::default();
        Some(BootstrapSource {
            video: resolve(s.video.as_ref()?),
            annotations: resolve(s.annotations.as_ref()?),
            worst: s.worst.unwrap_or(d.worst as u32),
            max_rounds: s.max_rounds.unwrap_or(d.max_rounds as u32),
            accept: s.accept.unwrap_or(d.accept),
            oracle: s.oracle.as_ref().map(resolve),
        })
    }

    /// The synthetic actor's tracker noise (the default when the file does not say).
    pub fn tracker_noise(&self) -> crate::actor::TrackerNoise {
        self.source.tracker_noise.unwrap_or_default()
    }

    /// The data source, with a relative `video` path resolved against the
    /// experiment file's directory.
    pub fn data_source(&self) -> DataSource {
        match &self.source.video {
            Some(v) => DataSource::Video(v.resolved(self.path.parent().unwrap_or(Path::new("")))),
            None => DataSource::Actor {
                seed: self.source.actor_seed.unwrap_or_default(),
                seconds: self.source.actor_seconds.unwrap_or_default(),
            },
        }
    }
}

/// A TOML error as `file:line: message`.
fn toml_error(err: &toml::de::Error, text: &str, path: &Path) -> Error {
    let msg = err.message().trim().to_string();
    match err.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            Error::at_line(path, line, msg)
        }
        None => Error::parse(path, msg),
    }
}

/// The 1-based line on which `key` is set in table `section` (`None`: the
/// top level), if it is written as `key = …` there.
fn key_line(text: &str, section: Option<&str>, key: &str) -> Option<usize> {
    let mut current: Option<String> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[') {
            current = Some(h.trim_end_matches(']').trim().to_string());
            continue;
        }
        if current.as_deref() == section
            && t.strip_prefix(key)
                .is_some_and(|r| r.trim_start().starts_with('='))
        {
            return Some(i + 1);
        }
    }
    None
}

/// An error at the line of `key` in `section`, or at the file.
fn key_error(path: &Path, text: &str, section: Option<&str>, key: &str, msg: String) -> Error {
    match key_line(text, section, key) {
        Some(line) => Error::at_line(path, line, msg),
        None => Error::parse(path, msg),
    }
}

/// `[source]`'s `annotations` and `oracle` are lists of the length of a
/// `video` list (one per clip), or single paths with a single `video`.
/// Errors name the key and its line.
fn check_clip_lists(src: &toml::Table, text: &str, path: &Path) -> Result<()> {
    let clips = |v: &toml::Value| match v {
        toml::Value::Array(a) => Some(a.len()),
        _ => None,
    };
    let Some(video) = src.get("video") else {
        return Ok(());
    };
    let n = clips(video);
    if n == Some(0) {
        return Err(key_error(
            path,
            text,
            Some("source"),
            "video",
            "key `source.video`: the list names no clips".into(),
        ));
    }
    for key in ["annotations", "oracle"] {
        let Some(v) = src.get(key) else { continue };
        let msg = match (n, clips(v)) {
            (Some(n), Some(m)) if n != m => format!(
                "key `source.{key}`: lists {m} path(s), but `source.video` lists {n} clips; give one per clip"
            ),
            (Some(n), None) => format!(
                "key `source.{key}`: is one path, but `source.video` lists {n} clips; give a list of one per clip"
            ),
            (None, Some(m)) => format!(
                "key `source.{key}`: lists {m} paths, but `source.video` is one path; give one path, or list the clips in `video`"
            ),
            _ => continue,
        };
        return Err(key_error(path, text, Some("source"), key, msg));
    }
    Ok(())
}

/// The checks serde cannot make, before the file is parsed into an
/// [`Experiment`]: `[models]` has only the keys of [`TrainOptions::keys`]
/// (its groups are flattened, which `deny_unknown_fields` does not support)
/// and those of [`TrainOptions::REQUIRED_IN_EXPERIMENT`]; `reference` and
/// `comparisons` name models. Errors name the key and its line.
fn check_keys(table: &toml::Table, text: &str, path: &Path) -> Result<()> {
    if let Some(toml::Value::Table(m)) = table.get("models") {
        let keys = TrainOptions::keys();
        for k in m.keys() {
            if !keys.contains(k) {
                let expected: Vec<String> = keys.iter().map(|k| format!("`{k}`")).collect();
                return Err(key_error(
                    path,
                    text,
                    Some("models"),
                    k,
                    format!(
                        "unknown field `{k}` in [models], expected one of {}",
                        expected.join(", ")
                    ),
                ));
            }
        }
        for k in TrainOptions::REQUIRED_IN_EXPERIMENT {
            if !m.contains_key(k) {
                return Err(Error::parse(
                    path,
                    format!("missing field `{k}` in [models]"),
                ));
            }
        }
    }
    if let Some(toml::Value::Table(src)) = table.get("source") {
        check_clip_lists(src, text, path)?;
    }
    let name = |key: &str, v: &toml::Value| -> Result<()> {
        match v.as_str().map(ModelName::parse) {
            Some(Ok(_)) | None => Ok(()), // not a string: serde names the type
            Some(Err(_)) => Err(key_error(
                path,
                text,
                None,
                key,
                format!(
                    "key `{key}`: unknown model {v}; known: {}",
                    ModelName::names()
                ),
            )),
        }
    };
    if let Some(r) = table.get("reference") {
        name("reference", r)?;
    }
    if let Some(toml::Value::Array(cs)) = table.get("comparisons") {
        for c in cs {
            name("comparisons", c)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_options_reach_training() {
        let text = include_str!("../experiments/bmvc2003.toml");
        let exp = Experiment::from_toml_str(text, Path::new("bmvc2003.toml")).unwrap();
        let o = exp.models.clone();
        assert_eq!(
            (
                o.states.jphmm_states,
                o.states.appearance_hmm_states,
                o.states.pathlet_hmm_states
            ),
            (80, 300, 200)
        );
        assert_eq!(o.hmm.covariance_prior, 1.0);
        assert!(!o.jphmm.jphmm_prune_unsupported);
        assert_eq!(o.jphmm.jphmm_lookahead, 0);
        assert_eq!(o.only, ModelName::paper_models());
        let look = text.replacen("[models]\n", "[models]\njphmm_lookahead = 16\n", 1);
        let exp = Experiment::from_toml_str(&look, Path::new("x.toml")).unwrap();
        assert_eq!(exp.models.jphmm.jphmm_lookahead, 16);
        let paper = text.replacen(
            "jphmm_prune_unsupported = false",
            "jphmm_prune_unsupported = true",
            1,
        );
        let exp = Experiment::from_toml_str(&paper, Path::new("x.toml")).unwrap();
        assert!(exp.models.jphmm.jphmm_prune_unsupported);
    }

    fn repo_file(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("experiments")
            .join(name)
    }

    #[test]
    fn shipped_files_load() {
        let e = Experiment::load(&repo_file("bmvc2003.toml")).unwrap();
        assert_eq!(e.name, "bmvc2003");
        assert_eq!(
            (e.fps, e.stimulus_seconds, e.response_seconds),
            (25.0, 10.0, 5.0)
        );
        assert_eq!(e.pool.size, 46);
        assert_eq!(e.reference, ModelName::Jphmm);
        assert_eq!(
            e.comparisons,
            ModelName::paper_models()[1..].to_vec(),
            "the paper's comparisons"
        );
        assert_eq!(
            (e.practice_trials, e.break_seconds, e.rest_seconds),
            (3, 120.0, 120.0)
        );
        assert_eq!(e.blocks, [20, 20]);
        assert_eq!(e.subjects, 20);
        assert_eq!(e.total_trials(), 43);
        assert_eq!(e.stimulus_frames(), 250);
        assert_eq!(
            (
                e.models.states.jphmm_states,
                e.models.states.appearance_hmm_states,
                e.models.states.pathlet_hmm_states
            ),
            (80, 300, 200)
        );
        assert_eq!(
            (
                e.models.space.pathlet_length,
                e.models.space.pathlet_variance,
                e.models.holdout
            ),
            (10, 0.99, 0.1)
        );
        assert_eq!(e.aam.variance, 0.98);
        assert_eq!(
            e.data_source(),
            DataSource::Actor {
                seed: 1,
                seconds: 3600.0
            }
        );
        assert_eq!(e.hash.len(), 64);
        let q = Experiment::load(&repo_file("quick.toml")).unwrap();
        assert_eq!(q.name, "quick");
        assert_eq!(q.blocks, [4, 4]);
        assert_eq!(q.stimulus_seconds, 2.0);
        assert_eq!(q.practice_trials, 1);
    }

    fn base() -> String {
        std::fs::read_to_string(repo_file("quick.toml")).unwrap()
    }

    fn err(text: &str) -> String {
        Experiment::from_toml_str(text, Path::new("x.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bootstrap_sources_resolve_and_validate() {
        let video = "[source]\nvideo = \"talk.mkv\"\n";
        let with = |extra: &str| {
            let b = base();
            let i = b.find("[source]").unwrap();
            let j = b.find("[aam]").unwrap();
            format!("{}{video}{extra}\n{}", &b[..i], &b[j..])
        };
        let x = Experiment::from_toml_str(
            &with("annotations = \"talk.ann\"\nworst = 4\naccept = 0\noracle = \"/t.csv\""),
            Path::new("exp/x.toml"),
        )
        .unwrap();
        let b = x.bootstrap_source().unwrap();
        assert_eq!(b.video.single(), Some(Path::new("exp/talk.mkv")));
        assert_eq!(b.annotations.single(), Some(Path::new("exp/talk.ann")));
        assert_eq!((b.worst, b.max_rounds, b.accept), (4, 10, 0.0));
        assert_eq!(
            b.oracle.as_ref().and_then(PathList::single),
            Some(Path::new("/t.csv"))
        );
        let x = Experiment::from_toml_str(&with(""), Path::new("x.toml")).unwrap();
        assert_eq!(x.bootstrap_source(), None);
        let e = err(&with("worst = 3"));
        assert!(
            e.contains("`source.worst`") && e.contains("annotations"),
            "{e}"
        );
        let e = err(&with("annotations = \"a\"\nworst = 0"));
        assert!(e.contains("`source.worst`"), "{e}");
        let e = err(&with("annotations = \"a\"\nmax_rounds = 0"));
        assert!(e.contains("`source.max_rounds`"), "{e}");
        let e = err(&with("annotations = \"a\"\naccept = -1"));
        assert!(e.contains("`source.accept`"), "{e}");
        let e = err(&base().replacen("actor_seed = ", "annotations = \"a\"\nactor_seed = ", 1));
        assert!(e.contains("`source.annotations`"), "{e}");
    }

    /// `base()` with `[source]` replaced by `source`.
    fn with_source(source: &str) -> String {
        let b = base();
        let i = b.find("[source]").unwrap();
        let j = b.find("[aam]").unwrap();
        format!("{}[source]\n{source}\n{}", &b[..i], &b[j..])
    }

    #[test]
    fn source_paths_are_one_path_or_one_per_clip() {
        // A list: every path resolved against the experiment's directory.
        let x = Experiment::from_toml_str(
            &with_source(
                "video = [\"a.mp4\", \"/abs/b.mp4\"]\nannotations = [\"a.ann\", \"b.ann\"]\noracle = [\"a.csv\", \"b.csv\"]",
            ),
            Path::new("exp/x.toml"),
        )
        .unwrap();
        let b = x.bootstrap_source().unwrap();
        assert_eq!(
            b.video.paths(),
            [PathBuf::from("exp/a.mp4"), PathBuf::from("/abs/b.mp4")]
        );
        assert_eq!(
            b.annotations.paths(),
            [PathBuf::from("exp/a.ann"), PathBuf::from("exp/b.ann")]
        );
        assert_eq!(b.oracle.as_ref().unwrap().len(), 2);
        assert_eq!(b.video.single(), None);
        assert!(matches!(x.data_source(), DataSource::Video(v) if v.len() == 2));
        // serialised: one path as a string (as a plain path), several as a list
        assert_eq!(
            serde_json::to_string(&PathList::one("a/b.mp4")).unwrap(),
            serde_json::to_string(Path::new("a/b.mp4")).unwrap()
        );
        assert_eq!(
            serde_json::to_string(&b.annotations).unwrap(),
            r#"["exp/a.ann","exp/b.ann"]"#
        );
        // a list of one is one path
        let x = Experiment::from_toml_str(
            &with_source("video = [\"a.mp4\"]\nannotations = [\"a.ann\"]"),
            Path::new("x.toml"),
        )
        .unwrap();
        assert_eq!(
            x.bootstrap_source().unwrap().video.single(),
            Some(Path::new("a.mp4"))
        );
        // lengths that differ, a list against one path, and the reverse: the key and its line
        let line_of = |t: &str, key: &str| {
            t.lines()
                .position(|l| l.starts_with(key))
                .map(|i| format!("x.toml:{}:", i + 1))
                .unwrap()
        };
        for (src, key) in [
            (
                "video = [\"a.mp4\", \"b.mp4\"]\nannotations = [\"a.ann\"]",
                "annotations",
            ),
            (
                "video = [\"a.mp4\", \"b.mp4\"]\nannotations = \"a.ann\"",
                "annotations",
            ),
            (
                "video = \"a.mp4\"\nannotations = [\"a.ann\", \"b.ann\"]",
                "annotations",
            ),
            (
                "video = [\"a.mp4\", \"b.mp4\"]\nannotations = [\"a.ann\", \"b.ann\"]\noracle = [\"a.csv\", \"b.csv\", \"c.csv\"]",
                "oracle",
            ),
        ] {
            let t = with_source(src);
            let e = err(&t);
            assert!(
                e.starts_with(&line_of(&t, key))
                    && e.contains(&format!("`source.{key}`"))
                    && !e.contains('\n'),
                "{src}: {e}"
            );
        }
        // not a path, an empty list
        let t = with_source("video = 3");
        let e = err(&t);
        assert!(
            e.starts_with(&line_of(&t, "video")) && e.contains("path"),
            "{e}"
        );
        for src in ["video = []", "video = []\nannotations = \"a.ann\""] {
            let t = with_source(src);
            let e = err(&t);
            assert!(e.starts_with(&line_of(&t, "video")), "{e}");
        }
        let t = with_source("video = [\"a\", 2]");
        let e = err(&t);
        assert!(e.starts_with(&line_of(&t, "video")), "{e}");
    }

    #[test]
    fn unknown_keys_are_named_with_line() {
        let t = base().replacen("fps =", "fsp = 3\nfps =", 1);
        let e = err(&t);
        assert!(
            e.contains("unknown field `fsp`") && e.starts_with("x.toml:"),
            "{e}"
        );
        let t = base().replacen("[aam]", "[aam]\ncolour = true", 1);
        let e = err(&t);
        assert!(e.contains("unknown field `colour`"), "{e}");
    }

    #[test]
    fn impossible_values_name_the_key() {
        let replace = |from: &str, to: &str| {
            let b = base();
            assert!(b.contains(from), "{from}");
            err(&b.replacen(from, to, 1))
        };
        let e = replace("rest_seconds = ", "rest_seconds = -");
        assert!(
            e.contains("`rest_seconds`") && e.contains("zero or positive"),
            "{e}"
        );
        let e = replace("allow_repeats = true", "allow_repeats = false");
        assert!(e.contains("`pool.size`"), "{e}");
        let e = replace("blocks = [4, 4]", "blocks = [4, 0]");
        assert!(e.contains("`blocks`"), "{e}");
        let e = replace("reference = \"jphmm\"", "reference = \"jphm\"");
        assert!(e.contains("`reference`"), "{e}");
        let e = replace("reference = \"jphmm\"", "reference = \"pathlet_hmm\"");
        assert!(e.contains("`reference`") && e.contains("must be"), "{e}");
        let e = replace("\"original\",", "\"jphmm\",");
        assert!(e.contains("`comparisons`"), "{e}");
        let e = replace("variance = 0.98", "variance = 1.5");
        assert!(e.contains("`aam.variance`"), "{e}");
        let e = replace("name = \"quick\"", "name = \"../x\"");
        assert!(e.contains("`name`"), "{e}");
        let e = replace("stimulus_seconds = 2.0", "stimulus_seconds = 2.01");
        assert!(e.contains("`stimulus_seconds`"), "{e}");
        let e = replace("actor_seed = ", "video = \"v\"\nactor_seed = ");
        assert!(e.contains("`source.video`"), "{e}");
        let e = replace("[models]\n", "[models]\ncovariance_prior = -2\n");
        assert!(e.contains("`models.covariance_prior`"), "{e}");
        let ok = base().replacen("[models]\n", "[models]\ncovariance_prior = 0.5\n", 1);
        let x = Experiment::from_toml_str(&ok, Path::new("x.toml")).unwrap();
        assert_eq!(x.models.hmm.covariance_prior, 0.5);
        assert!(!x.models.jphmm.jphmm_prune_unsupported);
        let ok = base().replacen(
            "[models]\n",
            "[models]\njphmm_prune_unsupported = false\n",
            1,
        );
        let x = Experiment::from_toml_str(&ok, Path::new("x.toml")).unwrap();
        assert!(!x.models.jphmm.jphmm_prune_unsupported);
        // the pathlet time share, the JPHMM's evidence and the k-means restarts
        use crate::models::jphmm::Evidence;
        let o = Experiment::from_toml_str(&base(), Path::new("x.toml"))
            .unwrap()
            .models;
        assert_eq!(
            o.space.time_share(),
            Some(crate::pathlet::DEFAULT_TIME_SHARE)
        );
        assert_eq!(o.jphmm.jphmm_evidence, Evidence::Tolerant);
        assert_eq!(o.hmm.n_init, crate::hmm::DEFAULT_N_INIT);
        let ok = base().replacen(
            "[models]\n",
            "[models]\npathlet_time_share = 0\njphmm_evidence = \"density\"\nn_init = 2\n",
            1,
        );
        let o = Experiment::from_toml_str(&ok, Path::new("x.toml"))
            .unwrap()
            .models;
        assert_eq!(
            (o.space.time_share(), o.jphmm.jphmm_evidence, o.hmm.n_init),
            (None, Evidence::Density, 2),
            "0 is the paper's comparable variance"
        );
        for bad in ["pathlet_time_share = 1.0", "pathlet_time_share = -0.1"] {
            let e = replace("[models]\n", &format!("[models]\n{bad}\n"));
            assert!(e.contains("`models.pathlet_time_share`"), "{e}");
        }
        // the variance weighting: 0 spells none, out-of-range values are refused
        for (key, want) in [
            ("pathlet_variance_weight = 0.65", Some(0.65)),
            ("pathlet_variance_weight = 0", None),
        ] {
            let ok = base().replacen("[models]\n", &format!("[models]\n{key}\n"), 1);
            let o = Experiment::from_toml_str(&ok, Path::new("x.toml"))
                .unwrap()
                .models;
            assert_eq!(o.space.variance_weight(), want, "{key}");
        }
        for bad in [
            "pathlet_variance_weight = -0.5",
            "pathlet_variance_weight = 9.0",
            "pathlet_variance_weight = nan",
        ] {
            let e = replace("[models]\n", &format!("[models]\n{bad}\n"));
            assert!(e.contains("`models.pathlet_variance_weight`"), "{bad}: {e}");
        }
        let e = replace("[models]\n", "[models]\nn_init = 0\n");
        assert!(e.contains("`models.n_init`"), "{e}");
        let e = replace("[models]\n", "[models]\njphmm_evidence = \"typical\"\n");
        assert!(e.contains("jphmm_evidence") || e.contains("typical"), "{e}");
        let ok = format!(
            "{}\n[online]\nconsent = \"I agree.\"\ncompletion_code = \"C0DE\"\n",
            base()
        );
        let x = Experiment::from_toml_str(&ok, Path::new("x.toml")).unwrap();
        assert_eq!(x.online.unwrap().completion_code.as_deref(), Some("C0DE"));
        let e = err(&format!(
            "{}\n[online]\ncompletion_url = \"javascript:alert(1)\"\n",
            base()
        ));
        assert!(e.contains("`online.completion_url`"), "{e}");
        let e = err(&format!("{}\n[online]\nconsent_text = \"x\"\n", base()));
        assert!(e.contains("unknown field `consent_text`"), "{e}");
        // A missing required key is named too.
        let e = replace("response_seconds = 3.0\n", "");
        assert!(e.contains("response_seconds"), "{e}");
    }
}
