//! Evaluatable ISF models (SPEC §4, §6) and their conversion to and from the stored
//! material document (`proto::IsfMaterial`). Evaluation is exactly what
//! `docs/isf-format.md` tells third parties to do.

use proto::{
    Basis, Channel, ChannelModel, CurvesModel, Form, IsfMaterial, Poly1d, Poly2d, Rational2d,
    Reparametrization,
};

use crate::basis::{self, MAX_DEGREE};
pub use crate::correction::LogCorrection;
use crate::error::{BrdfError, Result};
use crate::geometry::Vec3;
use crate::isf::{Stark, contract, psi_epsilon};

/// x' = x/(κ + (1 − κ)x): the homographic map of [0, 1] onto itself (0 ↦ 0, 1 ↦ 1).
pub fn homography(x: f64, kappa: f64) -> f64 {
    if kappa == 1.0 {
        x
    } else {
        x / (kappa + (1.0 - kappa) * x)
    }
}

/// A 1-D rational P(x')/Q(x') with x' = homography(x, κ).
#[derive(Debug, Clone, PartialEq)]
pub struct Rational1 {
    pub basis: Basis,
    pub numerator: Vec<f64>,
    pub denominator: Vec<f64>,
    /// 1 means no reparametrization.
    pub kappa: f64,
}

impl Rational1 {
    pub fn degrees(&self) -> (u32, u32) {
        (
            self.numerator.len() as u32 - 1,
            self.denominator.len() as u32 - 1,
        )
    }
    /// (P(x'), Q(x')) at x.
    pub fn parts(&self, x: f64) -> (f64, f64) {
        let xp = homography(x, self.kappa);
        (
            poly1(self.basis, &self.numerator, xp),
            poly1(self.basis, &self.denominator, xp),
        )
    }
    pub fn eval(&self, x: f64) -> f64 {
        let (p, q) = self.parts(x);
        p / q
    }
}

/// A bivariate rational P(r, s)/Q(r, s) in `basis::terms_2d` order.
#[derive(Debug, Clone, PartialEq)]
pub struct Rational2 {
    pub basis: Basis,
    pub num_degree: u32,
    pub den_degree: u32,
    pub numerator: Vec<f64>,
    pub denominator: Vec<f64>,
}

impl Rational2 {
    pub fn parts(&self, r: f64, s: f64) -> (f64, f64) {
        (
            poly2(self.basis, self.num_degree, &self.numerator, r, s),
            poly2(self.basis, self.den_degree, &self.denominator, r, s),
        )
    }
    pub fn eval(&self, r: f64, s: f64) -> f64 {
        let (p, q) = self.parts(r, s);
        p / q
    }
}

/// Σ c_k b_k(x): Clenshaw for Chebyshev, Horner for monomials, de Casteljau for Bernstein.
fn poly1(basis: Basis, coeffs: &[f64], x: f64) -> f64 {
    match basis {
        // b_k = c_k + 2y·b_{k+1} − b_{k+2};  Σ c_k T_k(y) = c_0 + y·b_1 − b_2.
        Basis::Chebyshev => {
            let y = 2.0 * x - 1.0;
            let (mut b1, mut b2) = (0.0, 0.0);
            for &c in coeffs[1..].iter().rev() {
                (b1, b2) = (c + 2.0 * y * b1 - b2, b1);
            }
            coeffs[0] + y * b1 - b2
        }
        Basis::Monomial => coeffs.iter().rev().fold(0.0, |acc, &c| acc * x + c),
        Basis::Bernstein => {
            let mut b = [0.0f64; MAX_DEGREE as usize + 1];
            let n = coeffs.len();
            b[..n].copy_from_slice(coeffs);
            for level in 1..n {
                for k in 0..n - level {
                    b[k] = (1.0 - x) * b[k] + x * b[k + 1];
                }
            }
            b[0]
        }
    }
}

fn poly2(basis: Basis, degree: u32, coeffs: &[f64], r: f64, s: f64) -> f64 {
    let n = coeffs.len();
    let mut b = [0.0f64; 64];
    if n <= b.len() {
        basis::eval_2d(basis, degree, r, s, &mut b[..n]);
        coeffs.iter().zip(&b[..n]).map(|(c, v)| c * v).sum()
    } else {
        let mut b = vec![0.0; n];
        basis::eval_2d(basis, degree, r, s, &mut b);
        coeffs.iter().zip(&b).map(|(c, v)| c * v).sum()
    }
}

/// One edited boundary curve (SPEC §8): the rational quadratic Bézier through
/// P₀ = (0, y₀), P₁ = (x₁, y₁) with weight w, and P₂ = (1, 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadBezier {
    pub y0: f64,
    pub control: [f64; 2],
    pub weight: f64,
}

impl QuadBezier {
    /// The parameter u where the abscissa x(u) = x. With B₀ = (1−u)², B₁ = 2u(1−u)w,
    /// B₂ = u²: x(u) = (B₁x₁ + B₂)/(B₀ + B₁ + B₂), so x(u) = x is the quadratic
    /// a·u² + b·u − x = 0 with a = 1 − 2wx₁ − 2x(1 − w), b = 2wx₁ + 2x(1 − w). Its root
    /// in [0, 1] is u = 2x/(b + √(b² + 4ax)) (no cancellation near x = 0).
    pub fn parameter_at(&self, x: f64) -> f64 {
        let x = x.clamp(0.0, 1.0);
        let (x1, w) = (self.control[0], self.weight);
        let a = 1.0 - 2.0 * w * x1 - 2.0 * x * (1.0 - w);
        let b = 2.0 * w * x1 + 2.0 * x * (1.0 - w);
        let disc = (b * b + 4.0 * a * x).max(0.0);
        let den = b + disc.sqrt();
        if den <= 0.0 {
            return if x > 0.0 { 1.0 } else { 0.0 };
        }
        (2.0 * x / den).clamp(0.0, 1.0)
    }

    /// The curve's height above abscissa x: y(u) = (B₀y₀ + B₁y₁)/(B₀ + B₁ + B₂).
    pub fn eval(&self, x: f64) -> f64 {
        let u = self.parameter_at(x);
        let (b0, b1, b2) = (
            (1.0 - u) * (1.0 - u),
            2.0 * u * (1.0 - u) * self.weight,
            u * u,
        );
        (b0 * self.y0 + b1 * self.control[1]) / (b0 + b1 + b2)
    }

    /// The point at parameter u, for drawing and tests.
    pub fn point(&self, u: f64) -> [f64; 2] {
        let (b0, b1, b2) = (
            (1.0 - u) * (1.0 - u),
            2.0 * u * (1.0 - u) * self.weight,
            u * u,
        );
        let d = b0 + b1 + b2;
        [
            (b1 * self.control[0] + b2) / d,
            (b0 * self.y0 + b1 * self.control[1]) / d,
        ]
    }

    /// The best control point and weight for a curve through (0, f(0)) and (1, 0): how a
    /// fitted rational curve becomes editable.
    ///
    /// Least squares of log(y + ε) (ε = 10⁻³ of the curve's largest value) over 64
    /// abscissae x_k = ((k + ½)/64)², dense near x = 0: a mirror-like peak and its tail
    /// weigh as much as its top, so the editable curve follows the fitted peak instead of
    /// a straight ramp. The control point stays on or above the axis (σ ≥ 0, as in the
    /// curve editor) and the weight in [10⁻³, 10³].
    pub fn approximate(f: impl Fn(f64) -> f64) -> QuadBezier {
        let y0 = f(0.0);
        let xs: Vec<f64> = (0..64).map(|k| ((k as f64 + 0.5) / 64.0).powi(2)).collect();
        let ys: Vec<f64> = xs.iter().map(|&x| f(x).max(0.0)).collect();
        let scale = ys
            .iter()
            .chain(std::iter::once(&y0))
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-12);
        let eps = 1e-3 * scale;
        let log_ys: Vec<f64> = ys.iter().map(|y| (y + eps).ln()).collect();
        let cost = |b: &QuadBezier| {
            xs.iter()
                .zip(&log_ys)
                .map(|(&x, &ly)| ((b.eval(x).max(0.0) + eps).ln() - ly).powi(2))
                .sum::<f64>()
        };
        let mut best = QuadBezier {
            y0,
            control: [0.5, y0 * 0.5],
            weight: 1.0,
        };
        let mut best_cost = cost(&best);
        // A coarse grid, then coordinate refinement with shrinking steps.
        for i in 0..=10 {
            for j in 0..=10 {
                for &w in &[0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 32.0, 100.0] {
                    let b = QuadBezier {
                        y0,
                        control: [i as f64 / 10.0, scale * j as f64 / 10.0],
                        weight: w,
                    };
                    let c = cost(&b);
                    if c < best_cost {
                        (best, best_cost) = (b, c);
                    }
                }
            }
        }
        let mut step = [0.05, 0.05 * scale, 0.5];
        for _ in 0..60 {
            let mut improved = false;
            for k in 0..3 {
                for sign in [-1.0, 1.0] {
                    let mut b = best;
                    match k {
                        0 => b.control[0] = (b.control[0] + sign * step[0]).clamp(0.0, 1.0),
                        1 => b.control[1] = (b.control[1] + sign * step[1]).max(0.0),
                        // Weights stay within [10⁻³, 10³]: beyond, the curve is the
                        // control polygon itself, and an editor cannot handle it.
                        _ => b.weight = (b.weight * (1.0 + sign * step[2])).clamp(1e-3, 1e3),
                    }
                    let c = cost(&b);
                    if c < best_cost {
                        (best, best_cost, improved) = (b, c, true);
                    }
                }
            }
            if !improved {
                step.iter_mut().for_each(|s| *s *= 0.5);
            }
        }
        best
    }
}

/// The σ of a Lambertian base ρ_d (sr⁻¹) at (r, s): ρ_d·t, t = 1 − r − s (SPEC §3).
pub fn diffuse_sigma(diffuse_per_sr: f64, r: f64, s: f64) -> f64 {
    diffuse_per_sr * (1.0 - r - s).max(0.0)
}

/// One channel's σ(r, s).
#[derive(Debug, Clone, PartialEq)]
pub enum ChannelSigma {
    /// Edited boundary curves: σ̃(r, s) = σ_s(s)·σ_r(r/(1 − s))/σ(0, 0) + ρ_d·t.
    Bezier {
        sigma00: f64,
        r_curve: QuadBezier,
        s_curve: QuadBezier,
        /// ρ_d of the Lambertian base, in sr⁻¹ (albedo/π): σ_d = ρ_d·(1 − r − s).
        diffuse_per_sr: f64,
    },
    Surface(Rational2),
    /// σ̃(r, s) = σ_s(s)·σ_r(r/(1 − s))/σ(0, 0) + ρ_d·t: a separable lobe (identically
    /// 0 when σ(0, 0) = 0) over a Lambertian base, whose ISF is the plane ρ_d·(1 − r − s)
    /// (SPEC §3). A lobe alone is rank one in (u, s), so it cannot hold a diffuse base
    /// and a highlight at once; the sum can.
    Curves {
        sigma00: f64,
        r_curve: Rational1,
        s_curve: Rational1,
        /// ρ_d of the Lambertian base, in sr⁻¹ (albedo/π); 0 for a lobe alone.
        diffuse_per_sr: f64,
    },
}

impl ChannelSigma {
    /// σ(r, s), never negative and always finite: a BRDF is never negative, and a
    /// numerator that dips below 0 between the LP's domain points (by the solver's
    /// tolerance) or an overflow would otherwise reach a renderer as NaN or black.
    pub fn sigma(&self, r: f64, s: f64) -> f64 {
        let v = self.sigma_unclamped(r, s);
        if v.is_finite() && v > 0.0 { v } else { 0.0 }
    }

    /// σ(r, s) as the rational model computes it, before the clamp to [0, ∞): the lobe
    /// (or surface) plus the Lambertian base.
    pub fn sigma_unclamped(&self, r: f64, s: f64) -> f64 {
        self.lobe_unclamped(r, s) + diffuse_sigma(self.diffuse_per_sr(), r, s)
    }

    /// ρ_d of the channel's Lambertian base, in sr⁻¹ (0 for surfaces and lobes alone).
    pub fn diffuse_per_sr(&self) -> f64 {
        match self {
            ChannelSigma::Bezier { diffuse_per_sr, .. }
            | ChannelSigma::Curves { diffuse_per_sr, .. } => *diffuse_per_sr,
            ChannelSigma::Surface(_) => 0.0,
        }
    }

    /// σ without the Lambertian base, clamped as [`ChannelSigma::sigma`] is: what the
    /// boundary curves of a curves or Bézier channel describe.
    pub fn lobe(&self, r: f64, s: f64) -> f64 {
        let v = self.lobe_unclamped(r, s);
        if v.is_finite() && v > 0.0 { v } else { 0.0 }
    }

    /// The separable lobe σ_s(s)·σ_r(r/(1 − s))/σ(0, 0) (0 when σ(0, 0) = 0), or the
    /// surface.
    fn lobe_unclamped(&self, r: f64, s: f64) -> f64 {
        match self {
            ChannelSigma::Surface(rat) => rat.eval(r, s),
            ChannelSigma::Bezier { sigma00, .. } | ChannelSigma::Curves { sigma00, .. }
                if *sigma00 == 0.0 =>
            {
                0.0
            }
            ChannelSigma::Bezier {
                sigma00,
                r_curve,
                s_curve,
                ..
            } => s_curve.eval(s) * r_curve.eval(contract(r, s)) / sigma00,
            ChannelSigma::Curves {
                sigma00,
                r_curve,
                s_curve,
                ..
            } => s_curve.eval(s) * r_curve.eval(contract(r, s)) / sigma00,
        }
    }

    /// Coefficients stored for this channel.
    pub fn coefficient_count(&self) -> usize {
        match self {
            // σ(0, 0) and, per curve, the control point and its weight; ρ_d when set.
            ChannelSigma::Bezier { diffuse_per_sr, .. } => 7 + usize::from(*diffuse_per_sr != 0.0),
            ChannelSigma::Surface(rat) => rat.numerator.len() + rat.denominator.len(),
            ChannelSigma::Curves {
                r_curve,
                s_curve,
                diffuse_per_sr,
                ..
            } => {
                r_curve.numerator.len()
                    + r_curve.denominator.len()
                    + s_curve.numerator.len()
                    + s_curve.denominator.len()
                    + usize::from(*diffuse_per_sr != 0.0)
            }
        }
    }
}

/// A fitted ISF material, ready to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub struct IsfModel {
    pub form: Form,
    pub basis: Basis,
    /// ε of ψ_ε.
    pub epsilon: f64,
    pub channels: [ChannelSigma; 3],
    /// Per channel, the factor exp(S(u, w)) over its form ([`LogCorrection`]); `None`:
    /// the form alone.
    pub corrections: [Option<LogCorrection>; 3],
}

impl IsfModel {
    /// A model of these channels, with no correction.
    pub fn new(form: Form, basis: Basis, epsilon: f64, channels: [ChannelSigma; 3]) -> IsfModel {
        IsfModel {
            form,
            basis,
            epsilon,
            channels,
            corrections: [None, None, None],
        }
    }

    /// σ(r, s) of every channel.
    pub fn sigma(&self, r: f64, s: f64) -> [f64; 3] {
        std::array::from_fn(|c| self.channel_sigma(c, r, s))
    }

    /// σ(r, s) of channel `c`: its form, times its correction when it has one. Never
    /// negative and always finite, as [`ChannelSigma::sigma`].
    pub fn channel_sigma(&self, c: usize, r: f64, s: f64) -> f64 {
        let v = self.channels[c].sigma(r, s);
        match &self.corrections[c] {
            Some(k) => k.apply(v, r, s),
            None => v,
        }
    }

    /// σ(r, s) of every channel as the rational models compute it, before the clamp to
    /// [0, ∞): what a check of an edited or fitted model must look at. The correction's
    /// factor is positive and finite, so it cannot change the sign.
    pub fn sigma_unclamped(&self, r: f64, s: f64) -> [f64; 3] {
        std::array::from_fn(|c| {
            let v = self.channels[c].sigma_unclamped(r, s);
            match &self.corrections[c] {
                Some(k) => v * k.factor(r, s),
                None => v,
            }
        })
    }

    /// Stored coefficients of channel `c`: its form's and its correction's.
    pub fn coefficient_count(&self, c: usize) -> usize {
        self.channels[c].coefficient_count()
            + self.corrections[c]
                .as_ref()
                .map_or(0, LogCorrection::coefficient_count)
    }

    /// ρ(l, v) ≈ σ(r, s)·ψ_ε(1 − r − s) (eq. 3.1), in sr⁻¹; 0 below the horizon.
    pub fn eval_brdf(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        if dir_in.z <= 0.0 || dir_out.z <= 0.0 {
            return [0.0; 3];
        }
        let st = Stark::from_directions(dir_in, dir_out);
        let k = psi_epsilon(dir_in.z * dir_out.z, self.epsilon);
        self.sigma(st.r.max(0.0), st.s.max(0.0)).map(|v| v * k)
    }

    /// ρ·cos θ_i ≈ σ(r, s)·ψ_ε(cos θ_o) (eq. 3.2), what a renderer integrates.
    pub fn eval_cosine_weighted(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        if dir_in.z <= 0.0 || dir_out.z <= 0.0 {
            return [0.0; 3];
        }
        let st = Stark::from_directions(dir_in, dir_out);
        let k = psi_epsilon(dir_out.z, self.epsilon);
        self.sigma(st.r.max(0.0), st.s.max(0.0)).map(|v| v * k)
    }

    /// The editable form of a curves model: each boundary curve approximated by a
    /// rational quadratic Bézier with the same σ(0, 0) (SPEC §8). `None` for surfaces.
    pub fn to_bezier(&self) -> Option<IsfModel> {
        let mut channels = Vec::with_capacity(3);
        let mut corrections: [Option<LogCorrection>; 3] = [None, None, None];
        for (c, ch) in self.channels.iter().enumerate() {
            let correction = &self.corrections[c];
            let (edited, keep) = match ch {
                ChannelSigma::Curves {
                    sigma00,
                    r_curve,
                    s_curve,
                    diffuse_per_sr,
                } => {
                    let bezier = |y0: f64, r: &dyn Fn(f64) -> f64, s: &dyn Fn(f64) -> f64, kd| {
                        ChannelSigma::Bezier {
                            sigma00: y0,
                            diffuse_per_sr: kd,
                            r_curve: QuadBezier {
                                y0,
                                ..QuadBezier::approximate(r)
                            },
                            s_curve: QuadBezier {
                                y0,
                                ..QuadBezier::approximate(s)
                            },
                        }
                    };
                    // σ of the channel as the fit renders it, correction included.
                    let fit = |r: f64, s: f64| self.channel_sigma(c, r, s);
                    // The lobe's own curves, under the channel's correction.
                    let mut options = vec![(
                        bezier(
                            *sigma00,
                            &|x| r_curve.eval(x),
                            &|x| s_curve.eval(x),
                            *diffuse_per_sr,
                        ),
                        true,
                    )];
                    if *diffuse_per_sr != 0.0 || correction.is_some() {
                        // One control point may not follow a lobe that the base (or the
                        // correction) has made sharp; the whole σ on the axes, as the fit
                        // renders it, as a lobe alone, may be closer.
                        options.push((
                            bezier(fit(0.0, 0.0), &|x| fit(x, 0.0), &|x| fit(0.0, x), 0.0),
                            false,
                        ));
                    }
                    // The editable form is whichever renders closer to the fit.
                    let distance = |(edited, keep): &(ChannelSigma, bool)| {
                        log_distance(&fit, &|r, s| {
                            let v = edited.sigma(r, s);
                            match correction {
                                Some(k) if *keep => k.apply(v, r, s),
                                _ => v,
                            }
                        })
                    };
                    options
                        .into_iter()
                        .map(|o| (distance(&o), o))
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                        .map(|(_, o)| o)?
                }
                ChannelSigma::Bezier { .. } => (ch.clone(), true),
                ChannelSigma::Surface(_) => return None,
            };
            if keep {
                corrections[c] = correction.clone();
            }
            channels.push(edited);
        }
        Some(IsfModel {
            form: Form::Bezier,
            basis: self.basis,
            epsilon: self.epsilon,
            channels: channels.try_into().ok()?,
            corrections,
        })
    }

    /// Reads and validates a stored material.
    pub fn from_material(m: &IsfMaterial) -> Result<IsfModel> {
        let bad = |msg: String| Err(BrdfError::InvalidMaterial(msg));
        if m.format != proto::ISF_FORMAT {
            return bad(format!(
                "format is {:?}, expected {:?}",
                m.format,
                proto::ISF_FORMAT
            ));
        }
        if m.version != proto::ISF_VERSION {
            return bad(format!(
                "version {} is not supported (this build reads {})",
                m.version,
                proto::ISF_VERSION
            ));
        }
        if !(m.epsilon.is_finite() && m.epsilon > 0.0 && m.epsilon < 1.0) {
            return bad(format!("epsilon {} must be in (0, 1)", m.epsilon));
        }
        if m.channels.len() != 3 {
            return bad(format!(
                "expected 3 channels (r, g, b), found {}",
                m.channels.len()
            ));
        }
        let mut channels = Vec::with_capacity(3);
        let mut corrections: [Option<LogCorrection>; 3] = [None, None, None];
        for (c, ch) in m.channels.iter().enumerate() {
            if ch.channel != Channel::ALL[c] {
                return bad(format!(
                    "channel {c} is {:?}, expected {:?}",
                    ch.channel,
                    Channel::ALL[c]
                ));
            }
            let where_ = format!("channel {:?}", ch.channel);
            if let Some(k) = &ch.correction {
                corrections[c] = Some(LogCorrection::checked(
                    k.degree,
                    &k.terms,
                    &k.coefficients,
                    &format!("{where_} correction"),
                )?);
            }
            channels.push(channel_from(m, ch, &where_)?);
        }
        let channels: [ChannelSigma; 3] = channels
            .try_into()
            .map_err(|_| BrdfError::InvalidMaterial("channels".into()))?;
        Ok(IsfModel {
            form: m.form,
            basis: m.basis,
            epsilon: m.epsilon,
            channels,
            corrections,
        })
    }

    /// The stored document of this model.
    pub fn to_material(
        &self,
        name: Option<String>,
        provenance: proto::Provenance,
        curve_linf: [[f64; 2]; 3],
    ) -> IsfMaterial {
        let channels = self
            .channels
            .iter()
            .enumerate()
            .map(|(c, sigma)| {
                let channel = Channel::ALL[c];
                let correction = self.corrections[c].as_ref().map(|k| Poly2d {
                    degree: k.degree(),
                    terms: k.terms().to_vec(),
                    coefficients: k.coefficients().to_vec(),
                });
                match sigma {
                    ChannelSigma::Bezier {
                        sigma00,
                        r_curve,
                        s_curve,
                        diffuse_per_sr,
                    } => ChannelModel {
                        channel,
                        surface: None,
                        curves: None,
                        bezier: Some(proto::BezierModel {
                            sigma00: *sigma00,
                            diffuse_per_sr: *diffuse_per_sr,
                            r_curve: proto::BezierCurve {
                                control: r_curve.control,
                                weight: r_curve.weight,
                            },
                            s_curve: proto::BezierCurve {
                                control: s_curve.control,
                                weight: s_curve.weight,
                            },
                        }),
                        correction,
                    },
                    ChannelSigma::Surface(rat) => ChannelModel {
                        channel,
                        surface: Some(Rational2d {
                            numerator: poly2d(rat.num_degree, &rat.numerator),
                            denominator: poly2d(rat.den_degree, &rat.denominator),
                        }),
                        curves: None,
                        bezier: None,
                        correction,
                    },
                    ChannelSigma::Curves {
                        sigma00,
                        r_curve,
                        s_curve,
                        diffuse_per_sr,
                    } => ChannelModel {
                        channel,
                        surface: None,
                        curves: Some(CurvesModel {
                            sigma00: *sigma00,
                            diffuse_per_sr: *diffuse_per_sr,
                            contraction: proto::Contraction::ROverOneMinusS,
                            r_curve: curve_to(r_curve, curve_linf[c][0]),
                            s_curve: curve_to(s_curve, curve_linf[c][1]),
                        }),
                        bezier: None,
                        correction,
                    },
                }
            })
            .collect();
        IsfMaterial {
            format: proto::ISF_FORMAT.into(),
            version: proto::ISF_VERSION,
            name,
            form: self.form,
            basis: self.basis,
            epsilon: self.epsilon,
            channels,
            provenance,
        }
    }
}

/// How differently two channels render, roughly as `Elog` sees it: the mean square of
/// ln(1 + σ/√t) − ln(1 + σ'/√t) (σ/√t ≈ ρ cosθ_i when l and v are mirror images) over a
/// 48-step grid of the (r, s) triangle, grazing t < cos²80° left out.
fn log_distance(a: &dyn Fn(f64, f64) -> f64, b: &dyn Fn(f64, f64) -> f64) -> f64 {
    const STEPS: usize = 48;
    let t_min = 80f64.to_radians().cos().powi(2);
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..=STEPS {
        for j in 0..=STEPS - i {
            let (r, s) = (i as f64 / STEPS as f64, j as f64 / STEPS as f64);
            let t = 1.0 - r - s;
            if t < t_min {
                continue;
            }
            let d = (a(r, s) / t.sqrt()).ln_1p() - (b(r, s) / t.sqrt()).ln_1p();
            sum += d * d;
            count += 1;
        }
    }
    sum / count.max(1) as f64
}

/// ρ_d of a stored Lambertian base: finite and ≥ 0.
fn check_diffuse(diffuse_per_sr: f64, where_: &str) -> Result<f64> {
    if diffuse_per_sr.is_finite() && diffuse_per_sr >= 0.0 {
        Ok(diffuse_per_sr)
    } else {
        Err(BrdfError::InvalidMaterial(format!(
            "{where_}: diffuse_per_sr {diffuse_per_sr} must be finite and >= 0"
        )))
    }
}

fn poly2d(degree: u32, coeffs: &[f64]) -> Poly2d {
    Poly2d {
        degree,
        terms: basis::terms_2d(degree),
        coefficients: coeffs.to_vec(),
    }
}

fn curve_to(r: &Rational1, relative_linf: f64) -> proto::Curve {
    let (m, n) = r.degrees();
    proto::Curve {
        reparametrization: if r.kappa == 1.0 {
            Reparametrization::Identity
        } else {
            Reparametrization::Homographic { kappa: r.kappa }
        },
        numerator: Poly1d {
            degree: m,
            coefficients: r.numerator.clone(),
        },
        denominator: Poly1d {
            degree: n,
            coefficients: r.denominator.clone(),
        },
        relative_linf,
    }
}

fn check_coeffs(coeffs: &[f64], what: &str) -> Result<()> {
    if let Some(i) = coeffs.iter().position(|v| !v.is_finite()) {
        return Err(BrdfError::InvalidMaterial(format!(
            "{what}: coefficient {i} is not finite"
        )));
    }
    Ok(())
}

fn check_poly2(p: &Poly2d, what: &str) -> Result<u32> {
    if p.degree > MAX_DEGREE {
        return Err(BrdfError::InvalidMaterial(format!(
            "{what}: degree {} exceeds {MAX_DEGREE}",
            p.degree
        )));
    }
    if p.coefficients.len() != basis::count_2d(p.degree) {
        return Err(BrdfError::InvalidMaterial(format!(
            "{what}: degree {} needs {} coefficients, found {}",
            p.degree,
            basis::count_2d(p.degree),
            p.coefficients.len()
        )));
    }
    if p.terms != basis::terms_2d(p.degree) {
        return Err(BrdfError::InvalidMaterial(format!(
            "{what}: terms are not in the documented graded order"
        )));
    }
    check_coeffs(&p.coefficients, what)?;
    Ok(p.degree)
}

fn curve_from(basis: Basis, c: &proto::Curve, what: &str) -> Result<Rational1> {
    for (p, part) in [(&c.numerator, "numerator"), (&c.denominator, "denominator")] {
        if p.degree > MAX_DEGREE || p.coefficients.len() != p.degree as usize + 1 {
            return Err(BrdfError::InvalidMaterial(format!(
                "{what} {part}: degree {} needs {} coefficients, found {} (max degree {MAX_DEGREE})",
                p.degree,
                p.degree as usize + 1,
                p.coefficients.len()
            )));
        }
        check_coeffs(&p.coefficients, &format!("{what} {part}"))?;
    }
    let kappa = match c.reparametrization {
        Reparametrization::Identity => 1.0,
        Reparametrization::Homographic { kappa } if kappa.is_finite() && kappa > 0.0 => kappa,
        Reparametrization::Homographic { kappa } => {
            return Err(BrdfError::InvalidMaterial(format!(
                "{what}: kappa {kappa} must be finite and > 0"
            )));
        }
    };
    Ok(Rational1 {
        basis,
        numerator: c.numerator.coefficients.clone(),
        denominator: c.denominator.coefficients.clone(),
        kappa,
    })
}

#[cfg(test)]
mod tests;

/// One stored channel's σ, checked against the document's form: the model the form
/// names and no other.
fn channel_from(m: &IsfMaterial, ch: &ChannelModel, where_: &str) -> Result<ChannelSigma> {
    let bad = |msg: String| BrdfError::InvalidMaterial(msg);
    Ok(match (m.form, &ch.surface, &ch.curves) {
        (Form::Bezier, None, None) => {
            let Some(bz) = &ch.bezier else {
                return Err(bad(format!(
                    "{where_}: form is bezier but the channel has no bezier model"
                )));
            };
            if !(bz.sigma00.is_finite() && bz.sigma00 >= 0.0) {
                return Err(bad(format!(
                    "{where_}: sigma00 {} must be finite and >= 0",
                    bz.sigma00
                )));
            }
            let curve = |c: &proto::BezierCurve, name: &str| -> Result<QuadBezier> {
                let [x, y] = c.control;
                if !(x.is_finite() && (0.0..=1.0).contains(&x)) {
                    return Err(BrdfError::InvalidMaterial(format!(
                        "{where_} {name}: control x {x} must be in [0, 1]"
                    )));
                }
                if !(y.is_finite() && c.weight.is_finite() && c.weight > 0.0) {
                    return Err(BrdfError::InvalidMaterial(format!(
                        "{where_} {name}: control y must be finite and weight > 0 (got {y}, {})",
                        c.weight
                    )));
                }
                Ok(QuadBezier {
                    y0: bz.sigma00,
                    control: c.control,
                    weight: c.weight,
                })
            };
            ChannelSigma::Bezier {
                sigma00: bz.sigma00,
                diffuse_per_sr: check_diffuse(bz.diffuse_per_sr, where_)?,
                r_curve: curve(&bz.r_curve, "r_curve")?,
                s_curve: curve(&bz.s_curve, "s_curve")?,
            }
        }
        (_, _, _) if ch.bezier.is_some() => {
            return Err(bad(format!(
                "{where_}: a bezier model is only valid with form bezier"
            )));
        }
        (Form::Surface, Some(rat), None) => ChannelSigma::Surface(Rational2 {
            basis: m.basis,
            num_degree: check_poly2(&rat.numerator, &format!("{where_} numerator"))?,
            den_degree: check_poly2(&rat.denominator, &format!("{where_} denominator"))?,
            numerator: rat.numerator.coefficients.clone(),
            denominator: rat.denominator.coefficients.clone(),
        }),
        (Form::Curves, None, Some(cm)) => {
            if !(cm.sigma00.is_finite() && cm.sigma00 >= 0.0) {
                return Err(bad(format!(
                    "{where_}: sigma00 {} must be finite and >= 0",
                    cm.sigma00
                )));
            }
            ChannelSigma::Curves {
                sigma00: cm.sigma00,
                diffuse_per_sr: check_diffuse(cm.diffuse_per_sr, where_)?,
                r_curve: curve_from(m.basis, &cm.r_curve, &format!("{where_} r_curve"))?,
                s_curve: curve_from(m.basis, &cm.s_curve, &format!("{where_} s_curve"))?,
            }
        }
        (form, _, _) => {
            return Err(bad(format!(
                "{where_}: form is {form:?} but the channel does not hold exactly that model"
            )));
        }
    })
}
