//! Experiment files for the tests: the part before `[pool]`.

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
