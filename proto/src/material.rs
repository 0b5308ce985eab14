//! The fitted ISF material document (`specula-isf`, version 1). It is self-describing so
//! that a third party can evaluate it without our code: `docs/isf-format.md` gives the
//! exact evaluation rules and a worked example.

use serde::{Deserialize, Serialize};

/// The `format` field every ISF material carries.
pub const ISF_FORMAT: &str = "specula-isf";
/// The current version of the ISF material document.
pub const ISF_VERSION: u32 = 1;

/// A fitted Isotropic Shading Function σ(r, s) = (n·l)(n·v)·ρ, one model per RGB channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct IsfMaterial {
    /// Always [`ISF_FORMAT`].
    pub format: String,
    /// Always [`ISF_VERSION`] for this layout.
    pub version: u32,
    /// Human-readable name (defaults to the source file's stem).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Which model every channel uses.
    pub form: Form,
    /// Which polynomial basis every numerator and denominator uses.
    pub basis: Basis,
    /// ε of the robust division ψ_ε (SPEC §6): ρ ≈ σ·ψ_ε(1 − r − s).
    pub epsilon: f64,
    /// Exactly three channels, in the order r, g, b.
    pub channels: Vec<ChannelModel>,
    /// Where the material came from and how well it fits.
    pub provenance: Provenance,
}

/// The two ISF forms of SPEC §4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// Two boundary curves σ_r(r) = σ(r, 0), σ_s(s) = σ(0, s) and the interpolation
    /// σ̃(r, s) = σ_s(s)·σ_r(r/(1 − s))/σ(0, 0).
    Curves,
    /// One bivariate rational P(r, s)/Q(r, s).
    Surface,
    /// Boundary curves edited as rational quadratic Béziers (SPEC §8), reconstructed as
    /// `curves` is. Made by editing, never by a fit; refit to get a rational form.
    Bezier,
    /// Not an ISF form: an analytic model (a `specula-analytic` document). Listings and
    /// filters use it; an ISF document never has it.
    Analytic,
}

impl Form {
    /// Every form, in the order listings offer them.
    pub const ALL: [Form; 4] = [Form::Curves, Form::Surface, Form::Bezier, Form::Analytic];

    /// The wire name: `curves`, `surface`, `bezier` or `analytic`.
    pub fn as_str(self) -> &'static str {
        match self {
            Form::Curves => "curves",
            Form::Surface => "surface",
            Form::Bezier => "bezier",
            Form::Analytic => "analytic",
        }
    }

    /// The form a wire name names.
    pub fn parse(name: &str) -> Option<Form> {
        Form::ALL.into_iter().find(|f| f.as_str() == name)
    }
}

/// Polynomial bases. 1-D terms are indexed by k = 0..=degree; 2-D terms by the
/// `terms` exponent pairs stored beside the coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Basis {
    /// Shifted Chebyshev: T_k(2x − 1); 2-D: T_a(2r − 1)·T_b(2s − 1).
    Chebyshev,
    /// Bernstein: C(n,k)·x^k·(1 − x)^(n−k); 2-D: the triangle's
    /// n!/(a! b! c!)·r^a·s^b·t^c with t = 1 − r − s and c = n − a − b.
    Bernstein,
    /// Monomial: x^k; 2-D: r^a·s^b.
    Monomial,
}

/// One colour channel's model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ChannelModel {
    /// `r`, `g` or `b`.
    pub channel: Channel,
    /// Set for [`Form::Surface`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<Rational2d>,
    /// Set for [`Form::Curves`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curves: Option<CurvesModel>,
    /// Set for [`Form::Bezier`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bezier: Option<BezierModel>,
    /// A smooth factor over the channel's model: σ̃ is multiplied by
    /// exp(clamp(S, −2, 2)), S(u, w) = Σ_i coefficients[i]·T_a(2u − 1)·T_b(2w − 1) with
    /// (a, b) = terms[i], T the Chebyshev polynomials, u = r/(1 − s) (0 when 1 − s ≤
    /// 1e-12) and w = s^¼. Always Chebyshev, whatever `basis` says. Absent: factor 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction: Option<Poly2d>,
}

/// The edited boundary curves of one channel (SPEC §8). Each curve is the planar rational
/// quadratic Bézier through P₀ = (0, sigma00) (shared: continuity at (0, 0)), the
/// control point P₁ with weight w₁, and P₂ = (1, 0); w₀ = w₂ = 1. σ_r(r) is the curve's
/// height where its abscissa x(u) = r; σ̃(r, s) = σ_s(s)·σ_r(r/(1 − s))/sigma00 +
/// diffuse_per_sr·(1 − r − s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BezierModel {
    pub sigma00: f64,
    /// ρ_d of the Lambertian base under the lobe, in sr⁻¹ (albedo/π); absent: 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub diffuse_per_sr: f64,
    pub r_curve: BezierCurve,
    pub s_curve: BezierCurve,
}

/// The free part of one edited curve: P₁ = (x, y) with x in [0, 1], and its weight > 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BezierCurve {
    pub control: [f64; 2],
    pub weight: f64,
}

/// A colour channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    R,
    G,
    B,
}

impl Channel {
    /// The three channels in storage order.
    pub const ALL: [Channel; 3] = [Channel::R, Channel::G, Channel::B];

    /// Position in RGB order.
    pub fn index(self) -> usize {
        match self {
            Channel::R => 0,
            Channel::G => 1,
            Channel::B => 2,
        }
    }

    /// The channel's name as people read it: red, green, blue.
    pub fn name(self) -> &'static str {
        match self {
            Channel::R => "red",
            Channel::G => "green",
            Channel::B => "blue",
        }
    }
}

/// σ(r, s) = P(r, s)/Q(r, s) on the triangle r, s ≥ 0, r + s ≤ 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Rational2d {
    pub numerator: Poly2d,
    pub denominator: Poly2d,
}

/// A bivariate polynomial of total degree `degree`: Σ_i coefficients[i]·b_{terms[i]}(r, s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Poly2d {
    pub degree: u32,
    /// Exponent pairs (a, b), a + b ≤ degree, in the order of `coefficients`.
    pub terms: Vec<[u32; 2]>,
    pub coefficients: Vec<f64>,
}

/// A univariate polynomial Σ_k coefficients[k]·b_k(x), k = 0..=degree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Poly1d {
    pub degree: u32,
    pub coefficients: Vec<f64>,
}

/// The boundary-curves model of one channel: a separable lobe over a Lambertian base,
/// σ̃(r, s) = σ_s(s)·σ_r(u)/sigma00 + diffuse_per_sr·(1 − r − s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CurvesModel {
    /// σ(0, 0) of the lobe, shared by both curves (σ_r(0) = σ_s(0) = sigma00).
    pub sigma00: f64,
    /// ρ_d of the Lambertian base, in sr⁻¹ (albedo/π); absent: 0, a lobe alone.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub diffuse_per_sr: f64,
    /// The map of [0, 1 − s] onto [0, 1] applied to r before σ_r.
    pub contraction: Contraction,
    /// σ_r(r): the lobe on the axis s = 0.
    pub r_curve: Curve,
    /// σ_s(s): the lobe on the axis r = 0.
    pub s_curve: Curve,
}

/// How r is contracted before the r-curve is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Contraction {
    /// u = r/(1 − s), and u = 0 when 1 − s ≤ 1e-12.
    ROverOneMinusS,
}

/// One boundary curve: a 1-D rational in the reparametrized variable x'.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Curve {
    /// The map x ↦ x' applied before the rational is evaluated.
    pub reparametrization: Reparametrization,
    pub numerator: Poly1d,
    pub denominator: Poly1d,
    /// max |σ − σ_fit| / max σ over the curve's own samples.
    pub relative_linf: f64,
}

/// A reparametrization of a curve's variable, applied at evaluation (exact, not folded).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reparametrization {
    /// x' = x.
    Identity,
    /// x' = x/(κ + (1 − κ)·x), κ > 0 (0 ↦ 0, 1 ↦ 1).
    Homographic { kappa: f64 },
}

/// Where a material came from and how well it fits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Provenance {
    /// SHA-256 of the measurement file's bytes, lowercase hex.
    pub source_sha256: String,
    /// `merl_binary`, `text_samples`, `rgl_bsdf`, `pbrt_irregular_isotropic`,
    /// `astm_e1392`, `utia_binary` or `edited`.
    pub source_format: String,
    /// The file name it was read from, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_name: Option<String>,
    /// A conversion applied on reading (spectral to RGB, tensor to the MERL grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conversion: Option<String>,
    /// The settings the fit ran with.
    pub settings: FitSettings,
    /// Per-channel errors (SPEC §7).
    pub errors: Vec<ChannelErrors>,
    /// The program that wrote the document, e.g. `specula 0.1.0`.
    pub generator: String,
}

/// The settings a fit ran with: enough to rerun it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FitSettings {
    pub form: Form,
    pub basis: Basis,
    /// Coefficient budget: per curve for `curves`, in total for `surface`; "at most".
    pub coefficients: u32,
    /// `auto`, `off`, or an explicit κ (curves only).
    pub reparametrization: String,
    pub papamarkos_start: bool,
    /// Degree splits started from their best neighbour's result.
    #[serde(default)]
    pub warm_start: bool,
    pub max_iterations: u32,
    pub time_budget_s: f64,
    /// Relative LP stopping tolerance: stop when the LP optimum z ≥ −tol·δ.
    pub tolerance: f64,
    /// Quantization step of (r, s) for scattered data (MERL uses exact grid classes).
    pub quantization: f64,
    pub lp_backend: String,
    /// What the DCA minimised: `render` (the weighted DCA that linearises Elog, with
    /// degrees and form chosen by Elog; SPEC §10) or `absolute` (the thesis's L∞).
    /// Absent in documents written before the objective existed (they used `absolute`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub objective: Option<String>,
}

/// SPEC §7 errors of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ChannelErrors {
    pub channel: Channel,
    /// E₂ over cluster medians.
    pub e2: f64,
    /// E∞ over cluster medians.
    pub einf: f64,
    /// E₂ over every raw valid sample.
    pub e2_raw: f64,
    /// E∞ over every raw valid sample.
    pub einf_raw: f64,
    /// The rendering error Elog over the raw valid samples below 80° (SPEC §10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog: Option<f64>,
    /// The (r, s) floor of the measurement: the Elog no function of (r, s) beats.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog_floor: Option<f64>,
}

/// Zero fields are left out of stored documents, so a material without them keeps its
/// bytes (and its ETag).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}
