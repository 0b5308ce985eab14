//! Writing RGL `.bsdf` tensor files: any isotropic BRDF in Dupuy & Jakob 2018's adaptive
//! parameterisation, the format that Mitsuba 3's `measured` plugin (and Specula's own
//! reader, [`super::rgl`]) loads.
//!
//! The file holds, for isotropic data (one φ_i = 0) at `theta_count` incident angles
//! (closer together towards grazing):
//!
//! - `ndf` D(θ_m) and `sigma` σ(θ_i) = ∫ D(m)·max(0, ωi·m) dm on a 64-point u_θ grid
//!   (u = √(2θ/π)). D is the material's own retro-reflection, D(θ) ∝ fr(ω, ω)·cos²θ (a
//!   microfacet BRDF's backscatter is F·D·G/(4 cos²θ)), floored at a quarter of its
//!   median: it only has to put the samples where the lobe is, for every value below is
//!   divided by it;
//! - `vndf`: a density over u_m whose marginal–conditional warp maps the unit square
//!   onto half vectors: the visible normals D(m)·max(0, ωi·m) times the Jacobian of
//!   u → m (∝ u_θ·sin θ_m), with sin θ_m + `POLE_SPREAD` for sin θ_m so that the pole,
//!   where a specular peak is, keeps a share of the lattice;
//! - `rgb`: at every node s of a `grid`² lattice of that square, with m = vndf(s) and
//!   ωo the mirror of ωi about m, S(ωi, ωo)·4σ(ωi)/D(m), where S = fr·cos θ_o is the
//!   value a reader returns (the `jacobian` flag is 1: readers multiply by D/(4σ));
//! - `luminance`: the rgb's luminance (with a floor), the density Mitsuba samples first.
//!
//! Readers interpolate bilinearly in the square and linearly in θ_i, so the nodes carry
//! the material exactly and the round trip's error is interpolation error.

use rayon::prelude::*;

use super::rgl::{DType, MAGIC, Warp, theta_to_u};
use crate::error::{BrdfError, Result};
use crate::geometry::Vec3;

/// How finely a material is tabulated.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// Incident angles from 0 to 90°, closer together towards grazing (37: every 3.75°
    /// at normal incidence and 1.8° at 80°; 19 evenly spaced, every 5°, gave a GGX of
    /// α 0.25 a round trip of Elog 1.9e-3, most of it between 70° and 80°).
    pub theta_count: usize,
    /// Nodes per side of the rgb and luminance lattices (96: a 6 MB file; at 64 the
    /// round trip of a GGX of α 0.25 is Elog 1.1e-3 against 5.9e-4).
    pub grid: usize,
    /// The `description` field.
    pub description: String,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            theta_count: 37,
            grid: 96,
            description: String::new(),
        }
    }
}

/// The warp's density in (u_θ, u_φ) is D·max(0, ωi·m)·u·(sin θ_m + POLE_SPREAD), not
/// the visible-normal density D·max(0, ωi·m)·u·sin θ_m of Dupuy & Jakob. Readers only
/// invert the warp (and sample by it, dividing by its pdf), so any positive density is
/// correct; theirs falls as u³ at the pole, where a specular peak is, and squeezes θ_h
/// up to ~5° into one cell of a 64² lattice, across which a diffuse term's cos θ_o is
/// not linear (1.3 % off at θ_h = 2° for a GGX of α 0.25). With the spread the pole
/// gets a share of the lattice that grows as θ_h, not θ_h².
const POLE_SPREAD: f64 = 0.1;

/// D's floor, as a fraction of its median over θ_m: half vectors far from the normal
/// (θ_h past 70°, grazing light and view on opposite sides) keep a share of the
/// lattice where cos²θ takes D to 0 (with a floor of 1e-3 of the peak the paper's round
/// trip was Elog 1.6e-2 there), while a sharp peak, far above the median, keeps its
/// own (a floor of 0.1 of the peak took a GGX of α 0.1 from 2e-3 to 9e-3).
const NDF_FLOOR: f64 = 0.25;

/// Nodes of the ndf, sigma and vndf grids per side.
const WARP_GRID: usize = 64;

/// One incident angle's tables: vndf, rgb and luminance.
struct Slice {
    vndf: Vec<f32>,
    rgb: Vec<f32>,
    luminance: Vec<f32>,
}

/// One field to write.
struct FieldOut {
    name: &'static str,
    dtype: DType,
    shape: Vec<u64>,
    bytes: Vec<u8>,
}

fn f32_field(name: &'static str, shape: Vec<u64>, values: &[f32]) -> FieldOut {
    FieldOut {
        name,
        dtype: DType::F32,
        shape,
        bytes: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

/// The container: magic, version 1.0, the field table, then each field's data at an
/// 8-byte aligned offset, all little-endian.
fn tensor_file(fields: &[FieldOut]) -> Vec<u8> {
    let header_len: usize = 12
        + 2
        + 4
        + fields
            .iter()
            .map(|f| 2 + f.name.len() + 2 + 1 + 8 + 8 * f.shape.len())
            .sum::<usize>();
    let align = |n: usize| n.div_ceil(8) * 8;
    let mut offsets = Vec::with_capacity(fields.len());
    let mut at = align(header_len);
    for f in fields {
        offsets.push(at);
        at = align(at + f.bytes.len());
    }
    let mut out = Vec::with_capacity(at);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(fields.len() as u32).to_le_bytes());
    for (f, offset) in fields.iter().zip(&offsets) {
        out.extend_from_slice(&(f.name.len() as u16).to_le_bytes());
        out.extend_from_slice(f.name.as_bytes());
        out.extend_from_slice(&(f.shape.len() as u16).to_le_bytes());
        out.push(f.dtype as u8);
        out.extend_from_slice(&(*offset as u64).to_le_bytes());
        for extent in &f.shape {
            out.extend_from_slice(&extent.to_le_bytes());
        }
    }
    for (f, offset) in fields.iter().zip(&offsets) {
        out.resize(*offset, 0);
        out.extend_from_slice(&f.bytes);
    }
    out.resize(at, 0);
    out
}

fn luminance(rgb: [f64; 3]) -> f64 {
    0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
}

/// u ∈ [0, 1] → θ = u²·π/2, and the u_φ ∈ [0, 1] → φ = 2π·u − π of the format.
fn u_to_theta(u: f64) -> f64 {
    u * u * std::f64::consts::FRAC_PI_2
}

fn u_to_phi(u: f64) -> f64 {
    (2.0 * u - 1.0) * std::f64::consts::PI
}

/// A table on evenly spaced u nodes at θ, linear in u between the nodes, as a reader
/// interpolates it (u computed in f32, as the reader computes it).
fn linear_in_u(table: &[f64], theta: f64) -> f64 {
    let n = table.len();
    let x = theta_to_u(theta as f32) as f64 * (n - 1) as f64;
    let i = (x.max(0.0) as usize).min(n - 2);
    let t = (x - i as f64).clamp(0.0, 1.0);
    table[i] * (1.0 - t) + table[i + 1] * t
}

/// The point of the unit square that `warp` maps to `s`: the inverse of its inverse,
/// by bisection (the marginal coordinate depends on y alone, the conditional one is
/// monotone in x at that y).
fn warp_sample(warp: &Warp, s: [f32; 2]) -> [f32; 2] {
    let bisect = |target: f32, at: &dyn Fn(f32) -> f32| {
        let (mut lo, mut hi) = (0.0f32, 1.0f32);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if at(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let y = bisect(s[1], &|y| warp.invert([0.5, y], &[])[1]);
    let x = bisect(s[0], &|x| warp.invert([x, y], &[])[0]);
    [x, y]
}

/// The material `fr` (ρ(ωi, ωo) in sr⁻¹ per channel, isotropic and reciprocal) as an
/// RGL `.bsdf` file's bytes.
pub fn export(
    fr: &(dyn Fn(Vec3, Vec3) -> [f64; 3] + Sync),
    options: &ExportOptions,
) -> Result<Vec<u8>> {
    let (nt, grid) = (options.theta_count, options.grid);
    if !(2..=90).contains(&nt) || !(4..=256).contains(&grid) {
        return Err(BrdfError::param(
            "export",
            format!("{nt} incident angles and a {grid}² lattice: expected 2..=90 and 4..=256"),
        ));
    }
    let n = WARP_GRID;
    let node_u = |k: usize, count: usize| k as f64 / (count - 1) as f64;

    // D(θ_m) ∝ luminance fr(ω, ω)·cos²θ, floored at NDF_FLOOR of its median.
    let retro: Vec<f64> = (0..n)
        .map(|k| {
            let theta = u_to_theta(node_u(k, n)).min(89.5f64.to_radians());
            let w = Vec3::from_spherical(theta, 0.0);
            let v = luminance(fr(w, w)) * theta.cos().powi(2);
            if v.is_finite() { v.max(0.0) } else { 0.0 }
        })
        .collect();
    let mut sorted = retro.clone();
    sorted.sort_by(f64::total_cmp);
    let (median, peak) = (sorted[n / 2], sorted[n - 1]);
    let floor = if median > 0.0 {
        NDF_FLOOR * median
    } else if peak > 0.0 {
        1e-3 * peak
    } else {
        1.0
    };
    let ndf_u: Vec<f64> = retro.iter().map(|v| v.max(floor)).collect();
    let ndf_at = |theta_m: f64| linear_in_u(&ndf_u, theta_m);

    // σ(θ_i) = ∫ D(m) max(0, ωi·m) dm, by the midpoint rule over (u_θ, φ) of m.
    let (iu, iphi) = (256usize, 128usize);
    let sigma_of = |theta_i: f64| -> f64 {
        let wi = Vec3::from_spherical(theta_i, 0.0);
        let mut sum = 0.0;
        for a in 0..iu {
            let u = (a as f64 + 0.5) / iu as f64;
            let theta = u_to_theta(u);
            // dω = sin θ dθ dφ, dθ = π u du.
            let jac = theta.sin() * std::f64::consts::PI * u / iu as f64;
            let d = ndf_at(theta);
            for b in 0..iphi {
                let phi = u_to_phi((b as f64 + 0.5) / iphi as f64);
                let cos = wi.dot(Vec3::from_spherical(theta, phi));
                if cos > 0.0 {
                    sum += d * cos * jac * std::f64::consts::TAU / iphi as f64;
                }
            }
        }
        sum
    };
    let sigma_u: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|k| sigma_of(u_to_theta(node_u(k, n))))
        .collect();
    let sigma_at = |theta_i: f64| linear_in_u(&sigma_u, theta_i);

    // Per incident angle: the vndf table and the rgb values at the lattice's nodes.
    // Closer together towards grazing, where lobes change fastest with θ_i:
    // θ = 90°·(1 − (1 − t)^1.5), every 3.75° at normal incidence and 1.8° at 80° (37).
    let theta_i: Vec<f64> = (0..nt)
        .map(|k| (1.0 - (1.0 - node_u(k, nt)).powf(1.5)) * std::f64::consts::FRAC_PI_2)
        .collect();
    let slices: Vec<Result<Slice>> = theta_i
        .par_iter()
        .map(|&ti| {
            let wi = Vec3::from_spherical(ti, 0.0);
            let mut vndf = vec![0.0f32; n * n];
            for y in 0..n {
                let phi = u_to_phi(node_u(y, n));
                for x in 0..n {
                    let u = node_u(x, n);
                    let theta = u_to_theta(u);
                    let m = Vec3::from_spherical(theta, phi);
                    let visible = wi.dot(m).max(0.0);
                    vndf[y * n + x] =
                        (ndf_at(theta) * visible * u * (theta.sin() + POLE_SPREAD)) as f32;
                }
            }
            let warp = Warp::new(n, n, vndf.clone(), Vec::new(), true, "the exported vndf")?;
            let scale = 4.0 * sigma_at(ti);
            let mut rgb = vec![0.0f32; 3 * grid * grid];
            let mut lum = vec![0.0f32; grid * grid];
            for y in 0..grid {
                for x in 0..grid {
                    let s = [node_u(x, grid) as f32, node_u(y, grid) as f32];
                    let u_m = warp_sample(&warp, s);
                    let (theta_m, phi_m) = (u_to_theta(u_m[0] as f64), u_to_phi(u_m[1] as f64));
                    let m = Vec3::from_spherical(theta_m, phi_m);
                    let c = wi.dot(m);
                    let wo = m * (2.0 * c) - wi;
                    let value = if c > 0.0 && wo.z > 1e-6 {
                        let f = fr(wi, wo);
                        f.map(|v| {
                            let v = v * wo.z * scale / ndf_at(theta_m);
                            if v.is_finite() { v.max(0.0) } else { 0.0 }
                        })
                    } else {
                        [0.0; 3]
                    };
                    for ch in 0..3 {
                        rgb[(ch * grid + y) * grid + x] = value[ch] as f32;
                    }
                    lum[y * grid + x] = luminance(value) as f32;
                }
            }
            let top = lum.iter().cloned().fold(0.0f32, f32::max);
            let lum_floor = if top > 0.0 { 1e-3 * top } else { 1.0 };
            lum.iter_mut().for_each(|v| *v = v.max(lum_floor));
            Ok(Slice {
                vndf,
                rgb,
                luminance: lum,
            })
        })
        .collect();
    let (mut vndf, mut rgb, mut lum) = (Vec::new(), Vec::new(), Vec::new());
    for slice in slices {
        let slice = slice?;
        vndf.extend(slice.vndf);
        rgb.extend(slice.rgb);
        lum.extend(slice.luminance);
    }

    // ndf and sigma: constant in φ, two rows.
    let two_rows =
        |values: &[f64]| -> Vec<f32> { values.iter().chain(values).map(|v| *v as f32).collect() };
    let (ntu, nu, gu) = (nt as u64, n as u64, grid as u64);
    let fields = vec![
        FieldOut {
            name: "version",
            dtype: DType::U32,
            shape: vec![2],
            bytes: [1u32, 0].iter().flat_map(|v| v.to_le_bytes()).collect(),
        },
        FieldOut {
            name: "description",
            dtype: DType::U8,
            shape: vec![options.description.len() as u64],
            bytes: options.description.as_bytes().to_vec(),
        },
        f32_field("phi_i", vec![1], &[0.0]),
        f32_field(
            "theta_i",
            vec![ntu],
            &theta_i.iter().map(|t| *t as f32).collect::<Vec<_>>(),
        ),
        f32_field("sigma", vec![2, nu], &two_rows(&sigma_u)),
        f32_field("ndf", vec![2, nu], &two_rows(&ndf_u)),
        f32_field("vndf", vec![1, ntu, nu, nu], &vndf),
        f32_field("luminance", vec![1, ntu, gu, gu], &lum),
        f32_field("rgb", vec![1, ntu, 3, gu, gu], &rgb),
        FieldOut {
            name: "jacobian",
            dtype: DType::U8,
            shape: vec![1],
            bytes: vec![1],
        },
    ];
    Ok(tensor_file(&fields))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic::{AnalyticModel, Brdf};
    use crate::measured::rgl::RglBrdf;

    /// The written file parses, its fields have the shapes Mitsuba checks, and the
    /// reader gives back the material at the lattice's resolution.
    #[test]
    fn an_exported_ggx_reads_back() {
        let ggx = AnalyticModel::Ggx {
            kd: [0.1, 0.2, 0.3],
            ks: [0.8; 3],
            alpha: 0.3,
            f0: 0.04,
        };
        let bytes = export(
            &|l, v| ggx.eval(l, v),
            &ExportOptions {
                description: "ggx".into(),
                ..ExportOptions::default()
            },
        )
        .expect("export");
        let back = RglBrdf::parse(&bytes).expect("parse");
        assert_eq!(back.description.as_deref(), Some("ggx"));
        let mut worst = 0.0f64;
        for (ti, to, dphi) in [
            (0.2, 0.4, 3.0),
            (0.5, 0.5, std::f64::consts::PI),
            (0.9, 0.3, 1.0),
            (0.1, 1.1, 2.0),
        ] {
            let (l, v) = (
                Vec3::from_spherical(ti, 0.3),
                Vec3::from_spherical(to, 0.3 + dphi),
            );
            let (want, got) = (ggx.eval(l, v), back.eval(l, v));
            for c in 0..3 {
                worst = worst.max(((got[c] + 0.01) / (want[c] + 0.01)).ln().abs());
            }
        }
        assert!(worst < 0.05, "log ratio {worst}");
    }
}
