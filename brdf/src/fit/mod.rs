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
pub use errors::{Errors, channel_errors, model_errors};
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
                (Ok((curves, base_note)), Some(_)) => {
                    // The render objective keeps whichever form renders better.
                    let with_base = |note: String| match &base_note {
                        Some(b) => format!("{b}; {note}"),
                        None => note,
                    };
                    match fit_form(data, scorers, &surface_opts, observer, NO_BASE) {
                        Ok(surface) => {
                            let (ec, es) = (
                                select.elog_of_model(&curves.model).overall,
                                select.elog_of_model(&surface.model).overall,
                            );
                            if es < ec {
                                (
                                    surface,
                                    Some(with_base(format!(
                                        "surface ({} coefficients, Elog {es:.4}) renders better than curves (Elog {ec:.4}) on this measurement",
                                        surface_opts.coefficients
                                    ))),
                                )
                            } else {
                                (
                                    curves,
                                    Some(with_base(format!(
                                        "curves (Elog {ec:.4}) render better than surface ({} coefficients, Elog {es:.4}) on this measurement",
                                        surface_opts.coefficients
                                    ))),
                                )
                            }
                        }
                        Err(_) => (curves, base_note),
                    }
                }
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

/// "a; b" of two optional notes.
fn join_notes(a: Option<String>, b: Option<String>) -> Option<String> {
    match (a, b) {
        (Some(a), Some(b)) => Some(format!("{a}; {b}")),
        (a, b) => a.or(b),
    }
}

/// Runners-up are first polished on every [`SCREEN_STEP`]-th selection sample.
const SCREEN_STEP: usize = 4;

/// The render objective's polish of a curves channel: the chosen pair (`pairs[0]`) one
/// curve at a time, then, on a measurement grid (`exact_grid`), both together
/// (`joint`), on the scorer's samples. Its runners-up, which scored worse as the DCA
/// left them, may end better after a joint polish: each is polished on a quarter of the
/// samples first, and only one that beats the chosen pair there is polished on all of
/// them. The lowest Elog wins. Scattered samples leave wide gaps between them, where a
/// joint step is free to bend both curves (an edit's Bézier conversion then cannot
/// follow them): there the pair is polished one curve at a time only.
fn polish_pairs<'a>(
    scorer: &ChannelScorer,
    sigma00: f64,
    pairs: &[(&'a Candidate, &'a Candidate)],
    exact_grid: bool,
    eps_q: f64,
) -> Option<(&'a Candidate, &'a Candidate, Rational1, Rational1, f64)> {
    let &(r_best, s_best) = pairs.first()?;
    let (r, s) = curves_of(r_best, s_best)?;
    let (r, s, kd, _) = gauss_newton::refine(scorer, sigma00, r, s, eps_q);
    if !exact_grid {
        return Some((r_best, s_best, r, s, kd));
    }
    let (r, s, kd, e) = joint::polish(&scorer.with_diffuse(kd), sigma00, r, s, eps_q);
    let mut kept = (e, r_best, s_best, r, s, kd);
    let screen = scorer.every(SCREEN_STEP);
    let chosen_on_screen = screen.mean_sq_curves(&kept.3, &kept.4, sigma00, kept.5);
    for &(r_pick, s_pick) in &pairs[1..] {
        let Some((r, s)) = curves_of(r_pick, s_pick) else {
            continue;
        };
        let (r, s, kd, e_screen) = joint::polish(&screen, sigma00, r, s, eps_q);
        if e_screen >= chosen_on_screen {
            continue;
        }
        let (r, s, kd, e) = joint::polish(&scorer.with_diffuse(kd), sigma00, r, s, eps_q);
        if e < kept.0 {
            kept = (e, r_pick, s_pick, r, s, kd);
        }
    }
    let (_, r_best, s_best, r, s, kd) = kept;
    Some((r_best, s_best, r, s, kd))
}

/// The fitted curves of an (r-curve, s-curve) candidate pair.
fn curves_of(r: &Candidate, s: &Candidate) -> Option<(Rational1, Rational1)> {
    match (&r.sigma, &s.sigma) {
        (Some(CandidateModel::Curve(r)), Some(CandidateModel::Curve(s))) => {
            Some((r.clone(), s.clone()))
        }
        _ => None,
    }
}

/// The surface budget that stands in for a curves budget of `per_curve` coefficients.
fn surface_budget(per_curve: u32) -> u32 {
    (per_curve * 6 / 5).clamp(6, MAX_COEFFICIENTS)
}

/// Fits one form (`opts.form`), choosing splits by `Elog` when `scorers` are given.
/// A curves fit puts its lobe over the Lambertian bases `diffuse` (ρ_d per channel, in
/// sr⁻¹; zeros for lobes alone), which the refinement on raw samples may move.
fn fit_form(
    data: &IsfData,
    scorers: Option<&[ChannelScorer]>,
    opts: &FitOptions,
    observer: &dyn FitObserver,
    diffuse: [f64; 3],
) -> Result<FitOutput> {
    fit_form_channels(data, scorers, opts, observer, diffuse, [true; 3])
}

/// A curves channel that was not fitted (σ = 0): what `fit_form_channels` puts in the
/// channels it was told to leave, for a caller that keeps only the others.
fn unfitted_curves(basis: Basis) -> ChannelSigma {
    let zero = Rational1 {
        basis,
        numerator: vec![0.0],
        denominator: vec![1.0],
        kappa: 1.0,
    };
    ChannelSigma::Curves {
        sigma00: 0.0,
        r_curve: zero.clone(),
        s_curve: zero,
        diffuse_per_sr: 0.0,
    }
}

/// `fit_form` of the channels where `fitted` is true only (channels are fitted, selected
/// and scored independently, so each comes out as `fit_form` would give it); the others
/// hold `unfitted_curves` and an empty report. Curves form only, where a second variant
/// differs from the first in some channels (`base::fit_curves`).
fn fit_form_channels(
    data: &IsfData,
    scorers: Option<&[ChannelScorer]>,
    opts: &FitOptions,
    observer: &dyn FitObserver,
    diffuse: [f64; 3],
    fitted: [bool; 3],
) -> Result<FitOutput> {
    debug_assert!(opts.form == Form::Curves || fitted == [true; 3]);
    // The scorers of a curves fit carry its bases, so that every score is of the sum.
    let based: Option<Vec<ChannelScorer>> = scorers
        .filter(|_| diffuse.iter().any(|&kd| kd != 0.0))
        .map(|all| {
            all.iter()
                .zip(diffuse)
                .map(|(s, kd)| s.with_diffuse(kd))
                .collect()
        });
    let scorers = based.as_deref().or(scorers);
    let started = Instant::now();
    let deadline = started + opts.time_budget;
    let cancelled = std::sync::atomic::AtomicBool::new(false);
    let settings = DcaSettings {
        max_iterations: opts.max_iterations,
        tolerance: opts.tolerance,
        eps_q: opts.eps_q,
        deadline: Some(deadline),
        papamarkos: opts.papamarkos,
        backend: opts.backend,
    };
    // Per-channel inputs.
    let mut curves: Vec<[CurveData; 2]> = Vec::new();
    let mut sigma00 = [0.0; 3];
    let mut channel_max = [0.0f64; 3];
    for (c, ch) in data.channels.iter().enumerate() {
        channel_max[c] = ch.clusters.iter().fold(0.0f64, |a, k| a.max(k.sigma));
        if opts.form == Form::Curves {
            let (r_data, s_data, f00) =
                curve_inputs(ch, c, opts.reparametrization, opts.objective, diffuse[c])?;
            sigma00[c] = f00;
            curves.push([r_data, s_data]);
        }
    }
    // Every degree split of every part of every channel.
    let mut jobs = Vec::new();
    for c in (0..3).filter(|&c| fitted[c]) {
        match opts.form {
            Form::Curves => {
                for (part, cd) in [(Part::RCurve, &curves[c][0]), (Part::SCurve, &curves[c][1])] {
                    for (m, n) in curve_splits(opts.coefficients, cd.x.len()) {
                        jobs.push(Job {
                            channel: c,
                            part,
                            degrees: (m, n),
                        });
                    }
                }
            }
            // `validate` refuses `Bezier` and `Analytic`; they never get here.
            Form::Surface | Form::Bezier | Form::Analytic => {
                // The render objective fits the small splits by the DCA (large ones
                // take seconds of LPs each) and reaches larger degrees by Gauss–Newton
                // from the best of them (`gauss_newton::climb_surface`).
                let dca_budget = match opts.objective {
                    Objective::Render => opts.coefficients.min(SURFACE_DCA_BUDGET),
                    Objective::Absolute => opts.coefficients,
                };
                for (m, n) in surface_splits(dca_budget, data.channels[c].clusters.len()) {
                    jobs.push(Job {
                        channel: c,
                        part: Part::Surface,
                        degrees: (m, n),
                    });
                }
            }
        }
    }
    for c in (0..3).filter(|&c| fitted[c]) {
        if !jobs.iter().any(|j| j.channel == c) {
            return Err(BrdfError::FitFailed {
                channel: CHANNEL_NAMES[c],
                message: format!(
                    "too few clusters for any degree split of {} coefficients",
                    opts.coefficients
                ),
            });
        }
    }
    // The clusters each surface candidate is fitted on, chosen once per channel: the
    // render objective fits a large surface on representative clusters (and measures it
    // on all of them); the thesis's L∞ needs every cluster.
    let members: Vec<Vec<usize>> = match opts.form {
        Form::Curves => vec![Vec::new(); 3],
        Form::Surface | Form::Bezier | Form::Analytic => data
            .channels
            .par_iter()
            .map(|ch| match opts.objective {
                Objective::Render => objective::representative_clusters(ch),
                Objective::Absolute => (0..ch.clusters.len()).collect(),
            })
            .collect(),
    };
    // Splits are fitted level by level in total degree m + n. Within a level every
    // split of every part of every channel runs in parallel; each starts from the better
    // of its finished neighbours (m − 1, n) and (m, n − 1), padded with a zero top
    // coefficient, which is a feasible iterate of the larger class (hierarchical bases).
    let hierarchical = opts.warm_start && opts.basis != Basis::Bernstein;
    let max_level = jobs
        .iter()
        .map(|j| j.degrees.0 + j.degrees.1)
        .max()
        .unwrap_or(0);
    let mut candidates: Vec<Candidate> = Vec::with_capacity(jobs.len());
    for level in 0..=max_level {
        let level_jobs: Vec<&Job> = jobs
            .iter()
            .filter(|j| j.degrees.0 + j.degrees.1 == level)
            .collect();
        let finished = &candidates;
        let results: Vec<Candidate> = level_jobs
            .par_iter()
            .map(|job| {
                let adapter = Adapter {
                    inner: observer,
                    channel: job.channel,
                    part: job.part,
                    degrees: job.degrees,
                    cancelled: &cancelled,
                };
                let warm = if hierarchical {
                    warm_start(finished, job)
                } else {
                    None
                };
                match job.part {
                    Part::RCurve | Part::SCurve => {
                        let cd = &curves[job.channel][usize::from(job.part == Part::SCurve)];
                        fit_curve(
                            job,
                            cd,
                            sigma00[job.channel],
                            opts.basis,
                            &settings,
                            &adapter,
                            warm.as_ref(),
                        )
                    }
                    Part::Surface => fit_surface(
                        job,
                        &data.channels[job.channel],
                        &members[job.channel],
                        opts.objective,
                        channel_max[job.channel],
                        opts.basis,
                        &settings,
                        &adapter,
                        warm.as_ref(),
                    ),
                }
            })
            .collect();
        candidates.extend(results);
    }
    let fit_ms = started.elapsed().as_secs_f64() * 1e3;

    // Selection, per channel.
    let select_started = Instant::now();
    let select_channel = |c: usize| -> Result<(ChannelSigma, Vec<Candidate>)> {
        if !fitted[c] {
            return Ok((unfitted_curves(opts.basis), Vec::new()));
        }
        let mine: Vec<&Candidate> = candidates
            .iter()
            .filter(|k| k.channel == c && k.sigma.is_some())
            .collect();
        let reasons: Vec<String> = candidates
            .iter()
            .filter(|k| k.channel == c)
            .filter_map(|k| {
                k.rejected
                    .as_ref()
                    .map(|r| format!("{:?} {:?}: {r}", k.part, k.degrees))
            })
            .take(3)
            .collect();
        let fail = |what: &str| BrdfError::FitFailed {
            channel: CHANNEL_NAMES[c],
            message: format!(
                "no {what} candidate passed validation ({})",
                reasons.join("; ")
            ),
        };
        match opts.form {
            // `validate` refuses `Bezier` and `Analytic`; they never get here.
            Form::Surface | Form::Bezier | Form::Analytic if scorers.is_some() => {
                let scorer = &scorers.map(|s| &s[c]).ok_or_else(|| fail("surface"))?;
                let scored: Vec<(f64, &Candidate)> = mine
                    .par_iter()
                    .filter_map(|k| match &k.sigma {
                        Some(CandidateModel::Surface(rat)) => {
                            Some((scorer.mean_sq(&|i| rat.eval(scorer.r[i], scorer.s[i])), *k))
                        }
                        _ => None,
                    })
                    .collect();
                let mut scored = scored;
                scored.sort_by(|a, b| {
                    a.0.total_cmp(&b.0)
                        .then(coefficient_count(a.1).cmp(&coefficient_count(b.1)))
                        .then(a.1.degrees.cmp(&b.1.degrees))
                });
                // The best few are polished on the raw samples for Elog (a refit is kept
                // only when it helps); the best after polishing wins.
                let polished: Vec<(f64, &Candidate, Rational2)> = scored
                    .iter()
                    .take(SURFACE_POLISHED)
                    .filter_map(|&(_, k)| match &k.sigma {
                        Some(CandidateModel::Surface(rat)) => {
                            let (rat, e) =
                                gauss_newton::refine_surface(scorer, rat.clone(), opts.eps_q);
                            Some((e, k, rat))
                        }
                        _ => None,
                    })
                    .collect();
                let (e, best, rat) = polished
                    .into_iter()
                    .min_by(|a, b| {
                        a.0.total_cmp(&b.0)
                            .then(coefficient_count(a.1).cmp(&coefficient_count(b.1)))
                            .then(a.1.degrees.cmp(&b.1.degrees))
                    })
                    .ok_or_else(|| fail("surface"))?;
                // Degrees beyond those the DCA fitted are reached by Gauss–Newton alone,
                // one degree at a time from the best polished surface (zero-padded, so
                // each climb starts from the same function), within the budget.
                let (rat, _) = gauss_newton::climb_surface(
                    scorer,
                    rat,
                    e,
                    opts.coefficients as usize,
                    opts.eps_q,
                );
                let mut chosen = best.clone();
                chosen.degrees = (rat.num_degree, rat.den_degree);
                Ok((ChannelSigma::Surface(rat), vec![chosen]))
            }
            Form::Surface | Form::Bezier | Form::Analytic => {
                let best = mine
                    .iter()
                    .min_by(|a, b| {
                        a.relative_linf
                            .total_cmp(&b.relative_linf)
                            .then(coefficient_count(a).cmp(&coefficient_count(b)))
                            .then(a.degrees.cmp(&b.degrees))
                    })
                    .ok_or_else(|| fail("surface"))?;
                let Some(CandidateModel::Surface(rat)) = &best.sigma else {
                    return Err(fail("surface"));
                };
                Ok((ChannelSigma::Surface(rat.clone()), vec![(*best).clone()]))
            }
            Form::Curves => {
                let rs: Vec<&Candidate> = mine
                    .iter()
                    .copied()
                    .filter(|k| k.part == Part::RCurve)
                    .collect();
                let ss: Vec<&Candidate> = mine
                    .iter()
                    .copied()
                    .filter(|k| k.part == Part::SCurve)
                    .collect();
                if rs.is_empty() {
                    return Err(fail("r-curve"));
                }
                if ss.is_empty() {
                    return Err(fail("s-curve"));
                }
                let pairs = match scorers {
                    Some(scorers) => select_curves_render(&scorers[c], sigma00[c], &rs, &ss),
                    None => vec![select_curves(
                        &data.channels[c],
                        sigma00[c],
                        &rs,
                        &ss,
                        opts.coefficients,
                    )],
                };
                let (r_best, s_best, r, s, kd) = match scorers {
                    Some(scorers) => {
                        polish_pairs(&scorers[c], sigma00[c], &pairs, data.exact_grid, opts.eps_q)
                            .ok_or_else(|| fail("curve"))?
                    }
                    None => {
                        let (r_best, s_best) = pairs[0];
                        let (r, s) = curves_of(r_best, s_best).ok_or_else(|| fail("curve"))?;
                        (r_best, s_best, r, s, diffuse[c])
                    }
                };
                Ok((
                    ChannelSigma::Curves {
                        sigma00: sigma00[c],
                        r_curve: r,
                        s_curve: s,
                        diffuse_per_sr: kd,
                    },
                    vec![s_best.clone(), r_best.clone()],
                ))
            }
        }
    };
    // Channels are independent: select them in parallel, then fail on the first error.
    let selected: Vec<Result<(ChannelSigma, Vec<Candidate>)>> =
        (0..3).into_par_iter().map(select_channel).collect();
    let mut channels: Vec<ChannelSigma> = Vec::new();
    let mut chosen_parts: Vec<Vec<Candidate>> = Vec::new();
    for result in selected {
        let (sigma, parts) = result?;
        channels.push(sigma);
        chosen_parts.push(parts);
    }
    let channels: [ChannelSigma; 3] = channels
        .try_into()
        .map_err(|_| BrdfError::Lp("channel count".into()))?;
    let model = IsfModel::new(opts.form, opts.basis, opts.epsilon, channels);
    let select_ms = select_started.elapsed().as_secs_f64() * 1e3;

    // Report.
    let report_started = Instant::now();
    let mut channel_reports = Vec::new();
    let mut curve_linf = [[0.0; 2]; 3];
    for c in 0..3 {
        let parts = &chosen_parts[c];
        let mut degrees = ChannelDegrees {
            surface: None,
            r_curve: None,
            s_curve: None,
        };
        let mut kappa = None;
        let mut curve_errors = None;
        for part in parts {
            let pair = Some(DegreePair {
                numerator: part.degrees.0,
                denominator: part.degrees.1,
            });
            match part.part {
                Part::Surface => degrees.surface = pair,
                Part::RCurve => degrees.r_curve = pair,
                Part::SCurve => degrees.s_curve = pair,
            }
        }
        if let ChannelSigma::Curves {
            r_curve, s_curve, ..
        } = &model.channels[c]
        {
            let r_linf = parts
                .iter()
                .find(|p| p.part == Part::RCurve)
                .map_or(0.0, |p| p.relative_linf);
            let s_linf = parts
                .iter()
                .find(|p| p.part == Part::SCurve)
                .map_or(0.0, |p| p.relative_linf);
            curve_linf[c] = [r_linf, s_linf];
            curve_errors = Some(CurveErrors {
                r_curve: r_linf,
                s_curve: s_linf,
            });
            kappa = Some(CurveKappa {
                r_curve: r_curve.kappa,
                s_curve: s_curve.kappa,
            });
        }
        let outcomes: Vec<&DcaOutcome> = parts.iter().filter_map(|p| p.outcome.as_ref()).collect();
        let stopped = outcomes
            .iter()
            .map(|o| o.stopped_because)
            .find(|s| !s.is_converged())
            .unwrap_or(
                if outcomes
                    .iter()
                    .all(|o| o.stopped_because == StopReason::Exact)
                {
                    StopReason::Exact
                } else {
                    StopReason::Converged
                },
            );
        let all_mine = candidates.iter().filter(|k| k.channel == c);
        channel_reports.push(ChannelReport {
            channel: proto::Channel::ALL[c],
            // The SPEC §7 errors are measured once, of the model `fit_scored` returns
            // (`measure_errors`): a form fitted here may be dropped or corrected.
            e2: 0.0,
            einf: 0.0,
            e2_raw: 0.0,
            einf_raw: 0.0,
            relative_linf: 0.0,
            elog: None,
            elog_floor: None,
            curve_linf: curve_errors,
            degrees,
            coefficients: model.channels[c].coefficient_count() as u32,
            iterations: outcomes.iter().map(|o| o.iterations).sum(),
            stopped_because: stopped,
            delta_history: outcomes
                .iter()
                .flat_map(|o| o.history.iter().copied())
                .collect(),
            candidates_fitted: all_mine.clone().count() as u32,
            candidates_rejected: all_mine.clone().filter(|k| k.sigma.is_none()).count() as u32,
            rejections: all_mine
                .filter_map(|k| {
                    k.rejected
                        .as_ref()
                        .map(|r| format!("{:?} {}/{}: {r}", k.part, k.degrees.0, k.degrees.1))
                })
                .take(MAX_REJECTIONS_REPORTED)
                .collect(),
            kappa,
        });
    }
    let stopped = if cancelled.load(std::sync::atomic::Ordering::Relaxed) {
        StopReason::Cancelled
    } else {
        channel_reports
            .iter()
            .map(|c| c.stopped_because)
            .find(|s| !s.is_converged())
            .unwrap_or(StopReason::Converged)
    };
    let clusters = ClusterSummary {
        clusters: std::array::from_fn(|c| data.channels[c].clusters.len() as u64),
        r_axis: std::array::from_fn(|c| data.channels[c].r_axis.len() as u64),
        s_axis: std::array::from_fn(|c| data.channels[c].s_axis.len() as u64),
        valid_samples: std::array::from_fn(|c| data.channels[c].raw.sigma.len() as u64),
        median_spread: std::array::from_fn(|c| median_spread(&data.channels[c], channel_max[c])),
    };
    let report_ms = report_started.elapsed().as_secs_f64() * 1e3;
    let report = FitReport {
        form: opts.form,
        basis: opts.basis,
        coefficients: channel_reports.iter().map(|c| c.coefficients).sum(),
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        stopped_because: stopped,
        channels: channel_reports,
        stages: StageTimes {
            project_ms: 0.0,
            cluster_ms: 0.0,
            fit_ms,
            select_ms,
            correct_ms: 0.0,
            report_ms,
        },
        clusters,
        lp_backend: opts.backend.name().into(),
        lp_solves: candidates
            .iter()
            .filter_map(|k| k.outcome.as_ref())
            .map(|o| o.lp_solves)
            .sum(),
        elog: None,
        elog_floor: None,
        objective: None,
        form_note: None,
    };
    Ok(FitOutput {
        model,
        report,
        curve_linf,
    })
}
