//! Nonlinear least-squares fits of the analytic models of [`crate::analytic`] to a
//! measurement: the baseline the ISF is compared against (thesis Table 3.1, Ngan et al.)
//! and the parameters an engine's own model needs. The problem (residuals over the
//! measurement's valid samples) is kept apart from the solver (the `levenberg-marquardt`
//! crate, with the central-difference Jacobian of [`crate::least_squares`]); parameters are mapped from unbounded
//! solver variables onto their physical ranges (a logistic map, log-spaced for
//! exponents), so every iterate is a valid model, and several physically sensible
//! starts are tried.
//!
//! Objectives:
//! - [`Objective::NganCosine`]: (ρ̂ − ρ)·cos θ_i, configurations with θ_i or θ_o beyond 80°
//!   dropped (Ngan et al. 2005);
//! - [`Objective::Isf`]: (ρ̂ − ρ)·cos θ_i cos θ_o = σ̂ − σ, the error the rational fit reports.
//!
//! Errors are always reported in ISF space over every raw valid sample (E₂, E∞ of SPEC §7),
//! so analytic and rational fits compare on equal terms.

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use levenberg_marquardt::{LevenbergMarquardt, TerminationReason};
use nalgebra::DVector;
pub use proto::AnalyticStop;

use crate::analytic::{AnalyticModel, Brdf, Rgb};
use crate::error::{BrdfError, Result};
use crate::fit::Source;
use crate::geometry::Vec3;
use crate::least_squares::{Numeric, Residuals};
use crate::measurement::Measurement;

mod kinds;
mod layout;

pub use kinds::{ModelKind, Objective};
use layout::{Layout, lafortune_axis};

/// Options of an analytic fit.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalyticFitOptions {
    pub model: ModelKind,
    /// Specular lobes, 1 or 2 (a second lobe adds its own ks and shape).
    pub lobes: u32,
    /// One lobe shape (and f0) for the three channels, RGB albedos per channel; otherwise
    /// every channel is fitted on its own.
    pub shared_lobe: bool,
    pub objective: Objective,
    /// Samples used by the solver (a deterministic subsample when there are more).
    pub max_samples: usize,
    pub time_budget: Duration,
}

impl Default for AnalyticFitOptions {
    fn default() -> Self {
        AnalyticFitOptions {
            model: ModelKind::Ggx,
            lobes: 1,
            shared_lobe: true,
            objective: Objective::NganCosine,
            max_samples: 20_000,
            time_budget: Duration::from_secs(60),
        }
    }
}

/// One fitted parameter, by its conventional name (`kd`, `ks`, `alpha`, `f0`, …; `ks2`,
/// `alpha2` for a second lobe).
#[derive(Debug, Clone, PartialEq)]
pub struct NamedParam {
    pub name: String,
    /// One value, or three (r, g, b).
    pub value: Vec<f64>,
}

/// Errors of one channel in ISF space over every raw valid sample (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelError {
    pub e2: f64,
    pub einf: f64,
    /// The rendering error Elog over the raw valid samples below 80° (SPEC §10).
    pub elog: Option<f64>,
    /// The measurement's (r, s) floor over the same samples.
    pub elog_floor: Option<f64>,
}

/// The result of an analytic fit.
#[derive(Debug, Clone)]
pub struct AnalyticFit {
    /// The fitted model: the sum of these (the first carries the diffuse term).
    pub lobes: Vec<AnalyticModel>,
    pub params: Vec<NamedParam>,
    pub errors: [ChannelError; 3],
    /// Free parameters.
    pub parameter_count: usize,
    /// Residual evaluations over all starts.
    pub evaluations: usize,
    pub starts: usize,
    pub wall_ms: f64,
    /// Why the best start's solver stopped.
    pub stopped_because: AnalyticStop,
}

impl AnalyticFit {
    /// ρ(l, v) of the fitted model.
    pub fn eval(&self, l: Vec3, v: Vec3) -> Rgb {
        sum_of_terms(&self.lobes, l, v)
    }
}

/// ρ(l, v) of a sum of terms.
fn sum_of_terms(terms: &[AnalyticModel], l: Vec3, v: Vec3) -> Rgb {
    let mut out = [0.0; 3];
    for t in terms {
        let r = t.eval(l, v);
        for c in 0..3 {
            out[c] += r[c];
        }
    }
    out
}

/// Per-channel errors as documents store them.
fn raw_errors(errors: &[ChannelError; 3]) -> Vec<proto::RawChannelErrors> {
    proto::Channel::ALL
        .iter()
        .zip(errors)
        .map(|(&channel, e)| proto::RawChannelErrors {
            channel,
            e2_raw: e.e2,
            einf_raw: e.einf,
            elog: e.elog,
            elog_floor: e.elog_floor,
        })
        .collect()
}

impl AnalyticFit {
    /// The library document of this fit: the model, every term's parameters, the
    /// settings, the errors and how the solver ran.
    pub fn material(
        &self,
        name: Option<String>,
        source: &Source,
        opts: &AnalyticFitOptions,
    ) -> Result<proto::AnalyticMaterial> {
        let lobes = self
            .lobes
            .iter()
            .map(AnalyticModel::doc_params)
            .collect::<Result<Vec<_>>>()?;
        Ok(proto::AnalyticMaterial {
            format: proto::ANALYTIC_FORMAT.into(),
            version: proto::ANALYTIC_VERSION,
            name,
            model: opts.model.name().into(),
            lobes,
            provenance: proto::AnalyticProvenance {
                source_sha256: source.sha256.clone(),
                source_format: source.format.clone(),
                source_name: source.name.clone(),
                conversion: source.conversion.clone(),
                settings: proto::AnalyticSettings {
                    lobes: opts.lobes,
                    shared_lobe: opts.shared_lobe,
                    objective: opts.objective.name().into(),
                    max_samples: opts.max_samples as u64,
                    time_budget_s: opts.time_budget.as_secs_f64(),
                },
                errors: raw_errors(&self.errors),
                parameters: self.parameter_count as u32,
                starts: self.starts as u32,
                evaluations: self.evaluations as u64,
                wall_ms: self.wall_ms,
                stopped_because: self.stopped_because,
                generator: format!("specula {}", env!("CARGO_PKG_VERSION")),
            },
        })
    }
}

/// The largest number of terms an analytic document may sum.
pub const MAX_DOCUMENT_TERMS: usize = 16;

/// The terms of an analytic document, validated: the format and version, a fittable
/// model, and every term's parameters complete and in range.
pub fn models_of(doc: &proto::AnalyticMaterial) -> Result<Vec<AnalyticModel>> {
    let bad = |m: String| BrdfError::InvalidMaterial(m);
    if doc.format != proto::ANALYTIC_FORMAT {
        return Err(bad(format!(
            "format is {:?}, expected {:?}",
            doc.format,
            proto::ANALYTIC_FORMAT
        )));
    }
    if doc.version != proto::ANALYTIC_VERSION {
        return Err(bad(format!(
            "version {} is not supported (this build reads {})",
            doc.version,
            proto::ANALYTIC_VERSION
        )));
    }
    ModelKind::parse(&doc.model)?;
    if doc.lobes.is_empty() || doc.lobes.len() > MAX_DOCUMENT_TERMS {
        return Err(bad(format!(
            "lobes: {} terms, expected 1 to {MAX_DOCUMENT_TERMS}",
            doc.lobes.len()
        )));
    }
    doc.lobes
        .iter()
        .enumerate()
        .map(|(i, params)| {
            AnalyticModel::from_doc_params(&doc.model, params)
                .map_err(|e| bad(format!("lobes[{i}]: {e}")))
        })
        .collect()
}

/// A valid sample.
#[derive(Debug, Clone, Copy)]
struct Obs {
    l: Vec3,
    v: Vec3,
    rho: Rgb,
}

/// The least-squares problem of one channel group.
struct Problem<'a> {
    layout: &'a Layout,
    obs: &'a [Obs],
    /// Which measurement channels this group fits.
    channels: &'a [usize],
    objective: Objective,
}

impl Problem<'_> {
    fn weight(&self, o: &Obs) -> f64 {
        match self.objective {
            Objective::NganCosine => o.l.z,
            Objective::Isf => o.l.z * o.v.z,
        }
    }
}

impl Residuals for Problem<'_> {
    fn residuals_at(&self, x: &[f64]) -> Vec<f64> {
        let channels = self.channels;
        let models = self
            .layout
            .models(x, |c| channels.iter().position(|&k| k == c).unwrap_or(0));
        let mut out = Vec::with_capacity(self.obs.len() * channels.len());
        for o in self.obs {
            let mut pred = [0.0; 3];
            for m in &models {
                let r = m.eval(o.l, o.v);
                for c in 0..3 {
                    pred[c] += r[c];
                }
            }
            let w = self.weight(o);
            for &c in channels {
                out.push((pred[c] - o.rho[c]) * w);
            }
        }
        out
    }
}

fn termination(t: &TerminationReason) -> AnalyticStop {
    match t {
        TerminationReason::Converged { .. } => AnalyticStop::Converged,
        TerminationReason::ResidualsZero => AnalyticStop::Exact,
        TerminationReason::Orthogonal => AnalyticStop::GradientOrthogonal,
        TerminationReason::LostPatience => AnalyticStop::EvaluationCap,
        _ => AnalyticStop::Other,
    }
}

/// One finished solver start, as observers see it.
#[derive(Debug, Clone, PartialEq)]
pub struct StartEvent {
    /// The measurement channels fitted together (0 = r).
    pub channels: Vec<usize>,
    /// Starts finished so far over the whole fit, this one included.
    pub start: usize,
    /// ½‖residuals‖² of this start's result.
    pub cost: f64,
    pub evaluations: usize,
    pub elapsed_ms: f64,
}

/// Fits `opts.model` to a measurement.
pub fn fit_analytic(m: &Measurement, opts: &AnalyticFitOptions) -> Result<AnalyticFit> {
    fit_analytic_observed(m, opts, &|_| ControlFlow::Continue(()))
}

/// [`fit_analytic`], telling `observer` about every finished start. When the observer
/// breaks (a cancelled job), no further start runs and the best model so far is
/// returned with `stopped_because` = `cancelled`.
pub fn fit_analytic_observed(
    m: &Measurement,
    opts: &AnalyticFitOptions,
    observer: &(dyn Fn(&StartEvent) -> ControlFlow<()> + Sync),
) -> Result<AnalyticFit> {
    if !(1..=2).contains(&opts.lobes) {
        return Err(BrdfError::param(
            "lobes",
            format!("{} must be 1 or 2", opts.lobes),
        ));
    }
    let started = Instant::now();
    let all = valid_samples(m);
    if all.is_empty() {
        return Err(BrdfError::Empty("no valid sample to fit".into()));
    }
    let obs = fitted_samples(&all, opts);
    // kd start: π × the 20th percentile of ρ per channel (mostly the diffuse floor).
    let kd0: Vec<f64> = (0..3)
        .map(|c| {
            let mut v: Vec<f64> = obs.iter().map(|o| o.rho[c]).collect();
            v.sort_by(f64::total_cmp);
            (v[v.len() / 5] * std::f64::consts::PI).clamp(1e-3, 0.95)
        })
        .collect();
    let groups: Vec<Vec<usize>> = if opts.shared_lobe {
        vec![vec![0, 1, 2]]
    } else {
        vec![vec![0], vec![1], vec![2]]
    };
    let mut run = Multistart {
        opts,
        obs: &obs,
        kd0: &kd0,
        started,
        observer,
        evaluations: 0,
        starts: 0,
        cancelled: false,
    };
    let mut lobes_per_group = Vec::new();
    let mut stopped = AnalyticStop::Other;
    let mut parameter_count = 0;
    for channels in &groups {
        let (layout, x, why) = run.fit_group(channels)?;
        parameter_count += layout.count();
        stopped = if run.cancelled {
            AnalyticStop::Cancelled
        } else {
            why
        };
        lobes_per_group.push((layout, x, channels.clone()));
    }
    let (lobes, params) = assemble(opts, &lobes_per_group);
    let mut fit = AnalyticFit {
        lobes,
        params,
        errors: [ChannelError {
            e2: 0.0,
            einf: 0.0,
            elog: None,
            elog_floor: None,
        }; 3],
        parameter_count,
        evaluations: run.evaluations,
        starts: run.starts,
        wall_ms: 0.0,
        stopped_because: stopped,
    };
    fit.errors = isf_errors(&all, |l, v| fit.eval(l, v));
    let mut errors = fit.errors;
    with_elog(&mut errors, m, &|l, v| fit.eval(l, v));
    fit.errors = errors;
    fit.wall_ms = started.elapsed().as_secs_f64() * 1e3;
    Ok(fit)
}

/// The samples the solver sees: Ngan drops grazing configurations (θ > 80°), where
/// measurements are least reliable; then a deterministic subsample, every k-th, of at
/// most `opts.max_samples`.
fn fitted_samples(all: &[Obs], opts: &AnalyticFitOptions) -> Vec<Obs> {
    let cos80 = 80f64.to_radians().cos();
    let usable: Vec<Obs> = match opts.objective {
        Objective::NganCosine => all
            .iter()
            .copied()
            .filter(|o| o.l.z >= cos80 && o.v.z >= cos80)
            .collect(),
        Objective::Isf => all.to_vec(),
    };
    let step = usable.len().div_ceil(opts.max_samples.max(1)).max(1);
    usable.iter().step_by(step).copied().collect()
}

/// The multistart Levenberg–Marquardt runs of one fit, and what they have counted.
struct Multistart<'a> {
    opts: &'a AnalyticFitOptions,
    obs: &'a [Obs],
    kd0: &'a [f64],
    started: Instant,
    observer: &'a (dyn Fn(&StartEvent) -> ControlFlow<()> + Sync),
    evaluations: usize,
    starts: usize,
    /// Set once the observer breaks; no further start runs.
    cancelled: bool,
}

/// A channel group's layout, its best parameters, and why its best start stopped.
type GroupFit = (Layout, Vec<f64>, AnalyticStop);

impl Multistart<'_> {
    /// The best of the model's starting shapes for `channels` fitted together; after
    /// the first, a start runs only within the time budget and uncancelled.
    fn fit_group(&mut self, channels: &[usize]) -> Result<GroupFit> {
        let opts = self.opts;
        let layout = Layout {
            model: opts.model,
            lobes: opts.lobes as usize,
            channels: channels.len(),
        };
        let mut best: Option<(f64, Vec<f64>, AnalyticStop)> = None;
        for shape0 in opts.model.starts() {
            if best.is_some() && (self.cancelled || self.started.elapsed() > opts.time_budget) {
                break;
            }
            let kd_start: Vec<f64> = channels.iter().map(|&c| self.kd0[c]).collect();
            let problem = Numeric {
                problem: Problem {
                    layout: &layout,
                    obs: self.obs,
                    channels,
                    objective: opts.objective,
                },
                x: DVector::from_vec(layout.start(&kd_start, &shape0)),
            };
            let (solved, report) = LevenbergMarquardt::new()
                .with_patience(60)
                .minimize(problem);
            self.starts += 1;
            self.evaluations += report.number_of_evaluations;
            let cost = report.objective_function;
            if cost.is_finite() && best.as_ref().is_none_or(|(b, _, _)| cost < *b) {
                best = Some((
                    cost,
                    solved.x.as_slice().to_vec(),
                    termination(&report.termination),
                ));
            }
            let event = StartEvent {
                channels: channels.to_vec(),
                start: self.starts,
                cost,
                evaluations: report.number_of_evaluations,
                elapsed_ms: self.started.elapsed().as_secs_f64() * 1e3,
            };
            self.cancelled |= (self.observer)(&event).is_break();
        }
        let (_, x, why) = best.ok_or_else(|| BrdfError::FitFailed {
            channel: "all",
            message: "no start gave a finite objective".into(),
        })?;
        Ok((layout, x, why))
    }
}

/// The groups' parameters as RGB terms and the named parameters a document stores.
/// Channels fitted apart have their own shapes: one term per channel, masked to it.
fn assemble(
    opts: &AnalyticFitOptions,
    lobes_per_group: &[(Layout, Vec<f64>, Vec<usize>)],
) -> (Vec<AnalyticModel>, Vec<NamedParam>) {
    let n_lobes = if opts.model == ModelKind::Lambert {
        1
    } else {
        opts.lobes as usize
    };
    let mut lobes: Vec<AnalyticModel> = Vec::new();
    let mut params: Vec<NamedParam> = Vec::new();
    for lobe in 0..n_lobes {
        let rgb = LobeRgb::gather(opts, lobes_per_group, lobe);
        rgb.push_params(opts, lobe, &mut params);
        for c in 0..3 {
            if opts.shared_lobe && c > 0 {
                break;
            }
            let pick = |v: [f64; 3]| -> Rgb {
                if opts.shared_lobe {
                    v
                } else {
                    std::array::from_fn(|k| if k == c { v[k] } else { 0.0 })
                }
            };
            let shape_c: Vec<f64> = rgb.shape.iter().map(|p| p[c]).collect();
            lobes.push(
                opts.model
                    .build(pick(rgb.kd), pick(rgb.ks), &shape_c, rgb.f0[c]),
            );
        }
    }
    (lobes, params)
}

/// One lobe's parameters per channel, gathered from the channel groups.
struct LobeRgb {
    kd: Rgb,
    ks: Rgb,
    /// shape[p][c]: shape parameter p of channel c.
    shape: Vec<[f64; 3]>,
    f0: Rgb,
}

impl LobeRgb {
    fn gather(
        opts: &AnalyticFitOptions,
        lobes_per_group: &[(Layout, Vec<f64>, Vec<usize>)],
        lobe: usize,
    ) -> LobeRgb {
        let mut rgb = LobeRgb {
            kd: [0.0; 3],
            ks: [0.0; 3],
            shape: vec![[0.0; 3]; opts.model.shape_params().len()],
            f0: [0.0; 3],
        };
        for (layout, x, channels) in lobes_per_group {
            let (kd, ls) = layout.decode(x);
            for (i, &c) in channels.iter().enumerate() {
                rgb.kd[c] = if lobe == 0 { kd[i] } else { 0.0 };
                if let Some((ks, s, f)) = ls.get(lobe) {
                    rgb.ks[c] = ks[i];
                    for (p, v) in s.iter().enumerate() {
                        rgb.shape[p][c] = *v;
                    }
                    rgb.f0[c] = *f;
                }
            }
        }
        rgb
    }

    /// The lobe's named parameters (`ks2`, `alpha2`, … for the second lobe), one value
    /// for a shared lobe shape and three otherwise.
    fn push_params(&self, opts: &AnalyticFitOptions, lobe: usize, params: &mut Vec<NamedParam>) {
        let suffix = if lobe == 0 {
            String::new()
        } else {
            format!("{}", lobe + 1)
        };
        let one_or_three = |v: [f64; 3]| {
            if opts.shared_lobe {
                vec![v[0]]
            } else {
                v.to_vec()
            }
        };
        if lobe == 0 {
            params.push(NamedParam {
                name: opts.model.albedo_names().0.into(),
                value: self.kd.to_vec(),
            });
        }
        if opts.model == ModelKind::Lambert {
            return;
        }
        params.push(NamedParam {
            name: format!("{}{suffix}", opts.model.albedo_names().1),
            value: self.ks.to_vec(),
        });
        for (p, (name, ..)) in opts.model.shape_params().iter().enumerate() {
            if *name == "axis" {
                // Reported as Lafortune's own coefficients.
                params.push(NamedParam {
                    name: format!("c_xy{suffix}"),
                    value: one_or_three(self.shape[p].map(|k| lafortune_axis(k).0)),
                });
                params.push(NamedParam {
                    name: format!("c_z{suffix}"),
                    value: one_or_three(self.shape[p].map(|k| lafortune_axis(k).1)),
                });
                continue;
            }
            params.push(NamedParam {
                name: format!("{name}{suffix}"),
                value: one_or_three(self.shape[p]),
            });
        }
        if opts.model.has_f0() {
            params.push(NamedParam {
                name: format!("f0{suffix}"),
                value: one_or_three(self.f0),
            });
        }
    }
}

/// The raw-sample errors an analytic fit reports, of any sum of terms (an edited
/// document's included) against a measurement: what a stored edit reports in place of
/// its fit's errors.
pub fn analytic_errors(
    terms: &[AnalyticModel],
    m: &Measurement,
) -> Result<Vec<proto::RawChannelErrors>> {
    let all = valid_samples(m);
    if all.is_empty() {
        return Err(BrdfError::Empty("no valid sample to compare with".into()));
    }
    let mut errors = isf_errors(&all, |l, v| sum_of_terms(terms, l, v));
    with_elog(&mut errors, m, &|l, v| sum_of_terms(terms, l, v));
    Ok(raw_errors(&errors))
}

/// Adds each channel's Elog (SPEC §10) and the measurement's (r, s) floor to `errors`.
fn with_elog(
    errors: &mut [ChannelError; 3],
    m: &Measurement,
    model: &(dyn Fn(Vec3, Vec3) -> Rgb + Sync),
) {
    let samples = crate::fidelity::ElogSamples::from_measurement(m);
    if let Some(e) = samples.elog_of_brdf(model) {
        let floor = samples.floor();
        for c in 0..3 {
            errors[c].elog = Some(e.channels[c]);
            errors[c].elog_floor = Some(floor.channels[c]);
        }
    }
}

/// Every measured sample above the horizon with finite, non-negative values.
fn valid_samples(m: &Measurement) -> Vec<Obs> {
    let mut all = Vec::new();
    m.for_each_sample(|l, v, rho| {
        if l.z > 0.0 && v.z > 0.0 && rho.iter().all(|x| *x >= 0.0 && x.is_finite()) {
            all.push(Obs { l, v, rho });
        }
    });
    all
}

/// E₂ = mean (σ − σ̂)² / mean σ², E∞ = max (σ − σ̂)² / mean σ² per channel, σ = t·ρ.
fn isf_errors(all: &[Obs], model: impl Fn(Vec3, Vec3) -> Rgb) -> [ChannelError; 3] {
    let mut sum_sq = [0.0f64; 3];
    let mut max_sq = [0.0f64; 3];
    let mut sum_ref = [0.0f64; 3];
    for o in all {
        let t = o.l.z * o.v.z;
        let pred = model(o.l, o.v);
        for c in 0..3 {
            let d = t * (pred[c] - o.rho[c]);
            sum_sq[c] += d * d;
            max_sq[c] = max_sq[c].max(d * d);
            sum_ref[c] += (t * o.rho[c]).powi(2);
        }
    }
    let n = all.len().max(1) as f64;
    std::array::from_fn(|c| {
        let norm = (sum_ref[c] / n).max(1e-300);
        ChannelError {
            e2: sum_sq[c] / n / norm,
            einf: max_sq[c] / norm,
            elog: None,
            elog_floor: None,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::layout::{from_range, to_range};
    use super::*;

    #[test]
    fn the_generating_model_has_no_error_and_another_has_some() {
        let ggx = AnalyticModel::Ggx {
            kd: [0.1; 3],
            ks: [1.0; 3],
            alpha: 0.2,
            f0: 0.04,
        };
        let merl = crate::merl::MerlBrdf::tabulate(|l, v| ggx.eval(l, v));
        let m = Measurement::Merl(merl);
        let exact = analytic_errors(std::slice::from_ref(&ggx), &m).expect("errors");
        assert!(exact.iter().all(|e| e.einf_raw < 1e-6), "{exact:?}");
        let rougher = AnalyticModel::Ggx {
            kd: [0.1; 3],
            ks: [1.0; 3],
            alpha: 0.4,
            f0: 0.04,
        };
        let off = analytic_errors(&[rougher], &m).expect("errors");
        assert!(off.iter().all(|e| e.einf_raw > 1e-3), "{off:?}");
    }

    #[test]
    fn ranges_round_trip() {
        for &(p, lo, hi, log) in &[
            (0.2, 0.0, 1.0, false),
            (0.05, 1e-3, 1.0, true),
            (300.0, 1.0, 1e5, true),
        ] {
            let back = to_range(from_range(p, lo, hi, log), lo, hi, log);
            assert!((back - p).abs() < 1e-9 * p.max(1.0), "{p} -> {back}");
        }
    }
}
