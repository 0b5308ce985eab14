//! The highlight's two texture layers (SPEC §9): colour and intensity, multiplied, read
//! in polar (θ, d) or cartesian coordinates of the sketching plane in curve units, with
//! the edits that paint them: gradients, brush strokes, filters and image import.

use std::f64::consts::TAU;

use super::{MAX_STROKE_POINTS, plane_to_image};
use crate::error::{BrdfError, Result};

/// How a layer is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parametrization {
    /// Horizontal axis θ/2π (wrapping), vertical axis d = ρ/R(θ).
    Polar,
    /// (p·x, p·y)/R(θ) = d(cos θ, sin θ), mapped from [−1, 1]² onto [0, 1]².
    Cartesian,
}

/// The largest layer side, in texels.
pub const MAX_LAYER_SIZE: usize = 1024;

/// The two multiplicative layers of one key: RGB colour × grey intensity, square,
/// `size` × `size` texels, row-major from the top (v = 0) down.
#[derive(Debug, Clone, PartialEq)]
pub struct Layers {
    pub size: usize,
    pub parametrization: Parametrization,
    pub colour: Vec<[f32; 3]>,
    pub intensity: Vec<f32>,
}

/// Which layer an edit paints into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayerKind {
    Colour,
    Intensity,
}

/// A colour stop of a gradient: position in [0, 1] and linear RGB.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourStop {
    pub at: f64,
    pub rgb: [f32; 3],
}

/// A vector gradient over the sketching plane's unit disk.
#[derive(Debug, Clone, PartialEq)]
pub enum Gradient {
    /// By distance from the centre: stop 0 at the centre, 1 on the curve.
    Polar(Vec<ColourStop>),
    /// Along a direction at `angle_rad`: stop 0 at −1, 1 at +1.
    Linear {
        angle_rad: f64,
        stops: Vec<ColourStop>,
    },
}

impl Gradient {
    fn at(stops: &[ColourStop], t: f64) -> [f32; 3] {
        let t = t.clamp(0.0, 1.0);
        match stops {
            [] => [1.0; 3],
            [only] => only.rgb,
            _ => {
                let k = stops.partition_point(|s| s.at <= t);
                if k == 0 {
                    return stops[0].rgb;
                }
                if k >= stops.len() {
                    return stops[stops.len() - 1].rgb;
                }
                let (a, b) = (&stops[k - 1], &stops[k]);
                let f = ((t - a.at) / (b.at - a.at).max(1e-12)) as f32;
                std::array::from_fn(|c| a.rgb[c] + f * (b.rgb[c] - a.rgb[c]))
            }
        }
    }

    /// The colour at a point of the plane, in units of the curve (|p| = 1 on it).
    pub fn colour(&self, p: [f64; 2]) -> [f32; 3] {
        match self {
            Gradient::Polar(stops) => Self::at(stops, (p[0] * p[0] + p[1] * p[1]).sqrt()),
            Gradient::Linear { angle_rad, stops } => {
                let t = p[0] * angle_rad.cos() + p[1] * angle_rad.sin();
                Self::at(stops, (t + 1.0) / 2.0)
            }
        }
    }

    fn validate(&self) -> Result<()> {
        let stops = match self {
            Gradient::Polar(s) | Gradient::Linear { stops: s, .. } => s,
        };
        if stops.is_empty() || stops.len() > 64 {
            return Err(BrdfError::param("gradient", "needs 1 to 64 colour stops"));
        }
        for w in stops.windows(2) {
            if w[1].at < w[0].at {
                return Err(BrdfError::param(
                    "gradient",
                    "stops must be in increasing order",
                ));
            }
        }
        if stops.iter().any(|s| {
            !(0.0..=1.0).contains(&s.at) || s.rgb.iter().any(|c| !c.is_finite() || *c < 0.0)
        }) {
            return Err(BrdfError::param(
                "gradient",
                "stop positions are in [0, 1] and colours finite and >= 0",
            ));
        }
        Ok(())
    }
}

impl Layers {
    /// Uniform layers.
    pub fn uniform(
        size: usize,
        parametrization: Parametrization,
        colour: [f32; 3],
        intensity: f32,
    ) -> Result<Layers> {
        if !(2..=MAX_LAYER_SIZE).contains(&size) {
            return Err(BrdfError::param(
                "size",
                format!("{size}: layers are 2 to {MAX_LAYER_SIZE} texels square"),
            ));
        }
        Ok(Layers {
            size,
            parametrization,
            colour: vec![colour; size * size],
            intensity: vec![intensity; size * size],
        })
    }

    /// Checks the sizes and values (after reading a document).
    pub fn validate(&self) -> Result<()> {
        let n = self.size * self.size;
        if !(2..=MAX_LAYER_SIZE).contains(&self.size)
            || self.colour.len() != n
            || self.intensity.len() != n
        {
            return Err(BrdfError::param(
                "layers",
                format!(
                    "size {} with {} colour and {} intensity texels",
                    self.size,
                    self.colour.len(),
                    self.intensity.len()
                ),
            ));
        }
        Ok(())
    }

    /// The texture coordinates (u, v) ∈ [0, 1]² of a point at distance d and angle θ.
    pub fn uv(&self, d: f64, theta_rad: f64) -> (f64, f64) {
        match self.parametrization {
            Parametrization::Polar => (theta_rad.rem_euclid(TAU) / TAU, d),
            Parametrization::Cartesian => (
                (d * theta_rad.cos() + 1.0) / 2.0,
                (d * theta_rad.sin() + 1.0) / 2.0,
            ),
        }
    }

    /// The plane point (in units of the curve) at the centre of texel (i, j).
    fn texel_point(&self, i: usize, j: usize) -> [f64; 2] {
        let u = (i as f64 + 0.5) / self.size as f64;
        let v = (j as f64 + 0.5) / self.size as f64;
        match self.parametrization {
            Parametrization::Polar => {
                let theta = u * TAU;
                [v * theta.cos(), v * theta.sin()]
            }
            Parametrization::Cartesian => [2.0 * u - 1.0, 2.0 * v - 1.0],
        }
    }

    /// Bilinear read of one layer at (u, v): texel centres at (i + ½)/size; u wraps for
    /// polar layers (the angle), everything else clamps to the edge.
    fn bilinear<T: Copy>(&self, data: &[T], u: f64, v: f64, lerp: impl Fn(T, T, f64) -> T) -> T {
        let n = self.size as i64;
        let last = (n - 1) as f64;
        let wrap = self.parametrization == Parametrization::Polar;
        let x = u * n as f64 - 0.5;
        let x = if wrap { x } else { x.clamp(0.0, last) };
        let y = (v * n as f64 - 0.5).clamp(0.0, last);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let column = |c: i64| if wrap { c.rem_euclid(n) } else { c.clamp(0, n - 1) } as usize;
        let (xa, xb) = (column(x0 as i64), column(x0 as i64 + 1));
        let (ya, yb) = (y0 as usize, (y0 as i64 + 1).min(n - 1) as usize);
        let w = self.size;
        let top = lerp(data[ya * w + xa], data[ya * w + xb], fx);
        let bottom = lerp(data[yb * w + xa], data[yb * w + xb], fx);
        lerp(top, bottom, fy)
    }

    /// colour × intensity at distance d and angle θ, filtered bilinearly.
    pub fn sample(&self, d: f64, theta_rad: f64) -> [f64; 3] {
        let (u, v) = self.uv(d, theta_rad);
        let c = self.bilinear(&self.colour, u, v, |a, b, t| {
            let t = t as f32;
            std::array::from_fn(|k| a[k] + t * (b[k] - a[k]))
        });
        let i = self.bilinear(&self.intensity, u, v, |a, b, t| a + t as f32 * (b - a));
        std::array::from_fn(|k| f64::from(c[k]) * f64::from(i))
    }

    /// Fills a layer with a gradient (the intensity layer takes the gradient's luminance).
    pub fn paint_gradient(&mut self, layer: LayerKind, gradient: &Gradient) -> Result<()> {
        gradient.validate()?;
        for j in 0..self.size {
            for i in 0..self.size {
                let c = gradient.colour(self.texel_point(i, j));
                self.set(layer, j * self.size + i, c, 1.0);
            }
        }
        Ok(())
    }

    fn set(&mut self, layer: LayerKind, idx: usize, rgb: [f32; 3], alpha: f32) {
        match layer {
            LayerKind::Colour => {
                let old = self.colour[idx];
                self.colour[idx] = std::array::from_fn(|k| old[k] + alpha * (rgb[k] - old[k]));
            }
            LayerKind::Intensity => {
                let grey = 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2];
                let old = self.intensity[idx];
                self.intensity[idx] = old + alpha * (grey - old);
            }
        }
    }

    /// A brush stroke: round dabs of `radius` (plane units, the curve at 1) along
    /// `points`, painting `rgb` with a soft edge (`hardness` ∈ [0, 1]: 1 is a hard disk).
    pub fn paint_brush(
        &mut self,
        layer: LayerKind,
        points: &[[f64; 2]],
        radius: f64,
        rgb: [f32; 3],
        hardness: f64,
    ) -> Result<()> {
        if !(radius.is_finite() && radius > 0.0 && (0.0..=1.0).contains(&hardness)) {
            return Err(BrdfError::param(
                "brush",
                format!("radius {radius} must be > 0 and hardness {hardness} in [0, 1]"),
            ));
        }
        if points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(BrdfError::param("brush", "stroke points must be finite"));
        }
        if rgb.iter().any(|c| !c.is_finite()) {
            return Err(BrdfError::param(
                "brush",
                format!("rgb {rgb:?} must be finite (an f32 holds up to 3.4e38)"),
            ));
        }
        // Every texel is tested against every dab: bound the work of one stroke.
        if points.len() > MAX_STROKE_POINTS || points.len() * self.size * self.size > 1 << 28 {
            return Err(BrdfError::param(
                "brush",
                format!(
                    "{} dabs on {}² texels is too much for one stroke (at most {MAX_STROKE_POINTS} dabs, 2^28 dab-texels)",
                    points.len(),
                    self.size
                ),
            ));
        }
        for j in 0..self.size {
            for i in 0..self.size {
                let p = self.texel_point(i, j);
                let dist = points
                    .iter()
                    .map(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min);
                if dist >= radius {
                    continue;
                }
                // Full strength inside hardness·radius, a smooth fall-off beyond.
                let inner = hardness * radius;
                let alpha = if dist <= inner {
                    1.0
                } else {
                    let t = (dist - inner) / (radius - inner).max(1e-12);
                    1.0 - t * t * (3.0 - 2.0 * t)
                };
                self.set(layer, j * self.size + i, rgb, alpha as f32);
            }
        }
        Ok(())
    }

    /// Filters the intensity layer: a Gaussian of `sigma_px` or a box of `radius_px`
    /// (separable; polar layers wrap around the angle axis).
    pub fn filter(&mut self, filter: Filter) -> Result<()> {
        let r = filter.radius_px()?;
        let kernel: Vec<f32> = match filter {
            Filter::Gaussian { sigma_px } => (-(r as i64)..=r as i64)
                .map(|k| (-(k * k) as f64 / (2.0 * sigma_px * sigma_px)).exp() as f32)
                .collect(),
            Filter::Box { .. } => vec![1.0; 2 * r + 1],
        };
        let sum: f32 = kernel.iter().sum();
        let half = (kernel.len() / 2) as i64;
        let n = self.size as i64;
        let wrap_x = self.parametrization == Parametrization::Polar;
        let pass = |src: &[f32], horizontal: bool| -> Vec<f32> {
            let mut out = vec![0.0; src.len()];
            for j in 0..n {
                for i in 0..n {
                    let mut acc = 0.0;
                    for (k, w) in kernel.iter().enumerate() {
                        let o = k as i64 - half;
                        let (x, y) = if horizontal { (i + o, j) } else { (i, j + o) };
                        let x = if wrap_x {
                            x.rem_euclid(n)
                        } else {
                            x.clamp(0, n - 1)
                        };
                        let y = y.clamp(0, n - 1);
                        acc += w * src[(y * n + x) as usize];
                    }
                    out[(j * n + i) as usize] = acc / sum;
                }
            }
            out
        };
        let h = pass(&self.intensity, true);
        self.intensity = pass(&h, false);
        Ok(())
    }

    /// Replaces a layer with an image, resampled bilinearly to the layer's size (RGB for
    /// the colour layer, luminance for the intensity layer); `rgb` is row-major, linear.
    ///
    /// The image lies on the plane as the object shows it ([`image_to_plane`]): it spans
    /// the square [−1, 1]² around the curve (in curve units), its top towards +x and its
    /// right towards −y. Each texel takes the image at its own plane point, whatever the
    /// layer's parametrization.
    pub fn import(
        &mut self,
        layer: LayerKind,
        width: usize,
        height: usize,
        rgb: &[[f32; 3]],
    ) -> Result<()> {
        if width == 0 || height == 0 || rgb.len() != width * height {
            return Err(BrdfError::param(
                "image",
                format!("{width}×{height} image with {} pixels", rgb.len()),
            ));
        }
        for j in 0..self.size {
            for i in 0..self.size {
                let [right, up] = plane_to_image(self.texel_point(i, j));
                // Image pixel centres at (k + ½)/size of [−1, 1], rows from the top.
                let x = ((right + 1.0) / 2.0 * width as f64 - 0.5).clamp(0.0, (width - 1) as f64);
                let y = ((1.0 - up) / 2.0 * height as f64 - 0.5).clamp(0.0, (height - 1) as f64);
                let (x0, y0) = (x.floor() as usize, y.floor() as usize);
                let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
                let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
                let px = |xx: usize, yy: usize| rgb[yy * width + xx];
                let mix = |a: [f32; 3], b: [f32; 3], t: f32| -> [f32; 3] {
                    std::array::from_fn(|k| a[k] + t * (b[k] - a[k]))
                };
                let c = mix(
                    mix(px(x0, y0), px(x1, y0), fx),
                    mix(px(x0, y1), px(x1, y1), fx),
                    fy,
                );
                self.set(layer, j * self.size + i, c, 1.0);
            }
        }
        Ok(())
    }
}

/// A filter of the intensity layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Filter {
    Gaussian { sigma_px: f64 },
    Box { radius_px: usize },
}

impl Filter {
    /// The kernel's radius, texels (it has 2r + 1 taps): ⌈3σ⌉ for a Gaussian of σ in
    /// (0, 64], the radius of a box in 1..=64; anything else is refused.
    pub fn radius_px(self) -> Result<usize> {
        match self {
            Filter::Gaussian { sigma_px } => {
                if !(sigma_px.is_finite() && sigma_px > 0.0 && sigma_px <= 64.0) {
                    return Err(BrdfError::param(
                        "sigma_px",
                        format!("{sigma_px} must be in (0, 64]"),
                    ));
                }
                Ok((3.0 * sigma_px).ceil() as usize)
            }
            Filter::Box { radius_px } => {
                if !(1..=64).contains(&radius_px) {
                    return Err(BrdfError::param(
                        "radius_px",
                        format!("{radius_px} must be in 1..=64"),
                    ));
                }
                Ok(radius_px)
            }
        }
    }
}
