//! The analytic models' shader code: one function per term, each the model's formula as
//! `brdf::analytic` evaluates it, built with the parent module's [`Gen`](super::Gen).

use brdf::analytic::{AnalyticModel, LafortuneLobe, Rgb};

use super::*;

/// Analytic model code, term for term what `brdf::analytic` evaluates: ρ is the sum of
/// `terms` (one `specula_term_{i}` each when there are several, e.g. two lobes).
pub fn analytic(terms: &[AnalyticModel], lang: Lang, mode: Numbers) -> Result<Generated> {
    if terms.is_empty() {
        return Err(RenderError::Material(
            "an analytic material needs a term".into(),
        ));
    }
    let mut g = Gen::new(lang, mode);
    let uses_fresnel = terms.iter().any(|model| {
        !matches!(
            model,
            AnalyticModel::Lambert { .. }
                | AnalyticModel::Ward { .. }
                | AnalyticModel::Lafortune { .. }
        )
    });
    if uses_fresnel {
        // Schlick: F = f0 + (1 − f0)(1 − cos θ)⁵.
        g.fn_open(
            "specula_fresnel",
            &[("f0", Ty::F32), ("c", Ty::F32)],
            Ty::F32,
        );
        g.let_(Ty::F32, "m", "1.0 - clamp(c, 0.0, 1.0)");
        g.line("return f0 + (1.0 - f0) * m * m * m * m * m;");
        g.fn_close();
    }
    if let [model] = terms {
        analytic_term(&mut g, model, "specula_brdf")?;
    } else {
        let mut sum = Vec::new();
        for (i, model) in terms.iter().enumerate() {
            let name = format!("specula_term_{i}");
            analytic_term(&mut g, model, &name)?;
            sum.push(format!("{name}(l, v)"));
        }
        g.fn_open("specula_brdf", &[("l", Ty::V3), ("v", Ty::V3)], Ty::V3);
        g.line(&format!("return {};", sum.join(" + ")));
        g.fn_close();
    }
    g.fn_open(
        "specula_cos_weighted",
        &[("l", Ty::V3), ("v", Ty::V3)],
        Ty::V3,
    );
    g.line("return specula_brdf(l, v) * max(l.z, 0.0);");
    g.fn_close();
    Ok(g.finish())
}

/// `fn {name}(l, v) -> vec3`: ρ of one analytic term.
fn analytic_term(g: &mut Gen, model: &AnalyticModel, name: &str) -> Result<()> {
    g.fn_open(name, &[("l", Ty::V3), ("v", Ty::V3)], Ty::V3);
    horizon(g);
    g.let_(Ty::V3, "h", "normalize(l + v)");
    g.let_(Ty::F32, "ch", "clamp(h.z, 0.0, 1.0)");
    g.let_(Ty::F32, "ldh", "clamp(dot(l, h), 0.0, 1.0)");
    // tan²θ_h = (1 − cos²θ_h)/cos²θ_h
    g.let_(
        Ty::F32,
        "tan2h",
        "max(1.0 - ch * ch, 0.0) / max(ch * ch, 1.0e-30)",
    );
    match model {
        AnalyticModel::Lambert { kd } => lambert_body(g, *kd)?,
        AnalyticModel::BlinnPhong {
            kd,
            ks,
            exponent,
            f0,
        } => blinn_phong_body(g, *kd, *ks, *exponent, *f0)?,
        AnalyticModel::CookTorrance {
            kd,
            ks,
            roughness,
            f0,
        } => cook_torrance_body(g, *kd, *ks, *roughness, *f0)?,
        AnalyticModel::Ggx { kd, ks, alpha, f0 } => ggx_body(g, *kd, *ks, *alpha, *f0)?,
        AnalyticModel::AshikhminShirley { rd, rs, exponent } => {
            ashikhmin_shirley_body(g, *rd, *rs, *exponent)?
        }
        AnalyticModel::Ward { kd, ks, alpha } => ward_body(g, *kd, *ks, *alpha)?,
        AnalyticModel::Lafortune { kd, lobes } => lafortune_body(g, *kd, lobes)?,
    }
    g.fn_close();
    Ok(())
}

/// π as the generated code spells it.
const PI_LITERAL: &str = "3.14159265358979";

/// `let {name} = vec3(c);`
fn let_rgb(g: &mut Gen, name: &str, c: [f64; 3]) -> Result<()> {
    let (x, y, z) = (g.num(c[0])?, g.num(c[1])?, g.num(c[2])?);
    let v = g.vec3(&x, &y, &z);
    g.let_(Ty::V3, name, &v);
    Ok(())
}

/// `let {name} = v;`
fn let_scalar(g: &mut Gen, name: &str, v: f64) -> Result<()> {
    let x = g.num(v)?;
    g.let_(Ty::F32, name, &x);
    Ok(())
}

/// ρ = kd/π.
fn lambert_body(g: &mut Gen, kd: Rgb) -> Result<()> {
    let pi = PI_LITERAL;
    let_rgb(g, "kd", kd)?;
    g.line(&format!("return kd / {pi};"));
    Ok(())
}

/// Normalised Blinn–Phong with Schlick Fresnel.
fn blinn_phong_body(g: &mut Gen, kd: Rgb, ks: Rgb, exponent: f64, f0: f64) -> Result<()> {
    let pi = PI_LITERAL;
    let_rgb(g, "kd", kd)?;
    let_rgb(g, "ks", ks)?;
    let_scalar(g, "e", exponent)?;
    let_scalar(g, "f0", f0)?;
    // D = (n + 2)/(2π)·(n·h)ⁿ, ρ_s = F·D/4.
    g.let_(
        Ty::F32,
        "d",
        &format!("(e + 2.0) / (2.0 * {pi}) * pow(ch, e)"),
    );
    g.let_(Ty::F32, "spec", "specula_fresnel(f0, ldh) * d / 4.0");
    g.line(&format!("return kd / {pi} + ks * spec;"));
    Ok(())
}

/// Cook–Torrance: Beckmann D and the V-cavity G.
fn cook_torrance_body(g: &mut Gen, kd: Rgb, ks: Rgb, roughness: f64, f0: f64) -> Result<()> {
    let pi = PI_LITERAL;
    let_rgb(g, "kd", kd)?;
    let_rgb(g, "ks", ks)?;
    let_scalar(g, "m", roughness)?;
    let_scalar(g, "f0", f0)?;
    // Beckmann D and the V-cavity G.
    g.let_(Ty::F32, "m2", "m * m");
    g.let_(
        Ty::F32,
        "d",
        &format!("exp(-tan2h / m2) / max({pi} * m2 * ch * ch * ch * ch, 1.0e-30)"),
    );
    g.let_(
        Ty::F32,
        "gm",
        "min(min(2.0 * ch * v.z / max(ldh, 1.0e-12), 2.0 * ch * l.z / max(ldh, 1.0e-12)), 1.0)",
    );
    g.let_(
        Ty::F32,
        "spec",
        "specula_fresnel(f0, ldh) * d * gm / (4.0 * l.z * v.z)",
    );
    g.line(&format!("return kd / {pi} + ks * spec;"));
    Ok(())
}

/// GGX with height-correlated Smith masking.
fn ggx_body(g: &mut Gen, kd: Rgb, ks: Rgb, alpha: f64, f0: f64) -> Result<()> {
    let pi = PI_LITERAL;
    let_rgb(g, "kd", kd)?;
    let_rgb(g, "ks", ks)?;
    let_scalar(g, "alpha", alpha)?;
    let_scalar(g, "f0", f0)?;
    // D = α²/(π((n·h)²(α² − 1) + 1)²), G₂ = 1/(1 + Λ(l) + Λ(v)).
    g.let_(Ty::F32, "a2", "alpha * alpha");
    g.let_(Ty::F32, "dd", "ch * ch * (a2 - 1.0) + 1.0");
    g.let_(Ty::F32, "d", &format!("a2 / ({pi} * dd * dd)"));
    g.let_(Ty::F32, "tl", "max(1.0 - l.z * l.z, 0.0) / (l.z * l.z)");
    g.let_(Ty::F32, "tv", "max(1.0 - v.z * v.z, 0.0) / (v.z * v.z)");
    g.let_(Ty::F32, "lam_l", "(-1.0 + sqrt(1.0 + a2 * tl)) / 2.0");
    g.let_(Ty::F32, "lam_v", "(-1.0 + sqrt(1.0 + a2 * tv)) / 2.0");
    g.let_(Ty::F32, "g2", "1.0 / (1.0 + lam_l + lam_v)");
    g.let_(
        Ty::F32,
        "spec",
        "specula_fresnel(f0, ldh) * d * g2 / (4.0 * l.z * v.z)",
    );
    g.line(&format!("return kd / {pi} + ks * spec;"));
    Ok(())
}

/// Ashikhmin–Shirley (2000), isotropic.
fn ashikhmin_shirley_body(g: &mut Gen, rd: Rgb, rs: Rgb, exponent: f64) -> Result<()> {
    let pi = PI_LITERAL;
    let_rgb(g, "rd", rd)?;
    let_rgb(g, "rs", rs)?;
    let_scalar(g, "e", exponent)?;
    g.let_(
        Ty::F32,
        "lobe",
        &format!("(e + 1.0) / (8.0 * {pi}) * pow(ch, e) / (max(ldh, 1.0e-12) * max(l.z, v.z))"),
    );
    g.let_(Ty::F32, "al", "1.0 - l.z / 2.0");
    g.let_(Ty::F32, "av", "1.0 - v.z / 2.0");
    g.let_(
        Ty::F32,
        "shape",
        &format!(
            "28.0 / (23.0 * {pi}) * (1.0 - al * al * al * al * al) * (1.0 - av * av * av * av * av)"
        ),
    );
    let f = g.vec3(
        "specula_fresnel(rs.x, ldh)",
        "specula_fresnel(rs.y, ldh)",
        "specula_fresnel(rs.z, ldh)",
    );
    g.line(&format!("return lobe * {f} + shape * rd * (1.0 - rs);"));
    Ok(())
}

/// Ward with the bounded-albedo normalisation.
fn ward_body(g: &mut Gen, kd: Rgb, ks: Rgb, alpha: f64) -> Result<()> {
    let pi = PI_LITERAL;
    let_rgb(g, "kd", kd)?;
    let_rgb(g, "ks", ks)?;
    let_scalar(g, "alpha", alpha)?;
    g.let_(Ty::F32, "a2", "alpha * alpha");
    g.let_(
        Ty::F32,
        "spec",
        &format!("exp(-tan2h / a2) / (4.0 * {pi} * a2 * max(ldh * ldh, 1.0e-30) * max(ch * ch * ch * ch, 1.0e-30))"),
    );
    g.line(&format!("return kd / {pi} + ks * spec;"));
    Ok(())
}

/// Lafortune lobes over a Lambertian.
fn lafortune_body(g: &mut Gen, kd: Rgb, lobes: &[LafortuneLobe]) -> Result<()> {
    let pi = PI_LITERAL;
    let_rgb(g, "kd", kd)?;
    g.var_(Ty::V3, "acc", &format!("kd / {pi}"));
    for (i, lobe) in lobes.iter().enumerate() {
        let (cxy, cz, e) = (g.num(lobe.c_xy)?, g.num(lobe.c_z)?, g.num(lobe.exponent)?);
        let_rgb(g, &format!("w{i}"), lobe.weight)?;
        g.let_(
            Ty::F32,
            &format!("dot{i}"),
            &format!("{cxy} * (l.x * v.x + l.y * v.y) + {cz} * l.z * v.z"),
        );
        g.line(&format!(
            "if (dot{i} > 0.0) {{ acc = acc + w{i} * pow(dot{i}, {e}); }}"
        ));
    }
    g.line("return acc;");
    Ok(())
}
