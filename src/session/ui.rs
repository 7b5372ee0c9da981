//! The session window (eframe/egui). It only draws the [`Session`]'s state and
//! forwards input to it; all timing and recording live in [`super::logic`].
//!
//! Time is read from `ui.input(|i| i.time)` — eframe's monotonic clock in the
//! real window, the harness's simulated clock in tests. Responses: click the
//! **Left** / **Right** target, or press the left / right arrow key. A break
//! is ended early by holding **Space** for
//! [`super::logic::HOLD_TO_CONTINUE_SECONDS`]; once its countdown is over the
//! subject clicks **Continue**.
//!
//! * **Keyboard focus.** The window asks for keyboard focus when it opens and
//!   at the start of every trial (`ViewportCommand::Focus`). The start screen
//!   says when the window does not have it. Each frame tells the session
//!   whether focus was lacking (`i.focused`, or a `WindowFocused(false)` event
//!   between frames), so a trial's row is flagged and the trial logged
//!   ([`Session::window_focus`]); a key arriving without focus, and a break
//!   spent without it, are written to the log.
//! * **Closing.** Closing the window while a session runs asks first (the
//!   close is cancelled, `ViewportCommand::CancelClose`, until confirmed) and
//!   pauses the session meanwhile ([`Session::pause`]: the trial in progress
//!   is voided and re-run); the rows recorded so far are kept either way and
//!   `--resume` continues them.
//! * **Earlier sessions.** The start screen names the earlier sessions of the
//!   subject id typed there ([`Session::prior_notice`]) and, unless a second
//!   session was asked for, disables *Start session* and shows the command
//!   that continues an interrupted one.
//! * **Repainting.** The window repaints at every display refresh only while
//!   something moves: the refresh-rate measurement on the start screen and
//!   stimulus playback. Countdowns repaint when their display changes (every
//!   50 ms in the response window, every second in a break, continuously
//!   while Space is held); the other screens repaint on input only.

use super::logic::{BreakKind, Phase, PriorNotice, Session, HOLD_TO_CONTINUE_SECONDS};
use crate::results::Side;
use egui::{
    Align, Color32, ColorImage, Key, Layout, RichText, TextureHandle, TextureOptions, Vec2,
    ViewportCommand,
};
use std::collections::BTreeMap;
use std::time::Duration;

/// Repaint interval of the response window's countdown, seconds.
const RESPONSE_REPAINT_SECONDS: f64 = 0.05;
/// Polling interval while a trial's stimuli are still being rendered, seconds.
const PRELOAD_POLL_SECONDS: f64 = 0.02;

/// The session app: a [`Session`] plus the start screen's text fields and the
/// two playback textures.
pub struct SessionApp {
    session: Session,
    subject: String,
    age: String,
    notes: String,
    error: Option<String>,
    textures: Option<[TextureHandle; 2]>,
    uploaded: Option<(usize, usize)>,
    /// Focus was requested when the window opened.
    opened: bool,
    /// The last trial index at whose start focus was requested.
    focus_requested_for: Option<usize>,
    /// The last trial index (or break) whose lack of focus was logged.
    unfocused_logged: Option<usize>,
    /// Whether the window had keyboard focus in the last frame.
    focused: bool,
    /// The "close the session?" question is shown.
    confirm_close: bool,
    /// The experimenter confirmed: let the window close.
    close_confirmed: bool,
    /// Keyboard focus requests sent so far.
    focus_requests: usize,
    /// The start screen's notice about the typed subject's earlier sessions,
    /// computed for the subject id it is keyed on.
    prior_notice: Option<(String, Option<PriorNotice>)>,
}

impl SessionApp {
    /// An app showing `session` from its start screen.
    pub fn new(session: Session) -> SessionApp {
        let subject = session.subject().to_string();
        SessionApp {
            session,
            subject,
            age: String::new(),
            notes: String::new(),
            error: None,
            textures: None,
            uploaded: None,
            opened: false,
            focus_requested_for: None,
            unfocused_logged: None,
            focused: true,
            confirm_close: false,
            close_confirmed: false,
            focus_requests: 0,
            prior_notice: None,
        }
    }

    /// The session being run.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Keyboard focus requests sent to the window so far (one when it
    /// opened, one as each trial started).
    pub fn focus_requests(&self) -> usize {
        self.focus_requests
    }

    /// Whether the window is asking the experimenter to confirm closing it.
    pub fn is_confirming_close(&self) -> bool {
        self.confirm_close
    }

    /// Draws one frame and handles its input, then schedules the next repaint
    /// (see the module docs).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let now = ui.input(|i| i.time);
        let ctx = ui.ctx().clone();
        // Focus over the frame interval just ended belongs to the phase before
        // the tick; a loss and return between two frames shows only as events.
        let (focused, blurred) = ctx.input(|i| {
            (
                i.focused,
                i.events
                    .iter()
                    .any(|e| matches!(e, egui::Event::WindowFocused(false))),
            )
        });
        self.session.window_focus(focused && !blurred);
        self.session.tick(now);
        self.session.window_focus(focused);
        self.handle_focus(&ctx);
        self.handle_close_request(&ctx, now);
        let (left, right, space) = ui.input(|i| {
            (
                i.key_pressed(Key::ArrowLeft),
                i.key_pressed(Key::ArrowRight),
                i.key_down(Key::Space),
            )
        });
        match self.session.phase() {
            Phase::Response { .. } => {
                if left {
                    self.session.respond(Side::Left, now);
                } else if right {
                    self.session.respond(Side::Right, now);
                }
            }
            Phase::Break { .. } => self.session.hold_continue(space, now),
            _ => {}
        }
        egui::CentralPanel::default().show(ui, |ui| match self.session.phase().clone() {
            Phase::Start => self.start_screen(ui, now),
            Phase::Instructions => self.instructions(ui, now),
            Phase::Neutral { .. } => fixation(ui),
            Phase::Playback { .. } => self.playback(ui),
            Phase::Response { .. } => self.response(ui, now),
            Phase::Break { kind, .. } => self.break_screen(ui, kind, now),
            // Behind the "Close the session?" question: nothing plays.
            Phase::Paused { .. } => fixation(ui),
            Phase::End => self.end_screen(ui),
            Phase::Failed(msg) => self.failed(ui, &msg),
        });
        if self.confirm_close {
            self.close_dialog(&ctx, now);
        }
        self.schedule_repaint(&ctx, now);
    }

    /// Asks for keyboard focus when the window opens and as each trial
    /// starts; notes keys that arrive, and breaks spent, without it (trials
    /// without it are noted by the session, [`Session::window_focus`]).
    fn handle_focus(&mut self, ctx: &egui::Context) {
        let (focused, key_event) = ctx.input(|i| {
            (
                i.focused,
                i.events
                    .iter()
                    .any(|e| matches!(e, egui::Event::Key { .. })),
            )
        });
        self.focused = focused;
        if !self.opened {
            self.opened = true;
            self.request_focus(ctx);
        }
        if let Phase::Neutral { index, .. } = *self.session.phase() {
            if self.focus_requested_for != Some(index) {
                self.focus_requested_for = Some(index);
                self.request_focus(ctx);
            }
        }
        if focused {
            return;
        }
        if key_event {
            self.session.note(format!(
                "a key press arrived while the window did not have keyboard focus ({})",
                phase_name(self.session.phase())
            ));
        }
        let Phase::Break { next, .. } = *self.session.phase() else {
            return;
        };
        if self.unfocused_logged != Some(next) {
            self.unfocused_logged = Some(next);
            self.session.note(format!(
                "the window did not have keyboard focus during the break before trial {}: Space could not reach it",
                next + 1
            ));
        }
    }

    fn request_focus(&mut self, ctx: &egui::Context) {
        self.focus_requests += 1;
        ctx.send_viewport_cmd(ViewportCommand::Focus);
    }

    /// Closing while the session runs: cancel the close, pause the session
    /// ([`Session::pause`]) and ask first.
    fn handle_close_request(&mut self, ctx: &egui::Context, now: f64) {
        let requested = ctx.input(|i| i.viewport().close_requested());
        if requested && self.session.is_running() && !self.close_confirmed {
            ctx.send_viewport_cmd(ViewportCommand::CancelClose);
            self.confirm_close = true;
            self.session.pause(now);
        }
        if !self.session.is_running() {
            self.confirm_close = false;
        }
    }

    fn close_dialog(&mut self, ctx: &egui::Context, now: f64) {
        let done = self.session.next_trial();
        let total = self.session.total_trials();
        let mut keep = false;
        let mut close = false;
        let r = egui::Modal::new(egui::Id::unique("confirm-close")).show(ctx, |ui| {
            ui.heading("Close the session?");
            ui.label(format!(
                "The session is paused. {done} of {total} trials are recorded; a trial that \
                 was interrupted is not, and runs again from its start."
            ));
            ui.label("A closed session can be continued later with --resume.");
            ui.add_space(8.0);
            ui.horizontal(|ui| {
                keep = ui.button("Keep the session running").clicked();
                close = ui.button("Close the session").clicked();
            });
        });
        // Escape or a click beside the question keeps the session running.
        if keep || r.should_close() {
            self.confirm_close = false;
            self.session.unpause(now);
        } else if close {
            self.confirm_close = false;
            self.close_confirmed = true;
            ctx.send_viewport_cmd(ViewportCommand::Close);
        }
    }

    /// Repaints at every refresh while something moves, when a countdown's
    /// display changes, and otherwise only on input.
    fn schedule_repaint(&self, ctx: &egui::Context, now: f64) {
        let after = |s: f64| ctx.request_repaint_after(Duration::from_secs_f64(s.max(0.001)));
        match *self.session.phase() {
            Phase::Start if self.session.measuring_refresh() => ctx.request_repaint(),
            Phase::Playback { .. } => ctx.request_repaint(),
            Phase::Neutral { until, .. } => after(if until > now {
                until - now
            } else {
                PRELOAD_POLL_SECONDS
            }),
            Phase::Response { deadline, .. } => {
                after((deadline - now).min(RESPONSE_REPAINT_SECONDS))
            }
            Phase::Break { until, .. } => {
                if self.session.is_holding() {
                    ctx.request_repaint();
                } else if until > now {
                    // The countdown shows whole seconds: wake when it changes.
                    let rem = until - now;
                    let to_next = rem - (rem.ceil() - 1.0);
                    after(to_next.min(rem));
                }
            }
            _ => {}
        }
    }

    fn start_screen(&mut self, ui: &mut egui::Ui, now: f64) {
        let e = self.session.experiment();
        ui.heading(format!("jphmm session — experiment {}", e.name));
        if !e.description.is_empty() {
            ui.label(&e.description);
        }
        ui.add_space(8.0);
        let resume = self.session.is_resume();
        egui::Grid::new("start")
            .num_columns(2)
            .spacing([12.0, 6.0])
            .show(ui, |ui| {
                let l = ui.label("Subject ID");
                ui.add_enabled(!resume, egui::TextEdit::singleline(&mut self.subject))
                    .labelled_by(l.id);
                ui.end_row();
                let l = ui.label("Age");
                ui.text_edit_singleline(&mut self.age).labelled_by(l.id);
                ui.end_row();
                let l = ui.label("Notes");
                ui.text_edit_singleline(&mut self.notes).labelled_by(l.id);
                ui.end_row();
                ui.label("Experiment file");
                ui.label(e.path.display().to_string());
                ui.end_row();
                let pool = self.session.pool();
                ui.label("Pool");
                ui.label(format!(
                    "{} ({} stimuli, manifest {})",
                    pool.dir.display(),
                    pool.manifest.stimuli.len(),
                    &pool.manifest_hash[..12.min(pool.manifest_hash.len())]
                ));
                ui.end_row();
                ui.label("Protocol");
                ui.label(format!(
                    "{} practice, blocks {:?}; {} s stimuli at {} fps, {} s to respond",
                    e.practice_trials, e.blocks, e.stimulus_seconds, e.fps, e.response_seconds
                ));
                ui.end_row();
                ui.label("Breaks");
                ui.label(format!(
                    "{} after the practice trials, {} between blocks",
                    duration_text(e.break_seconds),
                    duration_text(e.rest_seconds)
                ));
                ui.end_row();
                ui.label("Display");
                ui.label(match self.session.refresh_hz() {
                    Some(hz) => format!("{hz:.1} Hz measured"),
                    None => "measuring refresh rate…".to_string(),
                });
                ui.end_row();
            });
        if let Some(w) = self.session.refresh_warning() {
            ui.colored_label(Color32::from_rgb(220, 60, 40), format!("Warning: {w}"));
        }
        if !self.focused {
            ui.colored_label(
                Color32::from_rgb(220, 60, 40),
                "Warning: this window does not have keyboard focus; click into it before starting, \
                 or the arrow keys and Space will not reach it.",
            );
        }
        if resume {
            ui.label(format!(
                "Resuming an interrupted session at trial {} of {}.",
                self.session.next_trial() + 1,
                self.session.total_trials()
            ));
        }
        let typed = self.subject.trim().to_string();
        if self.prior_notice.as_ref().map(|(s, _)| s) != Some(&typed) {
            let notice = self.session.prior_notice(&typed);
            self.prior_notice = Some((typed, notice));
        }
        let mut refused = false;
        if let Some((_, Some(n))) = &self.prior_notice {
            refused = n.refused;
            let colour = if refused {
                Color32::from_rgb(220, 60, 40)
            } else {
                Color32::from_rgb(230, 160, 40)
            };
            ui.add_space(6.0);
            ui.add(egui::Label::new(RichText::new(format!("{}.", n.head)).color(colour)).wrap());
            if let Some(cmd) = &n.command {
                ui.label(RichText::new("Continue it with:").color(colour));
                ui.add(egui::Label::new(RichText::new(cmd).monospace()).wrap());
            }
            let mut advice = n.advice.clone();
            if let Some(c) = advice.get_mut(..1) {
                c.make_ascii_uppercase();
            }
            ui.label(RichText::new(format!("{advice}.")).color(colour));
        }
        if let Some(err) = &self.error {
            ui.colored_label(Color32::from_rgb(220, 60, 40), err);
        }
        ui.add_space(12.0);
        if ui
            .add_enabled(
                !refused,
                egui::Button::new(RichText::new("Start session").size(20.0)),
            )
            .clicked()
        {
            let mut fields = BTreeMap::new();
            for (k, v) in [("age", &self.age), ("notes", &self.notes)] {
                if !v.trim().is_empty() {
                    fields.insert(k.to_string(), v.trim().to_string());
                }
            }
            let display = ui.input(|i| {
                let ppp = i.pixels_per_point;
                let s = i.viewport().monitor_size.unwrap_or(i.content_rect().size()) * ppp;
                (s.x.round() as u32, s.y.round() as u32)
            });
            let unix_ms = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64);
            let subject = self.subject.trim().to_string();
            self.error = self
                .session
                .begin(now, unix_ms, &subject, fields, Some(display))
                .err()
                .map(|e| e.to_string());
        }
    }

    fn instructions(&mut self, ui: &mut egui::Ui, now: f64) {
        ui.add_space(24.0);
        ui.vertical_centered(|ui| {
            ui.heading(RichText::new("Instructions").size(28.0));
            ui.add_space(16.0);
            ui.label(RichText::new(self.session.experiment().instructions.trim()).size(20.0));
            ui.add_space(24.0);
            if ui.button(RichText::new("Begin").size(22.0)).clicked() {
                self.session.start_trials(now);
            }
        });
    }

    /// Where the two stimuli (and later the two targets) go: same size, side by side.
    fn layout(&self, ui: &egui::Ui) -> Vec2 {
        let (w, h) = self.session.frame_size();
        let avail = ui.available_size();
        let scale = ((avail.x - 3.0 * GAP) / 2.0 / w as f32)
            .min((avail.y - 120.0) / h as f32)
            .max(0.1);
        Vec2::new(w as f32 * scale, h as f32 * scale)
    }

    fn playback(&mut self, ui: &mut egui::Ui) {
        let size = self.layout(ui);
        let Some((k, l, r)) = self.session.frames() else {
            return;
        };
        let key = (self.session.next_trial(), k);
        let to_color = |img: &image::RgbImage| {
            ColorImage::from_rgb([img.width() as usize, img.height() as usize], img.as_raw())
        };
        match &mut self.textures {
            Some([tl, tr]) => {
                if self.uploaded != Some(key) {
                    tl.set(to_color(l), TextureOptions::LINEAR);
                    tr.set(to_color(r), TextureOptions::LINEAR);
                }
            }
            None => {
                let ctx = ui.ctx();
                self.textures = Some([
                    ctx.load_texture("left", to_color(l), TextureOptions::LINEAR),
                    ctx.load_texture("right", to_color(r), TextureOptions::LINEAR),
                ]);
            }
        }
        self.uploaded = Some(key);
        let [tl, tr] = self.textures.as_ref().expect("set above");
        centred_pair(ui, size, |ui, i| {
            ui.add(egui::Image::new(if i == 0 { tl } else { tr }).fit_to_exact_size(size));
        });
    }

    fn response(&mut self, ui: &mut egui::Ui, now: f64) {
        let size = self.layout(ui);
        let remaining = self.session.remaining(now).unwrap_or(0.0);
        let total = self.session.experiment().response_seconds;
        let mut chosen = None;
        centred_pair(ui, size, |ui, i| {
            let (label, side) = if i == 0 {
                ("Left", Side::Left)
            } else {
                ("Right", Side::Right)
            };
            let b = egui::Button::new(RichText::new(label).size(32.0)).min_size(size);
            if ui.add(b).clicked() {
                chosen = Some(side);
            }
        });
        if let Some(side) = chosen {
            self.session.respond(side, now);
        }
        ui.add_space(16.0);
        ui.vertical_centered(|ui| {
            ui.label(RichText::new("Which one looked more realistic? Click it, or press the left / right arrow key.").size(22.0));
            ui.label(RichText::new(format!("{remaining:.1} s left")).size(20.0));
            ui.add(egui::ProgressBar::new((remaining / total) as f32).desired_width(size.x * 2.0));
        });
    }

    fn break_screen(&mut self, ui: &mut egui::Ui, kind: BreakKind, now: f64) {
        let e = self.session.experiment();
        let title = match kind {
            BreakKind::AfterPractice => e.break_message.clone(),
            BreakKind::Rest(b) => format!("Rest — block {b} of {} done", e.blocks.len()),
        };
        let over = self.session.break_over(now);
        let remaining = self.session.remaining(now).unwrap_or(0.0);
        let hold = self.session.hold_progress(now);
        let mut cont = false;
        ui.add_space(40.0);
        ui.vertical_centered(|ui| {
            ui.heading(RichText::new(title).size(28.0));
            ui.add_space(16.0);
            if over {
                ui.label(RichText::new("Ready when you are.").size(22.0));
                cont = ui.button(RichText::new("Continue").size(22.0)).clicked();
            } else {
                let s = remaining.ceil() as u64;
                ui.label(RichText::new(format!("{}:{:02}", s / 60, s % 60)).size(40.0));
                ui.add_space(24.0);
                ui.label(format!(
                    "Experimenter: hold Space for {HOLD_TO_CONTINUE_SECONDS:.0} s to continue early."
                ));
                if hold > 0.0 {
                    ui.add(egui::ProgressBar::new(hold as f32).desired_width(240.0));
                }
            }
        });
        if cont {
            self.session.continue_after_break(now);
        }
    }

    fn end_screen(&mut self, ui: &mut egui::Ui) {
        ui.add_space(40.0);
        ui.vertical_centered(|ui| {
            ui.heading(RichText::new("Thank you! The session is complete.").size(28.0));
            if let Some((csv, _)) = self.session.paths() {
                ui.label(format!("Results: {}", csv.display()));
            }
            ui.label("You may close this window.");
        });
    }

    fn failed(&mut self, ui: &mut egui::Ui, msg: &str) {
        ui.colored_label(
            Color32::from_rgb(220, 60, 40),
            RichText::new(msg).size(20.0),
        );
        ui.label("The trials recorded so far are kept; continue the session with --resume.");
    }
}

/// A duration for the start screen: `2 min`, `90 s`, `none` for 0.
fn duration_text(seconds: f64) -> String {
    if seconds <= 0.0 {
        "none".into()
    } else if seconds >= 60.0 && (seconds / 60.0).fract() == 0.0 {
        format!("{} min", seconds / 60.0)
    } else {
        format!("{seconds} s")
    }
}

/// The phase's name, for log messages.
fn phase_name(p: &Phase) -> &'static str {
    match p {
        Phase::Start => "start screen",
        Phase::Instructions => "instructions",
        Phase::Neutral { .. } => "neutral interval",
        Phase::Playback { .. } => "playback",
        Phase::Response { .. } => "response window",
        Phase::Break { .. } => "break",
        Phase::Paused { .. } => "close question",
        Phase::End => "end screen",
        Phase::Failed(_) => "failure screen",
    }
}

impl eframe::App for SessionApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        SessionApp::ui(self, ui);
    }
}

const GAP: f32 = 24.0;

/// A blank screen with a fixation cross (the neutral interval).
fn fixation(ui: &mut egui::Ui) {
    let r = ui.max_rect();
    ui.painter().text(
        r.center(),
        egui::Align2::CENTER_CENTER,
        "+",
        egui::FontId::proportional(40.0),
        Color32::GRAY,
    );
}

/// Two equally sized cells, side by side, centred; `add(ui, 0)` is the left one.
fn centred_pair(ui: &mut egui::Ui, size: Vec2, mut add: impl FnMut(&mut egui::Ui, usize)) {
    let avail = ui.available_width();
    let pad = ((avail - 2.0 * size.x - GAP) / 2.0).max(0.0);
    ui.add_space(24.0);
    ui.with_layout(Layout::left_to_right(Align::Min), |ui| {
        ui.add_space(pad);
        add(ui, 0);
        ui.add_space(GAP);
        add(ui, 1);
    });
}
