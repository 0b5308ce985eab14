//! What a fit is asked for and what it answers: the options (objective, budgets,
//! reparametrization), the events an observer sees while the DCA runs, and the output
//! with its report and the measurement it came from.

use super::*;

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
    /// Render objective, curves form: also fit each channel as a lobe over a Lambertian
    /// base and keep whichever renders better (`false`: lobes alone, as the thesis).
    pub diffuse_base: bool,
    /// Render objective: end with a log-polynomial correction exp(S(u, w)) per channel
    /// (`crate::correction`), kept where it lowers `Elog` on held-out samples (`false`:
    /// the form alone).
    pub correction: bool,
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
            diffuse_base: true,
            correction: true,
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
