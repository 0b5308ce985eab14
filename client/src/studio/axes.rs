//! Axes for the Studio's hand-drawn plots (the curve editor's canvases): the map between
//! plot coordinates (x ∈ [0, 1], σ linear or log₁₀) and the screen, and the ticks and
//! labels drawn around it.

use eframe::egui;

/// A canvas's map between (x, σ) and the screen: x across, σ up, linear or log₁₀.
#[derive(Debug, Clone, Copy)]
pub struct Mapping {
    /// The plot area inside the canvas (the axes' labels sit outside it).
    pub plot: egui::Rect,
    pub y_max: f64,
    /// The bottom of a log scale (four decades below the top).
    pub y_min: f64,
    pub log: bool,
}

impl Mapping {
    pub fn to_screen(&self, x: f64, y: f64) -> egui::Pos2 {
        let t = if self.log {
            ((y.max(self.y_min) / self.y_min).log10() / (self.y_max / self.y_min).log10())
                .clamp(0.0, 1.0)
        } else {
            (y / self.y_max).clamp(0.0, 1.0)
        };
        egui::pos2(
            self.plot.min.x + x as f32 * self.plot.width(),
            self.plot.max.y - t as f32 * self.plot.height(),
        )
    }

    pub fn from_screen(&self, p: egui::Pos2) -> [f64; 2] {
        let x = f64::from((p.x - self.plot.min.x) / self.plot.width()).clamp(0.0, 1.0);
        let t = f64::from((self.plot.max.y - p.y) / self.plot.height()).clamp(0.0, 1.05);
        let y = if self.log {
            self.y_min * (self.y_max / self.y_min).powf(t)
        } else {
            t * self.y_max
        };
        [x, y]
    }

    /// The σ axis's ticks: every decade on a log scale, 0, half and the top on a linear
    /// one, each with its label.
    pub fn y_ticks(&self) -> Vec<(f64, String)> {
        if self.log {
            let (lo, hi) = (
                self.y_min.log10().ceil() as i32,
                self.y_max.log10().floor() as i32,
            );
            (lo..=hi)
                .map(|k| (10f64.powi(k), format!("1e{k}")))
                .collect()
        } else {
            [0.0, 0.5, 1.0]
                .into_iter()
                .map(|f| {
                    let v = f * self.y_max;
                    (v, short(v))
                })
                .collect()
        }
    }

    /// Axes with ticks and labels: x ∈ [0, 1] named `x_name` below, σ on the left.
    pub fn draw_axes(&self, painter: &egui::Painter, x_name: &str) {
        let stroke = egui::Stroke::new(1.0, egui::Color32::from_gray(90));
        let text = egui::Color32::from_gray(150);
        let font = egui::FontId::proportional(10.0);
        let p = self.plot;
        painter.line_segment([p.left_bottom(), p.right_bottom()], stroke);
        painter.line_segment([p.left_bottom(), p.left_top()], stroke);
        for k in 0..=4 {
            let x = p.min.x + p.width() * k as f32 / 4.0;
            painter.line_segment(
                [egui::pos2(x, p.max.y), egui::pos2(x, p.max.y + 3.0)],
                stroke,
            );
            painter.text(
                egui::pos2(x, p.max.y + 4.0),
                egui::Align2::CENTER_TOP,
                short(k as f64 / 4.0),
                font.clone(),
                text,
            );
        }
        painter.text(
            egui::pos2(p.max.x, p.max.y - 2.0),
            egui::Align2::RIGHT_BOTTOM,
            x_name,
            font.clone(),
            text,
        );
        for (v, label) in self.y_ticks() {
            let y = self.to_screen(0.0, v).y;
            painter.line_segment(
                [egui::pos2(p.min.x - 3.0, y), egui::pos2(p.min.x, y)],
                stroke,
            );
            painter.text(
                egui::pos2(p.min.x - 5.0, y),
                egui::Align2::RIGHT_CENTER,
                label,
                font.clone(),
                text,
            );
        }
        painter.text(
            egui::pos2(p.min.x + 4.0, p.min.y),
            egui::Align2::LEFT_TOP,
            "σ",
            font,
            text,
        );
    }
}

/// A tick label: up to three significant digits, exponent form beyond [0.01, 1000).
fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (0.01..1000.0).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(log: bool) -> Mapping {
        Mapping {
            plot: egui::Rect::from_min_max(egui::pos2(50.0, 20.0), egui::pos2(290.0, 200.0)),
            y_max: 31.6,
            y_min: 31.6e-4,
            log,
        }
    }

    #[test]
    fn ticks_cover_the_axis_and_sit_on_it() {
        let log = map(true);
        let ticks: Vec<f64> = log.y_ticks().iter().map(|t| t.0).collect();
        assert_eq!(ticks, [1e-2, 1e-1, 1.0, 1e1]);
        assert_eq!(log.y_ticks()[0].1, "1e-2");
        for (v, _) in log.y_ticks() {
            let y = log.to_screen(0.0, v).y;
            assert!((log.plot.min.y..=log.plot.max.y).contains(&y), "{v} at {y}");
        }
        let linear = map(false);
        let labels: Vec<String> = linear.y_ticks().into_iter().map(|t| t.1).collect();
        assert_eq!(labels, ["0", "15.8", "31.6"]);
        assert_eq!(linear.to_screen(0.0, 0.0).y, linear.plot.max.y);
        assert_eq!(short(0.25), "0.25");
        assert_eq!(short(1.0), "1");
        assert_eq!(short(2.5e-4), "2.5e-4");
    }
}
