//! The ISF fit end to end (SPEC §3–§7, §10): from clustered ISF data to a validated,
//! pole-free `IsfModel` and its report. Per channel and per degree split the fits are
//! independent DCA runs, so they all run in parallel; the selection afterwards is
//! deterministic, so the same input always gives the same coefficients.
//!
//! The default objective is the render objective (`objective`): a weighted DCA that
//! linearises `Elog`, degree splits and the form chosen by `Elog` on raw samples, and a
//! fallback to the surface form where the curves form cannot represent a channel. The
//! thesis's absolute L∞ fit stays available as [`Objective::Absolute`].

mod gauss_newton;
mod objective;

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
use crate::model::{ChannelSigma, IsfModel, Rational1, Rational2, homography};
use objective::ChannelScorer;

/// How a curve's variable is reparametrized before fitting (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reparam {
    /// κ such that half of the curve's total variation lies below x' = 0.5.
    Auto,
    /// x' = x.
    Off,
    /// x' = x/(κ + (1 − κ)x) with this κ.
    Kappa(f64),
}

impl Reparam {
    /// `auto`, `off`, or a positive number.
    pub fn parse(text: &str) -> Result<Reparam> {
        match text {
            "auto" => Ok(Reparam::Auto),
            "off" | "none" => Ok(Reparam::Off),
            other => match other.parse::<f64>() {
                Ok(k) if k.is_finite() && k > 0.0 => Ok(Reparam::Kappa(k)),
                _ => Err(BrdfError::param(
                    "reparam",
                    format!("{other:?}: expected auto, off or a kappa > 0"),
                )),
            },
        }
    }
    fn label(self) -> String {
        match self {
            Reparam::Auto => "auto".into(),
            Reparam::Off => "off".into(),
            Reparam::Kappa(k) => format!("{k}"),
        }
    }
}

/// What the DCA minimises, and how degree splits and forms are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The weighted DCA of SPEC §10 with weights that linearise `Elog`; degree splits
    /// (and, with `auto_form`, the form) chosen by `Elog` on raw samples.
    Render,
    /// The thesis: absolute L∞ of σ, degree splits chosen by L∞.
    Absolute,
}

impl Objective {
    /// `render` or `absolute`.
    pub fn parse(text: &str) -> Result<Objective> {
        match text {
            "render" => Ok(Objective::Render),
            "absolute" => Ok(Objective::Absolute),
            other => Err(BrdfError::param(
                "objective",
                format!("{other:?}: expected render or absolute"),
            )),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Objective::Render => "render",
            Objective::Absolute => "absolute",
        }
    }
}

/// Samples the render objective scores candidates on (a fixed random subsample).
pub const SELECTION_SAMPLES: usize = 25_000;

/// Everything a fit can be told.
#[derive(Debug, Clone, Copy)]
pub struct FitOptions {
    /// The form asked for; with `auto_form` the one tried first.
    pub form: Form,
    /// Never fail on a representable measurement and pick the form that renders best:
    /// a channel the curves form cannot represent (σ(0, 0) = 0 with signal elsewhere,
    /// too few samples on an axis) makes the material a surface; with the render
    /// objective the surface form is also fitted and kept when its `Elog` is lower.
    pub auto_form: bool,
    pub objective: Objective,
    pub basis: Basis,
    /// "At most" this many coefficients: per curve for curves, in total for surface.
    pub coefficients: u32,
    pub reparametrization: Reparam,
    pub papamarkos: bool,
    pub max_iterations: u32,
    /// Wall-clock budget of the whole fit; each DCA run stops at it with its best iterate.
    pub time_budget: Duration,
    /// Relative LP stopping tolerance: a DCA step with optimum z ≥ −tolerance·δ ends the run.
    pub tolerance: f64,
    /// Q ≥ eps_q on the domain set (normalised coefficients, |q_j| ≤ 1).
    pub eps_q: f64,
    /// ε of ψ_ε stored in the material.
    pub epsilon: f64,
    pub backend: LpBackend,
    pub cluster: ClusterSettings,
    /// Start each degree split from its best finished neighbour (Chebyshev, monomial).
    pub warm_start: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            form: Form::Curves,
            auto_form: true,
            objective: Objective::Render,
            basis: Basis::Chebyshev,
            coefficients: 10,
            reparametrization: Reparam::Auto,
            papamarkos: true,
            max_iterations: 60,
            time_budget: Duration::from_secs(120),
            tolerance: 1e-6,
            eps_q: 1e-4,
            epsilon: 0.01,
            backend: LpBackend::default(),
            cluster: ClusterSettings::default(),
            warm_start: true,
        }
    }
}

/// The largest coefficient budget accepted.
pub const MAX_COEFFICIENTS: u32 = 60;

impl FitOptions {
    /// Checks every option, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        let min = match self.form {
            Form::Curves => 3,
            Form::Surface => 2,
            Form::Bezier => {
                return Err(BrdfError::param(
                    "form",
                    "bezier curves are made by editing, not fitted; fit curves or surface"
                        .to_string(),
                ));
            }
            Form::Analytic => {
                return Err(BrdfError::param(
                    "form",
                    "analytic is not an ISF form; fit an analytic model with brdf::analytic_fit"
                        .to_string(),
                ));
            }
        };
        if self.coefficients < min || self.coefficients > MAX_COEFFICIENTS {
            return Err(BrdfError::param(
                "coeffs",
                format!(
                    "{} is outside [{min}, {MAX_COEFFICIENTS}] for the {:?} form",
                    self.coefficients, self.form
                ),
            ));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(BrdfError::param(
                "tolerance",
                format!("{} must be in (0, 1)", self.tolerance),
            ));
        }
        if !(self.eps_q.is_finite() && self.eps_q > 0.0 && self.eps_q < 1.0) {
            return Err(BrdfError::param(
                "eps-q",
                format!("{} must be in (0, 1)", self.eps_q),
            ));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.epsilon < 1.0) {
            return Err(BrdfError::param(
                "epsilon",
                format!("{} must be in (0, 1)", self.epsilon),
            ));
        }
        if self.max_iterations == 0 {
            return Err(BrdfError::param("max-iterations", "must be at least 1"));
        }
        Ok(())
    }

    /// The settings as stored in a material's provenance.
    pub fn settings(&self) -> proto::FitSettings {
        proto::FitSettings {
            form: self.form,
            basis: self.basis,
            coefficients: self.coefficients,
            reparametrization: self.reparametrization.label(),
            papamarkos_start: self.papamarkos,
            warm_start: self.warm_start,
            max_iterations: self.max_iterations,
            time_budget_s: self.time_budget.as_secs_f64(),
            tolerance: self.tolerance,
            quantization: self.cluster.quantization,
            lp_backend: self.backend.name().into(),
            objective: Some(self.objective.name().into()),
        }
    }
}

/// Which part of a channel's model a DCA run fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    RCurve,
    SCurve,
    Surface,
}

/// A progress event: one DCA iteration of one candidate.
#[derive(Debug, Clone, Copy)]
pub struct FitEvent {
    pub channel: usize,
    pub part: Part,
    pub degrees: (u32, u32),
    pub record: IterationRecord,
}

/// Sees every DCA iteration of a fit; `Break` cancels the whole fit (runs stop at
/// their best iterate and the fit reports `cancelled`).
pub trait FitObserver: Sync {
    fn on_event(&self, event: &FitEvent) -> ControlFlow<()>;
}

impl<F: Fn(&FitEvent) -> ControlFlow<()> + Sync> FitObserver for F {
    fn on_event(&self, event: &FitEvent) -> ControlFlow<()> {
        self(event)
    }
}

/// An observer that watches nothing.
pub fn no_observer(_: &FitEvent) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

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

/// A fitted, validated material with its report.
#[derive(Debug, Clone)]
pub struct FitOutput {
    pub model: IsfModel,
    pub report: FitReport,
    /// Per channel, the relative L∞ of the r- and s-curve (0 for the surface form).
    pub curve_linf: [[f64; 2]; 3],
}

impl FitOutput {
    /// The stored material document with its provenance.
    pub fn material(
        &self,
        name: Option<String>,
        source: Source,
        opts: &FitOptions,
    ) -> proto::IsfMaterial {
        let errors = self
            .report
            .channels
            .iter()
            .map(|c| proto::ChannelErrors {
                channel: c.channel,
                e2: c.e2,
                einf: c.einf,
                e2_raw: c.e2_raw,
                einf_raw: c.einf_raw,
                elog: c.elog,
                elog_floor: c.elog_floor,
            })
            .collect();
        let provenance = proto::Provenance {
            source_sha256: source.sha256,
            source_format: source.format,
            source_name: source.name,
            conversion: source.conversion,
            settings: opts.settings(),
            errors,
            generator: format!("specula {}", env!("CARGO_PKG_VERSION")),
        };
        self.model.to_material(name, provenance, self.curve_linf)
    }
}

/// Where a fitted measurement came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    pub sha256: String,
    pub format: String,
    pub name: Option<String>,
    /// A conversion applied on reading, e.g. spectral to RGB.
    pub conversion: Option<String>,
}

impl Source {
    /// Hashes the measurement's bytes.
    pub fn of_bytes(bytes: &[u8], format: &str, name: Option<String>) -> Source {
        use sha2::{Digest, Sha256};
        let digest = Sha256::digest(bytes);
        let sha256 = digest.iter().map(|b| format!("{b:02x}")).collect();
        Source {
            sha256,
            format: format.into(),
            name,
            conversion: crate::measured::conversion_of(format),
        }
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
    fn new(x: Vec<f64>, sigma: Vec<f64>, reparam: Reparam, objective: Objective) -> CurveData {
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
                .map(|(&x, &v)| objective::render_weight(1.0 - x, v, scale))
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
                curve_inputs(&data.channels[c], c, opts.reparametrization, opts.objective).err()
            })
        })
        .flatten();
    let (mut out, note) = match (opts.auto_form, curves_obstacle) {
        (false, _) => (fit_form(data, scorers, opts, observer)?, None),
        (true, Some(obstacle)) => (
            fit_form(data, scorers, &surface_opts, observer)?,
            Some(format!(
                "the curves form cannot represent this measurement ({obstacle}); fitted the surface form with {} coefficients instead",
                surface_opts.coefficients
            )),
        ),
        (true, None) if opts.form != Form::Curves => {
            (fit_form(data, scorers, opts, observer)?, None)
        }
        (true, None) => {
            let curves = fit_form(data, scorers, opts, observer);
            match (curves, scorers) {
                (Err(e), _) => (
                    fit_form(data, scorers, &surface_opts, observer)?,
                    Some(format!(
                        "the curves fit failed ({e}); fitted the surface form with {} coefficients instead",
                        surface_opts.coefficients
                    )),
                ),
                (Ok(curves), None) => (curves, None),
                // On a full grid the boundary axes are exact and dense: the curves form
                // is the thesis's best there, and the surface costs seconds more.
                (Ok(curves), Some(_)) if data.exact_grid => (curves, None),
                (Ok(curves), Some(_)) => {
                    // The render objective keeps whichever form renders better.
                    match fit_form(data, scorers, &surface_opts, observer) {
                        Ok(surface) => {
                            let (ec, es) = (
                                select.elog_of_model(&curves.model).overall,
                                select.elog_of_model(&surface.model).overall,
                            );
                            if es < ec {
                                (
                                    surface,
                                    Some(format!(
                                        "surface ({} coefficients, Elog {es:.4}) renders better than curves (Elog {ec:.4}) on this measurement",
                                        surface_opts.coefficients
                                    )),
                                )
                            } else {
                                (
                                    curves,
                                    Some(format!(
                                        "curves (Elog {ec:.4}) render better than surface ({} coefficients, Elog {es:.4}) on this measurement",
                                        surface_opts.coefficients
                                    )),
                                )
                            }
                        }
                        Err(_) => (curves, None),
                    }
                }
            }
        }
    };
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

/// The surface budget that stands in for a curves budget of `per_curve` coefficients.
fn surface_budget(per_curve: u32) -> u32 {
    (per_curve * 6 / 5).clamp(6, MAX_COEFFICIENTS)
}

/// Fits one form (`opts.form`), choosing splits by `Elog` when `scorers` are given.
fn fit_form(
    data: &IsfData,
    scorers: Option<&[ChannelScorer]>,
    opts: &FitOptions,
    observer: &dyn FitObserver,
) -> Result<FitOutput> {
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
                curve_inputs(ch, c, opts.reparametrization, opts.objective)?;
            sigma00[c] = f00;
            curves.push([r_data, s_data]);
        }
    }
    // Every degree split of every part of every channel.
    let mut jobs = Vec::new();
    for c in 0..3 {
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
    for c in 0..3 {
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
                let (r_best, s_best) = match scorers {
                    Some(scorers) => select_curves_render(&scorers[c], sigma00[c], &rs, &ss),
                    None => {
                        select_curves(&data.channels[c], sigma00[c], &rs, &ss, opts.coefficients)
                    }
                };
                let (Some(CandidateModel::Curve(r)), Some(CandidateModel::Curve(s))) =
                    (&r_best.sigma, &s_best.sigma)
                else {
                    return Err(fail("curve"));
                };
                // The render objective polishes the chosen pair on the raw samples.
                let (r, s) = match scorers {
                    Some(scorers) => {
                        let (r, s, _) = gauss_newton::refine(
                            &scorers[c],
                            sigma00[c],
                            r.clone(),
                            s.clone(),
                            opts.eps_q,
                        );
                        (r, s)
                    }
                    None => (r.clone(), s.clone()),
                };
                Ok((
                    ChannelSigma::Curves {
                        sigma00: sigma00[c],
                        r_curve: r,
                        s_curve: s,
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
    let model = IsfModel {
        form: opts.form,
        basis: opts.basis,
        epsilon: opts.epsilon,
        channels,
    };
    let select_ms = select_started.elapsed().as_secs_f64() * 1e3;

    // Report.
    let report_started = Instant::now();
    let mut channel_reports = Vec::new();
    let mut curve_linf = [[0.0; 2]; 3];
    let all_errors: Vec<Errors> = (0..3)
        .into_par_iter()
        .map(|c| {
            channel_errors(&data.channels[c], data.exact_grid, &|r, s| {
                model.channels[c].sigma(r, s)
            })
        })
        .collect();
    for c in 0..3 {
        let errs = all_errors[c];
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
            e2: errs.e2,
            einf: errs.einf,
            e2_raw: errs.e2_raw,
            einf_raw: errs.einf_raw,
            relative_linf: errs.relative_linf,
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

fn coefficient_count(c: &Candidate) -> u32 {
    match c.part {
        Part::Surface => (basis::count_2d(c.degrees.0) + basis::count_2d(c.degrees.1)) as u32,
        Part::RCurve | Part::SCurve => c.degrees.0 + c.degrees.1 + 2,
    }
}

/// The axis data of a channel and σ(0, 0): the origin cluster's median, or, when (0, 0)
/// was not measured, the mean of the two axis clusters nearest to it.
fn curve_inputs(
    ch: &ChannelData,
    c: usize,
    reparam: Reparam,
    objective: Objective,
) -> Result<(CurveData, CurveData, f64)> {
    let axis = |ids: &[u32], coord: &dyn Fn(usize) -> f64| -> (Vec<f64>, Vec<f64>) {
        ids.iter()
            .map(|&id| (coord(id as usize), ch.clusters[id as usize].sigma))
            .unzip()
    };
    let (rx, rf) = axis(&ch.r_axis, &|id| ch.clusters[id].r);
    let (sx, sf) = axis(&ch.s_axis, &|id| ch.clusters[id].s);
    for (name, xs) in [
        ("r axis (s = 0, mirror configurations)", &rx),
        ("s axis (r = 0, retro-reflection)", &sx),
    ] {
        if xs.len() < 2 {
            return Err(BrdfError::FitFailed {
                channel: CHANNEL_NAMES[c],
                message: format!(
                    "the curves form needs samples on the {name}; found {}. Use --form surface for such data",
                    xs.len()
                ),
            });
        }
    }
    let f00 = match ch.origin {
        Some(id) => ch.clusters[id as usize].sigma,
        None => (rf[0] + sf[0]) / 2.0,
    };
    let any_signal = ch.clusters.iter().any(|k| k.sigma > 0.0);
    if f00 <= 0.0 && any_signal {
        return Err(BrdfError::FitFailed {
            channel: CHANNEL_NAMES[c],
            message: "sigma(0, 0) is 0 but the channel is not black: the curves form divides by sigma(0, 0). Use --form surface"
                .into(),
        });
    }
    Ok((
        CurveData::new(rx, rf, reparam, objective),
        CurveData::new(sx, sf, reparam, objective),
        f00,
    ))
}

/// The warm start of `job`: the better (lower L∞) of its finished neighbours
/// (m − 1, n) and (m, n − 1) of the same channel and part, with coefficients padded by
/// zeros (1-D: the top term; 2-D: the new graded terms, which come last).
fn warm_start(finished: &[Candidate], job: &Job) -> Option<WarmStart> {
    let (m, n) = job.degrees;
    let neighbours = [(m.checked_sub(1), Some(n)), (Some(m), n.checked_sub(1))];
    let best = neighbours
        .iter()
        .filter_map(|&(a, b)| Some((a?, b?)))
        .filter_map(|deg| {
            finished.iter().find(|k| {
                k.channel == job.channel
                    && k.part == job.part
                    && k.degrees == deg
                    && k.outcome.is_some()
            })
        })
        .min_by(|a, b| {
            a.relative_linf
                .total_cmp(&b.relative_linf)
                .then(a.degrees.cmp(&b.degrees))
        })?;
    let outcome = best.outcome.as_ref()?;
    let (len_p, len_q) = match job.part {
        Part::Surface => (basis::count_2d(m), basis::count_2d(n)),
        Part::RCurve | Part::SCurve => (m as usize + 1, n as usize + 1),
    };
    let pad = |v: &[f64], len: usize| {
        let mut out = v.to_vec();
        out.resize(len, 0.0);
        out
    };
    Some(WarmStart {
        p: pad(&outcome.p, len_p),
        q: pad(&outcome.q, len_q),
        rows: outcome.rows.clone(),
    })
}

/// Curve splits within "at most `budget`" coefficients: m ≥ 1 (σ(0) > 0 = σ(1) needs a
/// non-constant numerator), m + n + 2 ≤ budget, and no more unknowns than samples.
fn curve_splits(budget: u32, samples: usize) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for m in 1..=MAX_DEGREE {
        for n in 0..=MAX_DEGREE {
            if m + n + 2 <= budget && (m + n + 1) as usize <= samples {
                out.push((m, n));
            }
        }
    }
    out
}

/// Surface splits: M + N ≤ budget with M = (m+1)(m+2)/2, N = (n+1)(n+2)/2.
fn surface_splits(budget: u32, samples: usize) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for m in 0..=MAX_DEGREE {
        for n in 0..=MAX_DEGREE {
            let total = basis::count_2d(m) + basis::count_2d(n);
            if total <= budget as usize && total <= samples + 1 {
                out.push((m, n));
            }
        }
    }
    out
}

/// Returns the check-set points where (p, q) fails validation.
type CheckFn<'a> = dyn Fn(&[f64], &[f64]) -> Vec<usize> + 'a;

/// Runs a DCA and validates the result on the dense check set; a failing result has
/// its failing points added to the domain set and is refitted, at most `REFINEMENTS` times.
fn fit_validated(
    build: &dyn Fn(&[usize]) -> RationalProblem,
    check: &CheckFn<'_>,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
    warm: Option<&WarmStart>,
) -> std::result::Result<DcaOutcome, String> {
    let mut extra: Vec<usize> = Vec::new();
    for _ in 0..=REFINEMENTS {
        let problem = build(&extra);
        // A refined domain set invalidates the warm start only if it violates the new points.
        let outcome =
            dca::solve_from(&problem, settings, observer, warm).map_err(|e| e.to_string())?;
        if outcome.p.iter().chain(&outcome.q).any(|v| !v.is_finite()) {
            return Err("non-finite coefficients".into());
        }
        let failing = check(&outcome.p, &outcome.q);
        if failing.is_empty() {
            return Ok(outcome);
        }
        extra.extend(failing);
        extra.sort_unstable();
        extra.dedup();
    }
    Err("a pole or a negative numerator remained after refining the domain set".into())
}

// Validation on the dense check set: Q ≥ ε_Q/2 (no pole) and σ = P/Q ≥ −1e-6 in units
// of the data's maximum (the LP solvers' tolerance; σ ≥ 0 up to that).
fn failing_points(p_at: &[f64], q_at: &[f64], eps_q: f64) -> Vec<usize> {
    let mut bad: Vec<usize> = (0..q_at.len())
        .filter(|&i| !(q_at[i] >= eps_q / 2.0 && p_at[i] >= -1e-6 * q_at[i] && p_at[i].is_finite()))
        .collect();
    bad.truncate(64);
    bad
}

fn fit_curve(
    job: &Job,
    cd: &CurveData,
    f00: f64,
    basis: Basis,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
    warm: Option<&WarmStart>,
) -> Candidate {
    let mut cand = Candidate::unfitted(job);
    let (m, n) = job.degrees;
    if cd.scale <= 0.0 {
        // A black curve: P ≡ 0, Q ≡ 1 is exact.
        let q_one = RationalProblem::new_1d(basis, (m, n), &[], &[], &[]).q_one;
        cand.sigma = Some(CandidateModel::Curve(Rational1 {
            basis,
            numerator: vec![0.0; m as usize + 1],
            denominator: q_one,
            kappa: 1.0,
        }));
        cand.relative_linf = 0.0;
        return cand;
    }
    let xp: Vec<f64> = cd.x.iter().map(|&x| homography(x, cd.kappa)).collect();
    let values: Vec<f64> = cd.sigma.iter().map(|v| v / cd.scale).collect();
    let f00n = f00 / cd.scale;
    let domain = grid_1d(DOMAIN_1D);
    let check_grid = grid_1d(CHECK_1D);
    let build = |extra: &[usize]| {
        let mut dom = domain.clone();
        dom.extend(extra.iter().map(|&i| check_grid[i]));
        let mut problem = RationalProblem::new_1d(basis, (m, n), &xp, &values, &dom);
        // σ(0) = σ(0,0): P(0) − σ00·Q(0) = 0;  σ(1) = 0: P(1) = 0.
        let (mut phi0, mut psi0) = (vec![0.0; m as usize + 1], vec![0.0; n as usize + 1]);
        basis::eval_1d(basis, m, 0.0, &mut phi0);
        basis::eval_1d(basis, n, 0.0, &mut psi0);
        let mut row0 = phi0;
        row0.extend(psi0.iter().map(|v| -f00n * v));
        problem.equalities.push((row0, 0.0));
        let mut phi1 = vec![0.0; m as usize + 1];
        basis::eval_1d(basis, m, 1.0, &mut phi1);
        phi1.extend(std::iter::repeat_n(0.0, n as usize + 1));
        problem.equalities.push((phi1, 0.0));
        problem.weights = cd.weights.clone();
        problem
    };
    let check = |p: &[f64], q: &[f64]| {
        let rat = Rational1 {
            basis,
            numerator: p.to_vec(),
            denominator: q.to_vec(),
            kappa: 1.0,
        };
        let (p_at, q_at): (Vec<f64>, Vec<f64>) = check_grid.iter().map(|&x| rat.parts(x)).unzip();
        failing_points(&p_at, &q_at, settings.eps_q)
    };
    match fit_validated(&build, &check, settings, observer, warm) {
        Ok(outcome) => {
            cand.relative_linf = outcome.delta;
            cand.sigma = Some(CandidateModel::Curve(Rational1 {
                basis,
                numerator: outcome.p.iter().map(|v| v * cd.scale).collect(),
                denominator: outcome.q.clone(),
                kappa: cd.kappa,
            }));
            cand.outcome = Some(outcome);
        }
        Err(e) => cand.rejected = Some(e),
    }
    cand
}

#[allow(clippy::too_many_arguments)]
fn fit_surface(
    job: &Job,
    ch: &ChannelData,
    objective: Objective,
    scale: f64,
    basis: Basis,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
    warm: Option<&WarmStart>,
) -> Candidate {
    let mut cand = Candidate::unfitted(job);
    let (m, n) = job.degrees;
    let q_one = RationalProblem::new_2d(basis, (m, n), &[], &[], &[]).q_one;
    if scale <= 0.0 {
        cand.sigma = Some(CandidateModel::Surface(Rational2 {
            basis,
            num_degree: m,
            den_degree: n,
            numerator: vec![0.0; basis::count_2d(m)],
            denominator: q_one,
        }));
        cand.relative_linf = 0.0;
        return cand;
    }
    // The render objective fits a large surface on representative clusters (and
    // measures it on all of them); the thesis's L∞ needs every cluster.
    let members: Vec<usize> = match objective {
        Objective::Render => objective::representative_clusters(ch),
        Objective::Absolute => (0..ch.clusters.len()).collect(),
    };
    let pts: Vec<[f64; 2]> = members
        .iter()
        .map(|&i| [ch.clusters[i].r, ch.clusters[i].s])
        .collect();
    let values: Vec<f64> = members
        .iter()
        .map(|&i| ch.clusters[i].sigma / scale)
        .collect();
    let weights: Vec<f64> = match objective {
        Objective::Render => members
            .iter()
            .map(|&i| {
                let k = &ch.clusters[i];
                objective::render_weight(1.0 - k.r - k.s, k.sigma, scale)
            })
            .collect(),
        Objective::Absolute => Vec::new(),
    };
    let domain = grid_triangle(DOMAIN_2D_STEPS);
    let check_grid = grid_triangle(CHECK_2D_STEPS);
    let build = |extra: &[usize]| {
        let mut dom = domain.clone();
        dom.extend(extra.iter().map(|&i| check_grid[i]));
        let mut problem = RationalProblem::new_2d(basis, (m, n), &pts, &values, &dom);
        problem.weights = weights.clone();
        problem
    };
    let check = |p: &[f64], q: &[f64]| {
        let rat = Rational2 {
            basis,
            num_degree: m,
            den_degree: n,
            numerator: p.to_vec(),
            denominator: q.to_vec(),
        };
        let (p_at, q_at): (Vec<f64>, Vec<f64>) =
            check_grid.iter().map(|pt| rat.parts(pt[0], pt[1])).unzip();
        failing_points(&p_at, &q_at, settings.eps_q)
    };
    match fit_validated(&build, &check, settings, observer, warm) {
        Ok(outcome) => {
            cand.relative_linf = outcome.delta;
            cand.sigma = Some(CandidateModel::Surface(Rational2 {
                basis,
                num_degree: m,
                den_degree: n,
                numerator: outcome.p.iter().map(|v| v * scale).collect(),
                denominator: outcome.q.clone(),
            }));
            cand.outcome = Some(outcome);
        }
        Err(e) => cand.rejected = Some(e),
    }
    cand
}

/// The render objective's pair: every fitted r- and s-curve is evaluated at the
/// scorer's samples, and the pair is chosen by coordinate descent on `Elog`, from the
/// curves that are best by their own (weighted) L∞.
fn select_curves_render<'a>(
    scorer: &ChannelScorer,
    sigma00: f64,
    rs: &[&'a Candidate],
    ss: &[&'a Candidate],
) -> (&'a Candidate, &'a Candidate) {
    let values = |cands: &[&'a Candidate], x: &[f64]| -> Vec<Vec<f64>> {
        cands
            .par_iter()
            .map(|k| match &k.sigma {
                Some(CandidateModel::Curve(c)) => x.iter().map(|&x| c.eval(x)).collect(),
                _ => vec![f64::NAN; x.len()],
            })
            .collect()
    };
    let (r_values, s_values) = (values(rs, &scorer.u), values(ss, &scorer.s));
    let best_own = |cands: &[&'a Candidate]| {
        (0..cands.len())
            .min_by(|&a, &b| {
                cands[a]
                    .relative_linf
                    .total_cmp(&cands[b].relative_linf)
                    .then(cands[a].degrees.cmp(&cands[b].degrees))
            })
            .unwrap_or(0)
    };
    let inv00 = if sigma00 > 0.0 { 1.0 / sigma00 } else { 0.0 };
    let ((i, j), _) = objective::descend_pair(
        scorer,
        &r_values,
        &s_values,
        inv00,
        (best_own(rs), best_own(ss)),
    );
    (rs[i], ss[j])
}

/// Picks the r- and s-curve pair whose reconstructed surface has the lowest L∞ over the
/// cluster medians. The pairs judged are those among, for every budget level b ≤ the
/// budget, the `TOP_PER_BUDGET` best curves of at most b coefficients by their own L∞;
/// a larger budget therefore judges a superset and never picks a worse material.
fn select_curves<'a>(
    ch: &ChannelData,
    sigma00: f64,
    rs: &[&'a Candidate],
    ss: &[&'a Candidate],
    budget: u32,
) -> (&'a Candidate, &'a Candidate) {
    let shortlist = |cands: &[&'a Candidate]| -> Vec<&'a Candidate> {
        let mut picked: Vec<&'a Candidate> = Vec::new();
        for b in 3..=budget {
            let mut level: Vec<&'a Candidate> = cands
                .iter()
                .copied()
                .filter(|k| coefficient_count(k) <= b)
                .collect();
            level.sort_by(|a, b| {
                a.relative_linf
                    .total_cmp(&b.relative_linf)
                    .then(a.degrees.cmp(&b.degrees))
            });
            for k in level.into_iter().take(TOP_PER_BUDGET) {
                if !picked.iter().any(|p| p.degrees == k.degrees) {
                    picked.push(k);
                }
            }
        }
        picked.sort_by_key(|k| k.degrees);
        picked
    };
    let (r_list, s_list) = (shortlist(rs), shortlist(ss));
    let curve = |k: &Candidate| match &k.sigma {
        Some(CandidateModel::Curve(c)) => c.clone(),
        _ => Rational1 {
            basis: Basis::Chebyshev,
            numerator: vec![0.0],
            denominator: vec![1.0],
            kappa: 1.0,
        },
    };
    let (r_curves, s_curves): (Vec<Rational1>, Vec<Rational1>) = (
        r_list.iter().map(|k| curve(k)).collect(),
        s_list.iter().map(|k| curve(k)).collect(),
    );
    let u: Vec<f64> = ch.clusters.iter().map(|p| contract(p.r, p.s)).collect();
    let inv00 = if sigma00 > 0.0 { 1.0 / sigma00 } else { 0.0 };
    // Exact branch and bound: the error of a pair over a subset of the clusters is a
    // lower bound of its error over all of them. Bound every pair on a subset (the
    // largest σ, where specular errors live, plus an even spread), then evaluate pairs
    // in order of their bound until the bound exceeds the best full error found.
    let n = ch.clusters.len();
    let by_sigma = top_k(n, 1024, |k| ch.clusters[k].sigma);
    let eval_at = |c: &Rational1, idx: &[usize], x: &(dyn Fn(usize) -> f64 + Sync)| -> Vec<f64> {
        idx.par_iter()
            .with_min_len(4096)
            .map(|&k| c.eval(x(k)))
            .collect()
    };
    let all: Vec<usize> = (0..n).collect();
    let mut r_full: Vec<Option<Vec<f64>>> = vec![None; r_list.len()];
    let mut s_full: Vec<Option<Vec<f64>>> = vec![None; s_list.len()];
    // The reference pair (best curves by their own L∞): its worst clusters are where
    // the separable reconstruction fails, for every pair alike, so they tighten the bounds.
    let (ri, si) = (
        (0..r_list.len())
            .min_by(|&a, &b| r_list[a].relative_linf.total_cmp(&r_list[b].relative_linf))
            .unwrap_or(0),
        (0..s_list.len())
            .min_by(|&a, &b| s_list[a].relative_linf.total_cmp(&s_list[b].relative_linf))
            .unwrap_or(0),
    );
    let rv = r_full[ri].insert(eval_at(&r_curves[ri], &all, &|k| u[k]));
    let sv = s_full[si].insert(eval_at(&s_curves[si], &all, &|k| ch.clusters[k].s));
    let by_error = top_k(n, 2048, |k| {
        (sv[k] * rv[k] * inv00 - ch.clusters[k].sigma).abs()
    });
    let mut subset: Vec<usize> = by_sigma
        .into_iter()
        .chain(by_error)
        .chain(spread_indices(n, 1024))
        .collect();
    subset.sort_unstable();
    subset.dedup();
    let r_sub: Vec<Vec<f64>> = r_curves
        .par_iter()
        .map(|c| eval_at(c, &subset, &|k| u[k]))
        .collect();
    let s_sub: Vec<Vec<f64>> = s_curves
        .par_iter()
        .map(|c| eval_at(c, &subset, &|k| ch.clusters[k].s))
        .collect();
    let pair_error = |rv: &[f64], sv: &[f64], idx: &[usize]| -> f64 {
        idx.iter()
            .enumerate()
            .map(|(t, &k)| (sv[t] * rv[t] * inv00 - ch.clusters[k].sigma).abs())
            .fold(0.0f64, f64::max)
    };
    let mut bounds: Vec<(f64, u32, usize, usize)> = Vec::new();
    for i in 0..r_list.len() {
        for j in 0..s_list.len() {
            let lb = pair_error(&r_sub[i], &s_sub[j], &subset);
            bounds.push((
                lb,
                coefficient_count(r_list[i]) + coefficient_count(s_list[j]),
                i,
                j,
            ));
        }
    }
    let order = |a: &(f64, u32, usize, usize), b: &(f64, u32, usize, usize)| {
        a.0.total_cmp(&b.0)
            .then(a.1.cmp(&b.1))
            .then((a.2, a.3).cmp(&(b.2, b.3)))
    };
    bounds.sort_by(order);
    let mut best: Option<(f64, u32, usize, usize)> = None;
    for &(lb, coeffs, i, j) in &bounds {
        if best.is_some_and(|b| lb > b.0) {
            break;
        }
        if r_full[i].is_none() {
            r_full[i] = Some(eval_at(&r_curves[i], &all, &|k| u[k]));
        }
        if s_full[j].is_none() {
            s_full[j] = Some(eval_at(&s_curves[j], &all, &|k| ch.clusters[k].s));
        }
        let (Some(rv), Some(sv)) = (&r_full[i], &s_full[j]) else {
            continue;
        };
        let err = pair_error(rv, sv, &all);
        let cand = (err, coeffs, i, j);
        if best.is_none_or(|b| order(&cand, &b).is_lt()) {
            best = Some(cand);
        }
    }
    let best = best.unwrap_or((0.0, 0, 0, 0));
    (r_list[best.2], s_list[best.3])
}

/// The indices of the `k` largest `key`s (ties by index), in no particular order: a
/// partial selection, linear in `n`.
fn top_k(n: usize, k: usize, key: impl Fn(usize) -> f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if n > k {
        idx.select_nth_unstable_by(k, |&a, &b| key(b).total_cmp(&key(a)).then(a.cmp(&b)));
        idx.truncate(k);
    }
    idx
}

fn spread_indices(len: usize, want: usize) -> impl Iterator<Item = usize> {
    let step = (len / want.max(1)).max(1);
    (0..len).step_by(step)
}

/// SPEC §7 errors of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    pub e2: f64,
    pub einf: f64,
    pub e2_raw: f64,
    pub einf_raw: f64,
    pub relative_linf: f64,
}

/// E₂ = mean (σ − σ̂)²/mean σ², E∞ = max (σ − σ̂)²/mean σ², over cluster medians and
/// over raw samples; plus max|σ − σ̂|/max σ over the medians.
pub fn channel_errors(
    ch: &ChannelData,
    exact_grid: bool,
    sigma: &(dyn Fn(f64, f64) -> f64 + Sync),
) -> Errors {
    let predicted: Vec<f64> = ch.clusters.par_iter().map(|k| sigma(k.r, k.s)).collect();
    // The ratios are scale-free: work in units of the largest |σ| so that squares of
    // huge (but finite) measurements cannot overflow.
    let unit = ch
        .clusters
        .iter()
        .map(|k| k.sigma.abs())
        .chain(ch.raw.sigma.iter().map(|v| v.abs()))
        .fold(0.0f64, f64::max);
    let unit = if unit > 0.0 && unit.is_finite() {
        1.0 / unit
    } else {
        1.0
    };
    let ratio = |sum_sq: f64, max_sq: f64, norm: f64, n: usize| -> (f64, f64) {
        if norm <= 0.0 {
            return (
                if sum_sq > 0.0 { f64::INFINITY } else { 0.0 },
                if max_sq > 0.0 { f64::INFINITY } else { 0.0 },
            );
        }
        (sum_sq / n as f64 / norm, max_sq / norm)
    };
    let (mut sum_sq, mut max_sq, mut sum_ref, mut max_abs, mut max_ref) =
        (0.0, 0.0f64, 0.0, 0.0f64, 0.0f64);
    for (k, p) in ch.clusters.iter().zip(&predicted) {
        let (v, d) = (k.sigma * unit, (k.sigma - p) * unit);
        sum_sq += d * d;
        max_sq = max_sq.max(d * d);
        sum_ref += v * v;
        max_abs = max_abs.max(d.abs());
        max_ref = max_ref.max(v.abs());
    }
    let n = ch.clusters.len().max(1);
    let (e2, einf) = ratio(sum_sq, max_sq, sum_ref / n as f64, n);
    let raw_pred: Vec<f64> = if exact_grid {
        ch.raw
            .cluster
            .iter()
            .map(|&id| predicted[id as usize])
            .collect()
    } else {
        ch.raw
            .r
            .par_iter()
            .zip(&ch.raw.s)
            .map(|(&r, &s)| sigma(r, s))
            .collect()
    };
    let (mut rs, mut rm, mut rr) = (0.0, 0.0f64, 0.0);
    for (v, p) in ch.raw.sigma.iter().zip(&raw_pred) {
        let (v, d) = (v * unit, (v - p) * unit);
        rs += d * d;
        rm = rm.max(d * d);
        rr += v * v;
    }
    let nr = ch.raw.sigma.len().max(1);
    let (e2_raw, einf_raw) = ratio(rs, rm, rr / nr as f64, nr);
    let relative_linf = if max_ref > 0.0 {
        max_abs / max_ref
    } else if max_abs > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    Errors {
        e2,
        einf,
        e2_raw,
        einf_raw,
        relative_linf,
    }
}

fn median_spread(ch: &ChannelData, scale: f64) -> f64 {
    if ch.clusters.is_empty() || scale <= 0.0 {
        return 0.0;
    }
    let mut spreads: Vec<f64> = ch.clusters.iter().map(|k| k.spread / scale).collect();
    spreads.sort_by(f64::total_cmp);
    spreads[spreads.len() / 2]
}

/// The errors of SPEC §7 of any ISF model (an edited one included) against a
/// measurement, per channel: what a stored edit reports in place of its fit's errors.
pub fn model_errors(model: &IsfModel, m: &Measurement) -> Result<Vec<proto::ChannelErrors>> {
    let data = IsfData::from_measurement(m, ClusterSettings::default())?;
    let samples = ElogSamples::from_measurement(m);
    let (elog, floor) = (samples.elog_of_model(model), samples.floor());
    Ok((0..3)
        .into_par_iter()
        .map(|c| {
            let e = channel_errors(&data.channels[c], data.exact_grid, &|r, s| {
                model.channels[c].sigma(r, s)
            });
            proto::ChannelErrors {
                channel: proto::Channel::ALL[c],
                e2: e.e2,
                einf: e.einf,
                e2_raw: e.e2_raw,
                einf_raw: e.einf_raw,
                elog: Some(elog.channels[c]),
                elog_floor: Some(floor.channels[c]),
            }
        })
        .collect())
}
