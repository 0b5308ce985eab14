//! The sketch-and-paint highlight model (SPEC §9, thesis ch. 2). An artist draws the shape
//! of a specular highlight and paints its colour on the *sketching plane*, the plane
//! perpendicular to the mirror direction of the light, for a few key light directions
//! (n, t, b). For any light the key configurations blend smoothly, and
//! highlight(l, v) = colour × intensity read at the view direction's place on the plane,
//! inside the shape; a coloured diffuse term is added so that it renders like a BRDF.
//!
//! Pieces: [`SketchFrame`] (the plane's frame from l), [`PolarSpline`] (the closed shape
//! R(θ), periodic cubic Hermite), [`Layers`] (the two multiplicative texture layers and
//! their polar or cartesian reading), [`LightingConfig`] (one key's shape and layers),
//! [`Highlight`] (the three keys, their blending, and evaluation), and the edit
//! operations, stroke fitting included (the only least-squares step of editing).

use std::f64::consts::{PI, TAU};

use crate::analytic::{Brdf, Rgb};
use crate::error::{BrdfError, Result};
use crate::geometry::Vec3;

/// The sketching plane of one light direction, in the local frame (n = z, t = x, b = y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SketchFrame {
    /// r_l = 2(n·l)n − l, the mirror direction: the plane's normal.
    pub mirror: Vec3,
    /// x = normalize(t × r_l) (b × r_l when t ∥ r_l).
    pub x: Vec3,
    /// y = r_l × x.
    pub y: Vec3,
}

/// Where a view direction falls on the sketching plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanePoint {
    /// ρ = |v − (v·r_l) r_l|, in [0, 1].
    pub rho: f64,
    /// θ = atan2(v·y, v·x), in (−π, π].
    pub theta_rad: f64,
}

impl SketchFrame {
    /// The frame of `dir_in_local` (a light above the horizon).
    pub fn new(dir_in_local: Vec3) -> SketchFrame {
        let l = dir_in_local;
        // r_l = 2(n·l)n − l with n = z.
        let mirror = Vec3::new(-l.x, -l.y, l.z);
        let t = Vec3::new(1.0, 0.0, 0.0);
        let mut x = t.cross(mirror);
        // t ∥ r_l only for a grazing light along ±t: the bitangent takes over there.
        if x.length() < 1e-9 {
            x = Vec3::new(0.0, 1.0, 0.0).cross(mirror);
        }
        let x = x.normalized();
        let y = mirror.cross(x);
        SketchFrame { mirror, x, y }
    }

    /// p = v − (v·r_l) r_l in polar coordinates; `None` behind the plane (v·r_l ≤ 0),
    /// where the highlight is 0.
    pub fn project(&self, dir_out_local: Vec3) -> Option<PlanePoint> {
        let v = dir_out_local;
        let along = v.dot(self.mirror);
        if along <= 0.0 {
            return None;
        }
        let (px, py) = (v.dot(self.x), v.dot(self.y));
        Some(PlanePoint {
            rho: (px * px + py * py).sqrt(),
            theta_rad: py.atan2(px),
        })
    }
}

/// One control point of a polar spline: its angle, its radius, and dR/dθ on each side
/// (equal for a smooth point, different at a corner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlPoint {
    pub theta_rad: f64,
    pub radius: f64,
    pub tangent_left: f64,
    pub tangent_right: f64,
}

/// The most control points a spline may have.
pub const MAX_POINTS: usize = 256;
/// The most points a stroke (fitted or painted) may have.
pub const MAX_STROKE_POINTS: usize = 8192;
/// The smallest radius R(θ) evaluates to (the distance field divides by it).
pub const MIN_RADIUS: f64 = 1e-4;

/// A closed, star-shaped polar spline R(θ) (Crespin et al. 1996): cubic Hermite between
/// neighbouring control points, periodic in θ.
#[derive(Debug, Clone, PartialEq)]
pub struct PolarSpline {
    /// Sorted by angle, every angle in [0, 2π), at least 3.
    points: Vec<ControlPoint>,
}

impl PolarSpline {
    /// Validates and sorts control points: 3 to [`MAX_POINTS`], finite, radii > 0,
    /// angles distinct modulo 2π.
    pub fn new(points: Vec<ControlPoint>) -> Result<PolarSpline> {
        if !(3..=MAX_POINTS).contains(&points.len()) {
            return Err(BrdfError::param(
                "curve",
                format!(
                    "{} control points; a curve has 3 to {MAX_POINTS}",
                    points.len()
                ),
            ));
        }
        let mut points = points;
        for (i, p) in points.iter_mut().enumerate() {
            let finite = [p.theta_rad, p.radius, p.tangent_left, p.tangent_right]
                .iter()
                .all(|v| v.is_finite());
            if !finite || p.radius <= 0.0 {
                return Err(BrdfError::param(
                    format!("curve[{i}]"),
                    format!("{p:?}: every value must be finite and the radius > 0"),
                ));
            }
            p.theta_rad = p.theta_rad.rem_euclid(TAU);
        }
        points.sort_by(|a, b| a.theta_rad.total_cmp(&b.theta_rad));
        for w in points.windows(2) {
            if w[1].theta_rad - w[0].theta_rad < 1e-9 {
                return Err(BrdfError::param(
                    "curve",
                    format!("two control points share the angle {} rad", w[0].theta_rad),
                ));
            }
        }
        Ok(PolarSpline { points })
    }

    pub fn points(&self) -> &[ControlPoint] {
        &self.points
    }

    /// The segment holding θ: (i, j, h, s) with θ between points i and j = i + 1 (mod n),
    /// h the angular length of the segment and s ∈ [0, 1) the position in it.
    fn segment(&self, theta_rad: f64) -> (usize, usize, f64, f64) {
        let n = self.points.len();
        let t = theta_rad.rem_euclid(TAU);
        let after = self.points.partition_point(|p| p.theta_rad <= t);
        let i = (after + n - 1) % n;
        let j = (i + 1) % n;
        let h = (self.points[j].theta_rad - self.points[i].theta_rad).rem_euclid(TAU);
        let h = if h <= 0.0 { TAU } else { h };
        let s = ((t - self.points[i].theta_rad).rem_euclid(TAU) / h).clamp(0.0, 1.0);
        (i, j, h, s)
    }

    /// The Hermite weights of (R_i, m_i⁺, R_j, m_j⁻) at θ: R(θ) = Σ weight·value.
    fn weights(&self, theta_rad: f64) -> (usize, usize, [f64; 4]) {
        let (i, j, h, s) = self.segment(theta_rad);
        let (s2, s3) = (s * s, s * s * s);
        // h00 = 2s³ − 3s² + 1, h10 = s³ − 2s² + s, h01 = −2s³ + 3s², h11 = s³ − s²;
        // tangents are dR/dθ, so h10 and h11 carry the segment's length h.
        (
            i,
            j,
            [
                2.0 * s3 - 3.0 * s2 + 1.0,
                h * (s3 - 2.0 * s2 + s),
                -2.0 * s3 + 3.0 * s2,
                h * (s3 - s2),
            ],
        )
    }

    /// R(θ), never below [`MIN_RADIUS`].
    pub fn radius(&self, theta_rad: f64) -> f64 {
        let (i, j, w) = self.weights(theta_rad);
        let (a, b) = (&self.points[i], &self.points[j]);
        let r = w[0] * a.radius + w[1] * a.tangent_right + w[2] * b.radius + w[3] * b.tangent_left;
        r.max(MIN_RADIUS)
    }

    /// The homothety R → k·R (glossiness: k < 1 is sharper).
    pub fn scaled(&self, k: f64) -> Result<PolarSpline> {
        if !(k.is_finite() && k > 0.0) {
            return Err(BrdfError::param("scale", format!("{k} must be > 0")));
        }
        PolarSpline::new(
            self.points
                .iter()
                .map(|p| ControlPoint {
                    radius: p.radius * k,
                    tangent_left: p.tangent_left * k,
                    tangent_right: p.tangent_right * k,
                    ..*p
                })
                .collect(),
        )
    }

    /// A spline through `f` at `n` angles (the `corners` among them), with one-sided
    /// derivatives as tangents, so corners stay sharp.
    pub fn from_fn(n: usize, corners: &[f64], f: impl Fn(f64) -> f64) -> Result<PolarSpline> {
        let n = n.clamp(3, MAX_POINTS);
        let mut angles: Vec<f64> = (0..n).map(|i| TAU * i as f64 / n as f64).collect();
        // Each corner replaces the nearest regular angle.
        for &c in corners {
            let c = c.rem_euclid(TAU);
            let nearest = (0..n)
                .min_by(|&a, &b| angle_gap(angles[a], c).total_cmp(&angle_gap(angles[b], c)))
                .unwrap_or(0);
            angles[nearest] = c;
        }
        let eps = 1e-6;
        let points = angles
            .iter()
            .map(|&a| ControlPoint {
                theta_rad: a,
                radius: f(a),
                tangent_left: (f(a) - f(a - eps)) / eps,
                tangent_right: (f(a + eps) - f(a)) / eps,
            })
            .collect();
        PolarSpline::new(points)
    }

    /// A circle of radius `r`.
    pub fn circle(r: f64, n: usize) -> Result<PolarSpline> {
        PolarSpline::from_fn(n, &[], |_| r)
    }

    /// An ellipse with semi-axes `a` (along x) and `b` (along y).
    pub fn ellipse(a: f64, b: f64, n: usize) -> Result<PolarSpline> {
        PolarSpline::from_fn(n, &[], |t| {
            a * b / ((b * t.cos()).powi(2) + (a * t.sin()).powi(2)).sqrt()
        })
    }

    /// `petals` petals: R = r_min + (r_max − r_min)·(1 + cos(kθ))/2.
    pub fn petals(petals: u32, r_min: f64, r_max: f64, n: usize) -> Result<PolarSpline> {
        let k = f64::from(petals.max(1));
        PolarSpline::from_fn(n, &[], |t| {
            r_min + (r_max - r_min) * 0.5 * (1.0 + (k * t).cos())
        })
    }

    /// A star with `spikes` points: straight edges between the outer and inner radii.
    pub fn star(spikes: u32, inner: f64, outer: f64, n: usize) -> Result<PolarSpline> {
        let k = spikes.max(2) as usize;
        let sector = TAU / k as f64;
        let corners: Vec<f64> = (0..2 * k).map(|i| i as f64 * sector / 2.0).collect();
        // Between an outer tip at angle 0 and an inner corner at sector/2: the straight
        // segment between the two points, in polar form.
        let tip = [outer, 0.0];
        let notch = [inner * (sector / 2.0).cos(), inner * (sector / 2.0).sin()];
        let edge = move |t: f64| {
            let local = t.rem_euclid(sector);
            let local = if local > sector / 2.0 {
                sector - local
            } else {
                local
            };
            ray_segment(local, tip, notch)
        };
        PolarSpline::from_fn(n.max(2 * k), &corners, edge)
    }

    /// A `width` × `height` rectangle centred on the plane's origin.
    pub fn rectangle(width: f64, height: f64, n: usize) -> Result<PolarSpline> {
        let (hw, hh) = (width / 2.0, height / 2.0);
        let c = hh.atan2(hw);
        PolarSpline::from_fn(n, &[c, PI - c, PI + c, TAU - c], move |t| {
            let (x, y) = (t.cos().abs().max(1e-12), t.sin().abs().max(1e-12));
            (hw / x).min(hh / y)
        })
    }

    /// Least-squares fit of a stroke (points on the sketching plane, in the plane's x, y)
    /// to the spline: the control points inside `arc` (angles from, to, counter-clockwise;
    /// `None`: the whole curve) get new radii and tangents (one tangent each: the fitted
    /// part is smooth); the others, and so the curve's continuity at the arc's ends, stay.
    /// Stroke points outside the arc are ignored.
    pub fn fit_stroke(&self, stroke: &[[f64; 2]], arc: Option<(f64, f64)>) -> Result<PolarSpline> {
        if stroke.len() > MAX_STROKE_POINTS {
            return Err(BrdfError::param(
                "stroke",
                format!(
                    "{} points; a stroke has at most {MAX_STROKE_POINTS}",
                    stroke.len()
                ),
            ));
        }
        let inside = |theta: f64| match arc {
            None => true,
            Some((from, to)) => {
                let span = (to - from).rem_euclid(TAU);
                (theta - from).rem_euclid(TAU) <= span
            }
        };
        let samples: Vec<(f64, f64)> = stroke
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| (p[1].atan2(p[0]), (p[0] * p[0] + p[1] * p[1]).sqrt()))
            .filter(|(t, r)| *r > 0.0 && inside(*t))
            .collect();
        let free: Vec<usize> = (0..self.points.len())
            .filter(|&i| inside(self.points[i].theta_rad))
            .collect();
        if free.is_empty() {
            return Err(BrdfError::param(
                "arc",
                "the selected arc holds no control point",
            ));
        }
        if samples.len() < 2 {
            return Err(BrdfError::param(
                "stroke",
                format!(
                    "{} usable stroke points in the selected arc; need at least 2",
                    samples.len()
                ),
            ));
        }
        // Unknowns: (R_i, m_i) per free point; R(θ) is linear in them. A small ridge
        // toward the current values keeps points without nearby stroke data in place.
        let column = |i: usize| free.iter().position(|&f| f == i);
        let n_unknowns = 2 * free.len();
        let lambda = 1e-3;
        let rows = samples.len() + n_unknowns;
        let mut a = nalgebra::DMatrix::<f64>::zeros(rows, n_unknowns);
        let mut b = nalgebra::DVector::<f64>::zeros(rows);
        for (row, &(theta, rho)) in samples.iter().enumerate() {
            let (i, j, w) = self.weights(theta);
            let mut rhs = rho;
            // Known terms move to the right-hand side.
            for (k, idx, is_radius, right_side) in [
                (0, i, true, true),
                (1, i, false, true),
                (2, j, true, false),
                (3, j, false, false),
            ] {
                match column(idx) {
                    Some(col) => a[(row, 2 * col + usize::from(!is_radius))] += w[k],
                    None => {
                        let p = &self.points[idx];
                        let value = if is_radius {
                            p.radius
                        } else if right_side {
                            p.tangent_right
                        } else {
                            p.tangent_left
                        };
                        rhs -= w[k] * value;
                    }
                }
            }
            b[row] = rhs;
        }
        for (col, &i) in free.iter().enumerate() {
            let p = &self.points[i];
            let row = samples.len() + 2 * col;
            a[(row, 2 * col)] = lambda;
            b[row] = lambda * p.radius;
            a[(row + 1, 2 * col + 1)] = lambda;
            b[row + 1] = lambda * 0.5 * (p.tangent_left + p.tangent_right);
        }
        let x = a
            .svd(true, true)
            .solve(&b, 1e-12)
            .map_err(|e| BrdfError::param("stroke", format!("least squares failed: {e}")))?;
        let mut points = self.points.clone();
        for (col, &i) in free.iter().enumerate() {
            let m = x[2 * col + 1];
            points[i] = ControlPoint {
                radius: x[2 * col].max(MIN_RADIUS),
                tangent_left: m,
                tangent_right: m,
                ..points[i]
            };
        }
        PolarSpline::new(points)
    }
}

/// |a − b| on the circle.
fn angle_gap(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

/// Where the ray at angle `t` from the origin meets the line through `p` and `q`.
fn ray_segment(t: f64, p: [f64; 2], q: [f64; 2]) -> f64 {
    let (dx, dy) = (t.cos(), t.sin());
    let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
    // Solve s·(dx, dy) = p + u·(e): s = (p × e)/(d × e).
    let denom = dx * ey - dy * ex;
    if denom.abs() < 1e-12 {
        return (p[0] * p[0] + p[1] * p[1]).sqrt();
    }
    ((p[0] * ey - p[1] * ex) / denom).abs()
}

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
        let kernel: Vec<f32> = match filter {
            Filter::Gaussian { sigma_px } => {
                if !(sigma_px.is_finite() && sigma_px > 0.0 && sigma_px <= 64.0) {
                    return Err(BrdfError::param(
                        "sigma_px",
                        format!("{sigma_px} must be in (0, 64]"),
                    ));
                }
                let r = (3.0 * sigma_px).ceil() as i64;
                (-r..=r)
                    .map(|k| (-(k * k) as f64 / (2.0 * sigma_px * sigma_px)).exp() as f32)
                    .collect()
            }
            Filter::Box { radius_px } => {
                if !(1..=64).contains(&radius_px) {
                    return Err(BrdfError::param(
                        "radius_px",
                        format!("{radius_px} must be in 1..=64"),
                    ));
                }
                vec![1.0; 2 * radius_px + 1]
            }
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
                let x = ((i as f64 + 0.5) / self.size as f64 * width as f64 - 0.5)
                    .clamp(0.0, (width - 1) as f64);
                let y = ((j as f64 + 0.5) / self.size as f64 * height as f64 - 0.5)
                    .clamp(0.0, (height - 1) as f64);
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

/// The key light directions, in the local frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Key {
    /// The normal, (0, 0, 1).
    N,
    /// The tangent, (1, 0, 0).
    T,
    /// The bitangent, (0, 1, 0).
    B,
}

impl Key {
    pub const ALL: [Key; 3] = [Key::N, Key::T, Key::B];

    pub fn name(self) -> &'static str {
        match self {
            Key::N => "n",
            Key::T => "t",
            Key::B => "b",
        }
    }

    pub fn parse(name: &str) -> Result<Key> {
        match name {
            "n" => Ok(Key::N),
            "t" => Ok(Key::T),
            "b" => Ok(Key::B),
            other => Err(BrdfError::param(
                "key",
                format!("{other:?}: expected n, t or b"),
            )),
        }
    }

    pub fn index(self) -> usize {
        match self {
            Key::N => 0,
            Key::T => 1,
            Key::B => 2,
        }
    }

    /// The key's light direction.
    pub fn dir_local(self) -> Vec3 {
        match self {
            Key::N => Vec3::new(0.0, 0.0, 1.0),
            Key::T => Vec3::new(1.0, 0.0, 0.0),
            Key::B => Vec3::new(0.0, 1.0, 0.0),
        }
    }

    /// The blending weights of (n, t, b) for a light `dir_in_local`: the squared
    /// direction cosines (l_z², l_x², l_y²). They sum to 1 for a unit l, equal 1 at
    /// their own key and 0 at the others, and are smooth over the whole hemisphere:
    /// spherical barycentric weights of the octant triangle (n, t, b), folded by the
    /// symmetry l_x → −l_x, l_y → −l_y.
    pub fn weights(dir_in_local: Vec3) -> [f64; 3] {
        let l = dir_in_local.normalized();
        [l.z * l.z, l.x * l.x, l.y * l.y]
    }
}

/// One key's lighting configuration: a shape and its layers.
#[derive(Debug, Clone, PartialEq)]
pub struct LightingConfig {
    pub curve: PolarSpline,
    pub layers: Layers,
}

/// A highlight asset: a configuration per key (n, t, b), the diffuse albedo and the
/// highlight's peak BRDF value.
#[derive(Debug, Clone, PartialEq)]
pub struct Highlight {
    /// In [`Key::ALL`] order: n, t, b.
    pub keys: [LightingConfig; 3],
    /// ρ_d = kd/π.
    pub kd: Rgb,
    /// ρ_s = scale × colour × intensity, sr⁻¹.
    pub specular_scale: f64,
}

impl Highlight {
    /// One configuration replicated to every key (the default).
    pub fn replicated(config: LightingConfig, kd: Rgb, specular_scale: f64) -> Highlight {
        Highlight {
            keys: [config.clone(), config.clone(), config],
            kd,
            specular_scale,
        }
    }

    pub fn key(&self, key: Key) -> &LightingConfig {
        &self.keys[key.index()]
    }

    pub fn key_mut(&mut self, key: Key) -> &mut LightingConfig {
        &mut self.keys[key.index()]
    }

    /// The blended shape for a light: R_l(θ) = Σ_k w_k(l)·R_k(θ). The Hermite form is
    /// linear in radii and tangents, so for keys with the same control angles this is
    /// exactly the interpolation of the curve parameters.
    pub fn radius(&self, dir_in_local: Vec3, theta_rad: f64) -> f64 {
        let w = Key::weights(dir_in_local);
        (0..3)
            .filter(|&k| w[k] > 0.0)
            .map(|k| w[k] * self.keys[k].curve.radius(theta_rad))
            .sum::<f64>()
            .max(MIN_RADIUS)
    }

    /// colour × intensity of the highlight (before `specular_scale`), 0 outside the shape
    /// or behind the sketching plane: the keys' layers read at (d, θ) of the blended
    /// shape and blended with the same weights.
    pub fn highlight(&self, dir_in_local: Vec3, dir_out_local: Vec3) -> Rgb {
        if dir_in_local.z <= 0.0 || dir_out_local.z <= 0.0 {
            return [0.0; 3];
        }
        let frame = SketchFrame::new(dir_in_local);
        let Some(p) = frame.project(dir_out_local) else {
            return [0.0; 3];
        };
        let d = p.rho / self.radius(dir_in_local, p.theta_rad);
        if d >= 1.0 {
            return [0.0; 3];
        }
        let w = Key::weights(dir_in_local);
        let mut out = [0.0; 3];
        for k in 0..3 {
            if w[k] > 0.0 {
                let c = self.keys[k].layers.sample(d, p.theta_rad);
                (0..3).for_each(|ch| out[ch] += w[k] * c[ch]);
            }
        }
        out
    }

    /// Which key dominates for a light (the largest weight).
    pub fn dominant_key(dir_in_local: Vec3) -> Key {
        let w = Key::weights(dir_in_local);
        let k = (0..3).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap_or(0);
        Key::ALL[k]
    }

    /// Checks every key.
    pub fn validate(&self) -> Result<()> {
        for (k, c) in self.keys.iter().enumerate() {
            c.layers
                .validate()
                .map_err(|e| BrdfError::param(format!("keys[{k}]"), e.to_string()))?;
        }
        if !(self.specular_scale.is_finite() && self.specular_scale >= 0.0) {
            return Err(BrdfError::param(
                "specular_scale",
                format!("{} must be >= 0", self.specular_scale),
            ));
        }
        if self.kd.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(BrdfError::param(
                "diffuse",
                format!("{:?} must be finite and >= 0", self.kd),
            ));
        }
        Ok(())
    }
}

impl Brdf for Highlight {
    /// ρ(l, v) = kd/π + specular_scale × highlight(l, v). An artist's model: it is not
    /// reciprocal, by design (the shape follows the light).
    fn eval(&self, dir_in: Vec3, dir_out: Vec3) -> Rgb {
        if dir_in.z <= 0.0 || dir_out.z <= 0.0 {
            return [0.0; 3];
        }
        let h = self.highlight(dir_in, dir_out);
        std::array::from_fn(|c| self.kd[c] / PI + self.specular_scale * h[c])
    }
}
