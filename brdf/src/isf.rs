//! Stark's barycentric (r, s, t) parametrization and the Isotropic Shading Function
//! (SPEC §3), with the inverse map used to place a configuration at any (r, s), and
//! the robust division ψ_ε of SPEC §6.

use crate::geometry::{HalfDiff, Vec3};

/// Stark's coordinates of a configuration; r + s + t = 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stark {
    pub r: f64,
    pub s: f64,
    pub t: f64,
}

impl Stark {
    /// r = (n·h)² − (n·l)(n·v), s = 1 − (n·h)², t = (n·l)(n·v).
    pub fn from_directions(dir_in: Vec3, dir_out: Vec3) -> Stark {
        let h = (dir_in + dir_out).normalized();
        let nh2 = h.z * h.z;
        let t = dir_in.z * dir_out.z;
        Stark {
            r: nh2 - t,
            s: 1.0 - nh2,
            t,
        }
    }

    /// The same from half/difference angles, in closed form:
    /// s = sin²θ_h, r = sin²θ_d·(cos²θ_h + sin²θ_h·cos²φ_d), t = 1 − r − s.
    /// Exact zeros on the axes (θ_h = 0 gives s = 0, θ_d = 0 gives r = 0).
    pub fn from_half_diff(hd: HalfDiff) -> Stark {
        let (sh, ch) = hd.theta_h_rad.sin_cos();
        let sd = hd.theta_d_rad.sin();
        let cp = hd.phi_d_rad.cos();
        let s = sh * sh;
        let r = sd * sd * (ch * ch + sh * sh * cp * cp);
        Stark {
            r,
            s,
            t: 1.0 - r - s,
        }
    }

    /// One configuration (l, v) with these (r, s): θ_h = asin(√s), φ_d = π/2 and
    /// sin²θ_d = r/(1 − s), so that t = (1 − s)(1 − r/(1 − s)) = 1 − r − s. Both
    /// directions are above the horizon for every (r, s) of the triangle.
    pub fn configuration(r: f64, s: f64) -> (Vec3, Vec3) {
        let s = s.clamp(0.0, 1.0);
        let u = contract(r, s);
        HalfDiff {
            theta_h_rad: s.sqrt().asin(),
            theta_d_rad: u.sqrt().asin(),
            phi_d_rad: std::f64::consts::FRAC_PI_2,
        }
        .to_directions()
    }
}

/// The ISF σ = t·ρ = (n·l)(n·v)·ρ.
pub fn isf_of_brdf(rho: f64, t: f64) -> f64 {
    t * rho
}

/// The default contraction of [0, 1 − s] onto [0, 1]: u = r/(1 − s), clamped, and
/// u = 0 at s → 1 (there σ_s(1) = 0, so the limit is 0 whatever u is).
pub fn contract(r: f64, s: f64) -> f64 {
    let room = 1.0 - s;
    if room <= 1e-12 {
        0.0
    } else {
        (r / room).clamp(0.0, 1.0)
    }
}

/// ψ_ε(x) = 1/x for x ≥ ε, and (3(x/ε) − 2(x/ε)²)/ε for 0 ≤ x < ε: C¹ at ε, 0 at 0.
pub fn psi_epsilon(x: f64, epsilon: f64) -> f64 {
    if x >= epsilon {
        1.0 / x
    } else if x <= 0.0 {
        0.0
    } else {
        let y = x / epsilon;
        (3.0 * y - 2.0 * y * y) / epsilon
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn random_pair(rng: &mut SplitMix64) -> (Vec3, Vec3) {
        let l = Vec3::from_spherical(rng.uniform() * 1.5, rng.uniform() * std::f64::consts::TAU);
        let v = Vec3::from_spherical(rng.uniform() * 1.5, rng.uniform() * std::f64::consts::TAU);
        (l, v)
    }

    #[test]
    fn barycentric_and_reciprocal() {
        let mut rng = SplitMix64::new(1);
        for _ in 0..1000 {
            let (l, v) = random_pair(&mut rng);
            let a = Stark::from_directions(l, v);
            let b = Stark::from_directions(v, l);
            assert!((a.r + a.s + a.t - 1.0).abs() < 1e-12);
            assert!(a.r >= -1e-12 && a.s >= -1e-12 && a.t >= 0.0);
            assert!((a.r - b.r).abs() < 1e-12 && (a.s - b.s).abs() < 1e-12);
            let hd = Stark::from_half_diff(HalfDiff::from_directions(l, v));
            assert!(
                (hd.r - a.r).abs() < 1e-9 && (hd.s - a.s).abs() < 1e-9,
                "{a:?} {hd:?}"
            );
        }
    }

    #[test]
    fn configuration_round_trip() {
        let mut rng = SplitMix64::new(2);
        for _ in 0..1000 {
            let s = rng.uniform();
            let r = rng.uniform() * (1.0 - s);
            let (l, v) = Stark::configuration(r, s);
            assert!(l.z >= 0.0 && v.z >= 0.0);
            let back = Stark::from_directions(l, v);
            assert!(
                (back.r - r).abs() < 1e-9 && (back.s - s).abs() < 1e-9,
                "{r} {s} {back:?}"
            );
        }
    }

    #[test]
    fn axes_are_mirror_and_retro() {
        // s = 0: mirror configurations, r = sin²θ.
        let theta = 0.6f64;
        let l = Vec3::from_spherical(theta, 0.0);
        let v = Vec3::from_spherical(theta, std::f64::consts::PI);
        let st = Stark::from_directions(l, v);
        assert!(st.s.abs() < 1e-12 && (st.r - theta.sin().powi(2)).abs() < 1e-12);
        // r = 0: retro-reflection l = v, s = sin²θ.
        let st = Stark::from_directions(l, l);
        assert!(st.r.abs() < 1e-12 && (st.s - theta.sin().powi(2)).abs() < 1e-12);
    }

    #[test]
    fn psi_is_c1() {
        let eps = 0.05;
        let below = psi_epsilon(eps * (1.0 - 1e-9), eps);
        assert!((below - 1.0 / eps).abs() < 1e-6);
        let h = 1e-7;
        let slope_below = (psi_epsilon(eps - h, eps) - psi_epsilon(eps - 2.0 * h, eps)) / h;
        let slope_above = (psi_epsilon(eps + 2.0 * h, eps) - psi_epsilon(eps + h, eps)) / h;
        assert!((slope_below - slope_above).abs() / slope_above.abs() < 1e-3);
        assert_eq!(psi_epsilon(0.0, eps), 0.0);
        assert_eq!(psi_epsilon(0.5, eps), 2.0);
    }
}
