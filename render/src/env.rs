//! Environment lighting: the procedural sky, `.hdr`/`.exr` maps read through `image`, and
//! importance sampling of an equirectangular map by marginal–conditional inversion of
//! its luminance·sin θ distribution (pbrt's `PiecewiseConstant2D`). The renderer draws
//! one pool of samples per scene; each pixel reads `samples_per_pixel` of them starting
//! at a hashed offset, identically on the GPU and the CPU.

use std::f32::consts::PI;

use crate::error::{RenderError, Result};
use crate::math::{V3, dot, normalize};

/// A linear-RGB equirectangular image: texel (i, j) covers u ∈ [i/W, (i+1)/W),
/// v ∈ [j/H, (j+1)/H); direction (sin θ cos φ, cos θ, sin θ sin φ), φ = 2πu, θ = πv.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvMap {
    pub width: u32,
    pub height: u32,
    /// Row-major RGB, radiance in W·sr⁻¹·m⁻² (relative).
    pub texels: Vec<[f32; 3]>,
}

/// Largest side of a map read from a file; larger maps are refused, not resampled.
pub const MAX_SIDE: u32 = 8192;

impl EnvMap {
    /// The default sky: a blue gradient over a grey ground, and a sun of ~0.5° half-angle
    /// softened to a few degrees so that a few hundred samples resolve it.
    pub fn sky(sun_elevation_deg: f32, sun_azimuth_deg: f32) -> EnvMap {
        let (width, height) = (256u32, 128u32);
        let (el, az) = (sun_elevation_deg.to_radians(), sun_azimuth_deg.to_radians());
        let sun = [el.cos() * az.cos(), el.sin(), el.cos() * az.sin()];
        let mut texels = Vec::with_capacity((width * height) as usize);
        for j in 0..height {
            for i in 0..width {
                let d = direction(
                    (i as f32 + 0.5) / width as f32,
                    (j as f32 + 0.5) / height as f32,
                );
                let up = d[1];
                let base = if up >= 0.0 {
                    // Horizon haze to zenith blue.
                    let t = up.powf(0.4);
                    lerp3([0.55, 0.6, 0.7], [0.12, 0.24, 0.55], t)
                } else {
                    lerp3([0.22, 0.2, 0.18], [0.08, 0.075, 0.07], (-up).powf(0.5))
                };
                let cos_sun = dot(d, sun);
                // A narrow lobe for the disc and a wide one for the glow around it.
                let disc = 300.0 * ((cos_sun - 1.0) / 0.0015).exp();
                let glow = 0.6 * ((cos_sun - 1.0) / 0.05).exp();
                let sunlight = if up > -0.05 { disc + glow } else { 0.0 };
                texels.push([
                    base[0] + sunlight,
                    base[1] + sunlight * 0.95,
                    base[2] + sunlight * 0.85,
                ]);
            }
        }
        EnvMap {
            width,
            height,
            texels,
        }
    }

    /// Reads a Radiance `.hdr` or OpenEXR file (or anything else `image` decodes).
    pub fn from_file(path: &str) -> Result<EnvMap> {
        let err = |reason: String| RenderError::Environment {
            path: path.to_string(),
            reason,
        };
        if path.trim().is_empty() {
            return Err(err(
                "no file given: type the path of an .hdr or .exr file, or browse to one".into(),
            ));
        }
        // What the OS says about a missing file ("No such file or directory (os error
        // 2)") is said in words.
        let img = image::ImageReader::open(path)
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::NotFound => err("there is no such file".into()),
                std::io::ErrorKind::PermissionDenied => {
                    err("the file cannot be read (permission denied)".into())
                }
                _ => err(e.to_string()),
            })?
            .with_guessed_format()
            .map_err(|e| err(e.to_string()))?
            .decode()
            .map_err(|e| err(e.to_string()))?;
        Self::from_image(img).map_err(|reason| err(reason.to_string()))
    }

    /// Converts a decoded image; refuses empty, oversized or non-finite maps.
    pub fn from_image(img: image::DynamicImage) -> Result<EnvMap, &'static str> {
        let rgb = img.into_rgb32f();
        let (width, height) = rgb.dimensions();
        if width == 0 || height == 0 {
            return Err("the image is empty");
        }
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err("the image is larger than 8192 pixels on a side");
        }
        let texels: Vec<[f32; 3]> = rgb.pixels().map(|p| [p[0], p[1], p[2]]).collect();
        if texels.iter().flatten().any(|v| !v.is_finite() || *v < 0.0) {
            return Err("a texel is negative or not finite");
        }
        Ok(EnvMap {
            width,
            height,
            texels,
        })
    }

    /// The texel that holds direction `d` (nearest, as the shader's `textureLoad`).
    pub fn lookup(&self, d: V3) -> [f32; 3] {
        let (i, j) = self.texel_of(d);
        self.texels[(j * self.width + i) as usize]
    }

    pub fn texel_of(&self, d: V3) -> (u32, u32) {
        let (u, v) = uv(d);
        let i = ((u * self.width as f32) as u32).min(self.width - 1);
        let j = ((v * self.height as f32) as u32).min(self.height - 1);
        (i, j)
    }
}

fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    std::array::from_fn(|c| a[c] + (b[c] - a[c]) * t)
}

/// (u, v) ↦ direction: φ = 2πu, θ = πv from +y.
pub fn direction(u: f32, v: f32) -> V3 {
    let (phi, theta) = (2.0 * PI * u, PI * v);
    let (st, ct) = theta.sin_cos();
    [st * phi.cos(), ct, st * phi.sin()]
}

/// direction ↦ (u, v) ∈ [0, 1)².
pub fn uv(d: V3) -> (f32, f32) {
    let mut phi = d[2].atan2(d[0]);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let theta = d[1].clamp(-1.0, 1.0).acos();
    (
        (phi / (2.0 * PI)).min(0.999_999),
        (theta / PI).min(0.999_999),
    )
}

/// One light sample: the direction to the light with its solid-angle pdf in `w`, and
/// the radiance (times the light's intensity) arriving from it. The renderers weight it
/// against BSDF sampling by multiple importance sampling (`render::sampling`).
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct EnvSample {
    /// xyz: unit direction (world); w: pdf(ω) in sr⁻¹.
    pub dir_pdf_world: [f32; 4],
    /// rgb: intensity·L(ω); a unused.
    pub radiance_rgb: [f32; 4],
}

/// The importance-sampling tables of a map.
#[derive(Debug, Clone)]
pub struct EnvSampler {
    /// CDF over rows, length H + 1.
    marginal_cdf: Vec<f64>,
    /// CDF over columns per row, (W + 1) per row.
    conditional_cdf: Vec<f64>,
    /// Function value p(i, j) ∝ luminance·sin θ, normalised so that Σ p·(1/W)(1/H) = 1.
    density: Vec<f64>,
    width: usize,
    height: usize,
}

fn luminance(c: [f32; 3]) -> f64 {
    0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
}

impl EnvSampler {
    pub fn new(map: &EnvMap) -> Result<EnvSampler> {
        let (w, h) = (map.width as usize, map.height as usize);
        let mut f = vec![0.0f64; w * h];
        for j in 0..h {
            let sin_theta = (PI as f64 * (j as f64 + 0.5) / h as f64).sin();
            for i in 0..w {
                f[j * w + i] = luminance(map.texels[j * w + i]) * sin_theta;
            }
        }
        let total: f64 = f.iter().sum::<f64>() / (w * h) as f64;
        if total <= 0.0 || !total.is_finite() {
            return Err(RenderError::Scene(
                "environment map: it is black everywhere, nothing to sample".into(),
            ));
        }
        let density: Vec<f64> = f.iter().map(|v| v / total).collect();
        let mut conditional_cdf = vec![0.0; (w + 1) * h];
        let mut row_mass = vec![0.0; h];
        for j in 0..h {
            let cdf = &mut conditional_cdf[j * (w + 1)..(j + 1) * (w + 1)];
            for i in 0..w {
                cdf[i + 1] = cdf[i] + density[j * w + i];
            }
            row_mass[j] = cdf[w];
            if cdf[w] > 0.0 {
                let norm = cdf[w];
                cdf.iter_mut().for_each(|v| *v /= norm);
            } else {
                for (i, v) in cdf.iter_mut().enumerate() {
                    *v = i as f64 / w as f64;
                }
            }
        }
        let mut marginal_cdf = vec![0.0; h + 1];
        for j in 0..h {
            marginal_cdf[j + 1] = marginal_cdf[j] + row_mass[j];
        }
        let norm = marginal_cdf[h];
        marginal_cdf.iter_mut().for_each(|v| *v /= norm);
        Ok(EnvSampler {
            marginal_cdf,
            conditional_cdf,
            density,
            width: w,
            height: h,
        })
    }

    /// Inverts a CDF: the bin holding u and the offset inside it.
    fn invert(cdf: &[f64], u: f64) -> (usize, f64) {
        let n = cdf.len() - 1;
        let k = cdf.partition_point(|&c| c <= u).clamp(1, n) - 1;
        let span = cdf[k + 1] - cdf[k];
        let du = if span > 0.0 { (u - cdf[k]) / span } else { 0.5 };
        (k, du.clamp(0.0, 1.0))
    }

    /// Maps (u1, u2) ∈ [0, 1)² to a direction, its texel and its solid-angle pdf
    /// p(ω) = p(u, v)/(2π² sin θ).
    pub fn sample(&self, u1: f64, u2: f64) -> (V3, (usize, usize), f64) {
        let (j, dv) = Self::invert(&self.marginal_cdf, u1);
        let row = &self.conditional_cdf[j * (self.width + 1)..(j + 1) * (self.width + 1)];
        let (i, du) = Self::invert(row, u2);
        let u = (i as f64 + du) / self.width as f64;
        let v = (j as f64 + dv) / self.height as f64;
        let dir = direction(u as f32, v as f32);
        let sin_theta = (PI as f64 * v).sin().max(1e-6);
        let pdf = self.density[j * self.width + i] / (2.0 * (PI as f64).powi(2) * sin_theta);
        (dir, (i, j), pdf)
    }

    /// `count` samples from a Hammersley set (stratified in u1, radical inverse in u2).
    pub fn pool(&self, map: &EnvMap, count: usize, intensity: f32) -> Vec<EnvSample> {
        (0..count)
            .map(|k| {
                let u1 = (k as f64 + 0.5) / count as f64;
                let u2 = radical_inverse(k as u32);
                let (dir, (i, j), pdf) = self.sample(u1, u2);
                let radiance = map.texels[j * self.width + i];
                let dir = normalize(dir);
                EnvSample {
                    dir_pdf_world: [dir[0], dir[1], dir[2], pdf.max(1e-12) as f32],
                    radiance_rgb: [
                        radiance[0] * intensity,
                        radiance[1] * intensity,
                        radiance[2] * intensity,
                        0.0,
                    ],
                }
            })
            .collect()
    }

    /// The density per texel, p(u, v), row-major: what the shader reads from the
    /// environment texture's alpha to evaluate `pdf`.
    pub fn texel_density(&self) -> Vec<f32> {
        self.density.iter().map(|d| *d as f32).collect()
    }
}

/// The solid-angle pdf with which `EnvSampler::sample` draws direction `d`, from the
/// per-texel density (`EnvSampler::texel_density`): p(ω) = p(u, v)/(2π² sin θ). f32, as
/// the shader computes it.
pub fn pdf_of_direction(map: &EnvMap, texel_density: &[f32], d: V3) -> f32 {
    let (i, j) = map.texel_of(d);
    let sin_theta = (1.0 - d[1] * d[1]).max(0.0).sqrt().max(1e-6);
    texel_density[(j * map.width + i) as usize] / (2.0 * PI * PI * sin_theta)
}

/// Van der Corput radical inverse in base 2.
fn radical_inverse(k: u32) -> f64 {
    k.reverse_bits() as f64 / 4_294_967_296.0
}

/// How many pool samples a scene draws for `samples_per_pixel`: four times as many (so
/// neighbouring pixels see different subsets), at least 1024 and at most 16384.
pub fn pool_size(samples_per_pixel: u32) -> usize {
    (samples_per_pixel as usize * 4).clamp(1024, 16_384)
}

/// The pool index of pixel (x, y)'s k-th sample; the shader computes the same.
pub fn pool_index(x: u32, y: u32, k: u32, pool: u32) -> u32 {
    let offset = crate::math::hash_u32(x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663));
    // An odd stride is coprime with any power of two; pools are not always powers of
    // two, so the index is reduced modulo the pool.
    offset.wrapping_add(k.wrapping_mul(2_654_435_761)) % pool
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_or_empty_path_is_said_in_words() {
        let empty = EnvMap::from_file("  ").expect_err("empty").to_string();
        assert!(empty.contains("no file given"), "{empty}");
        let missing = EnvMap::from_file("/nonexistent/sky.hdr")
            .expect_err("missing")
            .to_string();
        assert!(
            missing.contains("/nonexistent/sky.hdr") && missing.contains("no such file"),
            "{missing}"
        );
        assert!(!missing.contains("os error"), "{missing}");
    }

    #[test]
    fn uv_round_trips() {
        for &(u, v) in &[(0.1, 0.2), (0.7, 0.5), (0.95, 0.9)] {
            let (u2, v2) = uv(direction(u, v));
            assert!((u - u2).abs() < 1e-5 && (v - v2).abs() < 1e-5, "{u2} {v2}");
        }
    }

    /// ∫ L(ω) dω estimated from the importance-sampled pool equals the texel sum
    /// Σ L·ΔΩ: the sampler is unbiased.
    #[test]
    fn importance_sampling_integrates_the_map() {
        let map = EnvMap::sky(30.0, 45.0);
        let sampler = EnvSampler::new(&map).expect("sampler");
        let n = 65_536;
        let pool = sampler.pool(&map, n, 1.0);
        let estimate: f64 = pool
            .iter()
            .map(|s| s.radiance_rgb[1] as f64 / s.dir_pdf_world[3] as f64)
            .sum::<f64>()
            / n as f64;
        let (w, h) = (map.width as usize, map.height as usize);
        let mut exact = 0.0;
        for j in 0..h {
            let t0 = PI as f64 * j as f64 / h as f64;
            let t1 = PI as f64 * (j + 1) as f64 / h as f64;
            let d_omega = 2.0 * PI as f64 / w as f64 * (t0.cos() - t1.cos());
            for i in 0..w {
                exact += map.texels[j * w + i][1] as f64 * d_omega;
            }
        }
        assert!(
            (estimate / exact - 1.0).abs() < 0.02,
            "{estimate} vs {exact}"
        );
    }

    /// The pdf a BSDF-sampled direction is weighted with is the one its light sample
    /// was drawn with.
    #[test]
    fn the_pdf_of_a_direction_is_the_pdf_it_was_sampled_with() {
        let map = EnvMap::sky(30.0, 45.0);
        let sampler = EnvSampler::new(&map).expect("sampler");
        let density = sampler.texel_density();
        for s in sampler.pool(&map, 2048, 1.0) {
            let d = s.dir_pdf_world;
            let p = pdf_of_direction(&map, &density, [d[0], d[1], d[2]]);
            assert!((p / d[3] - 1.0).abs() < 1e-2, "{p} vs {}", d[3]);
        }
    }

    /// χ² test of `EnvSampler::sample` against its density, pbrt-v4 style: directions
    /// drawn from random (u1, u2) are binned over a 32×16 grid of (u, v) (each bin 8×8
    /// texels of the sky); a bin's expected count is its share of Σ p(u, v)/(W H);
    /// bins expecting fewer than 5 are pooled; the limit is the 1 − 1e-4 quantile.
    #[test]
    fn sampling_matches_the_density_by_chi_square() {
        let map = EnvMap::sky(30.0, 45.0);
        let sampler = EnvSampler::new(&map).expect("sampler");
        let (bw, bh) = (32usize, 16usize);
        let (w, h) = (map.width as usize, map.height as usize);
        let n = 200_000u32;
        let mut observed = vec![0.0f64; bw * bh];
        let mut rng = 0x2545_f491u32;
        let mut next = || {
            rng = crate::math::hash_u32(rng);
            (rng as f64 + 0.5) / 4_294_967_296.0
        };
        for _ in 0..n {
            let (d, _, _) = sampler.sample(next(), next());
            let (u, v) = uv(d);
            let (i, j) = ((u * bw as f32) as usize, (v * bh as f32) as usize);
            observed[j.min(bh - 1) * bw + i.min(bw - 1)] += 1.0;
        }
        let mut expected = vec![0.0f64; bw * bh];
        for (t, p) in sampler.texel_density().iter().enumerate() {
            let (i, j) = (t % w * bw / w, t / w * bh / h);
            expected[j * bw + i] += *p as f64 / (w * h) as f64 * n as f64;
        }
        crate::sampling::assert_chi_square(&observed, &expected);
    }

    #[test]
    fn samples_concentrate_on_the_sun() {
        let map = EnvMap::sky(30.0, 45.0);
        let sampler = EnvSampler::new(&map).expect("sampler");
        let (el, az) = (30f32.to_radians(), 45f32.to_radians());
        let sun = [el.cos() * az.cos(), el.sin(), el.cos() * az.sin()];
        let pool = sampler.pool(&map, 4096, 1.0);
        let near = pool
            .iter()
            .filter(|s| {
                let d = s.dir_pdf_world;
                dot([d[0], d[1], d[2]], sun) > 0.99
            })
            .count();
        // The sun region is ~0.5 % of the sphere; importance sampling sends far more there.
        assert!(near > 400, "{near}");
    }

    /// Radiance `.hdr` and OpenEXR files read back as the map that was written (HDR's
    /// shared-exponent encoding keeps about 1 % precision).
    #[test]
    fn hdr_and_exr_files_round_trip() {
        let map = EnvMap::sky(20.0, 100.0);
        let img = image::Rgb32FImage::from_fn(map.width, map.height, |i, j| {
            image::Rgb(map.texels[(j * map.width + i) as usize])
        });
        let dir = std::env::temp_dir().join(format!("specula-env-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        for (name, tolerance) in [("sky.hdr", 0.02), ("sky.exr", 1e-6)] {
            let path = dir.join(name);
            image::DynamicImage::ImageRgb32F(img.clone())
                .save(&path)
                .expect("write");
            let back = EnvMap::from_file(path.to_str().expect("utf-8 path")).expect("read");
            assert_eq!((back.width, back.height), (map.width, map.height));
            for (a, b) in back.texels.iter().zip(&map.texels) {
                // RGBE shares one exponent: errors scale with the brightest channel.
                let peak = b.iter().fold(1e-3f32, |m, v| m.max(*v));
                for c in 0..3 {
                    assert!(
                        (a[c] - b[c]).abs() <= tolerance * peak,
                        "{name}: {a:?} vs {b:?}"
                    );
                }
            }
        }
        let missing = EnvMap::from_file("/nonexistent/sky.hdr").expect_err("missing file");
        assert!(
            missing.to_string().contains("/nonexistent/sky.hdr"),
            "{missing}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn black_maps_are_refused() {
        let map = EnvMap {
            width: 4,
            height: 2,
            texels: vec![[0.0; 3]; 8],
        };
        assert!(EnvSampler::new(&map).is_err());
    }
}
