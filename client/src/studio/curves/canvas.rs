//! The curve editor's canvases: one per boundary curve, with its axes, every channel's
//! fitted and edited curve, and the handles P₀ and P₁ that a drag moves (each drag one
//! undoable step).

use eframe::egui;

use super::{Curve, CurveEditor, Handle, Mapping, pick, pick_copy};

impl CurveEditor {
    /// The largest height any channel's curves (edited and fitted) or control points
    /// reach, sampled at 65 abscissae.
    fn y_max(&self) -> f64 {
        let mut m = 0.0f64;
        for c in 0..3 {
            let (y, r, s) = self.curves(c);
            m = m.max(y).max(r.control[1]).max(s.control[1]);
            let fitted = &self.fitted.channels[c];
            for k in 0..=64 {
                let x = k as f64 / 64.0;
                m = m
                    .max(fitted.lobe(x, 0.0))
                    .max(fitted.lobe(0.0, x))
                    .max(r.eval(x))
                    .max(s.eval(x));
            }
        }
        if m.is_finite() && m > 0.0 {
            m * 1.1
        } else {
            1.0
        }
    }

    /// How a canvas of `rect` maps (x, σ) to the screen.
    pub fn mapping(&self, rect: egui::Rect) -> Mapping {
        let y_max = self.frozen_y_max.unwrap_or_else(|| self.y_max());
        Mapping {
            // Room on the left and below for the axes' labels.
            plot: egui::Rect::from_min_max(
                rect.min + egui::vec2(52.0, 20.0),
                rect.max - egui::vec2(10.0, 22.0),
            ),
            y_max,
            y_min: y_max * 1e-4,
            log: self.log_scale,
        }
    }

    /// Where a curve's control point P₁ is drawn on a canvas of `rect`.
    pub fn control_on_screen(&self, curve: Curve, rect: egui::Rect) -> egui::Pos2 {
        let (_, r, s) = self.curves(self.channel);
        let c = pick_copy(curve, r, s).control;
        self.mapping(rect).to_screen(c[0], c[1])
    }

    /// One curve's canvas: x ∈ [0, 1] across, σ up (linear, or log₁₀ over four decades).
    pub(super) fn canvas(&mut self, ui: &mut egui::Ui, curve: Curve) {
        let size = egui::vec2(300.0, 220.0);
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::drag());
        let title = match curve {
            Curve::R => "r curve sigma(r, 0)",
            Curve::S => "s curve sigma(0, s)",
        };
        response.widget_info(|| egui::WidgetInfo::labeled(egui::WidgetType::Other, true, title));
        let map = self.mapping(rect);
        let to_screen = |x: f64, y: f64| map.to_screen(x, y);
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 4.0, egui::Color32::from_gray(24));
        painter.text(
            rect.left_top() + egui::vec2(6.0, 2.0),
            egui::Align2::LEFT_TOP,
            title,
            egui::FontId::proportional(12.0),
            egui::Color32::GRAY,
        );
        map.draw_axes(
            &painter,
            match curve {
                Curve::R => "r",
                Curve::S => "s",
            },
        );
        self.draw_channels(&painter, &map, curve);
        let (y0, r, s) = self.curves(self.channel);
        let bz = pick_copy(curve, r, s);
        let p0 = to_screen(0.0, y0);
        let p1 = to_screen(bz.control[0], bz.control[1]);
        let p2 = to_screen(1.0, 0.0);
        painter.add(egui::Shape::dashed_line(
            &[p0, p1, p2],
            egui::Stroke::new(1.0, egui::Color32::LIGHT_GRAY),
            4.0,
            3.0,
        ));
        painter.circle_filled(p0, 5.0, egui::Color32::WHITE);
        painter.rect_filled(
            egui::Rect::from_center_size(p1, egui::vec2(9.0, 9.0)),
            1.0,
            egui::Color32::WHITE,
        );
        self.drag_handles(ui, &response, curve, &map, [p0, p1]);
    }

    /// Every channel's edited curve (bold for the one being edited) over its fitted
    /// lobe (faint).
    fn draw_channels(&self, painter: &egui::Painter, map: &Mapping, curve: Curve) {
        let to_screen = |x: f64, y: f64| map.to_screen(x, y);
        let colours = [
            egui::Color32::from_rgb(230, 90, 80),
            egui::Color32::from_rgb(90, 200, 110),
            egui::Color32::from_rgb(90, 140, 240),
        ];
        for c in 0..3 {
            let (_, r, s) = self.curves(c);
            let bz = pick_copy(curve, r, s);
            let edited: Vec<egui::Pos2> = (0..=96)
                .map(|k| {
                    let p = bz.point(k as f64 / 96.0);
                    to_screen(p[0], p[1])
                })
                .collect();
            let fitted: Vec<egui::Pos2> = (0..=96)
                .map(|k| {
                    let x = k as f64 / 96.0;
                    // The fitted lobe, what the edited Bézier curves stand for (the base
                    // is a number of its own in the editor).
                    let y = match curve {
                        Curve::R => self.fitted.channels[c].lobe(x, 0.0),
                        Curve::S => self.fitted.channels[c].lobe(0.0, x),
                    };
                    to_screen(x, y)
                })
                .collect();
            let faint = colours[c].gamma_multiply(0.35);
            painter.add(egui::Shape::line(fitted, egui::Stroke::new(1.0, faint)));
            let width = if c == self.channel { 2.5 } else { 1.0 };
            painter.add(egui::Shape::line(
                edited,
                egui::Stroke::new(width, colours[c]),
            ));
        }
    }

    /// Dragging: the handle nearest the press (within 14 px) follows the pointer; the
    /// whole drag is one undoable step. `handles` are P₀ and P₁ on screen.
    fn drag_handles(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        curve: Curve,
        map: &Mapping,
        handles: [egui::Pos2; 2],
    ) {
        let [p0, p1] = handles;
        let from_screen = |p: egui::Pos2| map.from_screen(p);
        if response.drag_started()
            && let Some(pos) = ui
                .input(|i| i.pointer.press_origin())
                .or_else(|| response.interact_pointer_pos())
        {
            let handle = if pos.distance(p1) <= 14.0 {
                Some(Handle::Control)
            } else if pos.distance(p0) <= 14.0 {
                Some(Handle::Start)
            } else {
                None
            };
            self.drag = handle.map(|h| (curve, h, self.model.clone()));
            if self.drag.is_some() {
                self.frozen_y_max = Some(map.y_max);
            }
        }
        if response.dragged()
            && let (Some((c, handle, _)), Some(pos)) =
                (self.drag.clone(), response.interact_pointer_pos())
            && c == curve
        {
            let [x, y] = from_screen(pos);
            match handle {
                Handle::Control => self.change(|_, r, s| pick(curve, r, s).control = [x, y]),
                Handle::Start => self.change(|y0, _, _| *y0 = y),
            }
        }
        if response.drag_stopped()
            && let Some((c, _, before)) = self.drag.take()
            && c == curve
        {
            self.frozen_y_max = None;
            if before != self.model {
                self.history.push(before);
                self.future.clear();
            }
        }
    }
}
