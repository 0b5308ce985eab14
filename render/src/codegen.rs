//! Shader code for a material, generated from its structure: WGSL for the renderer and
//! for export, GLSL, HLSL and Disney BRDF Explorer's `.brdf` for export. The code holds
//! only the terms the material uses: its basis, its degrees, its channels, unrolled.
//!
//! One generator serves every language. Control flow (`if`, `return`) and arithmetic are
//! spelled the same in all three; declarations, vector types and function headers differ
//! and go through [`Gen`]. In the renderer the numbers are read from a storage buffer
//! (`material_data`, a uniform block), so that two materials of the same structure share a pipeline; in
//! exported code they are literals.
//!
//! Every generated module defines, in the local shading frame (n = z):
//! - `specula_brdf(l, v)`: ρ(l, v) in sr⁻¹, RGB;
//! - `specula_cos_weighted(l, v)`: what a renderer multiplies by incident radiance,
//!   ρ·cos θ_l, which for ISF materials is eq. 3.2, σ(r, s)·ψ_ε(cos θ_o).

use std::fmt::Write as _;

use brdf::basis::{self, Basis};
use brdf::model::{ChannelSigma, IsfModel, LogCorrection, QuadBezier, Rational1};

use crate::error::{RenderError, Result};

mod analytic_code;

pub use analytic_code::analytic;

/// Output language.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Lang {
    Wgsl,
    Glsl,
    Hlsl,
}

/// Where numbers come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Numbers {
    /// Literals in the code (export).
    Baked,
    /// `material_data[k / 4][k % 4]`, a uniform `array<vec4<f32>, N>` (WGSL renderer).
    Buffer,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ty {
    F32,
    V3,
}

/// Generated code and, in [`Numbers::Buffer`] mode, the numbers it reads (and the
/// textures, for materials that read textures).
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    pub code: String,
    pub numbers: Vec<f32>,
    pub textures: Option<MaterialTextures>,
}

/// The textures of a highlight material (`shaders/highlight.wgsl`): its keys' curves,
/// one row of (θ, R, left tangent, right tangent) texels per key, and its keys' layers,
/// one array layer of (colour, intensity) texels per key.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialTextures {
    pub curve_width: u32,
    pub curve_rows: u32,
    pub curves: Vec<[f32; 4]>,
    pub layer_size: u32,
    pub layer_count: u32,
    pub layers: Vec<[u8; 4]>,
}

struct Gen {
    lang: Lang,
    mode: Numbers,
    out: String,
    numbers: Vec<f32>,
}

impl Gen {
    /// The code, preceded in buffer mode by the uniform block it reads.
    fn finish(self) -> Generated {
        let code = match self.mode {
            Numbers::Baked => self.out,
            Numbers::Buffer => format!(
                "@group(1) @binding(0) var<uniform> material_data: array<vec4<f32>, {}>;\n\n{}",
                self.numbers.len().div_ceil(4).max(1),
                self.out
            ),
        };
        Generated {
            code,
            numbers: self.numbers,
            textures: None,
        }
    }

    fn new(lang: Lang, mode: Numbers) -> Self {
        Gen {
            lang,
            mode,
            out: String::new(),
            numbers: Vec::new(),
        }
    }

    /// A number: a literal, or the next slot of the material buffer.
    fn num(&mut self, v: f64) -> Result<String> {
        if !v.is_finite() || v.abs() > f32::MAX as f64 {
            return Err(RenderError::Material(format!(
                "coefficient {v} does not fit a 32-bit float"
            )));
        }
        Ok(match self.mode {
            Numbers::Baked => lit(v),
            Numbers::Buffer => {
                let k = self.numbers.len();
                self.numbers.push(v as f32);
                // Constant indices into a fixed-size uniform array: no bounds checks.
                format!("material_data[{}u][{}]", k / 4, k % 4)
            }
        })
    }

    fn ty(&self, t: Ty) -> &'static str {
        match (self.lang, t) {
            (Lang::Wgsl, Ty::F32) => "f32",
            (Lang::Wgsl, Ty::V3) => "vec3<f32>",
            (Lang::Glsl, Ty::F32) | (Lang::Hlsl, Ty::F32) => "float",
            (Lang::Glsl, Ty::V3) => "vec3",
            (Lang::Hlsl, Ty::V3) => "float3",
        }
    }

    fn vec3(&self, x: &str, y: &str, z: &str) -> String {
        let t = self.ty(Ty::V3);
        format!("{t}({x}, {y}, {z})")
    }

    fn line(&mut self, s: &str) {
        self.out.push_str("    ");
        self.out.push_str(s);
        self.out.push('\n');
    }

    /// An immutable local.
    fn let_(&mut self, t: Ty, name: &str, expr: &str) {
        let s = match self.lang {
            Lang::Wgsl => format!("let {name}: {} = {expr};", self.ty(t)),
            _ => format!("{} {name} = {expr};", self.ty(t)),
        };
        self.line(&s);
    }

    /// A mutable local.
    fn var_(&mut self, t: Ty, name: &str, expr: &str) {
        let s = match self.lang {
            Lang::Wgsl => format!("var {name}: {} = {expr};", self.ty(t)),
            _ => format!("{} {name} = {expr};", self.ty(t)),
        };
        self.line(&s);
    }

    fn fn_open(&mut self, name: &str, params: &[(&str, Ty)], ret: Ty) {
        let list: Vec<String> = params
            .iter()
            .map(|(p, t)| match self.lang {
                Lang::Wgsl => format!("{p}: {}", self.ty(*t)),
                _ => format!("{} {p}", self.ty(*t)),
            })
            .collect();
        let s = match self.lang {
            Lang::Wgsl => format!("fn {name}({}) -> {} {{\n", list.join(", "), self.ty(ret)),
            _ => format!("{} {name}({}) {{\n", self.ty(ret), list.join(", ")),
        };
        self.out.push_str(&s);
    }

    fn fn_close(&mut self) {
        self.out.push_str("}\n\n");
    }

    fn zero3(&self) -> String {
        self.vec3("0.0", "0.0", "0.0")
    }
}

/// A float literal every language parses: always with an exponent, negatives bracketed.
/// `return` of a σ that is never negative and never NaN: a comparison with NaN is
/// false, so `x > 0 ? x : 0` maps NaN and negatives to 0 (where `max` is undefined
/// for NaN in GLSL and HLSL).
fn return_nonnegative(g: &mut Gen, expr: &str) {
    g.let_(Ty::F32, "sigma", expr);
    let clamped = match g.lang {
        Lang::Wgsl => "select(0.0, sigma, sigma > 0.0)",
        Lang::Glsl | Lang::Hlsl => "(sigma > 0.0) ? sigma : 0.0",
    };
    g.line(&format!("return {clamped};"));
}

/// The Lambertian base of a curves channel, ` + ρ_d·max(1 − r − s, 0)`, or nothing when
/// ρ_d = 0: the code holds only the terms the material uses.
fn diffuse_term(g: &mut Gen, diffuse_per_sr: f64) -> Result<String> {
    if diffuse_per_sr == 0.0 {
        return Ok(String::new());
    }
    let kd = g.num(diffuse_per_sr)?;
    Ok(format!(" + {kd} * max(1.0 - r - s, 0.0)"))
}

fn lit(v: f64) -> String {
    let s = format!("{:.9e}", v as f32);
    if v < 0.0 { format!("({s})") } else { s }
}

/// Emits `b{prefix}{k}` = b_k(x) for k = 0..=n (1-D basis values).
fn basis_1d(g: &mut Gen, basis: Basis, n: u32, x: &str, prefix: &str) {
    match basis {
        Basis::Chebyshev => {
            // T_0 = 1, T_1 = y, T_k = 2y·T_{k−1} − T_{k−2}, y = 2x − 1.
            g.let_(Ty::F32, &format!("{prefix}y"), &format!("2.0 * {x} - 1.0"));
            g.let_(Ty::F32, &format!("{prefix}0"), "1.0");
            if n >= 1 {
                g.let_(Ty::F32, &format!("{prefix}1"), &format!("{prefix}y"));
            }
            for k in 2..=n {
                let e = format!("2.0 * {prefix}y * {prefix}{} - {prefix}{}", k - 1, k - 2);
                g.let_(Ty::F32, &format!("{prefix}{k}"), &e);
            }
        }
        Basis::Monomial => {
            g.let_(Ty::F32, &format!("{prefix}0"), "1.0");
            for k in 1..=n {
                g.let_(
                    Ty::F32,
                    &format!("{prefix}{k}"),
                    &format!("{prefix}{} * {x}", k - 1),
                );
            }
        }
        Basis::Bernstein => {
            // C(n,k)·x^k·(1 − x)^(n−k) from the powers of x and of 1 − x.
            g.let_(Ty::F32, &format!("{prefix}px0"), "1.0");
            g.let_(Ty::F32, &format!("{prefix}qx0"), "1.0");
            for k in 1..=n {
                g.let_(
                    Ty::F32,
                    &format!("{prefix}px{k}"),
                    &format!("{prefix}px{} * {x}", k - 1),
                );
                g.let_(
                    Ty::F32,
                    &format!("{prefix}qx{k}"),
                    &format!("{prefix}qx{} * (1.0 - {x})", k - 1),
                );
            }
            for k in 0..=n {
                let c = binomial(n, k);
                g.let_(
                    Ty::F32,
                    &format!("{prefix}{k}"),
                    &format!("{} * {prefix}px{k} * {prefix}qx{}", lit(c), n - k),
                );
            }
        }
    }
}

fn binomial(n: u32, k: u32) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

fn factorial(n: u32) -> f64 {
    (1..=n).map(|x| x as f64).product()
}

/// Σ c_k·b_k; exact zero coefficients are left out of exported code.
fn dot_sum(g: &mut Gen, coeffs: &[f64], term: impl Fn(usize) -> String) -> Result<String> {
    let mut parts = Vec::new();
    for (k, &c) in coeffs.iter().enumerate() {
        if c == 0.0 && g.mode == Numbers::Baked {
            continue;
        }
        parts.push(format!("{} * {}", g.num(c)?, term(k)));
    }
    Ok(if parts.is_empty() {
        "0.0".to_string()
    } else {
        parts.join(" + ")
    })
}

/// One 1-D rational of a boundary curve, evaluated at `x`; returns the expression of
/// P(x')/Q(x').
fn rational_1d(
    g: &mut Gen,
    basis: Basis,
    curve: &Rational1,
    x: &str,
    prefix: &str,
) -> Result<String> {
    let xp = format!("{prefix}x");
    if curve.kappa == 1.0 {
        g.let_(Ty::F32, &xp, x);
    } else {
        // x' = x/(κ + (1 − κ)x): the homographic reparametrization (SPEC §4).
        let k = g.num(curve.kappa)?;
        g.let_(Ty::F32, &xp, &format!("{x} / ({k} + (1.0 - {k}) * {x})"));
    }
    let (m, n) = curve.degrees();
    // Chebyshev and monomial values do not depend on the degree, so numerator and
    // denominator share them; Bernstein bases of different degrees differ.
    let (num_b, den_b) = if basis == Basis::Bernstein && m != n {
        basis_1d(g, basis, m, &xp, &format!("{prefix}bm"));
        basis_1d(g, basis, n, &xp, &format!("{prefix}bn"));
        (format!("{prefix}bm"), format!("{prefix}bn"))
    } else {
        basis_1d(g, basis, m.max(n), &xp, &format!("{prefix}b"));
        (format!("{prefix}b"), format!("{prefix}b"))
    };
    let p = dot_sum(g, &curve.numerator, |k| format!("{num_b}{k}"))?;
    let q = dot_sum(g, &curve.denominator, |k| format!("{den_b}{k}"))?;
    g.let_(Ty::F32, &format!("{prefix}p"), &p);
    g.let_(Ty::F32, &format!("{prefix}q"), &q);
    Ok(format!("({prefix}p / {prefix}q)"))
}

/// One edited curve (SPEC §8) at abscissa `x`: solve x(u) = x for u (see
/// `brdf::model::QuadBezier::parameter_at`), then return the expression of y(u).
fn bezier_1d(g: &mut Gen, curve: &QuadBezier, x: &str, prefix: &str) -> Result<String> {
    let (x1, y1, w, y0) = (
        g.num(curve.control[0])?,
        g.num(curve.control[1])?,
        g.num(curve.weight)?,
        g.num(curve.y0)?,
    );
    g.let_(
        Ty::F32,
        &format!("{prefix}x"),
        &format!("clamp({x}, 0.0, 1.0)"),
    );
    g.let_(
        Ty::F32,
        &format!("{prefix}a"),
        &format!("1.0 - 2.0 * {w} * {x1} - 2.0 * {prefix}x * (1.0 - {w})"),
    );
    g.let_(
        Ty::F32,
        &format!("{prefix}bb"),
        &format!("2.0 * {w} * {x1} + 2.0 * {prefix}x * (1.0 - {w})"),
    );
    g.let_(
        Ty::F32,
        &format!("{prefix}den"),
        &format!(
            "{prefix}bb + sqrt(max({prefix}bb * {prefix}bb + 4.0 * {prefix}a * {prefix}x, 0.0))"
        ),
    );
    g.var_(Ty::F32, &format!("{prefix}u"), &format!("{prefix}x"));
    g.line(&format!(
        "if ({prefix}den > 0.0) {{ {prefix}u = clamp(2.0 * {prefix}x / {prefix}den, 0.0, 1.0); }}"
    ));
    // B₀ = (1−u)², B₁ = 2u(1−u)w, B₂ = u²; y = (B₀y₀ + B₁y₁)/(B₀ + B₁ + B₂).
    g.let_(
        Ty::F32,
        &format!("{prefix}b0"),
        &format!("(1.0 - {prefix}u) * (1.0 - {prefix}u)"),
    );
    g.let_(
        Ty::F32,
        &format!("{prefix}b1"),
        &format!("2.0 * {prefix}u * (1.0 - {prefix}u) * {w}"),
    );
    g.let_(
        Ty::F32,
        &format!("{prefix}b2"),
        &format!("{prefix}u * {prefix}u"),
    );
    Ok(format!(
        "(({prefix}b0 * {y0} + {prefix}b1 * {y1}) / ({prefix}b0 + {prefix}b1 + {prefix}b2))"
    ))
}

/// Emits `u` = r/(1 − s) clamped to [0, 1] (0 when 1 − s → 0): the curves' and the
/// correction's contraction of r.
fn contracted_u(g: &mut Gen) {
    g.let_(Ty::F32, "room", "1.0 - s");
    g.var_(Ty::F32, "u", "0.0");
    g.line("if (room > 1.0e-7) { u = clamp(r / room, 0.0, 1.0); }");
}

/// Emits `fn specula_sigma_{c}(r, s) -> f32` for one channel.
fn channel_fn(g: &mut Gen, basis: Basis, name: &str, sigma: &ChannelSigma) -> Result<()> {
    g.fn_open(name, &[("r", Ty::F32), ("s", Ty::F32)], Ty::F32);
    match sigma {
        ChannelSigma::Bezier {
            sigma00,
            r_curve,
            s_curve,
            diffuse_per_sr,
        } => {
            let base = diffuse_term(g, *diffuse_per_sr)?;
            if *sigma00 == 0.0 {
                return_nonnegative(g, &format!("0.0{base}"));
            } else {
                contracted_u(g);
                let fr = bezier_1d(g, r_curve, "u", "er")?;
                let fs = bezier_1d(g, s_curve, "s", "es")?;
                let s00 = g.num(*sigma00)?;
                return_nonnegative(g, &format!("{fs} * {fr} / {s00}{base}"));
            }
        }
        ChannelSigma::Curves {
            sigma00,
            r_curve,
            s_curve,
            diffuse_per_sr,
        } => {
            let base = diffuse_term(g, *diffuse_per_sr)?;
            if *sigma00 == 0.0 {
                return_nonnegative(g, &format!("0.0{base}"));
            } else {
                // σ̃(r, s) = σ_s(s)·σ_r(u)/σ(0, 0) + ρ_d·t, u = r/(1 − s) (0 when 1 − s → 0).
                contracted_u(g);
                let fr = rational_1d(g, basis, r_curve, "u", "cr")?;
                let fs = rational_1d(g, basis, s_curve, "s", "cs")?;
                let s00 = g.num(*sigma00)?;
                return_nonnegative(g, &format!("{fs} * {fr} / {s00}{base}"));
            }
        }
        ChannelSigma::Surface(rat) => {
            let n = rat.num_degree.max(rat.den_degree);
            let (nt, dt) = (
                basis::terms_2d(rat.num_degree),
                basis::terms_2d(rat.den_degree),
            );
            match basis {
                Basis::Chebyshev | Basis::Monomial => {
                    // T_a(2r − 1)·T_b(2s − 1), or r^a·s^b.
                    basis_1d(g, basis, n, "r", "br");
                    basis_1d(g, basis, n, "s", "bs");
                    let p = dot_sum(g, &rat.numerator, |i| {
                        format!("br{} * bs{}", nt[i][0], nt[i][1])
                    })?;
                    let q = dot_sum(g, &rat.denominator, |i| {
                        format!("br{} * bs{}", dt[i][0], dt[i][1])
                    })?;
                    g.let_(Ty::F32, "p", &p);
                    g.let_(Ty::F32, "q", &q);
                }
                Basis::Bernstein => {
                    // n!/(a! b! c!)·r^a·s^b·t^c with t = 1 − r − s, c = n − a − b.
                    g.let_(Ty::F32, "tt", "max(1.0 - r - s, 0.0)");
                    for (v, var) in [("pr", "r"), ("ps", "s"), ("pt", "tt")] {
                        g.let_(Ty::F32, &format!("{v}0"), "1.0");
                        for k in 1..=n {
                            g.let_(
                                Ty::F32,
                                &format!("{v}{k}"),
                                &format!("{v}{} * {var}", k - 1),
                            );
                        }
                    }
                    let term = |deg: u32, t: &[[u32; 2]], i: usize| {
                        let [a, b] = t[i];
                        let c = deg - a - b;
                        let w = factorial(deg) / (factorial(a) * factorial(b) * factorial(c));
                        format!("{} * pr{a} * ps{b} * pt{c}", lit(w))
                    };
                    let p = dot_sum(g, &rat.numerator, |i| term(rat.num_degree, &nt, i))?;
                    let q = dot_sum(g, &rat.denominator, |i| term(rat.den_degree, &dt, i))?;
                    g.let_(Ty::F32, "p", &p);
                    g.let_(Ty::F32, "q", &q);
                }
            }
            return_nonnegative(g, "p / q");
        }
    }
    g.fn_close();
    Ok(())
}

/// Emits `fn specula_correction(r, s) -> vec3`, every channel's correction factor
/// exp(clamp(S_c(u, w), −2, 2)), S_c = Σ c_k·T_a(2u − 1)·T_b(2w − 1), u = r/(1 − s),
/// w = s^¼ (`brdf::correction`): positive and finite, so the product keeps σ's sign.
/// u, w, the Chebyshev values and their products T_a·T_b are computed once for the
/// three channels; a channel without a correction has S = 0, a factor of 1.
fn correction_fn(g: &mut Gen, corrections: &[Option<LogCorrection>; 3]) -> Result<()> {
    g.fn_open(
        "specula_correction",
        &[("r", Ty::F32), ("s", Ty::F32)],
        Ty::V3,
    );
    contracted_u(g);
    g.let_(Ty::F32, "w", "sqrt(sqrt(clamp(s, 0.0, 1.0)))");
    let present = || corrections.iter().flatten();
    let degree = present().map(LogCorrection::degree).max().unwrap_or(0);
    basis_1d(g, Basis::Chebyshev, degree, "u", "ku");
    basis_1d(g, Basis::Chebyshev, degree, "w", "kw");
    let mut products: Vec<[u32; 2]> = present().flat_map(|k| k.terms().iter().copied()).collect();
    products.sort_unstable();
    products.dedup();
    for [a, b] in &products {
        g.let_(Ty::F32, &format!("k{a}_{b}"), &format!("ku{a} * kw{b}"));
    }
    let mut exponents = Vec::with_capacity(3);
    for (c, k) in corrections.iter().enumerate() {
        let Some(k) = k else {
            exponents.push("0.0".to_string());
            continue;
        };
        let sum = dot_sum(g, k.coefficients(), |i| {
            let [a, b] = k.terms()[i];
            format!("k{a}_{b}")
        })?;
        let name = format!("e{}", ["r", "g", "b"][c]);
        g.let_(Ty::F32, &name, &sum);
        exponents.push(name);
    }
    let e = g.vec3(&exponents[0], &exponents[1], &exponents[2]);
    let limit = lit(brdf::correction::S_MAX);
    let (lo, hi) = (
        g.vec3(
            &format!("-{limit}"),
            &format!("-{limit}"),
            &format!("-{limit}"),
        ),
        g.vec3(&limit, &limit, &limit),
    );
    g.line(&format!("return exp(clamp({e}, {lo}, {hi}));"));
    g.fn_close();
    Ok(())
}

/// The shared tail of every BRDF: the horizon test.
fn horizon(g: &mut Gen) {
    let z = g.zero3();
    g.line(&format!("if (l.z <= 0.0 || v.z <= 0.0) {{ return {z}; }}"));
}

/// ISF material code: σ per channel, ψ_ε, `specula_brdf` and `specula_cos_weighted`.
pub fn isf(model: &IsfModel, lang: Lang, mode: Numbers) -> Result<Generated> {
    let mut g = Gen::new(lang, mode);
    for (c, name) in ["specula_sigma_r", "specula_sigma_g", "specula_sigma_b"]
        .iter()
        .enumerate()
    {
        channel_fn(&mut g, model.basis, name, &model.channels[c])?;
    }
    // σ̃ of the form, times the channels' corrections exp(S(u, w)), where any has one.
    let corrected = model.corrections.iter().any(Option::is_some);
    if corrected {
        correction_fn(&mut g, &model.corrections)?;
    }
    // ψ_ε(x) = 1/x for x ≥ ε, (3(x/ε) − 2(x/ε)²)/ε below (SPEC §6).
    g.fn_open("specula_psi", &[("x", Ty::F32)], Ty::F32);
    let eps = g.num(model.epsilon)?;
    g.let_(Ty::F32, "eps", &eps);
    g.line("if (x >= eps) { return 1.0 / x; }");
    g.line("if (x <= 0.0) { return 0.0; }");
    g.let_(Ty::F32, "y", "x / eps");
    g.line("return (3.0 * y - 2.0 * y * y) / eps;");
    g.fn_close();
    // r = (n·h)² − (n·l)(n·v), s = 1 − (n·h)² (Stark).
    g.fn_open("specula_sigma", &[("l", Ty::V3), ("v", Ty::V3)], Ty::V3);
    g.let_(Ty::V3, "h", "normalize(l + v)");
    g.let_(Ty::F32, "nh2", "h.z * h.z");
    g.let_(Ty::F32, "r", "max(nh2 - l.z * v.z, 0.0)");
    g.let_(Ty::F32, "s", "max(1.0 - nh2, 0.0)");
    let v = g.vec3(
        "specula_sigma_r(r, s)",
        "specula_sigma_g(r, s)",
        "specula_sigma_b(r, s)",
    );
    if corrected {
        g.line(&format!("return {v} * specula_correction(r, s);"));
    } else {
        g.line(&format!("return {v};"));
    }
    g.fn_close();
    for (name, psi_of) in [
        // ρ ≈ σ·ψ_ε(cos θ_i cos θ_o) (eq. 3.1).
        ("specula_brdf", "l.z * v.z"),
        // ρ cos θ_i ≈ σ·ψ_ε(cos θ_o) (eq. 3.2).
        ("specula_cos_weighted", "v.z"),
    ] {
        g.fn_open(name, &[("l", Ty::V3), ("v", Ty::V3)], Ty::V3);
        horizon(&mut g);
        g.line(&format!(
            "return specula_sigma(l, v) * specula_psi({psi_of});"
        ));
        g.fn_close();
    }
    Ok(g.finish())
}

/// A self-contained export of `body` (from [`isf`] or [`analytic`] in baked mode) with a
/// header naming the material; `brdf-explorer` wraps GLSL in BRDF Explorer's `.brdf`
/// layout with its `BRDF(L, V, N, X, Y)` entry.
pub fn export(body: &str, title: &str, target: ExportTarget) -> String {
    let mut out = String::new();
    let comment = match target {
        ExportTarget::BrdfExplorer => "#",
        _ => "//",
    };
    let _ = writeln!(out, "{comment} {title}");
    let _ = writeln!(
        out,
        "{comment} Generated by specula {}: l and v are unit vectors in the local frame (n = z).",
        env!("CARGO_PKG_VERSION")
    );
    match target {
        ExportTarget::Wgsl | ExportTarget::Glsl | ExportTarget::Hlsl => {
            let _ = writeln!(
                out,
                "{comment} specula_brdf(l, v) is rho in 1/sr; specula_cos_weighted(l, v) is rho * cos(theta_l);\n\
                 {comment} specula_sample(v, u) draws l for u in [0,1)^3 and specula_pdf(l, v) is its density.\n"
            );
            out.push_str(body);
        }
        ExportTarget::BrdfExplorer => {
            out.push_str("analytic\n\n::begin parameters\n::end parameters\n\n::begin shader\n\n");
            out.push_str(body);
            out.push_str(
                "vec3 BRDF( vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y )\n{\n    \
                 vec3 l = vec3(dot(L, X), dot(L, Y), dot(L, N));\n    \
                 vec3 v = vec3(dot(V, X), dot(V, Y), dot(V, N));\n    \
                 return specula_brdf(l, v);\n}\n\n::end shader\n",
            );
        }
    }
    out
}

/// What `GET /v1/materials/{id}/code?lang=` offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportTarget {
    Wgsl,
    Glsl,
    Hlsl,
    BrdfExplorer,
}

impl ExportTarget {
    pub const NAMES: [&'static str; 4] = ["wgsl", "glsl", "hlsl", "brdf-explorer"];

    pub fn parse(name: &str) -> Option<ExportTarget> {
        match name {
            "wgsl" => Some(ExportTarget::Wgsl),
            "glsl" => Some(ExportTarget::Glsl),
            "hlsl" => Some(ExportTarget::Hlsl),
            "brdf-explorer" | "brdf" => Some(ExportTarget::BrdfExplorer),
            _ => None,
        }
    }

    pub fn lang(self) -> Lang {
        match self {
            ExportTarget::Wgsl => Lang::Wgsl,
            ExportTarget::Glsl | ExportTarget::BrdfExplorer => Lang::Glsl,
            ExportTarget::Hlsl => Lang::Hlsl,
        }
    }

    /// The file extension users expect.
    pub fn extension(self) -> &'static str {
        match self {
            ExportTarget::Wgsl => "wgsl",
            ExportTarget::Glsl => "glsl",
            ExportTarget::Hlsl => "hlsl",
            ExportTarget::BrdfExplorer => "brdf",
        }
    }

    pub fn content_type(self) -> &'static str {
        match self {
            ExportTarget::Wgsl => "text/wgsl; charset=utf-8",
            _ => "text/plain; charset=utf-8",
        }
    }
}

/// The highlight module: `shaders/highlight.wgsl` with its key count, the numbers it reads
/// and its textures. Keys that all hold the same configuration (the default, replicated)
/// are stored and evaluated once.
pub fn highlight(h: &brdf::highlight::Highlight) -> Result<Generated> {
    let keys: Vec<&brdf::highlight::LightingConfig> =
        if h.keys[1] == h.keys[0] && h.keys[2] == h.keys[0] {
            vec![&h.keys[0]]
        } else {
            h.keys.iter().collect()
        };
    let size = keys[0].layers.size;
    if keys.iter().any(|k| k.layers.size != size) {
        return Err(RenderError::Material(
            "every key of a highlight must have layers of the same size".into(),
        ));
    }
    let width = keys
        .iter()
        .map(|k| k.curve.points().len())
        .max()
        .unwrap_or(3);
    let mut curves = vec![[0.0f32; 4]; width * keys.len()];
    let mut numbers = vec![0.0f32; 12];
    numbers[..3].copy_from_slice(&h.kd.map(|v| v as f32));
    numbers[3] = h.specular_scale as f32;
    let mut layers = Vec::with_capacity(size * size * keys.len());
    for (k, key) in keys.iter().enumerate() {
        for (i, p) in key.curve.points().iter().enumerate() {
            curves[k * width + i] = [
                p.theta_rad as f32,
                p.radius as f32,
                p.tangent_left as f32,
                p.tangent_right as f32,
            ];
        }
        numbers[4 + k] = key.curve.points().len() as f32;
        numbers[8 + k] =
            f32::from(key.layers.parametrization == brdf::highlight::Parametrization::Polar);
        let unorm = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        for (c, i) in key.layers.colour.iter().zip(&key.layers.intensity) {
            layers.push([unorm(c[0]), unorm(c[1]), unorm(c[2]), unorm(*i)]);
        }
    }
    Ok(Generated {
        code: format!(
            "const HL_KEYS: u32 = {}u;\n{}",
            keys.len(),
            crate::shaders::HIGHLIGHT
        ),
        numbers,
        textures: Some(MaterialTextures {
            curve_width: width as u32,
            curve_rows: keys.len() as u32,
            curves,
            layer_size: size as u32,
            layer_count: keys.len() as u32,
            layers,
        }),
    })
}
