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

mod layers;
pub use layers::{
    ColourStop, Filter, Gradient, LayerKind, Layers, MAX_LAYER_SIZE, Parametrization,
};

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

/// A point of an upright picture of the plane (right, up: as a viewer sees the
/// highlight on the object) as plane coordinates (x, y) of [`SketchFrame`].
///
/// With the tangent t horizontal on the object (the renderer's frame: t = up × n) and
/// the mirror direction r_l towards the viewer, x = t × r_l points up on the screen and
/// y = r_l × x to the left, so (x, y) = (up, −right). This is a rotation (no mirror):
/// strokes keep their winding. The Studio draws the sketching plane through it and
/// images are imported through it, so the plane, the picture and the object agree.
pub fn image_to_plane([right, up]: [f64; 2]) -> [f64; 2] {
    [up, -right]
}

/// The inverse of [`image_to_plane`]: plane (x, y) as (right, up) = (−y, x).
pub fn plane_to_image([x, y]: [f64; 2]) -> [f64; 2] {
    [-y, x]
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
