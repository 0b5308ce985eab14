//! Directions in the local shading frame (t = x, b = y, n = z, SPEC §1) and the
//! changes of variables between spherical angles, Rusinkiewicz's half/difference
//! angles and direction pairs.

use std::ops::{Add, Mul, Neg, Sub};

/// A 3-vector in the local shading frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Vec3 {
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Vec3 { x, y, z }
    }
    pub fn dot(self, o: Vec3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    pub fn cross(self, o: Vec3) -> Vec3 {
        Vec3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    pub fn length(self) -> f64 {
        self.dot(self).sqrt()
    }
    /// The unit vector along `self`; the zero vector stays zero.
    pub fn normalized(self) -> Vec3 {
        let len = self.length();
        if len > 0.0 { self * (1.0 / len) } else { self }
    }
    /// Unit direction from polar angle θ (from n) and azimuth φ (from t).
    pub fn from_spherical(theta_rad: f64, phi_rad: f64) -> Vec3 {
        let (st, ct) = theta_rad.sin_cos();
        let (sp, cp) = phi_rad.sin_cos();
        Vec3::new(st * cp, st * sp, ct)
    }
    /// (θ, φ) of a unit direction, φ in (−π, π]. θ = atan2(√(x² + y²), z) stays
    /// accurate near the pole, where acos(z) loses half the digits.
    pub fn to_spherical(self) -> (f64, f64) {
        (self.x.hypot(self.y).atan2(self.z), self.y.atan2(self.x))
    }
    /// Rotation about the bitangent y by `angle_rad`.
    pub fn rotate_y(self, angle_rad: f64) -> Vec3 {
        let (s, c) = angle_rad.sin_cos();
        Vec3::new(c * self.x + s * self.z, self.y, -s * self.x + c * self.z)
    }
    /// Rotation about the normal z by `angle_rad`.
    pub fn rotate_z(self, angle_rad: f64) -> Vec3 {
        let (s, c) = angle_rad.sin_cos();
        Vec3::new(c * self.x - s * self.y, s * self.x + c * self.y, self.z)
    }
}

impl Add for Vec3 {
    type Output = Vec3;
    fn add(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl Sub for Vec3 {
    type Output = Vec3;
    fn sub(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl Mul<f64> for Vec3 {
    type Output = Vec3;
    fn mul(self, k: f64) -> Vec3 {
        Vec3::new(self.x * k, self.y * k, self.z * k)
    }
}
impl Neg for Vec3 {
    type Output = Vec3;
    fn neg(self) -> Vec3 {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

/// Rusinkiewicz's half/difference angles of an isotropic configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfDiff {
    pub theta_h_rad: f64,
    pub theta_d_rad: f64,
    /// φ_d in (−π, π]; isotropic, reciprocal data fold it into [0, π).
    pub phi_d_rad: f64,
}

impl HalfDiff {
    /// The direction pair (l, v) of these angles with φ_h = 0 (SPEC §2):
    /// h = (sin θ_h, 0, cos θ_h), d = sph(θ_d, φ_d) in h's frame, l = R_y(θ_h)·d,
    /// v = 2(l·h)h − l.
    pub fn to_directions(self) -> (Vec3, Vec3) {
        let h = Vec3::from_spherical(self.theta_h_rad, 0.0);
        let d = Vec3::from_spherical(self.theta_d_rad, self.phi_d_rad);
        let dir_in = d.rotate_y(self.theta_h_rad);
        let dir_out = h * (2.0 * dir_in.dot(h)) - dir_in;
        (dir_in, dir_out)
    }

    /// Half/difference angles of (l, v): h = (l + v)/|l + v|, d = R_y(−θ_h)·R_z(−φ_h)·l.
    pub fn from_directions(dir_in: Vec3, dir_out: Vec3) -> HalfDiff {
        let h = (dir_in + dir_out).normalized();
        let (theta_h_rad, phi_h_rad) = h.to_spherical();
        let d = dir_in.rotate_z(-phi_h_rad).rotate_y(-theta_h_rad);
        let (theta_d_rad, phi_d_rad) = d.to_spherical();
        HalfDiff {
            theta_h_rad,
            theta_d_rad,
            phi_d_rad,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spherical_round_trip() {
        for &(t, p) in &[(0.3, 0.2), (1.2, -2.0), (0.01, 3.0), (1.5, 1.0)] {
            let (t2, p2) = Vec3::from_spherical(t, p).to_spherical();
            assert!((t - t2).abs() < 1e-12 && (p - p2).abs() < 1e-12);
        }
    }

    #[test]
    fn half_diff_round_trip() {
        for &(th, td, pd) in &[(0.2, 0.4, 0.5), (0.7, 0.1, 2.5), (0.05, 1.2, -1.0)] {
            let hd = HalfDiff {
                theta_h_rad: th,
                theta_d_rad: td,
                phi_d_rad: pd,
            };
            let (l, v) = hd.to_directions();
            assert!((l.length() - 1.0).abs() < 1e-12 && (v.length() - 1.0).abs() < 1e-12);
            let back = HalfDiff::from_directions(l, v);
            assert!((back.theta_h_rad - th).abs() < 1e-9, "{back:?}");
            assert!((back.theta_d_rad - td).abs() < 1e-9, "{back:?}");
            assert!((back.phi_d_rad - pd).abs() < 1e-9, "{back:?}");
        }
    }
}
