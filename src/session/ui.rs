//! The session window (eframe/egui). It only draws the [`Session`]'s state and
//! forwards input to it; all timing and recording live in [`super::logic`].
//!
//! Time is read from `ui.input(|i| i.time)` — eframe's monotonic clock in the
//! real window, the harness's simulated clock in tests. Responses: click the
//! **Left** / **Right** target, or press the left / right arrow key. A break
//! is ended early by holding **Space** for
//! [`super::logic::HOLD_TO_CONTINUE_SECONDS`]; once its countdown is over the
//! subject clicks **Continue**.

use super::logic::{BreakKind, Phase, Session, HOLD_TO_CONTINUE_SECONDS};
use crate::results::Side;
use egui::{
    Align, Color32, ColorImage, Key, Layout, RichText, TextureHandle, TextureOptions, Vec2,
};
use std::collections::BTreeMap;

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
        }
    }

    /// The session being run.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Draws one frame and handles its input. Requests continuous repaints, so
    /// that playback is presented at every display refresh.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let now = ui.input(|i| i.time);
        self.session.tick(now);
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
            Phase::End => self.end_screen(ui),
            Phase::Failed(msg) => self.failed(ui, &msg),
        });
        ui.ctx().request_repaint();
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
        if resume {
            ui.label(format!(
                "Resuming an interrupted session at trial {} of {}.",
                self.session.next_trial() + 1,
                self.session.total_trials()
            ));
        }
        if let Some(err) = &self.error {
            ui.colored_label(Color32::from_rgb(220, 60, 40), err);
        }
        ui.add_space(12.0);
        if ui
            .button(RichText::new("Start session").size(20.0))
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
