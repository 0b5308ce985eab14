//! The ISF fit end to end (SPEC §3–§7, §10): from clustered ISF data to a validated,
//! pole-free `IsfModel` and its report. Per channel and per degree split the fits are
//! independent DCA runs, so they all run in parallel; the selection afterwards is
//! deterministic, so the same input always gives the same coefficients.
//!
//! The default objective is the render objective (`objective`): a weighted DCA that
//! linearises `Elog`, degree splits and the form chosen by `Elog` on raw samples, and a
//! fallback to the surface form where the curves form cannot represent a channel. The
//! thesis's absolute L∞ fit stays available as [`Objective::Absolute`].

mod base;
mod candidates;
mod correction;
mod errors;
mod form;
mod gauss_newton;
mod joint;
mod objective;
mod options;
mod select;

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use proto::{
    ChannelDegrees, ChannelReport, ClusterSummary, CurveErrors, CurveKappa, DegreePair, FitReport,
    Form, IterationRecord, StageTimes, StopReason,
};
use rayon::prelude::*;

use crate::basis::{self, Basis, MAX_DEGREE};
use crate::cluster::{ChannelData, ClusterSettings, IsfData};
use crate::dca::{self, DcaObserver, DcaOutcome, DcaSettings, RationalProblem, WarmStart};
use crate::error::{BrdfError, CHANNEL_NAMES, Result};
use crate::fidelity::ElogSamples;
use crate::isf::contract;
use crate::lp::LpBackend;
use crate::measurement::Measurement;
use crate::model::{ChannelSigma, IsfModel, Rational1, Rational2, diffuse_sigma, homography};
use objective::ChannelScorer;

use base::fit_curves;
use candidates::*;
use errors::median_spread;
pub use errors::{Errors, channel_errors, model_errors, remeasure};
use form::{fit_form, fit_form_channels};
pub use options::*;
use select::*;

struct Adapter<'a> {
    inner: &'a dyn FitObserver,
    channel: usize,
    part: Part,
    degrees: (u32, u32),
    cancelled: &'a std::sync::atomic::AtomicBool,
}

impl DcaObserver for Adapter<'_> {
    fn on_iteration(&self, record: &IterationRecord) -> ControlFlow<()> {
        use std::sync::atomic::Ordering;
        if self.cancelled.load(Ordering::Relaxed) {
            return ControlFlow::Break(());
        }
        let event = FitEvent {
            channel: self.channel,
            part: self.part,
            degrees: self.degrees,
            record: *record,
        };
        let flow = self.inner.on_event(&event);
        if flow.is_break() {
            self.cancelled.store(true, Ordering::Relaxed);
        }
        flow
    }
}

/// Projects, clusters and fits a measurement.
pub fn fit_measurement(
    m: &Measurement,
    opts: &FitOptions,
    observer: &dyn FitObserver,
) -> Result<(IsfData, FitOutput)> {
    opts.validate()?;
    let started = Instant::now();
    let data = IsfData::from_measurement(m, opts.cluster)?;
    let all = ElogSamples::from_measurement(m);
    let select = all.subsample_of(SELECTION_SAMPLES, 1);
    let project_ms = started.elapsed().as_secs_f64() * 1e3;
    let mut out = fit_scored(&data, &select, &all, opts, observer)?;
    out.report.stages.cluster_ms = project_ms;
    out.report.wall_ms += project_ms;
    Ok((data, out))
}

// Domain sets where P ≥ 0 and Q ≥ ε_Q are enforced, and the 4× denser validation sets.
const DOMAIN_1D: usize = 4097;
const CHECK_1D: usize = 16385;
const DOMAIN_2D_STEPS: usize = 128;
const CHECK_2D_STEPS: usize = 512;
// Candidates per budget level whose reconstructed surface is judged (curves form).
const TOP_PER_BUDGET: usize = 3;
const REFINEMENTS: usize = 4;
const MAX_REJECTIONS_REPORTED: usize = 8;
// Surface candidates (best by Elog) polished on the raw samples, render objective.
const SURFACE_POLISHED: usize = 3;
// Surface splits of at most this many coefficients are fitted by the DCA (render).
const SURFACE_DCA_BUDGET: u32 = 8;

fn grid_1d(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
}

fn grid_triangle(steps: usize) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity((steps + 1) * (steps + 2) / 2);
    for i in 0..=steps {
        for j in 0..=steps - i {
            out.push([i as f64 / steps as f64, j as f64 / steps as f64]);
        }
    }
    out
}

/// The one definition of a valid σ outside the fit, on the fit's own 2-D validation set
/// (the (r, s) triangle in `CHECK_2D_STEPS` steps): σ finite, within ±`max_abs`, and
/// ≥ 0 up to 1e-6 of the channel's largest |σ| at every point. An edited material must
/// pass it before it is stored, exactly as a fitted one passes the fit's validation.
pub fn check_sigma(model: &IsfModel, max_abs: f64) -> Result<()> {
    let grid = grid_triangle(CHECK_2D_STEPS);
    // σ at every validation point, evaluated once (in parallel).
    let sigma: Vec<[f64; 3]> = grid
        .par_iter()
        .map(|&[r, s]| model.sigma_unclamped(r, s))
        .collect();
    let mut largest = [0.0f64; 3];
    for v in &sigma {
        for c in 0..3 {
            largest[c] = largest[c].max(v[c].abs());
        }
    }
    for (&[r, s], v) in grid.iter().zip(&sigma) {
        for c in 0..3 {
            let x = v[c];
            if !x.is_finite() || x.abs() > max_abs || x < -1e-6 * largest[c] {
                return Err(BrdfError::InvalidMaterial(format!(
                    "channel {} has sigma {x} at r = {r:.3}, s = {s:.3}: sigma must stay finite (within ±{max_abs:e}) and >= 0",
                    CHANNEL_NAMES[c]
                )));
            }
        }
    }
    Ok(())
}

/// The data of one boundary curve.
#[derive(Debug, Clone)]
struct CurveData {
    x: Vec<f64>,
    sigma: Vec<f64>,
    /// max σ over the curve (its normalisation).
    scale: f64,
    kappa: f64,
    /// DCA weights in units of `scale` (empty: absolute L∞).
    weights: Vec<f64>,
}

impl CurveData {
    /// `base` is the Lambertian base taken off `sigma` (zeros for a lobe alone): the
    /// render weights are those of the whole σ.
    fn new(
        x: Vec<f64>,
        sigma: Vec<f64>,
        base: &[f64],
        reparam: Reparam,
        objective: Objective,
    ) -> CurveData {
        let scale = sigma.iter().fold(0.0f64, |a, &v| a.max(v));
        let kappa = match reparam {
            Reparam::Off => 1.0,
            Reparam::Kappa(k) => k,
            Reparam::Auto => auto_kappa(&x, &sigma),
        };
        // On both axes t = 1 − x: s = 0 gives t = 1 − r, r = 0 gives t = 1 − s.
        let weights = match objective {
            Objective::Render if scale > 0.0 => x
                .iter()
                .zip(&sigma)
                .zip(base)
                .map(|((&x, &v), &b)| objective::render_weight(1.0 - x, v + b, scale))
                .collect(),
            Objective::Render | Objective::Absolute => Vec::new(),
        };
        CurveData {
            x,
            sigma,
            scale,
            kappa,
            weights,
        }
    }
}

/// κ with x'(x_half) = 1/2, where x_half is where the cumulative total variation of
/// the data reaches half of the total: x_half/(κ + (1 − κ)x_half) = 1/2 ⇒ κ = x_half/(1 − x_half).
pub fn auto_kappa(x: &[f64], sigma: &[f64]) -> f64 {
    let total: f64 = sigma.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
    if total <= 0.0 || x.len() < 3 {
        return 1.0;
    }
    let mut acc = 0.0;
    let mut x_half = 0.5;
    for (k, w) in sigma.windows(2).enumerate() {
        let step = (w[1] - w[0]).abs();
        if acc + step >= total / 2.0 {
            let frac = if step > 0.0 {
                (total / 2.0 - acc) / step
            } else {
                0.0
            };
            x_half = x[k] + frac * (x[k + 1] - x[k]);
            break;
        }
        acc += step;
    }
    let x_half = x_half.clamp(1e-6, 1.0 - 1e-6);
    (x_half / (1.0 - x_half)).clamp(1e-5, 1e5)
}

/// One fitted candidate (a degree split of one part of one channel).
#[derive(Debug, Clone)]
struct Candidate {
    channel: usize,
    part: Part,
    degrees: (u32, u32),
    outcome: Option<DcaOutcome>,
    /// The model in σ units (de-normalised).
    sigma: Option<CandidateModel>,
    /// δ relative to the part's normalisation.
    relative_linf: f64,
    rejected: Option<String>,
}

impl Candidate {
    /// A candidate of `job` before its fit: no model, infinite error.
    fn unfitted(job: &Job) -> Candidate {
        Candidate {
            channel: job.channel,
            part: job.part,
            degrees: job.degrees,
            outcome: None,
            sigma: None,
            relative_linf: f64::INFINITY,
            rejected: None,
        }
    }
}

#[derive(Debug, Clone)]
enum CandidateModel {
    Curve(Rational1),
    Surface(Rational2),
}

struct Job {
    channel: usize,
    part: Part,
    degrees: (u32, u32),
}

/// Fits clustered ISF data. With no measurement at hand, `Elog` is estimated from the
/// clusters' raw samples with cosθ_i = cosθ_o = √t; [`fit_measurement`] uses the
/// measured directions.
pub fn fit(data: &IsfData, opts: &FitOptions, observer: &dyn FitObserver) -> Result<FitOutput> {
    let all = objective::samples_of_data(data);
    let select = all.subsample_of(SELECTION_SAMPLES, 1);
    fit_scored(data, &select, &all, opts, observer)
}

/// Fits clustered ISF data, scoring candidates by `Elog` on `select` (render
/// objective) and reporting `Elog` and the (r, s) floor over `report`.
pub fn fit_scored(
    data: &IsfData,
    select: &ElogSamples,
    report: &ElogSamples,
    opts: &FitOptions,
    observer: &dyn FitObserver,
) -> Result<FitOutput> {
    opts.validate()?;
    let started = Instant::now();
    let scorers: Option<Vec<ChannelScorer>> = (opts.objective == Objective::Render).then(|| {
        (0..3)
            .map(|c| ChannelScorer::new(select, c, opts.epsilon))
            .collect()
    });
    let scorers = scorers.as_deref();
    let surface_opts = FitOptions {
        form: Form::Surface,
        coefficients: match opts.form {
            Form::Curves => surface_budget(opts.coefficients),
            _ => opts.coefficients,
        },
        ..*opts
    };
    let curves_obstacle = (opts.form == Form::Curves)
        .then(|| {
            (0..3).find_map(|c| {
                curve_inputs(
                    &data.channels[c],
                    c,
                    opts.reparametrization,
                    opts.objective,
                    0.0,
                )
                .err()
            })
        })
        .flatten();
    const NO_BASE: [f64; 3] = [0.0; 3];
    let (mut out, note) = match (opts.auto_form, curves_obstacle) {
        (false, _) if opts.form == Form::Curves => {
            fit_curves(data, scorers, select, opts, observer)?
        }
        (false, _) => (fit_form(data, scorers, opts, observer, NO_BASE)?, None),
        (true, Some(obstacle)) => (
            fit_form(data, scorers, &surface_opts, observer, NO_BASE)?,
            Some(format!(
                "the curves form cannot represent this measurement ({obstacle}); fitted the surface form with {} coefficients instead",
                surface_opts.coefficients
            )),
        ),
        (true, None) if opts.form != Form::Curves => {
            (fit_form(data, scorers, opts, observer, NO_BASE)?, None)
        }
        (true, None) => {
            let curves = fit_curves(data, scorers, select, opts, observer);
            match (curves, scorers) {
                (Err(e), _) => (
                    fit_form(data, scorers, &surface_opts, observer, NO_BASE)?,
                    Some(format!(
                        "the curves fit failed ({e}); fitted the surface form with {} coefficients instead",
                        surface_opts.coefficients
                    )),
                ),
                (Ok(curves), None) => curves,
                // On a full grid the boundary axes are exact and dense: the curves form
                // is the thesis's best there, and the surface costs seconds more.
                (Ok(curves), Some(_)) if data.exact_grid => curves,
                (Ok((curves, base_note)), Some(_)) => better_form(
                    data,
                    scorers,
                    select,
                    &surface_opts,
                    observer,
                    curves,
                    base_note,
                ),
            }
        }
    };
    let note = match (scorers, opts.correction) {
        (Some(scorers), true) => join_notes(note, correction::correct(&mut out, scorers)),
        _ => note,
    };
    errors::measure_errors(data, &mut out);
    // Elog and the floor over the reported samples (SPEC §10).
    let elog = report.elog_of_model(&out.model);
    let floor = report.floor();
    for (c, ch) in out.report.channels.iter_mut().enumerate() {
        ch.elog = Some(elog.channels[c]);
        ch.elog_floor = Some(floor.channels[c]);
    }
    out.report.elog = Some(elog.overall);
    out.report.elog_floor = Some(floor.overall);
    out.report.objective = Some(opts.objective.name().into());
    out.report.form_note = note;
    out.report.wall_ms = started.elapsed().as_secs_f64() * 1e3;
    Ok(out)
}

/// The render objective's auto form: the curves fit against the surface fit of
/// `surface_opts`, whichever renders better (Elog on `select`), with a note that says
/// so after the curves' own note. The curves stand when the surface does not fit.
fn better_form(
    data: &IsfData,
    scorers: Option<&[ChannelScorer]>,
    select: &ElogSamples,
    surface_opts: &FitOptions,
    observer: &dyn FitObserver,
    curves: FitOutput,
    base_note: Option<String>,
) -> (FitOutput, Option<String>) {
    let with_base = |note: String| match &base_note {
        Some(b) => format!("{b}; {note}"),
        None => note,
    };
    let Ok(surface) = fit_form(data, scorers, surface_opts, observer, [0.0; 3]) else {
        return (curves, base_note);
    };
    let (ec, es) = (
        select.elog_of_model(&curves.model).overall,
        select.elog_of_model(&surface.model).overall,
    );
    if es < ec {
        let note = with_base(format!(
            "surface ({} coefficients, Elog {es:.4}) renders better than curves (Elog {ec:.4}) on this measurement",
            surface_opts.coefficients
        ));
        (surface, Some(note))
    } else {
        let note = with_base(format!(
            "curves (Elog {ec:.4}) render better than surface ({} coefficients, Elog {es:.4}) on this measurement",
            surface_opts.coefficients
        ));
        (curves, Some(note))
    }
}

/// "a; b" of two optional notes.
fn join_notes(a: Option<String>, b: Option<String>) -> Option<String> {
    match (a, b) {
        (Some(a), Some(b)) => Some(format!("{a}; {b}")),
        (a, b) => a.or(b),
    }
}

/// The surface budget that stands in for a curves budget of `per_curve` coefficients.
fn surface_budget(per_curve: u32) -> u32 {
    (per_curve * 6 / 5).clamp(6, MAX_COEFFICIENTS)
}
