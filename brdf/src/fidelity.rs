//! Fidelity where users look (SPEC §10): the rendering error `Elog` of Löw et al. 2012
//! and the (r, s) floor of a measurement.
//!
//! `Elog` is the log-compressed, cosine-weighted RMS error over the raw valid samples
//! with θ_i, θ_o < 80°:
//!
//! ```text
//! Elog = sqrt( mean_c mean_k ( ln(1 + ρ̂_c cosθ_i) − ln(1 + ρ_c cosθ_i) )² )
//! ```
//!
//! The floor is the `Elog` of the best piecewise-constant function of (r, s) on a
//! G × G grid over (u, w) = (r/(1 − s), s^¼): no ISF can do better at that resolution.
//! The samples are gathered once per measurement ([`ElogSamples`]); the fitter scores
//! its candidates on a deterministic subsample of them, and reports use them all.

use rayon::prelude::*;

use crate::geometry::Vec3;
use crate::isf::{Stark, contract, psi_epsilon};
use crate::measurement::Measurement;
use crate::merl;
use crate::model::IsfModel;
use crate::rng::SplitMix64;

/// θ_i, θ_o must stay below this for a sample to count (SPEC §10).
pub const MAX_THETA_DEG: f64 = 80.0;
/// Cells per side of the floor's (u, w) grid.
pub const FLOOR_GRID: usize = 256;

/// The raw valid samples of a measurement below 80°, in Stark coordinates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ElogSamples {
    pub r: Vec<f64>,
    pub s: Vec<f64>,
    pub cos_in: Vec<f64>,
    pub cos_out: Vec<f64>,
    /// The directions themselves, for models that are not functions of (r, s); empty
    /// for samples estimated from clustered data.
    pub dir_in: Vec<Vec3>,
    pub dir_out: Vec<Vec3>,
    /// Measured ρ per channel in sr⁻¹; negative where the channel is unmeasured.
    pub rho: Vec<[f64; 3]>,
}

/// The rendering error of one model: per channel and overall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elog {
    pub channels: [f64; 3],
    pub overall: f64,
}

impl Elog {
    /// The overall error of per-channel errors: Elog² is the mean of the channels' Elog².
    pub fn from_channels(channels: [f64; 3]) -> Elog {
        Elog {
            channels,
            overall: (channels.iter().map(|e| e * e).sum::<f64>() / 3.0).sqrt(),
        }
    }
}

impl ElogSamples {
    /// Every valid sample of `m` with θ_i, θ_o < 80°.
    pub fn from_measurement(m: &Measurement) -> ElogSamples {
        let cos_max = MAX_THETA_DEG.to_radians().cos();
        // A kept sample with its Stark coordinates (r ≥ 0, s ∈ [0, 1]).
        let keep = |l: Vec3, v: Vec3, rgb: [f64; 3]| -> Option<(Vec3, Vec3, [f64; 3], f64, f64)> {
            (l.z > cos_max && v.z > cos_max && rgb.iter().any(|&x| x >= 0.0)).then(|| {
                let st = Stark::from_directions(l, v);
                let rgb = rgb.map(|x| if x.is_finite() { x } else { -1.0 });
                (l, v, rgb, st.r.max(0.0), st.s.clamp(0.0, 1.0))
            })
        };
        let mut all = ElogSamples::default();
        let push = |part: &mut ElogSamples, (l, v, rgb, r, s): (Vec3, Vec3, [f64; 3], f64, f64)| {
            part.r.push(r);
            part.s.push(s);
            part.cos_in.push(l.z);
            part.cos_out.push(v.z);
            part.dir_in.push(l);
            part.dir_out.push(v);
            part.rho.push(rgb);
        };
        match m {
            // A MERL grid is 1.46 M bins: one θ_h row (16,200 bins) per parallel task,
            // from tabulated sines and cosines, concatenated in order.
            Measurement::Merl(grid) => {
                let dirs = merl::BinDirections::new();
                let rows: Vec<ElogSamples> = (0..merl::THETA_H_RES)
                    .into_par_iter()
                    .map(|i| {
                        let mut part = ElogSamples::default();
                        let first = merl::index(i, 0, 0);
                        for idx in first..first + merl::THETA_D_RES * merl::PHI_D_RES {
                            let (_, j, k) = merl::unindex(idx);
                            let (l, v) = dirs.get(i, j, k);
                            let rgb = std::array::from_fn(|c| grid.value(c, idx).unwrap_or(-1.0));
                            if let Some(kept) = keep(l, v, rgb) {
                                push(&mut part, kept);
                            }
                        }
                        part
                    })
                    .collect();
                all.reserve(rows.iter().map(ElogSamples::len).sum());
                for row in rows {
                    all.append(row);
                }
            }
            Measurement::Samples(_) => {
                m.for_each_sample(|l, v, rgb| {
                    if let Some(kept) = keep(l, v, rgb) {
                        push(&mut all, kept);
                    }
                });
            }
        }
        all
    }

    fn reserve(&mut self, n: usize) {
        self.r.reserve(n);
        self.s.reserve(n);
        self.cos_in.reserve(n);
        self.cos_out.reserve(n);
        self.dir_in.reserve(n);
        self.dir_out.reserve(n);
        self.rho.reserve(n);
    }

    /// Appends `other`'s samples after these, in order.
    fn append(&mut self, other: ElogSamples) {
        self.r.extend(other.r);
        self.s.extend(other.s);
        self.cos_in.extend(other.cos_in);
        self.cos_out.extend(other.cos_out);
        self.dir_in.extend(other.dir_in);
        self.dir_out.extend(other.dir_out);
        self.rho.extend(other.rho);
    }

    /// At most about `max` of them, picked at random with a fixed `seed` (each sample
    /// is kept with probability max/total), so that the same data give the same set.
    pub fn subsample(m: &Measurement, max: usize, seed: u64) -> ElogSamples {
        let all = Self::from_measurement(m);
        all.subsample_of(max, seed)
    }

    /// At most about `max` of these samples, each kept with probability max/len by a
    /// generator seeded with `seed`.
    pub fn subsample_of(&self, max: usize, seed: u64) -> ElogSamples {
        if self.len() <= max {
            return self.clone();
        }
        let keep = max as f64 / self.len() as f64;
        let mut rng = SplitMix64::new(seed ^ 0x005E_C01A);
        let mut out = ElogSamples::default();
        for k in 0..self.len() {
            if rng.uniform() < keep {
                out.r.push(self.r[k]);
                out.s.push(self.s[k]);
                out.cos_in.push(self.cos_in[k]);
                out.cos_out.push(self.cos_out[k]);
                if let (Some(&l), Some(&v)) = (self.dir_in.get(k), self.dir_out.get(k)) {
                    out.dir_in.push(l);
                    out.dir_out.push(v);
                }
                out.rho.push(self.rho[k]);
            }
        }
        out
    }

    pub fn len(&self) -> usize {
        self.r.len()
    }

    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }

    /// `Elog` of a model given as ρ̂ per sample (`rho_hat(k)`, in sr⁻¹). A negative or
    /// non-finite ρ̂ counts as 0, as a renderer that clamps would show it.
    pub fn elog(&self, rho_hat: &(dyn Fn(usize) -> [f64; 3] + Sync)) -> Elog {
        // Fixed chunks summed in order: the same model always gets the same bits.
        const CHUNK: usize = 4096;
        let partial: Vec<([f64; 3], [u64; 3])> = (0..self.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|chunk| {
                let (mut sum, mut count) = ([0.0f64; 3], [0u64; 3]);
                for k in chunk * CHUNK..((chunk + 1) * CHUNK).min(self.len()) {
                    let predicted = rho_hat(k);
                    for c in 0..3 {
                        if let Some(d) = self.log_error(k, c, predicted[c]) {
                            sum[c] += d * d;
                            count[c] += 1;
                        }
                    }
                }
                (sum, count)
            })
            .collect();
        let mut sums = ([0.0f64; 3], [0u64; 3]);
        for (s, n) in &partial {
            for c in 0..3 {
                sums.0[c] += s[c];
                sums.1[c] += n[c];
            }
        }
        let mean_sq: [f64; 3] = std::array::from_fn(|c| sums.0[c] / sums.1[c].max(1) as f64);
        Elog::from_channels(mean_sq.map(f64::sqrt))
    }

    /// ln(1 + ρ̂ cosθ_i) − ln(1 + ρ cosθ_i) at sample `k`, channel `c`; `None` when
    /// the channel is unmeasured there.
    pub fn log_error(&self, k: usize, c: usize, rho_hat: f64) -> Option<f64> {
        let rho = self.rho[k][c];
        if rho < 0.0 {
            return None;
        }
        let predicted = if rho_hat.is_finite() {
            rho_hat.max(0.0)
        } else {
            0.0
        };
        let ci = self.cos_in[k];
        Some((predicted * ci).ln_1p() - (rho * ci).ln_1p())
    }

    /// `Elog` of an ISF model: ρ̂ = σ̂(r, s)·ψ_ε(cosθ_i cosθ_o) (eq. 3.1).
    pub fn elog_of_model(&self, model: &IsfModel) -> Elog {
        self.elog(&|k| {
            let psi = psi_epsilon(self.cos_in[k] * self.cos_out[k], model.epsilon);
            model.sigma(self.r[k], self.s[k]).map(|v| v * psi)
        })
    }

    /// `Elog` of any BRDF ρ̂(l, v), e.g. an analytic fit. Needs the directions
    /// (samples from a measurement); `None` for samples estimated from clusters.
    pub fn elog_of_brdf(&self, rho_hat: &(dyn Fn(Vec3, Vec3) -> [f64; 3] + Sync)) -> Option<Elog> {
        (self.dir_in.len() == self.len())
            .then(|| self.elog(&|k| rho_hat(self.dir_in[k], self.dir_out[k])))
    }

    /// The (r, s) floor: the `Elog` of the piecewise-constant ρ̂ whose value in each
    /// cell of the (u, w) = (r/(1 − s), s^¼) grid is expm1(mean ln(1 + ρ)) over the
    /// cell's valid samples.
    pub fn floor(&self) -> Elog {
        let g = FLOOR_GRID;
        let cell_of = |k: usize| -> usize {
            let u = contract(self.r[k], self.s[k]).clamp(0.0, 1.0);
            let w = self.s[k].clamp(0.0, 1.0).powf(0.25);
            let iu = ((u * g as f64) as usize).min(g - 1);
            let iw = ((w * g as f64) as usize).min(g - 1);
            iu * g + iw
        };
        let cells: Vec<usize> = (0..self.len()).into_par_iter().map(cell_of).collect();
        let mut sum = vec![[0.0f64; 3]; g * g];
        let mut count = vec![[0u32; 3]; g * g];
        for (k, &cell) in cells.iter().enumerate() {
            for c in 0..3 {
                let rho = self.rho[k][c];
                if rho >= 0.0 {
                    sum[cell][c] += rho.ln_1p();
                    count[cell][c] += 1;
                }
            }
        }
        let value: Vec<[f64; 3]> = sum
            .iter()
            .zip(&count)
            .map(|(s, n)| std::array::from_fn(|c| (s[c] / f64::from(n[c].max(1))).exp_m1()))
            .collect();
        self.elog(&|k| value[cells[k]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_samples() -> ElogSamples {
        ElogSamples {
            r: vec![0.1, 0.2],
            s: vec![0.0, 0.3],
            cos_in: vec![1.0, 0.5],
            cos_out: vec![0.9, 0.5],
            rho: vec![[1.0, 2.0, -1.0], [0.5, 0.0, 3.0]],
            ..ElogSamples::default()
        }
    }

    #[test]
    fn elog_by_hand() {
        let set = two_samples();
        // ρ̂ = 2ρ everywhere (ρ̂ of an unmeasured channel is ignored).
        let e = set.elog(&|k| set.rho[k].map(|v| 2.0 * v));
        // r: sample 0: ln(1 + 2) − ln(1 + 1) = ln 1.5; sample 1: ln(1 + 0.5) − ln(1 + 0.25) = ln 1.2.
        let r = ((1.5f64.ln().powi(2) + 1.2f64.ln().powi(2)) / 2.0).sqrt();
        // g: sample 0: ln 5 − ln 3; sample 1: 0.
        let g = ((5.0f64 / 3.0).ln().powi(2) / 2.0).sqrt();
        // b: only sample 1: ln(1 + 3) − ln(1 + 1.5).
        let b = (4.0f64 / 2.5).ln();
        assert!((e.channels[0] - r).abs() < 1e-12);
        assert!((e.channels[1] - g).abs() < 1e-12);
        assert!((e.channels[2] - b).abs() < 1e-12);
        let overall = ((r * r + g * g + b * b) / 3.0).sqrt();
        assert!((e.overall - overall).abs() < 1e-12);
    }

    #[test]
    fn negative_and_nan_predictions_count_as_zero() {
        let set = two_samples();
        let clamped = set.elog(&|_| [-5.0, f64::NAN, -1.0]);
        let zero = set.elog(&|_| [0.0; 3]);
        assert_eq!(clamped, zero);
        let exact = set.elog(&|k| set.rho[k]);
        assert_eq!(exact.overall, 0.0);
    }

    #[test]
    fn floor_of_a_function_of_r_s_is_near_zero() {
        // ρ depends on (r, s) only and is constant per cell up to the cell's size.
        let mut set = ElogSamples::default();
        let mut rng = SplitMix64::new(3);
        for _ in 0..20_000 {
            let (r, s) = (rng.uniform() * 0.5, rng.uniform() * 0.5);
            let ci = 0.2 + 0.8 * rng.uniform();
            set.r.push(r);
            set.s.push(s);
            set.cos_in.push(ci);
            set.cos_out.push(((1.0 - r - s) / ci).min(1.0));
            let rho = 0.3 + 0.1 * r;
            set.rho.push([rho, 2.0 * rho, -1.0]);
        }
        let floor = set.floor();
        assert!(floor.overall < 1e-3, "{floor:?}");
        // A constant that ignores r is worse than the floor.
        let constant = set.elog(&|_| [0.32, 0.64, 0.0]);
        assert!(constant.overall > floor.overall);
    }
}
