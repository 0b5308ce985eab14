//! Plots as PNG, drawn straight into an `image` buffer with a built-in 3×5 pixel font
//! (no font files, no system libraries):
//! - the ISF over the (r, s) triangle, measured cluster medians beside the fit, on a
//!   log colour scale (the thesis's Fig. 3.5);
//! - the two boundary curves σ(r, 0) and σ(0, s), fitted lines with the measured
//!   medians on the axes as crosses, log σ (Fig. 3.6);
//! - δ per DCA iteration of each channel's chosen model (log δ).
//!
//! Channels are drawn in their own colour (r, g, b) except the heat map, which shows
//! luminance 0.2126 r + 0.7152 g + 0.0722 b.

use brdf::cluster::IsfData;
use brdf::model::IsfModel;
use image::{Rgba, RgbaImage};

use crate::post::heat;

const BG: Rgba<u8> = Rgba([250, 250, 248, 255]);
const INK: Rgba<u8> = Rgba([40, 40, 45, 255]);
const GRID: Rgba<u8> = Rgba([215, 215, 210, 255]);
const EMPTY: Rgba<u8> = Rgba([200, 200, 200, 255]);
const CHANNEL: [Rgba<u8>; 3] = [
    Rgba([205, 40, 40, 255]),
    Rgba([30, 150, 50, 255]),
    Rgba([40, 70, 210, 255]),
];
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// 3×5 glyphs, one row per entry, bit 2 = left column.
fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        ',' => [0, 0, 0, 2, 4],
        '=' => [0, 7, 0, 7, 0],
        ':' => [0, 2, 0, 2, 0],
        '|' => [2, 2, 2, 2, 2],
        'a' => [0, 6, 1, 7, 7],
        'c' => [0, 7, 4, 4, 7],
        'd' => [1, 1, 7, 5, 7],
        'e' => [2, 5, 7, 4, 3],
        'f' => [3, 4, 6, 4, 4],
        'g' => [7, 5, 7, 1, 6],
        'h' => [4, 4, 7, 5, 5],
        'i' => [2, 0, 2, 2, 2],
        'l' => [6, 2, 2, 2, 7],
        'm' => [0, 7, 7, 5, 5],
        'n' => [0, 6, 5, 5, 5],
        'o' => [0, 7, 5, 5, 7],
        'p' => [7, 5, 7, 4, 4],
        'r' => [0, 5, 6, 4, 4],
        's' => [3, 4, 2, 1, 6],
        't' => [4, 7, 4, 4, 3],
        'u' => [0, 5, 5, 5, 7],
        'v' => [0, 5, 5, 5, 2],
        'x' => [0, 5, 2, 2, 5],
        'k' => [4, 5, 6, 5, 5],
        'w' => [0, 5, 5, 7, 7],
        'b' => [4, 4, 6, 5, 6],
        'j' => [1, 0, 1, 1, 6],
        'q' => [7, 5, 7, 1, 1],
        'z' => [0, 7, 2, 4, 7],
        '/' => [1, 1, 2, 4, 4],
        '_' => [0, 0, 0, 0, 7],
        'y' => [5, 5, 7, 1, 6],
        'E' => [7, 4, 7, 4, 7],
        'R' => [6, 5, 6, 5, 5],
        'G' => [7, 4, 5, 5, 7],
        'B' => [6, 5, 6, 5, 6],
        _ => [0; 5],
    }
}

/// Draws `text` with its top-left at (x, y), each font pixel `k`×`k`.
pub fn text(img: &mut RgbaImage, x: i32, y: i32, text: &str, k: i32, color: Rgba<u8>) {
    for (n, c) in text.chars().enumerate() {
        let rows = glyph(c);
        for (row, bits) in rows.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    fill(
                        img,
                        x + (n as i32 * 4 + col) * k,
                        y + row as i32 * k,
                        k,
                        k,
                        color,
                    );
                }
            }
        }
    }
}

fn fill(img: &mut RgbaImage, x: i32, y: i32, w: i32, h: i32, color: Rgba<u8>) {
    for yy in y.max(0)..(y + h).min(img.height() as i32) {
        for xx in x.max(0)..(x + w).min(img.width() as i32) {
            img.put_pixel(xx as u32, yy as u32, color);
        }
    }
}

fn put(img: &mut RgbaImage, x: i32, y: i32, color: Rgba<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, color);
    }
}

fn line(img: &mut RgbaImage, (x0, y0): (f64, f64), (x1, y1): (f64, f64), color: Rgba<u8>) {
    let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as i32).max(1);
    for k in 0..=steps {
        let t = k as f64 / steps as f64;
        let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
        put(img, x.round() as i32, y.round() as i32, color);
        put(img, x.round() as i32, y.round() as i32 + 1, color);
    }
}

fn cross(img: &mut RgbaImage, x: f64, y: f64, color: Rgba<u8>) {
    let (x, y) = (x.round() as i32, y.round() as i32);
    for d in -2..=2 {
        put(img, x + d, y + d, color);
        put(img, x + d, y - d, color);
    }
}

/// A short number label: 3 significant digits, exponent form outside [1e-2, 1e3).
pub fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e3).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// A plot frame: the pixel box of the data area and its value ranges.
struct Frame {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    /// Value ranges; y is log10 when `log_y`.
    xr: (f64, f64),
    yr: (f64, f64),
    log_y: bool,
}

impl Frame {
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let y = if self.log_y { y.max(1e-300).log10() } else { y };
        let fx = (x - self.xr.0) / (self.xr.1 - self.xr.0);
        let fy = ((y - self.yr.0) / (self.yr.1 - self.yr.0)).clamp(-0.02, 1.02);
        (self.x0 + fx * self.w, self.y0 + (1.0 - fy) * self.h)
    }

    fn axes(&self, img: &mut RgbaImage, x_name: &str, y_name: &str) {
        for k in 0..=4 {
            let t = k as f64 / 4.0;
            let gx = self.x0 + t * self.w;
            let gy = self.y0 + t * self.h;
            line(img, (gx, self.y0), (gx, self.y0 + self.h), GRID);
            line(img, (self.x0, gy), (self.x0 + self.w, gy), GRID);
            let xv = self.xr.0 + t * (self.xr.1 - self.xr.0);
            text(
                img,
                gx as i32 - 6,
                (self.y0 + self.h) as i32 + 6,
                &label(xv),
                2,
                INK,
            );
            let yv = self.yr.1 - t * (self.yr.1 - self.yr.0);
            let yl = if self.log_y {
                label(10f64.powf(yv))
            } else {
                label(yv)
            };
            text(
                img,
                self.x0 as i32 - 8 * yl.len() as i32 - 6,
                gy as i32 - 5,
                &yl,
                2,
                INK,
            );
        }
        line(
            img,
            (self.x0, self.y0 + self.h),
            (self.x0 + self.w, self.y0 + self.h),
            INK,
        );
        line(img, (self.x0, self.y0), (self.x0, self.y0 + self.h), INK);
        text(
            img,
            (self.x0 + self.w / 2.0) as i32 - 4 * x_name.len() as i32,
            (self.y0 + self.h) as i32 + 22,
            x_name,
            2,
            INK,
        );
        text(img, self.x0 as i32 - 4, self.y0 as i32 - 16, y_name, 2, INK);
    }
}

fn luminance(v: [f64; 3]) -> f64 {
    LUMA[0] * v[0] + LUMA[1] * v[1] + LUMA[2] * v[2]
}

/// Log colour of σ between `lo` and `hi`.
fn heat_log(v: f64, lo: f64, hi: f64) -> Rgba<u8> {
    let t = ((v.max(lo).log10() - lo.log10()) / (hi.log10() - lo.log10())) as f32;
    let c = heat(t);
    Rgba([c[0], c[1], c[2], 255])
}

/// Measured cluster medians beside the fitted σ over the (r, s) triangle (luminance, log
/// scale over four decades below the largest measured value). Each panel is `side`².
pub fn isf_heatmap(data: &IsfData, model: &IsfModel, side: u32) -> RgbaImage {
    let margin = 60u32;
    let mut img = RgbaImage::from_pixel(2 * side + 3 * margin, side + 2 * margin, BG);
    // Luminance of every cluster: clusters of the three channels share (r, s) cells.
    let n = side as usize;
    let mut sum = vec![0.0f64; n * n];
    let mut count = vec![0u32; n * n];
    for (c, ch) in data.channels.iter().enumerate() {
        for k in &ch.clusters {
            let i = ((k.r * n as f64) as usize).min(n - 1);
            let j = ((k.s * n as f64) as usize).min(n - 1);
            sum[j * n + i] += LUMA[c] * k.sigma;
            count[j * n + i] += 1;
        }
    }
    // Three channels per cell on average: luminance ≈ 3·mean of the weighted values.
    let measured: Vec<Option<f64>> = sum
        .iter()
        .zip(&count)
        .map(|(s, &c)| (c > 0).then(|| 3.0 * s / c as f64))
        .collect();
    // MERL's θ_h grid leaves rows of empty cells between its s values: show each empty
    // cell as the nearest measured cell of its column within 4 cells (display only).
    let measured: Vec<Option<f64>> = (0..n * n)
        .map(|idx| {
            let (i, j) = (idx % n, idx / n);
            (0..=4usize).find_map(|d| {
                let below = j.checked_sub(d).and_then(|jj| measured[jj * n + i]);
                let above = (j + d < n).then(|| measured[(j + d) * n + i]).flatten();
                below.or(above)
            })
        })
        .collect();
    let hi = measured
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(*v))
        .max(1e-12);
    let lo = hi * 1e-4;
    for (panel, name) in [(0u32, "measured"), (1, "fit")] {
        let ox = margin + panel * (side + margin);
        for j in 0..side {
            for i in 0..side {
                let (r, s) = (
                    (i as f64 + 0.5) / side as f64,
                    (j as f64 + 0.5) / side as f64,
                );
                if r + s > 1.0 {
                    continue;
                }
                let color = if panel == 0 {
                    measured[j as usize * n + i as usize].map_or(EMPTY, |v| heat_log(v, lo, hi))
                } else {
                    heat_log(luminance(model.sigma(r, s)), lo, hi)
                };
                img.put_pixel(ox + i, margin + side - 1 - j, color);
            }
        }
        let frame = Frame {
            x0: ox as f64,
            y0: margin as f64,
            w: side as f64,
            h: side as f64,
            xr: (0.0, 1.0),
            yr: (0.0, 1.0),
            log_y: false,
        };
        frame.axes(&mut img, "r", "s");
        text(&mut img, ox as i32 + side as i32 / 2 - 16, 8, name, 3, INK);
    }
    // The colour bar, with its ends labelled.
    let bar_x = (2 * side + 2 * margin + 10) as i32;
    for y in 0..side as i32 {
        let t = 1.0 - y as f32 / side as f32;
        let c = heat(t);
        fill(
            &mut img,
            bar_x,
            margin as i32 + y,
            14,
            1,
            Rgba([c[0], c[1], c[2], 255]),
        );
    }
    text(&mut img, bar_x - 4, margin as i32 - 14, &label(hi), 2, INK);
    text(
        &mut img,
        bar_x - 4,
        (margin + side) as i32 + 4,
        &label(lo),
        2,
        INK,
    );
    img
}

/// σ(r, 0) and σ(0, s): fitted curves as lines, measured axis medians as crosses.
pub fn boundary_curves(data: &IsfData, model: &IsfModel, side: u32) -> RgbaImage {
    let margin = 70u32;
    let mut img = RgbaImage::from_pixel(2 * side + 3 * margin, side + 2 * margin, BG);
    let mut hi = 0.0f64;
    for ch in &data.channels {
        for k in ch.r_axis.iter().chain(&ch.s_axis) {
            hi = hi.max(ch.clusters[*k as usize].sigma);
        }
    }
    let hi = hi
        .max((0..3).map(|c| model.sigma(0.0, 0.0)[c]).fold(0.0, f64::max))
        .max(1e-12);
    let lo = hi * 1e-4;
    for (panel, name) in [(0u32, "s=0: sigma(r)"), (1, "r=0: sigma(s)")] {
        let frame = Frame {
            x0: (margin + panel * (side + margin)) as f64,
            y0: margin as f64,
            w: side as f64,
            h: side as f64,
            xr: (0.0, 1.0),
            yr: (lo.log10(), hi.log10() + 0.05),
            log_y: true,
        };
        frame.axes(&mut img, if panel == 0 { "r" } else { "s" }, "");
        text(&mut img, frame.x0 as i32 + 10, 10, name, 3, INK);
        for (c, ch) in data.channels.iter().enumerate() {
            let axis = if panel == 0 { &ch.r_axis } else { &ch.s_axis };
            for k in axis {
                let cl = &ch.clusters[*k as usize];
                let x = if panel == 0 { cl.r } else { cl.s };
                let (px, py) = frame.px(x, cl.sigma.max(lo));
                cross(&mut img, px, py, CHANNEL[c]);
            }
            let mut prev = None;
            for k in 0..=400 {
                let x = k as f64 / 400.0 * 0.999;
                let v = if panel == 0 {
                    model.sigma(x, 0.0)
                } else {
                    model.sigma(0.0, x)
                }[c];
                let p = frame.px(x, v.max(lo));
                if let Some(q) = prev {
                    line(&mut img, q, p, CHANNEL[c]);
                }
                prev = Some(p);
            }
        }
    }
    img
}

/// δ per DCA iteration of each channel's chosen model, log δ against iteration.
pub fn convergence(report: &proto::FitReport, width: u32, height: u32) -> RgbaImage {
    let margin = 70u32;
    let mut img = RgbaImage::from_pixel(width + 2 * margin, height + 2 * margin, BG);
    let histories: Vec<&Vec<proto::IterationRecord>> =
        report.channels.iter().map(|c| &c.delta_history).collect();
    let max_iter = histories.iter().map(|h| h.len()).max().unwrap_or(1).max(2) as f64 - 1.0;
    let deltas = histories
        .iter()
        .flat_map(|h| h.iter().map(|r| r.delta))
        .filter(|d| *d > 0.0);
    let (lo, hi) = deltas.fold((f64::INFINITY, 0.0f64), |(lo, hi), d| {
        (lo.min(d), hi.max(d))
    });
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (lo * 0.8, hi * 1.25)
    } else {
        (1e-3, 1.0)
    };
    let frame = Frame {
        x0: margin as f64,
        y0: margin as f64,
        w: width as f64,
        h: height as f64,
        xr: (0.0, max_iter),
        yr: (lo.log10(), hi.log10()),
        log_y: true,
    };
    frame.axes(&mut img, "iteration", "delta");
    let title = match report.form {
        proto::Form::Curves => "delta per dca iteration (s-curve, then r-curve)",
        _ => "delta per dca iteration",
    };
    text(&mut img, margin as i32, 10, title, 3, INK);
    for (c, h) in histories.iter().enumerate() {
        let mut prev = None;
        for (k, rec) in h.iter().enumerate() {
            let p = frame.px(k as f64, rec.delta.max(lo));
            cross(&mut img, p.0, p.1, CHANNEL[c]);
            if let Some(q) = prev {
                line(&mut img, q, p, CHANNEL[c]);
            }
            prev = Some(p);
        }
        text(
            &mut img,
            (margin + width) as i32 - 40,
            margin as i32 + 10 + 14 * c as i32,
            ["R", "G", "B"][c],
            2,
            CHANNEL[c],
        );
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_short_and_every_label_character_has_a_glyph() {
        assert_eq!(label(0.5), "0.5");
        assert_eq!(label(1.0), "1");
        assert_eq!(label(2.5e-5), "2.5e-5");
        for name in [
            "measured",
            "fit",
            "iteration",
            "delta",
            "delta per dca iteration (s-curve, then r-curve)",
            "s=0: sigma(r)",
            "r=0: sigma(s)",
            "RGB",
            "0123456789.-+e",
        ] {
            for c in name.chars().filter(|c| *c != ' ') {
                assert!(glyph(c) != [0; 5], "no glyph for {c:?}");
            }
        }
    }
}

/// One point of a comparison chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub x: f64,
    /// Plotted on a log axis; must be > 0.
    pub y: f64,
    /// 0: ISF, 1: analytic (colour); drawn as a cross with its label.
    pub series: usize,
    pub label: String,
}

/// A scatter chart, log y, linear x: e.g. E₂ against coefficient count, ISF fits in blue
/// and analytic fits in red, each point labelled.
pub fn scatter(
    points: &[Point],
    title: &str,
    x_name: &str,
    y_name: &str,
    width: u32,
    height: u32,
) -> RgbaImage {
    let margin = 80u32;
    let mut img = RgbaImage::from_pixel(width + 2 * margin, height + 2 * margin, BG);
    let xs = points.iter().map(|p| p.x);
    let (x_lo, x_hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    let (x_lo, x_hi) = if x_lo.is_finite() {
        (0.0f64.min(x_lo), x_hi * 1.1 + 1.0)
    } else {
        (0.0, 1.0)
    };
    let ys = points.iter().map(|p| p.y).filter(|y| *y > 0.0);
    let (y_lo, y_hi) = ys.fold((f64::INFINITY, 0.0f64), |(lo, hi), y| {
        (lo.min(y), hi.max(y))
    });
    let (y_lo, y_hi) = if y_lo.is_finite() && y_hi > 0.0 {
        (y_lo / 2.0, y_hi * 2.0)
    } else {
        (1e-3, 1.0)
    };
    let frame = Frame {
        x0: margin as f64,
        y0: margin as f64,
        w: width as f64,
        h: height as f64,
        xr: (x_lo, x_hi),
        yr: (y_lo.log10(), y_hi.log10()),
        log_y: true,
    };
    frame.axes(&mut img, x_name, y_name);
    text(&mut img, margin as i32, 10, title, 3, INK);
    let colors = [CHANNEL[2], CHANNEL[0], CHANNEL[1]];
    for p in points {
        let (px, py) = frame.px(p.x, p.y.max(y_lo));
        let color = colors[p.series % colors.len()];
        for d in -1..=1 {
            cross(&mut img, px + d as f64 * 0.5, py, color);
        }
        text(
            &mut img,
            px as i32 + 6,
            py as i32 - 4,
            &p.label.to_lowercase(),
            1,
            color,
        );
    }
    img
}

/// E₂ against coefficient count for a comparison table: ISF fits blue, analytic red,
/// each point labelled with its method.
pub fn comparison_chart(rows: &[proto::ComparisonRow]) -> RgbaImage {
    let points: Vec<Point> = rows
        .iter()
        .map(|r| Point {
            x: r.coefficients as f64,
            y: r.e2.max(1e-30),
            series: (r.kind == "analytic") as usize,
            label: r.method.clone(),
        })
        .collect();
    scatter(
        &points,
        "e2 against coefficients (isf blue, analytic red)",
        "coefficients",
        "e2",
        640,
        360,
    )
}
