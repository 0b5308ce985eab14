//! The fit tab: pick a measurement (typed, dropped or browsed), choose the ISF form or an
//! analytic model, submit, follow the DCA's δ live from the job's events, and cancel.

use std::ops::ControlFlow;
use std::path::PathBuf;

use eframe::egui;
use proto::JobState;

use super::browser::{self, Browse, Browsed};
use super::{Msg, Studio, describe};

/// Where a fit submitted from the Studio is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FitPhase {
    /// Nothing submitted yet.
    #[default]
    Idle,
    /// The measurement is being uploaded.
    Uploading,
    /// The upload or the submission failed (the error is in the top bar).
    NotSubmitted,
    /// The server's job, in the state it last reported.
    Job(JobState),
}

impl FitPhase {
    /// Whether the fit may still change (Start is disabled, Cancel enabled).
    pub fn running(self) -> bool {
        matches!(
            self,
            FitPhase::Uploading | FitPhase::Job(JobState::Queued | JobState::Running)
        )
    }

    /// Whether the fit has ended, well or not.
    pub fn ended(self) -> bool {
        matches!(
            self,
            FitPhase::NotSubmitted
                | FitPhase::Job(JobState::Succeeded | JobState::Failed | JobState::Cancelled)
        )
    }

    pub fn label(self) -> &'static str {
        match self {
            FitPhase::Idle => "-",
            FitPhase::Uploading => "uploading",
            FitPhase::NotSubmitted => "not submitted",
            FitPhase::Job(s) => s.as_str(),
        }
    }
}

/// The live state of a submitted fit.
#[derive(Debug, Default)]
pub struct FitRun {
    pub job: Option<String>,
    /// (iteration count, δ) of every DCA iteration seen.
    pub deltas: Vec<[f64; 2]>,
    pub phase: FitPhase,
    /// The material it made, once it succeeded.
    pub material: Option<String>,
}

impl Studio {
    /// Submits a fit of the file at `fit_path` and follows its events.
    pub fn start_fit(&mut self) {
        self.fit = FitRun {
            phase: FitPhase::Uploading,
            ..Default::default()
        };
        let name = Some(self.fit_name.trim().to_string()).filter(|n| !n.is_empty());
        let tags = Some(super::library::parse_tags(&self.fit_tags)).filter(|t| !t.is_empty());
        let path = PathBuf::from(self.fit_path.trim());
        let (coeffs, model, form, lobes) = (
            self.fit_coeffs,
            self.fit_model.clone(),
            self.fit_form,
            self.fit_lobes,
        );
        let (client, tx, ctx) = (self.client.clone(), self.tx.clone(), self.ctx.clone());
        std::thread::spawn(move || {
            let repaint = || {
                if let Some(c) = &ctx {
                    c.request_repaint();
                }
            };
            let request = client.upload_file(&path).and_then(|info| {
                let common = proto::FitCommon {
                    measurement: info.id,
                    name,
                    tags,
                    time_budget_s: None,
                    refit: None,
                };
                let req = if model == "isf" {
                    proto::FitRequest::Isf(proto::IsfFitRequest {
                        common,
                        coeffs: Some(coeffs),
                        form: Some(form),
                        ..Default::default()
                    })
                } else {
                    proto::FitRequest::Analytic(proto::AnalyticFitRequest {
                        common,
                        model: model.clone(),
                        lobes: Some(lobes),
                        ..Default::default()
                    })
                };
                client.fit(&req)
            });
            let job = match request {
                Ok(created) => created.id,
                Err(e) => {
                    let _ = tx.send(Msg::FitStarted(Err(describe(&e))));
                    repaint();
                    return;
                }
            };
            let _ = tx.send(Msg::FitStarted(Ok(job.to_string())));
            repaint();
            let ended = client.follow(&job, |ev| {
                let _ = tx.send(Msg::FitEvent(ev.clone()));
                repaint();
                ControlFlow::Continue(())
            });
            let _ = tx.send(Msg::FitEnded(
                ended.map(|_| job.into_string()).map_err(|e| describe(&e)),
            ));
            repaint();
        });
    }

    pub fn cancel_fit(&mut self) {
        if let Some(job) = self.fit.job.clone() {
            self.spawn(move |c| {
                Msg::FitEnded(
                    c.cancel(&job)
                        .map(|j| j.id.into_string())
                        .map_err(|e| describe(&e)),
                )
            });
        }
    }

    pub(super) fn fit_ui(&mut self, ui: &mut egui::Ui) {
        egui::CentralPanel::default().show(ui, |ui| {
            ui.heading("Fit a measurement");
            let label = ui.label("Measurement file (drop one on the window, or give its path)");
            ui.add(egui::TextEdit::singleline(&mut self.fit_path).hint_text("path"))
                .labelled_by(label.id);
            ui.horizontal(|ui| {
                let l = ui.label("Name");
                ui.add(
                    egui::TextEdit::singleline(&mut self.fit_name)
                        .hint_text("the file's name")
                        .desired_width(200.0),
                )
                .labelled_by(l.id);
                let l = ui.label("Tags");
                ui.add(
                    egui::TextEdit::singleline(&mut self.fit_tags)
                        .hint_text("comma-separated")
                        .desired_width(200.0),
                )
                .labelled_by(l.id);
            });
            ui.horizontal(|ui| {
                ui.label("Model");
                for m in ["isf", "ggx", "cook-torrance", "blinn-phong"] {
                    ui.selectable_value(&mut self.fit_model, m.to_string(), m);
                }
            });
            if ui.button("Browse…").clicked() {
                browser::list(
                    &self.worker(),
                    Browse::Measurement,
                    browser::start_dir(&self.fit_path),
                );
            }
            if let Some(b) = &self.browser {
                match b.ui(ui) {
                    Browsed::Nothing => {}
                    Browsed::Enter(dir) => browser::list(&self.worker(), Browse::Measurement, dir),
                    Browsed::Pick(path) => {
                        self.fit_path = path.display().to_string();
                        self.browser = None;
                    }
                    Browsed::Close => self.browser = None,
                }
            }
            if self.fit_model == "isf" {
                ui.horizontal(|ui| {
                    ui.label("Form");
                    ui.selectable_value(&mut self.fit_form, proto::Form::Curves, "curves");
                    ui.selectable_value(&mut self.fit_form, proto::Form::Surface, "surface");
                });
                let per = if self.fit_form == proto::Form::Curves {
                    "coefficients per curve"
                } else {
                    "coefficients"
                };
                ui.add(egui::Slider::new(&mut self.fit_coeffs, 3..=20).text(per));
            } else {
                ui.add(egui::Slider::new(&mut self.fit_lobes, 1..=3).text("lobes"));
            }
            ui.horizontal(|ui| {
                let running = self.fit.phase.running();
                if ui
                    .add_enabled(!running, egui::Button::new("Start fit"))
                    .clicked()
                {
                    self.start_fit();
                }
                if ui
                    .add_enabled(
                        running && self.fit.job.is_some(),
                        egui::Button::new("Cancel fit"),
                    )
                    .clicked()
                {
                    self.cancel_fit();
                }
                ui.label(format!("Job state: {}", self.fit.phase.label()));
            });
            if let Some(m) = &self.fit.material {
                ui.label(format!("New material {m}, opened in the 3-D viewer"));
            }
            ui.label(format!(
                "{} iterations seen (log10 δ per iteration)",
                self.fit.deltas.len()
            ));
            egui_plot::Plot::new("delta")
                .height(220.0)
                .show(ui, |plot| {
                    plot.line(egui_plot::Line::new("log10 delta", self.fit.deltas.clone()));
                });
        });
    }
}
