//! Ground-truth behaviour events of the synthetic actor and their CSV form.
//!
//! `events.csv` has the header `kind,start_frame,end_frame,start_s,end_s,value`:
//! one row per event, sorted by start time. `start_frame` is the first frame
//! whose time `i / fps` is at or after `start_s`; `end_frame` is exclusive (the
//! first frame at or after `end_s`), so an event covers frames
//! `start_frame..end_frame`. `value` is the event's intensity or parameter
//! (nod depth in degrees, smile and brow-raise intensity, syllable jaw target,
//! gaze-shift target angle in degrees, 1 otherwise).

use serde::Serialize;
use std::fmt;

/// The kinds of ground-truth event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A speaking turn (conversational turn-process episode).
    Speaking,
    /// A listening turn: the interlocutor speaks.
    Listening,
    /// A thinking pause (gaze aversion, closed lips).
    Pause,
    /// A laughing episode.
    Laughing,
    /// An intonational phrase inside a speaking turn.
    Phrase,
    /// One syllable (jaw/lip opening-closing cycle) inside a phrase.
    Syllable,
    /// An emphasised (pitch-accented) syllable.
    Emphasis,
    /// A brow raise.
    BrowRaise,
    /// A head nod (beat nod while speaking, back-channel nod while listening).
    Nod,
    /// A smile (slow onset and offset).
    Smile,
    /// A blink.
    Blink,
    /// A gaze shift (saccade to a new target, held until the next shift).
    GazeShift,
}

impl EventKind {
    /// The snake_case name used in `events.csv`.
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Speaking => "speaking",
            EventKind::Listening => "listening",
            EventKind::Pause => "pause",
            EventKind::Laughing => "laughing",
            EventKind::Phrase => "phrase",
            EventKind::Syllable => "syllable",
            EventKind::Emphasis => "emphasis",
            EventKind::BrowRaise => "brow_raise",
            EventKind::Nod => "nod",
            EventKind::Smile => "smile",
            EventKind::Blink => "blink",
            EventKind::GazeShift => "gaze_shift",
        }
    }

    /// True for the four turn-process episode kinds, which tile the timeline.
    pub fn is_turn(self) -> bool {
        matches!(
            self,
            EventKind::Speaking | EventKind::Listening | EventKind::Pause | EventKind::Laughing
        )
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One ground-truth event: `kind` from `start_s` to `end_s` (seconds).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// What happened.
    pub kind: EventKind,
    /// Start time, seconds.
    pub start_s: f64,
    /// End time, seconds (exclusive).
    pub end_s: f64,
    /// Intensity or parameter of the event (see the module docs).
    pub value: f64,
}

impl Event {
    /// First frame at or after the start time.
    pub fn start_frame(&self, fps: f64) -> usize {
        time_to_frame(self.start_s, fps)
    }
    /// First frame at or after the end time (exclusive end).
    pub fn end_frame(&self, fps: f64) -> usize {
        time_to_frame(self.end_s, fps)
    }
    /// Duration in seconds.
    pub fn duration(&self) -> f64 {
        self.end_s - self.start_s
    }
}

fn time_to_frame(t: f64, fps: f64) -> usize {
    // A tiny tolerance so that t = i / fps maps to i despite rounding.
    (t * fps - 1e-9).ceil().max(0.0) as usize
}

/// Writes events as CSV text (header plus one row per event).
pub fn write_csv(w: &mut dyn std::io::Write, events: &[Event], fps: f64) -> std::io::Result<()> {
    writeln!(w, "kind,start_frame,end_frame,start_s,end_s,value")?;
    for e in events {
        writeln!(
            w,
            "{},{},{},{:.4},{:.4},{:.4}",
            e.kind,
            e.start_frame(fps),
            e.end_frame(fps),
            e.start_s,
            e.end_s,
            e.value
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_half_open() {
        let e = Event {
            kind: EventKind::Blink,
            start_s: 0.4,
            end_s: 0.61,
            value: 1.0,
        };
        assert_eq!(e.start_frame(25.0), 10);
        assert_eq!(e.end_frame(25.0), 16);
        let mut out = Vec::new();
        write_csv(&mut out, &[e], 25.0).unwrap();
        let s = String::from_utf8(out).unwrap();
        assert_eq!(
            s,
            "kind,start_frame,end_frame,start_s,end_s,value\nblink,10,16,0.4000,0.6100,1.0000\n"
        );
    }
}
