//! The whole session driven through the window with egui_kittest (headless,
//! simulated clock): clicking the targets, the arrow keys, a response timing
//! out, the hold-to-continue break and a rest; the CSV is checked row by row.

mod common;

use common::session::*;
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use jphmm::results::{read_session_csv, Block, SessionMeta, Side};
use jphmm::session::logic::{Phase, Session, Setup};
use jphmm::session::ui::SessionApp;
use std::sync::Arc;

const DT: f32 = 0.04;

fn harness(app: SessionApp) -> Harness<'static, SessionApp> {
    Harness::builder()
        .with_step_dt(DT)
        .with_size([1000.0, 700.0])
        .build_ui_state(|ui, app: &mut SessionApp| app.ui(ui), app)
}

/// Whether some node's label or value contains `text` (labels carry their text as the value).
fn shows(h: &Harness<'_, SessionApp>, text: &str) -> bool {
    h.query_all_by(|n| {
        n.value().is_some_and(|v| v.contains(text)) || n.label().is_some_and(|l| l.contains(text))
    })
    .next()
    .is_some()
}

#[track_caller]
fn assert_shows(h: &Harness<'_, SessionApp>, text: &str) {
    assert!(
        shows(h, text),
        "{text:?} is not on screen; phase {:?}",
        phase(h)
    );
}

fn phase(h: &Harness<'_, SessionApp>) -> Phase {
    h.state().session().phase().clone()
}

/// Steps until the response window of a trial is open (the targets are shown).
fn until_response(h: &mut Harness<'_, SessionApp>) {
    for _ in 0..500 {
        if matches!(phase(h), Phase::Response { .. }) {
            h.step(); // draw the targets
            return;
        }
        h.step();
    }
    panic!("no response window; phase {:?}", phase(h));
}

#[test]
fn whole_session_through_the_ui() {
    let a = tiny_area();
    let setup = Setup::new(a.load(), &a.stimuli, &a.results, "s07", false).unwrap();
    let mut h = harness(SessionApp::new(Session::new(
        setup,
        Arc::new(FakeRenderer),
        false,
    )));

    // Start screen: the refresh rate is measured (25 Hz at 40 ms steps).
    h.run_steps(30);
    assert_shows(&h, "25.0 Hz measured");
    assert_shows(&h, "Pool");
    h.get_by_label("Start session").click();
    h.run_steps(2);
    assert_eq!(phase(&h), Phase::Instructions);
    assert_shows(&h, "Choose the more realistic face.");
    h.get_by_label("Begin").click();
    h.step();

    // Practice trial: playback, then click the left target.
    let mut saw_playback = false;
    for _ in 0..100 {
        h.step();
        if matches!(phase(&h), Phase::Playback { .. }) {
            saw_playback = true;
            assert!(
                h.query_by_label("Left").is_none(),
                "no targets during playback"
            );
        }
        if matches!(phase(&h), Phase::Response { .. }) {
            break;
        }
    }
    assert!(saw_playback);
    h.step();
    assert_shows(&h, "s left");
    h.get_by_label("Left").click();
    h.run_steps(2);

    // The break for questions: a countdown, ended early only by holding Space.
    assert!(matches!(phase(&h), Phase::Break { .. }), "{:?}", phase(&h));
    assert_shows(&h, "Break for questions");
    assert_shows(&h, "hold Space");
    assert!(h.query_by_label("Continue").is_none());
    h.key_down(egui::Key::Space);
    h.run_steps(20); // 0.8 s: not enough
    assert!(matches!(phase(&h), Phase::Break { .. }));
    h.key_up(egui::Key::Space);
    h.run_steps(2);
    h.key_down(egui::Key::Space);
    h.run_steps(53); // > 2 s held
    h.key_up(egui::Key::Space);
    assert!(!matches!(phase(&h), Phase::Break { .. }), "{:?}", phase(&h));

    // Block 1: the right arrow key, then a timeout.
    until_response(&mut h);
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    until_response(&mut h);
    // Let the 1 s window run out (25 steps) without answering.
    h.run_steps(27);

    // The rest between blocks: wait out its countdown, then Continue.
    assert!(matches!(phase(&h), Phase::Break { .. }), "{:?}", phase(&h));
    assert_shows(&h, "Rest");
    h.run_steps(27);
    h.get_by_label("Continue").click();
    h.run_steps(2);

    // Block 2: right click, left click, timeout.
    until_response(&mut h);
    h.get_by_label("Right").click();
    h.run_steps(2);
    until_response(&mut h);
    h.get_by_label("Left").click();
    h.run_steps(2);
    until_response(&mut h);
    h.run_steps(27);
    assert_eq!(phase(&h), Phase::End);
    assert_shows(&h, "Thank you! The session is complete.");

    let csv = only_csv(&a.results, "tiny");
    let rows = read_session_csv(&csv).unwrap();
    let want = [
        Some(Side::Left),
        Some(Side::Right),
        None,
        Some(Side::Right),
        Some(Side::Left),
        None,
    ];
    let blocks = [
        Block::Practice,
        Block::Number(1),
        Block::Number(1),
        Block::Number(2),
        Block::Number(2),
        Block::Number(2),
    ];
    assert_eq!(rows.len(), 6);
    let sched = h.state().session().schedule().unwrap().clone();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.trial as usize, i + 1);
        assert_eq!(r.block, blocks[i], "row {i}");
        assert_eq!(r.response, want[i], "row {i}");
        assert!(sched.trials[i].matches(r));
        assert_eq!(r.chose_jphmm, want[i].map(|s| s == r.jphmm_side));
        match want[i] {
            // A click is three input events (move, press, release): answered on
            // the third step after the targets appear, i.e. 80–160 ms.
            Some(_) => {
                let rt = r.rt_ms.unwrap();
                assert!((40.0..=200.0).contains(&rt), "row {i}: rt {rt}");
            }
            None => assert!(r.rt_ms.is_none()),
        }
        assert_eq!((r.frames_shown, r.frames_dropped), (5, 0), "row {i}");
        assert_eq!(r.subject, "s07");
    }
    let json = csv.with_extension("json");
    let meta = SessionMeta::read(&json).unwrap();
    assert!(meta.completed);
    assert_eq!(meta.measured_refresh_hz.map(|x| x.round()), Some(25.0));
}

#[test]
fn start_screen_fields_and_bad_subject() {
    let a = tiny_area();
    let setup = Setup::new(a.load(), &a.stimuli, &a.results, "s08", false).unwrap();
    let mut h = harness(SessionApp::new(Session::new(
        setup,
        Arc::new(FakeRenderer),
        false,
    )));
    h.run_steps(3);
    // The subject id is pre-filled; a path character typed in is refused on Start.
    let id = h.get_by_role_and_label(egui::accesskit::Role::TextInput, "Subject ID");
    id.focus();
    id.type_text("/x");
    h.run_steps(2);
    h.get_by_label("Start session").click();
    h.run_steps(2);
    assert_eq!(phase(&h), Phase::Start);
    assert_shows(&h, "invalid subject id");
    assert!(!a.results.join("tiny").read_dir().unwrap().any(|e| e
        .unwrap()
        .path()
        .extension()
        .is_some_and(|x| x == "csv")));
}
