//! Experiment files for the tests: the part before `[pool]`, and a small
//! bootstrapped-video experiment.

/// The timing and size of a test experiment; [`Head::toml`] writes its lines
/// (reference `jphmm` against the paper's four comparisons, one practice trial).
pub struct Head<'a> {
    /// The experiment's name.
    pub name: &'a str,
    /// Seconds per stimulus.
    pub stimulus_seconds: f64,
    /// Seconds to respond.
    pub response_seconds: f64,
    /// Seconds of the neutral face between stimuli.
    pub neutral_seconds: f64,
    /// Seconds of each break.
    pub break_seconds: f64,
    /// The blocks' trial counts, as a TOML array, e.g. `"[2, 3]"`.
    pub blocks: &'a str,
    /// Seconds of rest.
    pub rest_seconds: f64,
    /// Planned subjects.
    pub subjects: usize,
}

impl Head<'_> {
    /// The experiment file's top-level lines.
    pub fn toml(&self) -> String {
        format!(
            r#"name = "{}"
fps = 25.0
stimulus_seconds = {:?}
response_seconds = {:?}
neutral_seconds = {:?}
reference = "jphmm"
comparisons = ["original", "appearance_hmm", "pathlet_hmm", "smoothed_pathlet_hmm"]
practice_trials = 1
break_seconds = {:?}
blocks = {}
rest_seconds = {:?}
subjects = {}
instructions = "Choose the more realistic face."
"#,
            self.name,
            self.stimulus_seconds,
            self.response_seconds,
            self.neutral_seconds,
            self.break_seconds,
            self.blocks,
            self.rest_seconds,
            self.subjects
        )
    }
}

/// Writes `DIR/NAME.toml`: a small experiment bootstrapped from video, whose
/// `[source]` holds `source` (the `video` and `annotations` lines, plus any
/// extra keys), with the demo's test sizes.
pub fn video_bootstrap(dir: &std::path::Path, name: &str, source: &str) -> std::path::PathBuf {
    let head = Head {
        name,
        stimulus_seconds: 2.0,
        response_seconds: 3.0,
        neutral_seconds: 0.5,
        break_seconds: 10.0,
        blocks: "[2, 2]",
        rest_seconds: 5.0,
        subjects: 1,
    }
    .toml();
    let text = format!(
        r#"{head}
[pool]
size = 3
seed = 42
allow_repeats = true

[source]
{source}
worst = 4
max_rounds = 2
accept = 0.0

[aam]
frames = 8
variance = 0.98

[models]
jphmm_states = 3
appearance_hmm_states = 4
pathlet_hmm_states = 3
pathlet_length = 10
pathlet_variance = 0.99
pathlet_max_dims = 6
holdout = 0.2
seed = 7
"#
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}
