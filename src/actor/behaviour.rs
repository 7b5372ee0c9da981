//! The actor's behaviour: a conversational turn process, the discrete events it
//! drives, and the continuous facial signals that follow them.
//!
//! The generator is deliberately *not* any model the project fits (it is not an
//! HMM over pathlets, nor any Gaussian HMM): it is a hierarchy of point and
//! renewal processes on two time scales, rendered into smooth signals by
//! second-order dynamics.
//!
//! * **Long scale (seconds to minutes).** A semi-Markov turn process over
//!   `speaking`, `listening`, `pause` (thinking) and `laughing` episodes with
//!   non-exponential durations (log-normal speaking and laughing turns, gamma
//!   listening turns and pauses), modulated by a slow Ornstein–Uhlenbeck
//!   "engagement" process (time constant two minutes) that lengthens turns,
//!   speeds up speech and makes laughter and smiles more likely.
//! * **Short scale (tenths of a second).** Inside speaking turns, intonational
//!   phrases (log-normal lengths, gamma gaps) made of syllables at 3–6 Hz, each
//!   an onset consonant (bilabial closure, or a partial one) and a vowel with
//!   its own mouth shape (open, mid, spread, rounded); pitch accents on one or
//!   two syllables per phrase, with larger jaw opening, brow raises and beat
//!   nods. While listening: back-channel nods (one to three cycles), smiles
//!   with slow onset and offset, slow head sway. While pausing: gaze aversion,
//!   pressed lips, a frown or a raised brow. While laughing: a broad smile,
//!   squinting, rhythmic "ha" jaw openings, the head tipped back.
//! * **Blinks** are a point process with hazard
//!   `h(t) = h_state · (1 + 3 e^{-(t - t_b)/0.5 s}) · r(t - t_last)`: a base rate
//!   per turn state, a boost after the latest turn boundary `t_b`, and a
//!   refractory ramp `r` after the previous blink. Each blink closes fast and
//!   opens slowly (asymmetric lid dynamics).
//! * **Gaze** is a sequence of fixations joined by saccades; the head follows
//!   a quarter of each gaze shift.
//!
//! Every continuous signal `x` follows its target `u(t)` (a sum of the
//! episode levels, event pulses and Ornstein–Uhlenbeck drift) through a
//! mass–spring–damper
//!
//! ```text
//!     x'' = ω² (u − x) − 2 ζ ω x'
//! ```
//!
//! integrated with semi-implicit Euler steps of at most 10 ms, so signals and
//! their velocities are continuous: nothing ever jumps. `ω` may differ for
//! rising and falling targets (a lid closes at ω = 70 s⁻¹ and opens at 26 s⁻¹).

use super::events::{Event, EventKind};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Gamma, LogNormal, StandardNormal};

/// Number of continuous behaviour signals.
pub const N_SIGNALS: usize = 17;

/// Indices of the behaviour signals in a [`Timeline`] row.
pub mod sig {
    /// Jaw opening, 0 (closed) to 1 (wide open).
    pub const JAW: usize = 0;
    /// Lip rounding (o, u), 0 to 1.
    pub const ROUND: usize = 1;
    /// Lip spreading (i), 0 to 1.
    pub const SPREAD: usize = 2;
    /// Lip pressing / bilabial closure, 0 to 1.
    pub const PRESS: usize = 3;
    /// Smile, 0 to 1.
    pub const SMILE: usize = 4;
    /// Brow raise, 0 to 1.
    pub const BROW_RAISE: usize = 5;
    /// Frown (inner brows lowered and drawn together), 0 to 1.
    pub const FROWN: usize = 6;
    /// Blink lid closure, 0 (open) to 1 (closed).
    pub const LID: usize = 7;
    /// Squint (cheek raise, narrowed eyes), 0 to 1.
    pub const SQUINT: usize = 8;
    /// Horizontal gaze, -1 (actor's right, image left) to 1.
    pub const GAZE_X: usize = 9;
    /// Vertical gaze, -1 (down) to 1 (up).
    pub const GAZE_Y: usize = 10;
    /// Head yaw, radians (positive turns the face towards image right).
    pub const YAW: usize = 11;
    /// Head pitch, radians (positive tips the face down, as in a nod).
    pub const PITCH: usize = 12;
    /// Head roll, radians (positive tilts the top of the head to image left).
    pub const ROLL: usize = 13;
    /// Head translation x, in head units (about 7 cm), positive right.
    pub const TX: usize = 14;
    /// Head translation y, in head units, positive up.
    pub const TY: usize = 15;
    /// Log scale (leaning towards the camera is positive).
    pub const SCALE: usize = 16;
}

/// Column names of the signals (as in `signals.csv`).
pub const SIGNAL_NAMES: [&str; N_SIGNALS] = [
    "jaw",
    "round",
    "spread",
    "press",
    "smile",
    "brow_raise",
    "frown",
    "lid",
    "squint",
    "gaze_x",
    "gaze_y",
    "yaw",
    "pitch",
    "roll",
    "tx",
    "ty",
    "log_scale",
];

/// Spring parameters per signal: (ω rising, ω falling, ζ).
const SPRINGS: [(f64, f64, f64); N_SIGNALS] = [
    (30.0, 30.0, 0.75), // jaw
    (30.0, 30.0, 0.85), // round
    (30.0, 30.0, 0.85), // spread
    (36.0, 36.0, 0.85), // press
    (2.6, 1.7, 1.0),    // smile: slow onset and offset
    (15.0, 7.0, 0.9),   // brow raise
    (5.0, 4.0, 1.0),    // frown
    (70.0, 26.0, 0.9),  // lid: fast close, slower open
    (6.0, 5.0, 1.0),    // squint
    (45.0, 45.0, 0.85), // gaze x (saccades)
    (45.0, 45.0, 0.85), // gaze y
    (5.0, 5.0, 0.9),    // yaw
    (13.0, 13.0, 0.65), // pitch: quick nods with a little overshoot
    (4.0, 4.0, 1.0),    // roll
    (2.0, 2.0, 1.0),    // tx
    (2.0, 2.0, 1.0),    // ty
    (1.0, 1.0, 1.0),    // log scale
];

/// The simulated behaviour: one row of signals per frame, and the events.
#[derive(Debug, Clone)]
pub struct Timeline {
    /// Frames per second.
    pub fps: f64,
    /// Signals sampled at frame times `i / fps`.
    pub signals: Vec<[f64; N_SIGNALS]>,
    /// Ground-truth events sorted by start time (only those starting before the end).
    pub events: Vec<Event>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Turn {
    Speaking,
    Listening,
    Pause,
    Laughing,
}

impl Turn {
    fn kind(self) -> EventKind {
        match self {
            Turn::Speaking => EventKind::Speaking,
            Turn::Listening => EventKind::Listening,
            Turn::Pause => EventKind::Pause,
            Turn::Laughing => EventKind::Laughing,
        }
    }
}

/// Piecewise-constant additive targets on the integration grid.
struct Targets {
    h: f64,
    rows: Vec<[f32; N_SIGNALS]>,
}

impl Targets {
    fn index(&self, t: f64) -> usize {
        ((t / self.h - 1e-9).ceil().max(0.0) as usize).min(self.rows.len())
    }
    /// Adds `amp` to signal `s`'s target on `[t0, t1)`.
    fn add(&mut self, s: usize, t0: f64, t1: f64, amp: f64) {
        let (a, b) = (self.index(t0), self.index(t1));
        for r in &mut self.rows[a..b.max(a)] {
            r[s] += amp as f32;
        }
    }
    /// Adds a ramp from `a0` to `a1` over `[t0, t1)`.
    fn add_ramp(&mut self, s: usize, t0: f64, t1: f64, a0: f64, a1: f64) {
        // The slope uses the unclipped length, so a shorter actor is an exact prefix.
        let full = |t: f64| (t / self.h - 1e-9).ceil().max(0.0) as usize;
        let n = full(t1).saturating_sub(full(t0)).max(1) as f64;
        let (a, b) = (self.index(t0), self.index(t1));
        for (k, r) in self.rows[a..b.max(a)].iter_mut().enumerate() {
            r[s] += (a0 + (a1 - a0) * k as f64 / n) as f32;
        }
    }
}

fn rng_stream(seed: u64, stream: u64) -> ChaCha8Rng {
    use rand::SeedableRng;
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

fn gamma(rng: &mut ChaCha8Rng, shape: f64, scale: f64) -> f64 {
    Gamma::new(shape, scale).expect("valid gamma").sample(rng)
}

fn lognormal(rng: &mut ChaCha8Rng, median: f64, sigma: f64) -> f64 {
    LogNormal::new(median.ln(), sigma)
        .expect("valid lognormal")
        .sample(rng)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Simulates `seconds` of behaviour at `fps`, deterministically from `seed`.
///
/// The processes are generated forward in time from independent random
/// streams, so a shorter actor is an exact prefix of a longer one with the same
/// seed.
pub fn simulate(seed: u64, seconds: f64, fps: f64) -> Timeline {
    let n_frames = (seconds * fps).round().max(0.0) as usize;
    let substeps = ((1.0 / fps) / 0.01).ceil().max(1.0) as usize;
    let h = 1.0 / (fps * substeps as f64);
    let n_sub = n_frames * substeps + 1;
    let end = n_sub as f64 * h;
    let mut tg = Targets {
        h,
        rows: vec![[0.0; N_SIGNALS]; n_sub],
    };
    let mut events = Vec::new();

    // Slow engagement process (OU, tau = 120 s, sd 0.6), on the frame grid.
    let mood = {
        let mut r = rng_stream(seed, 1);
        let a = (-1.0 / (fps * 120.0)).exp();
        let s = 0.6 * (1.0 - a * a).sqrt();
        let mut m = 0.6 * normal(&mut r);
        let mut v = Vec::with_capacity(n_frames.max(1));
        for _ in 0..n_frames.max(1) {
            v.push(m);
            m = a * m + s * normal(&mut r);
        }
        v
    };
    let mood_at = |t: f64| mood[((t * fps) as usize).min(mood.len() - 1)];

    // ---- Turn process (semi-Markov, non-exponential durations) ----
    let mut turns: Vec<(Turn, f64, f64)> = Vec::new();
    {
        let mut r = rng_stream(seed, 2);
        let mut t = 0.0;
        let mut cur = if r.gen::<f64>() < 0.5 {
            Turn::Speaking
        } else {
            Turn::Listening
        };
        while t < end {
            let e = mood_at(t);
            let d = match cur {
                Turn::Speaking => lognormal(&mut r, 6.5 * (0.25 * e).exp(), 0.55).clamp(1.5, 40.0),
                Turn::Listening => gamma(&mut r, 2.2, 3.2).clamp(1.0, 40.0),
                Turn::Pause => gamma(&mut r, 3.0, 0.5).clamp(0.5, 5.0),
                Turn::Laughing => lognormal(&mut r, 1.8, 0.35).clamp(0.8, 5.0),
            };
            turns.push((cur, t, t + d));
            t += d;
            let laugh = (0.12 * (1.0 + 0.7 * e)).clamp(0.02, 0.3);
            let u: f64 = r.gen();
            cur = match cur {
                Turn::Speaking => {
                    if u < laugh {
                        Turn::Laughing
                    } else if u < laugh + 0.28 {
                        Turn::Pause
                    } else {
                        Turn::Listening
                    }
                }
                Turn::Listening => {
                    if u < laugh {
                        Turn::Laughing
                    } else if u < laugh + 0.12 {
                        Turn::Pause
                    } else {
                        Turn::Speaking
                    }
                }
                Turn::Pause => {
                    if u < 0.75 {
                        Turn::Speaking
                    } else {
                        Turn::Listening
                    }
                }
                Turn::Laughing => {
                    if u < 0.45 {
                        Turn::Speaking
                    } else {
                        Turn::Listening
                    }
                }
            };
        }
    }
    for &(k, t0, t1) in &turns {
        events.push(Event {
            kind: k.kind(),
            start_s: t0,
            end_s: t1,
            value: 1.0,
        });
    }

    // Gaze fixations (time, x, y), in time order; the first at t = 0.
    let mut gaze: Vec<(f64, f64, f64)> = vec![(0.0, 0.0, 0.0)];
    let mut gr = rng_stream(seed, 3);

    // ---- Episode contents ----
    let mut r = rng_stream(seed, 4);
    for &(turn, t0, t1) in &turns {
        let e = mood_at(t0);
        let t1c = t1.min(end);
        match turn {
            Turn::Speaking => {
                tg.add(sig::BROW_RAISE, t0, t1, 0.06);
                tg.add(sig::SMILE, t0, t1, (0.04 + 0.08 * e).max(0.0));
                let rate = (4.5 + 0.35 * normal(&mut r) + 0.3 * e).clamp(3.6, 5.6);
                let loud = (1.0 + 0.12 * normal(&mut r) + 0.08 * e).clamp(0.7, 1.3);
                if r.gen::<f64>() < 0.2 {
                    let ts = t0 + r.gen::<f64>() * (t1 - t0) * 0.7;
                    smile(&mut tg, &mut events, &mut r, ts, 0.5);
                }
                let mut t = t0 + 0.1 + 0.15 * r.gen::<f64>();
                while t < t1 - 0.4 && t < end {
                    let pd = lognormal(&mut r, 1.9, 0.45).clamp(0.5, 5.0).min(t1 - t);
                    let p_end = phrase(&mut tg, &mut events, &mut r, t, t + pd, rate, loud);
                    // Head moves between phrases; a slight lift at phrase onset.
                    tg.add(sig::YAW, t, p_end, 0.08 * normal(&mut r));
                    tg.add_ramp(sig::PITCH, t, p_end, -0.035, 0.01);
                    // Speakers avert gaze at phrase onsets and return towards the end.
                    if r.gen::<f64>() < 0.55 {
                        let sx = if r.gen::<bool>() { 1.0 } else { -1.0 };
                        look(
                            t,
                            sx * gr.gen_range(0.3..0.8),
                            gr.gen_range(-0.35..0.4),
                            &mut gaze,
                        );
                        let back = (t + lognormal(&mut gr, 0.9, 0.5)).min(p_end);
                        look(
                            back,
                            0.1 * normal(&mut gr),
                            0.08 * normal(&mut gr),
                            &mut gaze,
                        );
                    } else {
                        look(t, 0.12 * normal(&mut gr), 0.1 * normal(&mut gr), &mut gaze);
                    }
                    t = p_end + gamma(&mut r, 4.0, 0.07);
                }
            }
            Turn::Listening => {
                tg.add(sig::PITCH, t0, t1, 0.03);
                tg.add(sig::ROLL, t0, t1, 0.06 * normal(&mut r));
                tg.add(sig::YAW, t0, t1, 0.05 * normal(&mut r));
                tg.add(sig::SMILE, t0, t1, (0.06 + 0.1 * e).max(0.0));
                if r.gen::<f64>() < 0.45 + 0.2 * e {
                    let ts = t0 + r.gen::<f64>() * (t1 - t0) * 0.6;
                    smile(&mut tg, &mut events, &mut r, ts, 1.0);
                }
                // Back-channel nods, one to three cycles each.
                let mut t = t0 + gamma(&mut r, 2.5, 0.8);
                while t < t1 - 0.5 && t < end {
                    let cycles = 1 + (r.gen::<f64>() * 2.6) as usize;
                    let depth = r.gen_range(0.05..0.10) * (1.0 + 0.2 * e).max(0.5);
                    let mut tn = t;
                    for c in 0..cycles {
                        let d = depth * 0.75f64.powi(c as i32);
                        tg.add(sig::PITCH, tn, tn + 0.2, d);
                        tn += r.gen_range(0.33..0.42);
                    }
                    events.push(Event {
                        kind: EventKind::Nod,
                        start_s: t,
                        end_s: tn,
                        value: depth.to_degrees(),
                    });
                    t = tn + gamma(&mut r, 2.5, 1.6);
                }
                // Mostly on the interlocutor; occasional brief glances away.
                let mut t = t0 + 0.2;
                look(t, 0.1 * normal(&mut gr), 0.06 * normal(&mut gr), &mut gaze);
                t += gamma(&mut gr, 2.0, 2.5);
                while t < t1 - 0.3 && t < end {
                    if gr.gen::<f64>() < 0.3 {
                        let sx = if gr.gen::<bool>() { 1.0 } else { -1.0 };
                        look(
                            t,
                            sx * gr.gen_range(0.35..0.8),
                            gr.gen_range(-0.4..0.3),
                            &mut gaze,
                        );
                        let back = (t + gr.gen_range(0.5..1.5)).min(t1);
                        look(
                            back,
                            0.1 * normal(&mut gr),
                            0.06 * normal(&mut gr),
                            &mut gaze,
                        );
                        t = back;
                    } else {
                        look(t, 0.15 * normal(&mut gr), 0.1 * normal(&mut gr), &mut gaze);
                    }
                    t += gamma(&mut gr, 2.0, 2.5);
                }
            }
            Turn::Pause => {
                tg.add(sig::PRESS, t0, t1, 0.35);
                tg.add(sig::JAW, t0, t1, -0.02);
                if r.gen::<f64>() < 0.6 {
                    tg.add(sig::FROWN, t0, t1, r.gen_range(0.3..0.7));
                } else {
                    let a = r.gen_range(0.3..0.6);
                    tg.add(sig::BROW_RAISE, t0 + 0.15, t1, a);
                    events.push(Event {
                        kind: EventKind::BrowRaise,
                        start_s: t0 + 0.15,
                        end_s: t1,
                        value: a,
                    });
                }
                let sx = if gr.gen::<bool>() { 1.0 } else { -1.0 };
                let gx = sx * gr.gen_range(0.4..0.9);
                let gy = if gr.gen::<f64>() < 0.6 {
                    gr.gen_range(0.3..0.8)
                } else {
                    gr.gen_range(-0.7..-0.3)
                };
                look(t0 + 0.15, gx, gy, &mut gaze);
                tg.add(sig::ROLL, t0, t1, 0.05 * sx);
                tg.add(sig::PITCH, t0, t1, -0.08 * gy);
            }
            Turn::Laughing => {
                let a = r.gen_range(0.8..1.0);
                tg.add(sig::SMILE, t0, t1, a);
                events.push(Event {
                    kind: EventKind::Smile,
                    start_s: t0,
                    end_s: t1,
                    value: a,
                });
                tg.add(sig::SQUINT, t0, t1, r.gen_range(0.5..0.8));
                tg.add(sig::BROW_RAISE, t0, t1, 0.25);
                tg.add(sig::PITCH, t0, t1, -r.gen_range(0.06..0.12));
                tg.add(sig::GAZE_Y, t0, t1, -0.15);
                let f = r.gen_range(4.2..5.2);
                let amp = r.gen_range(0.4..0.65);
                let mut t = t0 + 0.1;
                let mut k = 0;
                while t < t1c - 0.1 {
                    let d = amp * (-(t - t0) / (t1 - t0) * 1.2).exp();
                    tg.add(sig::JAW, t, t + 0.55 / f, d);
                    tg.add(sig::PITCH, t, t + 0.5 / f, -0.02);
                    t += 1.0 / f;
                    k += 1;
                }
                let _ = k;
            }
        }
    }

    // Gaze targets, and the head following a quarter of the gaze angle.
    for (k, g) in gaze.iter().enumerate() {
        let next = gaze.get(k + 1).map_or(end, |n| n.0);
        tg.add(sig::GAZE_X, g.0, next, g.1);
        tg.add(sig::GAZE_Y, g.0, next, g.2);
        tg.add(sig::YAW, g.0, next, 0.25 * 0.45 * g.1);
        tg.add(sig::PITCH, g.0, next, -0.25 * 0.3 * g.2);
        if k > 0 {
            let prev = gaze[k - 1];
            let amp = ((g.1 - prev.1) * 0.45)
                .hypot((g.2 - prev.2) * 0.3)
                .to_degrees();
            events.push(Event {
                kind: EventKind::GazeShift,
                start_s: g.0,
                end_s: next,
                value: amp,
            });
        }
    }

    // ---- Blinks: a point process with state, boundary and refractory terms ----
    {
        let mut br = rng_stream(seed, 5);
        let bh = 0.01;
        let mut t = 0.0;
        let mut last_blink = -10.0;
        let mut turn_i = 0;
        while t < end {
            while turn_i + 1 < turns.len() && turns[turn_i].2 <= t {
                turn_i += 1;
            }
            let (turn, tb, _) = turns[turn_i];
            let base = match turn {
                Turn::Speaking => 0.30,
                Turn::Listening => 0.22,
                Turn::Pause => 0.34,
                Turn::Laughing => 0.36,
            } * (1.0 - 0.15 * mood_at(t)).max(0.5);
            let boost = if turn_i > 0 {
                1.0 + 3.0 * (-(t - tb) / 0.5).exp()
            } else {
                1.0
            };
            let since = t - last_blink;
            let refr = ((since - 0.35) / 0.65).clamp(0.0, 1.0);
            if br.gen::<f64>() < base * boost * refr * bh {
                let double = br.gen::<f64>() < 0.07;
                let n = if double { 2 } else { 1 };
                for k in 0..n {
                    let tk = t + k as f64 * 0.32;
                    let amp = if br.gen::<f64>() < 0.1 {
                        br.gen_range(0.55..0.8)
                    } else {
                        br.gen_range(0.95..1.05)
                    };
                    let close = br.gen_range(0.07..0.1);
                    tg.add(sig::LID, tk, tk + close, amp);
                    events.push(Event {
                        kind: EventKind::Blink,
                        start_s: tk,
                        end_s: tk + 0.3,
                        value: amp.min(1.0),
                    });
                }
                last_blink = t + (n - 1) as f64 * 0.32;
            }
            t += bh;
        }
    }

    // ---- Slow drifts (OU), then the spring dynamics ----
    let mut nr = rng_stream(seed, 6);
    // (signal, tau s, sd) of the drift added to the target.
    const OU: [(usize, f64, f64); 9] = [
        (sig::YAW, 2.5, 0.05),
        (sig::PITCH, 1.5, 0.02),
        (sig::ROLL, 3.0, 0.03),
        (sig::TX, 6.0, 0.05),
        (sig::TY, 6.0, 0.03),
        (sig::SCALE, 20.0, 0.03),
        (sig::BROW_RAISE, 1.0, 0.03),
        (sig::SMILE, 5.0, 0.03),
        (sig::GAZE_X, 0.8, 0.02),
    ];
    let mut ou = [0.0f64; 9];
    let mut ou_a = [0.0; 9];
    let mut ou_s = [0.0; 9];
    for (k, &(_, tau, sd)) in OU.iter().enumerate() {
        ou_a[k] = (-h / tau).exp();
        ou_s[k] = sd * (1.0 - ou_a[k] * ou_a[k]).sqrt();
        ou[k] = sd * normal(&mut nr);
    }
    let mut x = [0.0f64; N_SIGNALS];
    let mut v = [0.0f64; N_SIGNALS];
    let target = |row: &[f32; N_SIGNALS], ou: &[f64; 9]| {
        let mut u = [0.0f64; N_SIGNALS];
        for s in 0..N_SIGNALS {
            u[s] = row[s] as f64;
        }
        for (k, &(s, _, _)) in OU.iter().enumerate() {
            u[s] += ou[k];
        }
        for s in [
            sig::SMILE,
            sig::BROW_RAISE,
            sig::SQUINT,
            sig::ROUND,
            sig::SPREAD,
            sig::PRESS,
            sig::FROWN,
        ] {
            u[s] = u[s].clamp(0.0, 1.0);
        }
        u[sig::LID] = u[sig::LID].clamp(0.0, 1.05);
        u
    };
    x.copy_from_slice(&target(&tg.rows[0], &ou));
    let mut signals = Vec::with_capacity(n_frames);
    for (i, row) in tg.rows.iter().enumerate() {
        if i % substeps == 0 && signals.len() < n_frames {
            signals.push(x);
        }
        let u = target(row, &ou);
        for s in 0..N_SIGNALS {
            let (wu, wd, z) = SPRINGS[s];
            let w = if u[s] > x[s] { wu } else { wd };
            let acc = w * w * (u[s] - x[s]) - 2.0 * z * w * v[s];
            v[s] += h * acc;
            x[s] += h * v[s];
        }
        for k in 0..9 {
            ou[k] = ou_a[k] * ou[k] + ou_s[k] * normal(&mut nr);
        }
    }

    let secs = n_frames as f64 / fps;
    events.retain(|e| e.start_s < secs);
    for e in &mut events {
        e.end_s = e.end_s.min(secs);
    }
    events.sort_by(|a, b| a.start_s.total_cmp(&b.start_s).then(a.kind.cmp(&b.kind)));
    Timeline {
        fps,
        signals,
        events,
    }
}

/// Appends a fixation at `t` (ignored unless later than the previous one).
fn look(t: f64, x: f64, y: f64, gaze: &mut Vec<(f64, f64, f64)>) {
    if t > gaze.last().map_or(0.0, |g| g.0) {
        gaze.push((t, x.clamp(-1.0, 1.0), y.clamp(-1.0, 1.0)));
    }
}

/// A smile episode with slow onset and offset (the smile spring does the rest).
fn smile(tg: &mut Targets, events: &mut Vec<Event>, r: &mut ChaCha8Rng, t: f64, scale: f64) {
    let d = lognormal(r, 3.0, 0.4).clamp(1.0, 10.0);
    let a = r.gen_range(0.35..0.7) * scale;
    tg.add(sig::SMILE, t, t + d, a);
    events.push(Event {
        kind: EventKind::Smile,
        start_s: t,
        end_s: t + d,
        value: a,
    });
}

/// One intonational phrase of syllables from `t0`, ending by `t1`; returns its end.
#[allow(clippy::too_many_arguments)]
fn phrase(
    tg: &mut Targets,
    events: &mut Vec<Event>,
    r: &mut ChaCha8Rng,
    t0: f64,
    t1: f64,
    rate: f64,
    loud: f64,
) -> f64 {
    // Syllable boundaries first, so accents can be placed by position.
    let mut bounds = vec![t0];
    let mut t = t0;
    loop {
        let d = lognormal(r, 1.0 / rate, 0.22).clamp(0.11, 0.45);
        if t + 0.6 * d > t1 && bounds.len() > 1 {
            break;
        }
        t += d;
        bounds.push(t);
        if t >= t1 {
            break;
        }
    }
    let n = bounds.len() - 1;
    let mut accent = vec![false; n];
    if r.gen::<f64>() < 0.85 {
        let mut k = 0;
        while k + 1 < n && r.gen::<f64>() < 0.4 {
            k += 1;
        }
        accent[n - 1 - k] = true;
    }
    if n > 3 && r.gen::<f64>() < 0.5 {
        accent[r.gen_range(0..2)] = true;
    }
    for s in 0..n {
        let (a, b) = (bounds[s], bounds[s + 1]);
        let d = b - a;
        let decl = 1.1 - 0.25 * s as f64 / n as f64;
        let stress = if accent[s] { 1.35 } else { 1.0 };
        let amp = loud * decl * stress * r.gen_range(0.75..1.1);
        // Onset consonant: bilabial closure, labiodental, or another.
        let u: f64 = r.gen();
        let on = a + 0.3 * d;
        if u < 0.22 {
            tg.add(sig::PRESS, a, on, 0.7);
            tg.add(sig::JAW, a, on, 0.02);
        } else if u < 0.32 {
            tg.add(sig::PRESS, a, on, 0.35);
            tg.add(sig::JAW, a, on, 0.08);
        } else {
            tg.add(sig::JAW, a, on, 0.12 * amp);
        }
        // Vowel nucleus: open, mid, spread or rounded.
        let v: f64 = r.gen();
        let (jaw, round, spread) = if v < 0.35 {
            (r.gen_range(0.5..0.72), 0.0, 0.1)
        } else if v < 0.6 {
            (r.gen_range(0.3..0.45), 0.0, 0.3)
        } else if v < 0.8 {
            (r.gen_range(0.15..0.3), 0.0, 0.75)
        } else {
            (r.gen_range(0.25..0.45), 0.8, 0.0)
        };
        let nuc_end = a + 0.85 * d;
        let jaw = (jaw * amp).min(0.85);
        tg.add(sig::JAW, on, nuc_end, jaw);
        tg.add(sig::ROUND, on, nuc_end, round);
        tg.add(sig::SPREAD, on, nuc_end, spread);
        tg.add(sig::JAW, nuc_end, b, 0.15 * amp);
        events.push(Event {
            kind: EventKind::Syllable,
            start_s: a,
            end_s: b,
            value: jaw,
        });
        if accent[s] {
            events.push(Event {
                kind: EventKind::Emphasis,
                start_s: a,
                end_s: b,
                value: stress,
            });
            if r.gen::<f64>() < 0.55 {
                let br = r.gen_range(0.5..1.0);
                let bd = r.gen_range(0.3..0.6);
                tg.add(sig::BROW_RAISE, a, a + bd, br);
                events.push(Event {
                    kind: EventKind::BrowRaise,
                    start_s: a,
                    end_s: a + bd,
                    value: br,
                });
            }
            if r.gen::<f64>() < 0.6 {
                let depth = r.gen_range(0.045..0.09);
                tg.add(sig::PITCH, on, on + 0.18, depth);
                events.push(Event {
                    kind: EventKind::Nod,
                    start_s: on,
                    end_s: on + 0.4,
                    value: depth.to_degrees(),
                });
            }
        }
    }
    let p_end = bounds[n];
    events.push(Event {
        kind: EventKind::Phrase,
        start_s: t0,
        end_s: p_end,
        value: n as f64,
    });
    p_end
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_property_and_continuity() {
        let a = simulate(7, 20.0, 25.0);
        let b = simulate(7, 40.0, 25.0);
        assert_eq!(a.signals.len(), 500);
        for i in 0..500 {
            for (s, name) in SIGNAL_NAMES.iter().enumerate() {
                assert_eq!(
                    a.signals[i][s], b.signals[i][s],
                    "frame {i} signal {}",
                    name
                );
            }
        }
        for w in a.signals.windows(2) {
            for s in 0..N_SIGNALS {
                // Saccades and blinks are ballistic: fast, but still continuous.
                let bound = if s == sig::GAZE_X || s == sig::GAZE_Y || s == sig::LID {
                    1.0
                } else {
                    0.5
                };
                assert!(
                    (w[1][s] - w[0][s]).abs() < bound,
                    "signal {} jumps",
                    SIGNAL_NAMES[s]
                );
            }
        }
    }

    #[test]
    fn turns_tile_the_timeline() {
        let t = simulate(3, 120.0, 25.0);
        let turns: Vec<_> = t.events.iter().filter(|e| e.kind.is_turn()).collect();
        assert!(turns.len() > 5);
        assert_eq!(turns[0].start_s, 0.0);
        for w in turns.windows(2) {
            assert!((w[1].start_s - w[0].end_s).abs() < 1e-9);
        }
        assert!((turns.last().unwrap().end_s - 120.0).abs() < 1e-9);
    }
}
