//! The parameters of the actor's behaviour generator, grouped by behaviour.
//!
//! [`BehaviourParams::default`] is the default actor. Times are in seconds,
//! rates in events per second, head angles in radians, head translations in
//! head units (about 7 cm), gaze in the signal units of
//! [`sig::GAZE_X`](super::sig::GAZE_X) and [`sig::GAZE_Y`](super::sig::GAZE_Y)
//! (-1 to 1), and every other facial signal in its 0-to-1 units. "Engagement"
//! `e` is the slow Ornstein–Uhlenbeck process of the module docs
//! (dimensionless, mean 0); a parameter named `*_engagement` is the gain of `e`
//! in the quantity it modulates.

use super::{sig, N_SIGNALS};

/// A closed interval `[lo, hi]` used to clamp a sampled value, or a half-open
/// interval `[lo, hi)` a value is drawn uniformly from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// Shorthand constructor of an [`Interval`].
const fn iv(lo: f64, hi: f64) -> Interval {
    Interval { lo, hi }
}

/// A log-normal duration clamped to an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogNormalDuration {
    /// Median, seconds.
    pub median_s: f64,
    /// Standard deviation of the log duration (dimensionless).
    pub sigma: f64,
    /// Clamp of the drawn duration, seconds.
    pub clamp_s: Interval,
}

/// A gamma-distributed duration clamped to an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GammaDuration {
    /// Shape (dimensionless).
    pub shape: f64,
    /// Scale, seconds (the mean is `shape · scale_s`).
    pub scale_s: f64,
    /// Clamp of the drawn duration, seconds.
    pub clamp_s: Interval,
}

/// A gamma-distributed interval without a clamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GammaInterval {
    /// Shape (dimensionless).
    pub shape: f64,
    /// Scale, seconds (the mean is `shape · scale_s`).
    pub scale_s: f64,
}

/// The second-order dynamics of one signal: `x'' = ω² (u − x) − 2 ζ ω x'`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// Natural frequency ω while the target is above the signal, s⁻¹.
    pub omega_rise: f64,
    /// Natural frequency ω while the target is at or below the signal, s⁻¹.
    pub omega_fall: f64,
    /// Damping ratio ζ (dimensionless; 1 is critical damping).
    pub zeta: f64,
}

/// An Ornstein–Uhlenbeck drift added to one signal's target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    /// The signal index (see [`sig`]).
    pub signal: usize,
    /// Time constant, seconds.
    pub tau_s: f64,
    /// Stationary standard deviation, in the signal's units.
    pub sd: f64,
}

/// A fixation drawn near the interlocutor: normal offsets with these standard
/// deviations, in gaze units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GazeJitter {
    /// Standard deviation of the horizontal gaze.
    pub sd_x: f64,
    /// Standard deviation of the vertical gaze.
    pub sd_y: f64,
}

/// An averted fixation: horizontal magnitude and vertical position drawn
/// uniformly (the horizontal side is a fair coin), in gaze units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GazeAversion {
    /// Magnitude of the horizontal gaze.
    pub x: Interval,
    /// Vertical gaze.
    pub y: Interval,
}

/// All parameters of [`simulate_with`](super::simulate_with).
#[derive(Debug, Clone, PartialEq)]
pub struct BehaviourParams {
    /// Longest integration step of the spring dynamics, seconds.
    pub max_step_s: f64,
    /// The slow engagement process.
    pub engagement: EngagementParams,
    /// The semi-Markov turn process.
    pub turns: TurnParams,
    /// Speaking turns: the phrase structure and the speaker's head and gaze.
    pub speaking: SpeakingParams,
    /// Syllables, vowels, consonants and pitch accents inside a phrase.
    pub speech: SpeechParams,
    /// Listening turns: back-channel nods, smiles and glances.
    pub listening: ListeningParams,
    /// Pauses (thinking): pressed lips, frown or raised brow, gaze aversion.
    pub pause: PauseParams,
    /// Laughing turns.
    pub laughing: LaughingParams,
    /// Smile episodes inside speaking and listening turns.
    pub smiles: SmileParams,
    /// The head following the gaze.
    pub gaze: GazeParams,
    /// The blink point process.
    pub blinks: BlinkParams,
    /// Slow Ornstein–Uhlenbeck drifts added to the targets.
    pub drifts: Vec<Drift>,
    /// Upper clamp of the lid target (a little over 1 squeezes the lids shut).
    pub lid_target_max: f64,
    /// The spring dynamics of each signal, indexed by [`sig`].
    pub springs: [Spring; N_SIGNALS],
}

/// The slow engagement process `e(t)`, an Ornstein–Uhlenbeck process sampled on
/// the frame grid.
#[derive(Debug, Clone, PartialEq)]
pub struct EngagementParams {
    /// Time constant, seconds.
    pub tau_s: f64,
    /// Stationary standard deviation (dimensionless).
    pub sd: f64,
}

/// The turn process: durations per turn state and the transition probabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct TurnParams {
    /// Probability that the actor starts speaking (else listening).
    pub p_first_speaking: f64,
    /// Speaking turn duration; its median is multiplied by `exp(speaking_engagement · e)`.
    pub speaking: LogNormalDuration,
    /// Gain of engagement in the log median speaking duration.
    pub speaking_engagement: f64,
    /// Listening turn duration.
    pub listening: GammaDuration,
    /// Pause duration.
    pub pause: GammaDuration,
    /// Laughing turn duration.
    pub laughing: LogNormalDuration,
    /// Probability of laughing next, from speaking or listening, before engagement.
    pub p_laugh: f64,
    /// Engagement gain of the laugh probability: `p_laugh · (1 + p_laugh_engagement · e)`.
    pub p_laugh_engagement: f64,
    /// Clamp of the engagement-modulated laugh probability.
    pub p_laugh_clamp: Interval,
    /// Probability of a pause after speaking (listening otherwise, after laughter).
    pub p_pause_after_speaking: f64,
    /// Probability of a pause after listening (speaking otherwise, after laughter).
    pub p_pause_after_listening: f64,
    /// Probability of speaking after a pause (listening otherwise).
    pub p_speaking_after_pause: f64,
    /// Probability of speaking after laughing (listening otherwise).
    pub p_speaking_after_laughing: f64,
}

/// Speaking turns.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeakingParams {
    /// Brow raise level throughout the turn.
    pub brow_raise: f64,
    /// Smile level throughout the turn, at zero engagement (floored at 0).
    pub smile: f64,
    /// Engagement gain of the smile level.
    pub smile_engagement: f64,
    /// Mean syllable rate of a turn, syllables per second.
    pub rate_hz: f64,
    /// Standard deviation of a turn's syllable rate between turns, syllables per second.
    pub rate_sd_hz: f64,
    /// Engagement gain of the syllable rate, syllables per second.
    pub rate_engagement_hz: f64,
    /// Clamp of a turn's syllable rate, syllables per second.
    pub rate_clamp_hz: Interval,
    /// Mean loudness (a gain on articulation amplitudes, dimensionless).
    pub loudness: f64,
    /// Standard deviation of a turn's loudness.
    pub loudness_sd: f64,
    /// Engagement gain of the loudness.
    pub loudness_engagement: f64,
    /// Clamp of a turn's loudness.
    pub loudness_clamp: Interval,
    /// Probability of a smile episode during the turn.
    pub p_smile: f64,
    /// The smile starts uniformly in this leading fraction of the turn.
    pub smile_window: f64,
    /// Amplitude scale of that smile episode.
    pub smile_scale: f64,
    /// Delay of the first phrase after the turn start, seconds.
    pub first_phrase_delay_s: f64,
    /// Uniform jitter added to that delay, seconds (drawn from `[0, this)`).
    pub first_phrase_jitter_s: f64,
    /// No phrase starts later than this before the turn's end, seconds.
    pub last_phrase_margin_s: f64,
    /// Phrase length (cut at the turn's end).
    pub phrase: LogNormalDuration,
    /// Gap between phrases.
    pub phrase_gap: GammaInterval,
    /// Standard deviation of the head yaw held through a phrase, radians.
    pub phrase_yaw_sd_rad: f64,
    /// Pitch ramp over a phrase, start value (negative lifts the head), radians.
    pub phrase_pitch_start_rad: f64,
    /// Pitch ramp over a phrase, end value, radians.
    pub phrase_pitch_end_rad: f64,
    /// Probability of averting the gaze at a phrase onset.
    pub p_avert: f64,
    /// The averted fixation.
    pub avert: GazeAversion,
    /// Median time until the gaze returns (log-normal, cut at the phrase end), seconds.
    pub avert_return_median_s: f64,
    /// Standard deviation of the log of that time.
    pub avert_return_sigma: f64,
    /// The returning fixation near the interlocutor.
    pub avert_back: GazeJitter,
    /// The phrase-onset fixation when the gaze is not averted.
    pub onset_fixation: GazeJitter,
}

/// Syllables and accents of one intonational phrase.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeechParams {
    /// Standard deviation of the log syllable duration (the median is the
    /// inverse of the turn's syllable rate).
    pub syllable_sigma: f64,
    /// Clamp of a syllable's duration, seconds.
    pub syllable_clamp_s: Interval,
    /// A final syllable is kept if this fraction of it fits before the phrase end.
    pub last_syllable_fit: f64,
    /// Probability of a nuclear accent in the phrase.
    pub p_nuclear_accent: f64,
    /// Probability, per step, that the nuclear accent moves one syllable further from the end.
    pub p_accent_shift: f64,
    /// Phrases longer than this many syllables may carry an early accent.
    pub early_accent_min_syllables: usize,
    /// Probability of an early accent.
    pub p_early_accent: f64,
    /// The early accent falls uniformly on one of the first this-many syllables.
    pub early_accent_span: usize,
    /// Declination: amplitude gain of the first syllable.
    pub declination_start: f64,
    /// Declination: the gain falls by this much over the phrase.
    pub declination_drop: f64,
    /// Amplitude gain of an accented syllable.
    pub stress: f64,
    /// Per-syllable amplitude jitter (uniform gain).
    pub amplitude_jitter: Interval,
    /// End of the onset consonant, as a fraction of the syllable.
    pub onset_fraction: f64,
    /// End of the vowel nucleus, as a fraction of the syllable.
    pub nucleus_fraction: f64,
    /// The onset consonants, tried in order (see [`Consonant::cum_p`]).
    pub consonants: [Consonant; 2],
    /// Jaw opening (times the syllable amplitude) of any other onset.
    pub other_onset_jaw: f64,
    /// The vowels, tried in order (see [`Vowel::cum_p`]).
    pub vowels: [Vowel; 4],
    /// Upper clamp of a vowel's jaw opening.
    pub jaw_max: f64,
    /// Jaw opening (times the syllable amplitude) after the nucleus.
    pub coda_jaw: f64,
    /// Probability that an accent raises the brows.
    pub p_accent_brow: f64,
    /// Amplitude of an accent's brow raise.
    pub accent_brow: Interval,
    /// Duration of an accent's brow raise, seconds.
    pub accent_brow_s: Interval,
    /// Probability that an accent comes with a beat nod.
    pub p_accent_nod: f64,
    /// Depth of a beat nod, radians of pitch.
    pub accent_nod_rad: Interval,
    /// Duration of the beat nod's pitch target, seconds.
    pub accent_nod_s: f64,
    /// Duration of the beat nod event (the pitch back at rest), seconds.
    pub accent_nod_event_s: f64,
}

/// An onset consonant class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consonant {
    /// Cumulative probability: the class is chosen when the syllable's uniform
    /// draw is below this (and not below the previous class's).
    pub cum_p: f64,
    /// Lip press during the onset.
    pub press: f64,
    /// Jaw opening during the onset.
    pub jaw: f64,
}

/// A vowel class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vowel {
    /// Cumulative probability: the vowel is chosen when the syllable's uniform
    /// draw is below this (and not below the previous vowel's).
    pub cum_p: f64,
    /// Jaw opening (times the syllable amplitude, then clamped).
    pub jaw: Interval,
    /// Lip rounding.
    pub round: f64,
    /// Lip spreading.
    pub spread: f64,
}

/// Listening turns.
#[derive(Debug, Clone, PartialEq)]
pub struct ListeningParams {
    /// Pitch held through the turn (a slight downward tilt), radians.
    pub pitch_rad: f64,
    /// Standard deviation of the roll held through the turn, radians.
    pub roll_sd_rad: f64,
    /// Standard deviation of the yaw held through the turn, radians.
    pub yaw_sd_rad: f64,
    /// Smile level throughout the turn at zero engagement (floored at 0).
    pub smile: f64,
    /// Engagement gain of the smile level.
    pub smile_engagement: f64,
    /// Probability of a smile episode at zero engagement.
    pub p_smile: f64,
    /// Engagement gain of that probability.
    pub p_smile_engagement: f64,
    /// The smile starts uniformly in this leading fraction of the turn.
    pub smile_window: f64,
    /// Amplitude scale of that smile episode.
    pub smile_scale: f64,
    /// Delay of the first back-channel nod after the turn start.
    pub first_nod: GammaInterval,
    /// No nod starts later than this before the turn's end, seconds.
    pub last_nod_margin_s: f64,
    /// Nod cycles are `1 + ⌊u · this⌋` for a uniform `u`.
    pub nod_cycles_span: f64,
    /// Depth of the first nod cycle, radians of pitch.
    pub nod_depth_rad: Interval,
    /// Engagement gain of the nod depth.
    pub nod_depth_engagement: f64,
    /// Floor of the engagement factor of the nod depth.
    pub nod_depth_engagement_min: f64,
    /// Each further cycle's depth is this fraction of the previous one's.
    pub nod_decay: f64,
    /// Duration of a cycle's downward pitch target, seconds.
    pub nod_down_s: f64,
    /// Period of a nod cycle, seconds.
    pub nod_period_s: Interval,
    /// Gap between nods.
    pub nod_gap: GammaInterval,
    /// Delay of the first fixation on the interlocutor after the turn start, seconds.
    pub first_fixation_delay_s: f64,
    /// The first fixation.
    pub first_fixation: GazeJitter,
    /// Interval between fixations.
    pub fixation_gap: GammaInterval,
    /// No fixation starts later than this before the turn's end, seconds.
    pub last_fixation_margin_s: f64,
    /// Probability that a fixation is a glance away.
    pub p_glance: f64,
    /// The glance's fixation.
    pub glance: GazeAversion,
    /// Duration of a glance (cut at the turn's end), seconds.
    pub glance_s: Interval,
    /// The fixation after a glance.
    pub glance_back: GazeJitter,
    /// A fixation that is not a glance.
    pub fixation: GazeJitter,
}

/// Pauses.
#[derive(Debug, Clone, PartialEq)]
pub struct PauseParams {
    /// Lip press through the pause.
    pub press: f64,
    /// Jaw target through the pause (slightly closed).
    pub jaw: f64,
    /// Probability of a frown (a raised brow otherwise).
    pub p_frown: f64,
    /// Frown level.
    pub frown: Interval,
    /// Brow raise level.
    pub brow_raise: Interval,
    /// Delay of the brow raise and of the gaze aversion after the pause start, seconds.
    pub onset_delay_s: f64,
    /// Magnitude of the horizontal averted gaze.
    pub gaze_x: Interval,
    /// Probability of looking up (down otherwise).
    pub p_look_up: f64,
    /// Vertical gaze when looking up.
    pub gaze_up: Interval,
    /// Vertical gaze when looking down.
    pub gaze_down: Interval,
    /// Roll towards the averted side, radians.
    pub roll_rad: f64,
    /// Pitch per unit of vertical gaze (negative tips the head up with an upward gaze), radians.
    pub pitch_per_gaze_y_rad: f64,
}

/// Laughing turns.
#[derive(Debug, Clone, PartialEq)]
pub struct LaughingParams {
    /// Smile level.
    pub smile: Interval,
    /// Squint level.
    pub squint: Interval,
    /// Brow raise level.
    pub brow_raise: f64,
    /// Head tipped back by this pitch, radians.
    pub tip_back_rad: Interval,
    /// Vertical gaze offset.
    pub gaze_y: f64,
    /// Rate of the "ha" jaw openings, per second.
    pub ha_rate_hz: Interval,
    /// Jaw amplitude of the first "ha".
    pub ha_jaw: Interval,
    /// Delay of the first "ha" after the turn start, seconds.
    pub first_ha_delay_s: f64,
    /// No "ha" starts later than this before the turn's end, seconds.
    pub last_ha_margin_s: f64,
    /// The amplitude decays as `exp(−ha_decay · (t − t0)/(t1 − t0))` over the turn.
    pub ha_decay: f64,
    /// Jaw opening per "ha", as a fraction of its period.
    pub ha_open_fraction: f64,
    /// Pitch pulse per "ha", as a fraction of its period.
    pub ha_pitch_fraction: f64,
    /// Pitch pulse per "ha" (negative tips back), radians.
    pub ha_pitch_rad: f64,
}

/// Smile episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct SmileParams {
    /// Duration of an episode.
    pub duration: LogNormalDuration,
    /// Amplitude (before the caller's scale).
    pub amplitude: Interval,
}

/// The head following the gaze.
#[derive(Debug, Clone, PartialEq)]
pub struct GazeParams {
    /// Fraction of each gaze angle the head turns through.
    pub head_follow: f64,
    /// Horizontal gaze angle of gaze 1, radians.
    pub x_rad: f64,
    /// Vertical gaze angle of gaze 1, radians.
    pub y_rad: f64,
}

/// The blink point process,
/// `h(t) = h_state · (1 + boost e^{-(t - t_b)/boost_tau}) · r(t - t_last)`.
#[derive(Debug, Clone, PartialEq)]
pub struct BlinkParams {
    /// Time step of the hazard, seconds.
    pub step_s: f64,
    /// Base rate while speaking, blinks per second.
    pub rate_speaking_hz: f64,
    /// Base rate while listening, blinks per second.
    pub rate_listening_hz: f64,
    /// Base rate while pausing, blinks per second.
    pub rate_pause_hz: f64,
    /// Base rate while laughing, blinks per second.
    pub rate_laughing_hz: f64,
    /// Engagement gain of the rate: factor `1 − this · e`.
    pub rate_engagement: f64,
    /// Floor of that factor.
    pub rate_engagement_min: f64,
    /// Hazard boost right after a turn boundary (factor `1 + boost`).
    pub boost: f64,
    /// Decay time of the boost, seconds.
    pub boost_tau_s: f64,
    /// No blink within this long of the previous one, seconds.
    pub refractory_s: f64,
    /// The hazard then ramps back over this long, seconds.
    pub refractory_ramp_s: f64,
    /// Time of the "previous blink" at the start (long before it), seconds.
    pub initial_last_s: f64,
    /// Probability that a blink is double.
    pub p_double: f64,
    /// Interval between the two blinks of a double, seconds.
    pub double_gap_s: f64,
    /// Probability that a blink is partial.
    pub p_partial: f64,
    /// Lid closure of a partial blink.
    pub partial: Interval,
    /// Lid closure of a full blink.
    pub full: Interval,
    /// Time the lid target stays closed, seconds.
    pub close_s: Interval,
    /// Duration of the blink event (closing and reopening), seconds.
    pub event_s: f64,
}

impl Default for BehaviourParams {
    fn default() -> Self {
        let spring = |omega_rise, omega_fall, zeta| Spring {
            omega_rise,
            omega_fall,
            zeta,
        };
        let jitter = |sd_x, sd_y| GazeJitter { sd_x, sd_y };
        let drift = |signal, tau_s, sd| Drift { signal, tau_s, sd };
        BehaviourParams {
            max_step_s: 0.01,
            engagement: EngagementParams {
                tau_s: 120.0,
                sd: 0.6,
            },
            turns: TurnParams {
                p_first_speaking: 0.5,
                speaking: LogNormalDuration {
                    median_s: 6.5,
                    sigma: 0.55,
                    clamp_s: iv(1.5, 40.0),
                },
                speaking_engagement: 0.25,
                listening: GammaDuration {
                    shape: 2.2,
                    scale_s: 3.2,
                    clamp_s: iv(1.0, 40.0),
                },
                pause: GammaDuration {
                    shape: 3.0,
                    scale_s: 0.5,
                    clamp_s: iv(0.5, 5.0),
                },
                laughing: LogNormalDuration {
                    median_s: 1.8,
                    sigma: 0.35,
                    clamp_s: iv(0.8, 5.0),
                },
                p_laugh: 0.12,
                p_laugh_engagement: 0.7,
                p_laugh_clamp: iv(0.02, 0.3),
                p_pause_after_speaking: 0.28,
                p_pause_after_listening: 0.12,
                p_speaking_after_pause: 0.75,
                p_speaking_after_laughing: 0.45,
            },
            speaking: SpeakingParams {
                brow_raise: 0.06,
                smile: 0.04,
                smile_engagement: 0.08,
                rate_hz: 4.5,
                rate_sd_hz: 0.35,
                rate_engagement_hz: 0.3,
                rate_clamp_hz: iv(3.6, 5.6),
                loudness: 1.0,
                loudness_sd: 0.12,
                loudness_engagement: 0.08,
                loudness_clamp: iv(0.7, 1.3),
                p_smile: 0.2,
                smile_window: 0.7,
                smile_scale: 0.5,
                first_phrase_delay_s: 0.1,
                first_phrase_jitter_s: 0.15,
                last_phrase_margin_s: 0.4,
                phrase: LogNormalDuration {
                    median_s: 1.9,
                    sigma: 0.45,
                    clamp_s: iv(0.5, 5.0),
                },
                phrase_gap: GammaInterval {
                    shape: 4.0,
                    scale_s: 0.07,
                },
                phrase_yaw_sd_rad: 0.08,
                phrase_pitch_start_rad: -0.035,
                phrase_pitch_end_rad: 0.01,
                p_avert: 0.55,
                avert: GazeAversion {
                    x: iv(0.3, 0.8),
                    y: iv(-0.35, 0.4),
                },
                avert_return_median_s: 0.9,
                avert_return_sigma: 0.5,
                avert_back: jitter(0.1, 0.08),
                onset_fixation: jitter(0.12, 0.1),
            },
            speech: SpeechParams {
                syllable_sigma: 0.22,
                syllable_clamp_s: iv(0.11, 0.45),
                last_syllable_fit: 0.6,
                p_nuclear_accent: 0.85,
                p_accent_shift: 0.4,
                early_accent_min_syllables: 3,
                p_early_accent: 0.5,
                early_accent_span: 2,
                declination_start: 1.1,
                declination_drop: 0.25,
                stress: 1.35,
                amplitude_jitter: iv(0.75, 1.1),
                onset_fraction: 0.3,
                nucleus_fraction: 0.85,
                consonants: [
                    // Bilabial closure (p, b, m).
                    Consonant {
                        cum_p: 0.22,
                        press: 0.7,
                        jaw: 0.02,
                    },
                    // Labiodental (f, v): a partial closure.
                    Consonant {
                        cum_p: 0.32,
                        press: 0.35,
                        jaw: 0.08,
                    },
                ],
                other_onset_jaw: 0.12,
                vowels: [
                    // Open (a).
                    Vowel {
                        cum_p: 0.35,
                        jaw: iv(0.5, 0.72),
                        round: 0.0,
                        spread: 0.1,
                    },
                    // Mid (e).
                    Vowel {
                        cum_p: 0.6,
                        jaw: iv(0.3, 0.45),
                        round: 0.0,
                        spread: 0.3,
                    },
                    // Spread (i).
                    Vowel {
                        cum_p: 0.8,
                        jaw: iv(0.15, 0.3),
                        round: 0.0,
                        spread: 0.75,
                    },
                    // Rounded (o, u).
                    Vowel {
                        cum_p: 1.0,
                        jaw: iv(0.25, 0.45),
                        round: 0.8,
                        spread: 0.0,
                    },
                ],
                jaw_max: 0.85,
                coda_jaw: 0.15,
                p_accent_brow: 0.55,
                accent_brow: iv(0.5, 1.0),
                accent_brow_s: iv(0.3, 0.6),
                p_accent_nod: 0.6,
                accent_nod_rad: iv(0.045, 0.09),
                accent_nod_s: 0.18,
                accent_nod_event_s: 0.4,
            },
            listening: ListeningParams {
                pitch_rad: 0.03,
                roll_sd_rad: 0.06,
                yaw_sd_rad: 0.05,
                smile: 0.06,
                smile_engagement: 0.1,
                p_smile: 0.45,
                p_smile_engagement: 0.2,
                smile_window: 0.6,
                smile_scale: 1.0,
                first_nod: GammaInterval {
                    shape: 2.5,
                    scale_s: 0.8,
                },
                last_nod_margin_s: 0.5,
                nod_cycles_span: 2.6,
                nod_depth_rad: iv(0.05, 0.10),
                nod_depth_engagement: 0.2,
                nod_depth_engagement_min: 0.5,
                nod_decay: 0.75,
                nod_down_s: 0.2,
                nod_period_s: iv(0.33, 0.42),
                nod_gap: GammaInterval {
                    shape: 2.5,
                    scale_s: 1.6,
                },
                first_fixation_delay_s: 0.2,
                first_fixation: jitter(0.1, 0.06),
                fixation_gap: GammaInterval {
                    shape: 2.0,
                    scale_s: 2.5,
                },
                last_fixation_margin_s: 0.3,
                p_glance: 0.3,
                glance: GazeAversion {
                    x: iv(0.35, 0.8),
                    y: iv(-0.4, 0.3),
                },
                glance_s: iv(0.5, 1.5),
                glance_back: jitter(0.1, 0.06),
                fixation: jitter(0.15, 0.1),
            },
            pause: PauseParams {
                press: 0.35,
                jaw: -0.02,
                p_frown: 0.6,
                frown: iv(0.3, 0.7),
                brow_raise: iv(0.3, 0.6),
                onset_delay_s: 0.15,
                gaze_x: iv(0.4, 0.9),
                p_look_up: 0.6,
                gaze_up: iv(0.3, 0.8),
                gaze_down: iv(-0.7, -0.3),
                roll_rad: 0.05,
                pitch_per_gaze_y_rad: -0.08,
            },
            laughing: LaughingParams {
                smile: iv(0.8, 1.0),
                squint: iv(0.5, 0.8),
                brow_raise: 0.25,
                tip_back_rad: iv(0.06, 0.12),
                gaze_y: -0.15,
                ha_rate_hz: iv(4.2, 5.2),
                ha_jaw: iv(0.4, 0.65),
                first_ha_delay_s: 0.1,
                last_ha_margin_s: 0.1,
                ha_decay: 1.2,
                ha_open_fraction: 0.55,
                ha_pitch_fraction: 0.5,
                ha_pitch_rad: -0.02,
            },
            smiles: SmileParams {
                duration: LogNormalDuration {
                    median_s: 3.0,
                    sigma: 0.4,
                    clamp_s: iv(1.0, 10.0),
                },
                amplitude: iv(0.35, 0.7),
            },
            gaze: GazeParams {
                head_follow: 0.25,
                x_rad: 0.45,
                y_rad: 0.3,
            },
            blinks: BlinkParams {
                step_s: 0.01,
                rate_speaking_hz: 0.30,
                rate_listening_hz: 0.22,
                rate_pause_hz: 0.34,
                rate_laughing_hz: 0.36,
                rate_engagement: 0.15,
                rate_engagement_min: 0.5,
                boost: 3.0,
                boost_tau_s: 0.5,
                refractory_s: 0.35,
                refractory_ramp_s: 0.65,
                initial_last_s: -10.0,
                p_double: 0.07,
                double_gap_s: 0.32,
                p_partial: 0.1,
                partial: iv(0.55, 0.8),
                full: iv(0.95, 1.05),
                close_s: iv(0.07, 0.1),
                event_s: 0.3,
            },
            drifts: vec![
                drift(sig::YAW, 2.5, 0.05),
                drift(sig::PITCH, 1.5, 0.02),
                drift(sig::ROLL, 3.0, 0.03),
                drift(sig::TX, 6.0, 0.05),
                drift(sig::TY, 6.0, 0.03),
                drift(sig::SCALE, 20.0, 0.03),
                drift(sig::BROW_RAISE, 1.0, 0.03),
                drift(sig::SMILE, 5.0, 0.03),
                drift(sig::GAZE_X, 0.8, 0.02),
            ],
            lid_target_max: 1.05,
            springs: [
                spring(30.0, 30.0, 0.75), // jaw
                spring(30.0, 30.0, 0.85), // round
                spring(30.0, 30.0, 0.85), // spread
                spring(36.0, 36.0, 0.85), // press
                spring(2.6, 1.7, 1.0),    // smile: slow onset and offset
                spring(15.0, 7.0, 0.9),   // brow raise
                spring(5.0, 4.0, 1.0),    // frown
                spring(70.0, 26.0, 0.9),  // lid: fast close, slower open
                spring(6.0, 5.0, 1.0),    // squint
                spring(45.0, 45.0, 0.85), // gaze x (saccades)
                spring(45.0, 45.0, 0.85), // gaze y
                spring(5.0, 5.0, 0.9),    // yaw
                spring(13.0, 13.0, 0.65), // pitch: quick nods with a little overshoot
                spring(4.0, 4.0, 1.0),    // roll
                spring(2.0, 2.0, 1.0),    // tx
                spring(2.0, 2.0, 1.0),    // ty
                spring(1.0, 1.0, 1.0),    // log scale
            ],
        }
    }
}
