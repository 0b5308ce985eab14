//! Charts of fits as images, drawn with `plotters` into an RGB buffer, with text set in
//! an embedded TrueType font (egui's Ubuntu Light, through `ab_glyph`: no font files
//! on disk, no system libraries):
//! - the ISF over the (r, s) triangle, measured cluster medians beside the fit, on a
//!   log colour scale with a labelled colour bar (the thesis's Fig. 3.5);
//! - the two boundary curves σ(r, 0) and σ(0, s), fitted lines with the measured
//!   medians on the axes as crosses, log σ (Fig. 3.6);
//! - δ per DCA iteration of each channel's chosen model (log δ);
//! - scatter charts of named series (the comparison chart, the benches' Pareto and
//!   fidelity charts), one colour and marker per series named in a legend, so that no
//!   point carries a label that could overlap another.
//!
//! Channels are drawn in their own colour (r, g, b) except the heat map, which shows
//! luminance 0.2126 r + 0.7152 g + 0.0722 b.

use std::error::Error;
use std::sync::OnceLock;

use brdf::cluster::IsfData;
use brdf::model::IsfModel;
use image::{Rgba, RgbaImage};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::error::{RenderError, Result};
use crate::post::{heat, label};

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// What a drawing step returns: plotters' errors, boxed, become one [`RenderError::Plot`].
type Drawn = std::result::Result<(), Box<dyn Error>>;

/// The family every chart's text is set in, registered once from the embedded font.
const FONT: &str = "sans-serif";
const BG: RGBColor = RGBColor(250, 250, 248);
const INK: RGBColor = RGBColor(40, 40, 45);
const GRID: RGBColor = RGBColor(228, 228, 222);
const EMPTY: RGBColor = RGBColor(200, 200, 200);
const CHANNEL: [RGBColor; 3] = [
    RGBColor(205, 40, 40),
    RGBColor(30, 150, 50),
    RGBColor(40, 70, 210),
];
const CHANNEL_NAME: [&str; 3] = ["red", "green", "blue"];
/// Series colours: Tableau 10, distinct for the colour-blind in the first few.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];
const TITLE_PT: u32 = 17;
const AXIS_PT: u32 = 14;
const TICK_PT: u32 = 12;

/// Registers the embedded font under [`FONT`], once per process.
fn register_fonts() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT).is_ok()
    });
    ok.then_some(())
        .ok_or_else(|| RenderError::Plot("the embedded chart font does not load".into()))
}

/// A `width`×`height` chart: `draw` paints on a blank canvas, the result comes back as
/// an opaque RGBA image.
fn canvas(width: u32, height: u32, draw: impl FnOnce(&Area) -> Drawn) -> Result<RgbaImage> {
    register_fonts()?;
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        let drawn: Drawn = root
            .fill(&BG)
            .map_err(Into::into)
            .and_then(|()| draw(&root))
            .and_then(|()| root.present().map_err(Into::into));
        drawn.map_err(|e| RenderError::Plot(e.to_string()))?;
    }
    Ok(RgbaImage::from_fn(width, height, |x, y| {
        let i = (y as usize * width as usize + x as usize) * 3;
        Rgba([rgb[i], rgb[i + 1], rgb[i + 2], 255])
    }))
}

fn font(pt: u32) -> TextStyle<'static> {
    (FONT, pt).into_font().color(&INK)
}

/// A tick label in the chart's short number format (see [`label`]).
fn tick(v: &f64) -> String {
    label(*v)
}

/// A tick of a log axis drawn as linear in log10: two significant digits, whole numbers
/// written out up to a million (10^2.5 → "320").
fn round_label(v: f64) -> String {
    if (1.0..1e6).contains(&v) {
        let step = 10f64.powi(v.log10().floor() as i32 - 1);
        format!("{:.0}", (v / step).round() * step)
    } else {
        label(v)
    }
}

fn luminance(v: [f64; 3]) -> f64 {
    LUMA[0] * v[0] + LUMA[1] * v[1] + LUMA[2] * v[2]
}

/// Where the parts of [`isf_heatmap`] lie, in pixels: what a test needs to read a
/// panel back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeatmapLayout {
    /// Top-left pixel of the measured and the fitted panel's data area; each is
    /// `side`² with r to the right and s up.
    pub panel_px: [(u32, u32); 2],
    pub side: u32,
    pub width: u32,
    pub height: u32,
}

impl HeatmapLayout {
    const LEFT: u32 = 58;
    const TOP: u32 = 40;
    const BOTTOM: u32 = 52;
    const BAR: u32 = 150;

    pub fn new(side: u32) -> HeatmapLayout {
        let panel = |k: u32| (Self::LEFT + k * (side + Self::LEFT), Self::TOP);
        HeatmapLayout {
            panel_px: [panel(0), panel(1)],
            side,
            width: 2 * (side + Self::LEFT) + Self::BAR,
            height: Self::TOP + side + Self::BOTTOM,
        }
    }
}

/// The luminance of the measured cluster medians on a `n`×`n` grid of (r, s) cells
/// (row j is s, column i is r); `None` where no cluster falls.
fn measured_cells(data: &IsfData, n: usize) -> Vec<Option<f64>> {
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
    (0..n * n)
        .map(|idx| {
            let (i, j) = (idx % n, idx / n);
            (0..=4usize).find_map(|d| {
                let below = j.checked_sub(d).and_then(|jj| measured[jj * n + i]);
                let above = (j + d < n).then(|| measured[(j + d) * n + i]).flatten();
                below.or(above)
            })
        })
        .collect()
}

/// The heat colour of `v` on a log scale from `lo` (cold) to `hi` (hot).
fn heat_log(v: f64, lo: f64, hi: f64) -> RGBColor {
    let t = ((v.max(lo).log10() - lo.log10()) / (hi.log10() - lo.log10())) as f32;
    let c = heat(t);
    RGBColor(c[0], c[1], c[2])
}

/// Measured cluster medians beside the fitted σ over the (r, s) triangle (luminance, log
/// scale over four decades below the largest measured value), with a colour bar. Each
/// panel's data area is `side`²; [`HeatmapLayout::new`] says where.
pub fn isf_heatmap(data: &IsfData, model: &IsfModel, side: u32) -> Result<RgbaImage> {
    let layout = HeatmapLayout::new(side);
    let n = side as usize;
    let measured = measured_cells(data, n);
    let hi = measured
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(*v))
        .max(1e-12);
    let lo = hi * 1e-4;
    canvas(layout.width, layout.height, |root| {
        let titles = ["measured (cluster medians)", "fit σ(r, s)"];
        for (panel, title) in titles.into_iter().enumerate() {
            let (x0, y0) = layout.panel_px[panel];
            let area = root.clone().shrink(
                (x0 - HeatmapLayout::LEFT, y0),
                (side + HeatmapLayout::LEFT, side + HeatmapLayout::BOTTOM),
            );
            let mut chart = ChartBuilder::on(&area)
                .set_label_area_size(LabelAreaPosition::Left, HeatmapLayout::LEFT)
                .set_label_area_size(LabelAreaPosition::Bottom, HeatmapLayout::BOTTOM)
                .build_cartesian_2d(0.0..1.0f64, 0.0..1.0f64)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("r")
                .y_desc("s")
                .x_labels(6)
                .y_labels(6)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .label_style(font(TICK_PT))
                .axis_desc_style(font(AXIS_PT))
                .draw()?;
            for j in 0..side {
                for i in 0..side - j.min(side) {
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
                    let (px, py) = ((x0 + i) as i32, (y0 + side - 1 - j) as i32);
                    root.draw_pixel((px, py), &color)?;
                }
            }
            root.draw(&Text::new(
                title,
                (x0 as i32, (y0 / 2) as i32 - 8),
                font(TITLE_PT),
            ))?;
        }
        colour_bar(root, &layout, lo, hi)
    })
}

/// The heat map's colour bar right of the panels: log σ luminance from `lo` (bottom) to
/// `hi` (top), a tick and a label at each power of ten and at both ends.
fn colour_bar(root: &Area, layout: &HeatmapLayout, lo: f64, hi: f64) -> Drawn {
    let (x0, y0) = (
        layout.panel_px[1].0 + layout.side + 18,
        layout.panel_px[1].1,
    );
    let (bar_w, side) = (16u32, layout.side);
    for y in 0..side {
        let t = 1.0 - y as f32 / (side - 1).max(1) as f32;
        let c = heat(t);
        root.draw(&Rectangle::new(
            [
                (x0 as i32, (y0 + y) as i32),
                ((x0 + bar_w) as i32, (y0 + y + 1) as i32),
            ],
            RGBColor(c[0], c[1], c[2]).filled(),
        ))?;
    }
    let (log_lo, log_hi) = (lo.log10(), hi.log10());
    let y_of = |v: f64| {
        let t = (v.log10() - log_lo) / (log_hi - log_lo);
        y0 as i32 + ((1.0 - t) * f64::from(side - 1)).round() as i32
    };
    let decades = (log_lo.ceil() as i32..=log_hi.floor() as i32).map(|p| 10f64.powi(p));
    let mut ticks: Vec<f64> = decades.collect();
    // The ends too, unless a power of ten sits within a label's height of one.
    for end in [lo, hi] {
        if ticks.iter().all(|t| (y_of(*t) - y_of(end)).abs() > 14) {
            ticks.push(end);
        }
    }
    let right = (x0 + bar_w) as i32;
    for t in ticks {
        let y = y_of(t);
        root.draw(&PathElement::new(vec![(right, y), (right + 5, y)], INK))?;
        root.draw(&Text::new(label(t), (right + 8, y - 7), font(TICK_PT)))?;
    }
    root.draw(&Text::new(
        "σ luminance, 1/sr",
        (x0 as i32 - 6, y0 as i32 - 22),
        font(TICK_PT),
    ))?;
    Ok(())
}

/// The log range a set of positive values spans, widened by `pad` on each side; `None`
/// when no value is positive.
fn log_span(values: impl Iterator<Item = f64>, pad: f64) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    (lo.is_finite() && hi > 0.0).then(|| {
        let hi = if hi > lo { hi } else { lo * 10.0 };
        (lo / pad, hi * pad)
    })
}

/// σ(r, 0) and σ(0, s): fitted curves as lines, measured axis medians as crosses, each
/// channel in its colour; each panel's data area is about `side`².
pub fn boundary_curves(data: &IsfData, model: &IsfModel, side: u32) -> Result<RgbaImage> {
    let mut hi = 0.0f64;
    for ch in &data.channels {
        for k in ch.r_axis.iter().chain(&ch.s_axis) {
            hi = hi.max(ch.clusters[*k as usize].sigma);
        }
    }
    let hi = hi.max(model.sigma(0.0, 0.0).into_iter().fold(0.0, f64::max)) * 1.2;
    let hi = hi.max(1e-12);
    let lo = hi * 1e-4;
    let (left, bottom, top) = (70u32, 50u32, 44u32);
    let (width, height) = (2 * (side + left + 20), side + bottom + top);
    canvas(width, height, |root| {
        let panels = root.split_evenly((1, 2));
        for (panel, area) in panels.iter().enumerate() {
            let (title, x_name) = match panel {
                0 => ("along s = 0: σ(r, 0)", "r"),
                _ => ("along r = 0: σ(0, s)", "s"),
            };
            let mut chart = ChartBuilder::on(area)
                .caption(title, font(TITLE_PT))
                .margin_right(20)
                .set_label_area_size(LabelAreaPosition::Left, left)
                .set_label_area_size(LabelAreaPosition::Bottom, bottom)
                .build_cartesian_2d(0.0..1.0f64, (lo..hi).log_scale())?;
            chart
                .configure_mesh()
                .light_line_style(TRANSPARENT)
                .bold_line_style(GRID)
                .x_desc(x_name)
                .y_desc("σ, 1/sr")
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .y_labels(6)
                .label_style(font(TICK_PT))
                .axis_desc_style(font(AXIS_PT))
                .draw()?;
            for (c, ch) in data.channels.iter().enumerate() {
                let color = CHANNEL[c];
                let axis = if panel == 0 { &ch.r_axis } else { &ch.s_axis };
                let crosses = axis.iter().map(|k| {
                    let cl = &ch.clusters[*k as usize];
                    let x = if panel == 0 { cl.r } else { cl.s };
                    Cross::new((x, cl.sigma.clamp(lo, hi)), 3, color)
                });
                let measured = chart.draw_series(crosses)?;
                if c == 0 {
                    measured
                        .label("measured medians")
                        .legend(|(x, y)| Cross::new((x + 10, y), 4, INK));
                }
                let fitted = (0..=400).map(|k| {
                    let x = k as f64 / 400.0 * 0.999;
                    let v = if panel == 0 {
                        model.sigma(x, 0.0)
                    } else {
                        model.sigma(0.0, x)
                    }[c];
                    (x, v.clamp(lo, hi))
                });
                chart
                    .draw_series(LineSeries::new(fitted, color.stroke_width(2)))?
                    .label(format!("fit, {}", CHANNEL_NAME[c]))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            if panel == 0 {
                legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
            }
        }
        Ok(())
    })
}

/// Draws a chart's legend in a framed box.
fn legend<'a, X, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    at: SeriesLabelPosition,
) -> Drawn
where
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(at)
        .background_style(BG.mix(0.9))
        .border_style(INK.mix(0.4))
        .label_font(font(TICK_PT))
        .draw()?;
    Ok(())
}

/// δ per DCA iteration of each channel's chosen model, log δ against iteration; the data
/// area is about `width`×`height`.
pub fn convergence(report: &proto::FitReport, width: u32, height: u32) -> Result<RgbaImage> {
    let histories: Vec<&Vec<proto::IterationRecord>> =
        report.channels.iter().map(|c| &c.delta_history).collect();
    let max_iter = histories.iter().map(|h| h.len()).max().unwrap_or(1).max(2) - 1;
    let deltas = histories.iter().flat_map(|h| h.iter().map(|r| r.delta));
    let (lo, hi) = log_span(deltas, 1.5).unwrap_or((1e-3, 1.0));
    let title = match report.form {
        proto::Form::Curves => "δ per DCA iteration (s-curve, then r-curve)",
        _ => "δ per DCA iteration",
    };
    canvas(width + 110, height + 110, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, font(TITLE_PT))
            .margin(12)
            .set_label_area_size(LabelAreaPosition::Left, 70)
            .set_label_area_size(LabelAreaPosition::Bottom, 48)
            .build_cartesian_2d(0.0..max_iter as f64, (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .bold_line_style(GRID)
            .x_desc("iteration")
            .y_desc("δ (relative to the fitted maximum)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&tick)
            .y_labels(6)
            .label_style(font(TICK_PT))
            .axis_desc_style(font(AXIS_PT))
            .draw()?;
        for (c, h) in histories.iter().enumerate() {
            let color = CHANNEL[c % 3];
            let points: Vec<(f64, f64)> = h
                .iter()
                .enumerate()
                .map(|(k, rec)| (k as f64, rec.delta.clamp(lo, hi)))
                .collect();
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    color.stroke_width(2),
                ))?
                .label(CHANNEL_NAME[c % 3])
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart.draw_series(points.iter().map(|p| Circle::new(*p, 3, color.filled())))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    })
}

/// One named series of a scatter chart: its points are joined by a line when `joined`.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub joined: bool,
}

impl Series {
    /// Named points grouped into one series per name, in order of first appearance,
    /// each series' points sorted by x.
    pub fn by_name(
        points: impl IntoIterator<Item = (String, (f64, f64))>,
        joined: bool,
    ) -> Vec<Series> {
        let mut out: Vec<Series> = Vec::new();
        for (name, point) in points {
            match out.iter_mut().find(|s| s.name == name) {
                Some(s) => s.points.push(point),
                None => out.push(Series {
                    name,
                    points: vec![point],
                    joined,
                }),
            }
        }
        for s in &mut out {
            s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        out
    }
}

/// How a scatter chart's axes read.
#[derive(Debug, Clone, PartialEq)]
pub struct Axes {
    pub title: String,
    pub x_name: String,
    pub y_name: String,
    pub log_x: bool,
    /// A horizontal reference line and its legend name, e.g. the (r, s) floor.
    pub y_reference: Option<(f64, String)>,
}

/// A scatter chart of `series`, log y (and log x when `axes.log_x`), one colour and
/// marker per series named in the legend; the data area is about `width`×`height`.
pub fn scatter(series: &[Series], axes: &Axes, width: u32, height: u32) -> Result<RgbaImage> {
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let ys = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .chain(axes.y_reference.iter().map(|r| r.0));
    let (y_lo, y_hi) = log_span(ys, 2.0).unwrap_or((1e-3, 1.0));
    // Room on the right for the legend, one line per series.
    let longest = series
        .iter()
        .map(|s| s.name.chars().count())
        .max()
        .unwrap_or(4);
    let legend_w = 40 + 7 * longest as u32;
    // A log x axis is drawn as a linear axis over log10 x, its ticks labelled 10^v.
    let to_x = |x: f64| if axes.log_x { x.max(1e-300).log10() } else { x };
    let (x_lo, x_hi) = if axes.log_x {
        let (lo, hi) = log_span(xs, 1.5).unwrap_or((1.0, 10.0));
        (lo.log10(), hi.log10())
    } else {
        let (lo, hi) = xs.fold((0.0f64, 1.0f64), |(lo, hi), x| (lo.min(x), hi.max(x)));
        (lo, hi + 0.08 * (hi - lo))
    };
    let series: Vec<Series> = series
        .iter()
        .map(|s| Series {
            points: s.points.iter().map(|&(x, y)| (to_x(x), y)).collect(),
            ..s.clone()
        })
        .collect();
    canvas(width + 120 + legend_w, height + 110, |root| {
        let x_label = |v: &f64| {
            if axes.log_x {
                round_label(10f64.powf(*v))
            } else {
                label(*v)
            }
        };
        let mut chart = ChartBuilder::on(root)
            .caption(axes.title.as_str(), font(TITLE_PT))
            .margin(12)
            .margin_right(12 + legend_w)
            .set_label_area_size(LabelAreaPosition::Left, 76)
            .set_label_area_size(LabelAreaPosition::Bottom, 48)
            .build_cartesian_2d(x_lo..x_hi, (y_lo..y_hi).log_scale())?;
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .bold_line_style(GRID)
            .x_desc(axes.x_name.as_str())
            .y_desc(axes.y_name.as_str())
            .x_label_formatter(&x_label)
            .y_label_formatter(&tick)
            .y_labels(6)
            .label_style(font(TICK_PT))
            .axis_desc_style(font(AXIS_PT))
            .draw()?;
        scatter_series(root, &mut chart, &series, axes, (x_lo, x_hi), (y_lo, y_hi))
    })
}

type ScatterChart<'a> =
    ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, LogCoord<f64>>>;

/// The points (and lines) of every series and the reference line, then the legend
/// beside the data area, where it covers nothing.
fn scatter_series(
    root: &Area,
    chart: &mut ScatterChart,
    series: &[Series],
    axes: &Axes,
    (x_lo, x_hi): (f64, f64),
    (y_lo, y_hi): (f64, f64),
) -> Drawn {
    let clamp = |(x, y): (f64, f64)| (x.clamp(x_lo, x_hi), y.clamp(y_lo, y_hi));
    let mut entries: Vec<(&str, Option<usize>, RGBColor)> = Vec::new();
    if let Some((y, name)) = &axes.y_reference {
        let line = [(x_lo, *y), (x_hi, *y)];
        chart.draw_series(DashedLineSeries::new(line, 6, 4, INK.stroke_width(1)))?;
        entries.push((name.as_str(), None, INK));
    }
    for (k, s) in series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let marker = k / PALETTE.len() % 3;
        let points: Vec<(f64, f64)> = s.points.iter().copied().map(clamp).collect();
        if s.joined && points.len() > 1 {
            chart.draw_series(LineSeries::new(
                points.iter().copied(),
                color.stroke_width(2),
            ))?;
        }
        chart.draw_series(points.iter().map(|p| marker_at(*p, marker, color)))?;
        entries.push((s.name.as_str(), Some(marker), color));
    }
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    side_legend(root, (xs.end + 14, ys.start), &entries)
}

/// A legend at pixel `(x, y)`: per entry its marker (`None`: a dashed line)
/// in its colour, then its name, one entry per line.
fn side_legend(
    root: &Area,
    (x, y): (i32, i32),
    entries: &[(&str, Option<usize>, RGBColor)],
) -> Drawn {
    let line_h = 20;
    for (k, (name, marker, color)) in entries.iter().enumerate() {
        let cy = y + 10 + line_h * k as i32;
        match marker {
            Some(m) => root.draw(&marker_at((x + 8, cy), *m, *color))?,
            None => {
                root.draw(&PathElement::new(vec![(x, cy), (x + 6, cy)], INK))?;
                root.draw(&PathElement::new(vec![(x + 10, cy), (x + 16, cy)], INK))?;
            }
        }
        root.draw(&Text::new(*name, (x + 24, cy - 8), font(TICK_PT)))?;
    }
    Ok(())
}

/// A series marker: a filled circle, a triangle or a cross.
fn marker_at<DB, C>(at: C, marker: usize, color: RGBColor) -> DynElement<'static, DB, C>
where
    DB: DrawingBackend,
    C: Clone + 'static,
{
    match marker {
        0 => Circle::new(at, 4, color.filled()).into_dyn(),
        1 => TriangleMarker::new(at, 5, color.filled()).into_dyn(),
        _ => Cross::new(at, 4, color.stroke_width(2)).into_dyn(),
    }
}

/// The comparison of fits on one measurement: E₂ (ISF space) and, where the rows have
/// it, the rendering error Elog with the (r, s) floor, each against the coefficient
/// count. ISF rows of one form are one series joined by a line over their budgets;
/// each analytic model is its own series.
pub fn comparison_chart(rows: &[proto::ComparisonRow]) -> Result<RgbaImage> {
    // `isf curves 8` → `isf curves`; analytic methods are named as they are.
    let name = |r: &proto::ComparisonRow| match r.kind.as_str() {
        "isf" => r
            .method
            .trim_end_matches(|c: char| c.is_ascii_digit())
            .trim_end()
            .to_string(),
        _ => r.method.clone(),
    };
    let series_of = |metric: fn(&proto::ComparisonRow) -> Option<f64>| {
        let isf = rows.iter().filter(|r| r.kind == "isf");
        let analytic = rows.iter().filter(|r| r.kind != "isf");
        let points = |r: &proto::ComparisonRow| {
            metric(r).map(|y| (name(r), (f64::from(r.coefficients), y.max(1e-30))))
        };
        let mut out = Series::by_name(isf.filter_map(points), true);
        out.extend(Series::by_name(analytic.filter_map(points), false));
        out
    };
    let e2 = scatter(
        &series_of(|r| Some(r.e2)),
        &Axes {
            title: "typical error E₂ (ISF space) against coefficients".into(),
            x_name: "coefficients (ISF) or parameters (analytic)".into(),
            y_name: "E₂".into(),
            log_x: false,
            y_reference: None,
        },
        560,
        340,
    )?;
    let elog_series = series_of(|r| r.elog);
    if elog_series.is_empty() {
        return Ok(e2);
    }
    let floor = rows.iter().find_map(|r| r.elog_floor);
    let elog = scatter(
        &elog_series,
        &Axes {
            title: "rendering error Elog (SPEC §10) against coefficients".into(),
            x_name: "coefficients (ISF) or parameters (analytic)".into(),
            y_name: "Elog".into(),
            log_x: false,
            y_reference: floor.map(|f| (f, "(r, s) floor".into())),
        },
        560,
        340,
    )?;
    let (w, h) = (e2.width().max(elog.width()), e2.height() + elog.height());
    let mut out = RgbaImage::from_pixel(w, h, Rgba([BG.0, BG.1, BG.2, 255]));
    image::imageops::replace(&mut out, &e2, 0, 0);
    image::imageops::replace(&mut out, &elog, 0, i64::from(e2.height()));
    Ok(out)
}

/// The Pareto chart of the synthetic suite (`cargo bench -p specula-client --bench
/// pareto`): E∞ against fit time, one series per method and one point per material;
/// `rows` are (method, wall ms, E∞). Exact fits sit at the 1e-8 floor.
pub fn pareto_chart(rows: &[(String, f64, f64)]) -> Result<RgbaImage> {
    let series = Series::by_name(
        rows.iter()
            .map(|(method, ms, einf)| (method.clone(), (ms.max(0.1), einf.max(1e-8)))),
        false,
    );
    scatter(
        &series,
        &Axes {
            title: "Peak error E∞ against fit time, one point per material (exact fits at 1e-8)"
                .into(),
            x_name: "wall time of the fit, ms (log)".into(),
            y_name: "E∞ (ISF space)".into(),
            log_x: true,
            y_reference: None,
        },
        760,
        420,
    )
}
