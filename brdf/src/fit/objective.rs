//! The render objective of the fit (SPEC §10): DCA weights that linearise `Elog`, the
//! choice of degree splits by `Elog` on raw samples instead of by L∞, and the
//! representative clusters a surface is fitted on.
//!
//! `Elog` compares ln(1 + ρ cosθ_i) = ln(1 + σ/cosθ_o). To first order an error Δσ of
//! the ISF costs Δσ/(cosθ_o + σ), so the DCA weight of a cluster is w = cosθ_o + σ with
//! cosθ_o ≈ √t (exact on both boundary axes, where l and v are mirror images), and
//! cosθ_o held at cos 80° or more, since grazing samples do not count in `Elog`. The
//! weighted DCA then minimises a relative error near the peak and an absolute one in
//! the dark tail, which is what a log-compressed image shows.

use rayon::prelude::*;

use crate::cluster::{ChannelData, IsfData};
use crate::fidelity::{ElogSamples, MAX_THETA_DEG};
use crate::isf::{contract, psi_epsilon};
use crate::model::Rational1;

/// Weights below this (in units of the data's maximum) are raised to it, so that
/// noise near zero cannot dominate (τ of SPEC §10).
const WEIGHT_FLOOR: f64 = 1e-3;
/// Representative clusters per side of the (u, s^¼) grid a large surface fit uses.
const SURFACE_GRID: usize = 40;
/// The brightest clusters always kept in a surface fit (the highlight).
const SURFACE_PEAK: usize = 256;
/// Clusters above which a surface is fitted on representatives.
pub(crate) const SURFACE_FULL_MAX: usize = 4000;

/// w_k = max(√t_k, cos 80°) + σ_k, in units of `scale` (the normalisation of σ),
/// at least [`WEIGHT_FLOOR`].
pub(crate) fn render_weight(t: f64, sigma: f64, scale: f64) -> f64 {
    let cos_min = MAX_THETA_DEG.to_radians().cos();
    let w = (t.max(0.0).sqrt().max(cos_min) + sigma.max(0.0)) / scale;
    w.max(WEIGHT_FLOOR)
}

/// Samples approximated from clustered data when no measurement is at hand:
/// cosθ_i = cosθ_o = √t and ρ = σ/t, each channel's own samples, beyond 80° dropped.
pub(crate) fn samples_of_data(data: &IsfData) -> ElogSamples {
    let cos_min = MAX_THETA_DEG.to_radians().cos();
    let mut out = ElogSamples::default();
    for (c, ch) in data.channels.iter().enumerate() {
        for k in 0..ch.raw.sigma.len() {
            let (r, s) = if data.exact_grid {
                let cl = &ch.clusters[ch.raw.cluster[k] as usize];
                (cl.r, cl.s)
            } else {
                (ch.raw.r[k], ch.raw.s[k])
            };
            let t = 1.0 - r - s;
            let cos = t.max(0.0).sqrt();
            if cos <= cos_min {
                continue;
            }
            let mut rho = [-1.0; 3];
            rho[c] = ch.raw.sigma[k].max(0.0) / t;
            out.r.push(r);
            out.s.push(s);
            out.cos_in.push(cos);
            out.cos_out.push(cos);
            out.rho.push(rho);
        }
    }
    out
}

/// One channel's samples, ready to score candidate σ̂ against: per sample the factor
/// ψ_ε(t)·cosθ_i that turns σ̂ into ρ̂ cosθ_i, and the target ln(1 + ρ cosθ_i).
/// A scorer may hold a Lambertian base ρ_d·t that is added to every candidate (the
/// curves form's base, fitted apart from the lobe).
#[derive(Debug, Clone)]
pub(crate) struct ChannelScorer {
    pub r: Vec<f64>,
    pub s: Vec<f64>,
    /// r/(1 − s), the r-curve's argument.
    pub u: Vec<f64>,
    /// t = 1 − r − s.
    t: Vec<f64>,
    factor: Vec<f64>,
    target: Vec<f64>,
    /// ρ_d of the base added to every σ̂, in sr⁻¹.
    diffuse_per_sr: f64,
}

impl ChannelScorer {
    pub fn new(samples: &ElogSamples, channel: usize, epsilon: f64) -> ChannelScorer {
        let mut out = ChannelScorer {
            r: Vec::new(),
            s: Vec::new(),
            u: Vec::new(),
            t: Vec::new(),
            factor: Vec::new(),
            target: Vec::new(),
            diffuse_per_sr: 0.0,
        };
        for k in 0..samples.len() {
            let rho = samples.rho[k][channel];
            if rho < 0.0 {
                continue;
            }
            let (ci, co) = (samples.cos_in[k], samples.cos_out[k]);
            out.r.push(samples.r[k]);
            out.s.push(samples.s[k]);
            out.u.push(contract(samples.r[k], samples.s[k]));
            out.t.push((1.0 - samples.r[k] - samples.s[k]).max(0.0));
            out.factor.push(psi_epsilon(ci * co, epsilon) * ci);
            out.target.push((rho * ci).ln_1p());
        }
        out
    }

    pub fn len(&self) -> usize {
        self.r.len()
    }

    /// The same samples with a Lambertian base ρ_d·t under every candidate.
    pub fn with_diffuse(&self, diffuse_per_sr: f64) -> ChannelScorer {
        ChannelScorer {
            diffuse_per_sr,
            ..self.clone()
        }
    }

    /// Every `step`-th sample (the selection samples are a random subsample already,
    /// so this is one too), over the same base.
    pub fn every(&self, step: usize) -> ChannelScorer {
        self.every_from(0, step)
    }

    /// Every `step`-th sample from sample `start` on: `every_from(0, 2)` and
    /// `every_from(1, 2)` split the samples into two disjoint halves.
    pub fn every_from(&self, start: usize, step: usize) -> ChannelScorer {
        let pick = |v: &[f64]| {
            v.iter()
                .skip(start)
                .step_by(step.max(1))
                .copied()
                .collect::<Vec<f64>>()
        };
        ChannelScorer {
            r: pick(&self.r),
            s: pick(&self.s),
            u: pick(&self.u),
            t: pick(&self.t),
            factor: pick(&self.factor),
            target: pick(&self.target),
            diffuse_per_sr: self.diffuse_per_sr,
        }
    }

    /// ρ_d of the base this scorer adds, in sr⁻¹.
    pub fn diffuse_per_sr(&self) -> f64 {
        self.diffuse_per_sr
    }

    /// The base's σ at sample `k`: ρ_d·t_k.
    pub fn base_at(&self, k: usize) -> f64 {
        self.diffuse_per_sr * self.t[k]
    }

    /// t = 1 − r − s at sample `k`.
    pub fn t_at(&self, k: usize) -> f64 {
        self.t[k]
    }

    /// ψ_ε(t)·cosθ_i at sample `k`: σ̂ times this is ρ̂ cosθ_i.
    pub fn factor_at(&self, k: usize) -> f64 {
        self.factor[k]
    }

    /// ln(1 + ρ cosθ_i) at sample `k`.
    pub fn target_at(&self, k: usize) -> f64 {
        self.target[k]
    }

    /// mean_k (ln(1 + σ̂_k ψ cosθ_i) − ln(1 + ρ_k cosθ_i))² for σ̂_k = `sigma_hat(k)`
    /// over this scorer's base.
    pub fn mean_sq(&self, sigma_hat: &(dyn Fn(usize) -> f64 + Sync)) -> f64 {
        self.mean_sq_over(sigma_hat, self.diffuse_per_sr)
    }

    /// The same over the base ρ_d = `diffuse_per_sr` instead of this scorer's.
    pub fn mean_sq_over(
        &self,
        sigma_hat: &(dyn Fn(usize) -> f64 + Sync),
        diffuse_per_sr: f64,
    ) -> f64 {
        if self.target.is_empty() {
            return 0.0;
        }
        // Fixed chunks summed in order: the same input gives the same bits (the
        // selection compares these sums), whatever the threads did.
        let partial: Vec<f64> = chunks(self.len())
            .into_par_iter()
            .map(|range| {
                range
                    .map(|k| {
                        let v = sigma_hat(k) + diffuse_per_sr * self.t[k];
                        let v = if v.is_finite() { v.max(0.0) } else { 0.0 };
                        let d = (v * self.factor[k]).ln_1p() - self.target[k];
                        d * d
                    })
                    .sum::<f64>()
            })
            .collect();
        partial.iter().sum::<f64>() / self.len() as f64
    }

    /// The mean square of the curves form's lobe σ_s(s)·σ_r(u)/σ(0, 0) over the base
    /// ρ_d = `diffuse_per_sr`.
    pub fn mean_sq_curves(
        &self,
        r_curve: &Rational1,
        s_curve: &Rational1,
        sigma00: f64,
        diffuse_per_sr: f64,
    ) -> f64 {
        self.mean_sq_over(
            &|k| s_curve.eval(self.s[k]) * r_curve.eval(self.u[k]) / sigma00,
            diffuse_per_sr,
        )
    }

    /// The same for a separable σ̂_k = a_k·b_k·scale, without parallel overhead (the
    /// caller runs many pairs in parallel).
    pub fn mean_sq_product(&self, a: &[f64], b: &[f64], scale: f64) -> f64 {
        if self.target.is_empty() {
            return 0.0;
        }
        let mut sum = 0.0;
        for k in 0..self.len() {
            let v = a[k] * b[k] * scale + self.base_at(k);
            let v = if v.is_finite() { v.max(0.0) } else { 0.0 };
            let d = (v * self.factor[k]).ln_1p() - self.target[k];
            sum += d * d;
        }
        sum / self.len() as f64
    }
}

/// Clusters whose t = (n·l)(n·v) is below this do not estimate the base (grazing
/// samples are the least reliable, and `Elog` leaves them out).
const DIFFUSE_MIN_T: f64 = 0.1;
/// The quantile of ρ = σ/t that estimates the base: a lower envelope, above the noise.
const DIFFUSE_QUANTILE: f64 = 0.05;
/// Bases below this ρ_d (sr⁻¹) are not tried.
const DIFFUSE_MIN_PER_SR: f64 = 1e-4;
/// The base never takes more than this share of σ(0, 0), so the lobe keeps a σ(0, 0)
/// of its own to divide by.
const DIFFUSE_MAX_SHARE: f64 = 0.8;

/// A first estimate of a channel's Lambertian base ρ_d (sr⁻¹): every material's ρ lies
/// above its diffuse part, and a lobe falls off away from its peak, so a low quantile of
/// ρ = σ/t over the well-lit clusters is close to ρ_d. The refinement on raw samples
/// moves it from there; 0 when the channel has no such clusters.
pub(crate) fn diffuse_estimate(ch: &ChannelData) -> f64 {
    let mut rho: Vec<f64> = ch
        .clusters
        .iter()
        .filter_map(|cl| {
            let t = 1.0 - cl.r - cl.s;
            (t >= DIFFUSE_MIN_T && cl.sigma.is_finite()).then(|| (cl.sigma / t).max(0.0))
        })
        .collect();
    if rho.len() < 16 {
        return 0.0;
    }
    // The quantile's order statistic, without sorting the other half-million.
    let at = ((rho.len() - 1) as f64 * DIFFUSE_QUANTILE) as usize;
    let (_, &mut low, _) = rho.select_nth_unstable_by(at, f64::total_cmp);
    // σ(0, 0) as the curves form takes it, with no base.
    let origin = super::candidates::lobe_sigma00(ch, 0.0).unwrap_or(0.0);
    let kd = low.min(DIFFUSE_MAX_SHARE * origin);
    // A base this faint moves ln(1 + ρ cosθ) by less than 1e-4: it cannot show.
    if kd >= DIFFUSE_MIN_PER_SR { kd } else { 0.0 }
}

/// Index ranges of fixed size covering 0..len, for reductions that must not depend on
/// how rayon splits the work (floating-point sums are summed chunk by chunk, in order).
pub(crate) fn chunks(len: usize) -> Vec<std::ops::Range<usize>> {
    const CHUNK: usize = 4096;
    (0..len.div_ceil(CHUNK))
        .map(|c| c * CHUNK..((c + 1) * CHUNK).min(len))
        .collect()
}

/// Chooses an (r-curve, s-curve) pair by coordinate descent on `Elog`: from the pair
/// `start`, the best r-curve for the current s-curve, then the best s-curve for that
/// r-curve, until neither changes. `r_values[i][k]` and `s_values[j][k]` are the
/// candidates' values at the scorer's samples. Returns the pair and its mean square.
pub(crate) fn descend_pair(
    scorer: &ChannelScorer,
    r_values: &[Vec<f64>],
    s_values: &[Vec<f64>],
    inv_sigma00: f64,
    start: (usize, usize),
) -> ((usize, usize), f64) {
    let (mut i, mut j) = start;
    let mut best = scorer.mean_sq_product(&r_values[i], &s_values[j], inv_sigma00);
    for _ in 0..6 {
        let pick = |scores: Vec<f64>, current: usize, best: f64| -> (usize, f64) {
            scores
                .into_iter()
                .enumerate()
                .fold(
                    (current, best),
                    |acc, (k, v)| if v < acc.1 { (k, v) } else { acc },
                )
        };
        let r_scores: Vec<f64> = r_values
            .par_iter()
            .map(|rv| scorer.mean_sq_product(rv, &s_values[j], inv_sigma00))
            .collect();
        let (ni, nb) = pick(r_scores, i, best);
        let s_scores: Vec<f64> = s_values
            .par_iter()
            .map(|sv| scorer.mean_sq_product(&r_values[ni], sv, inv_sigma00))
            .collect();
        let (nj, nb) = pick(s_scores, j, nb);
        let moved = (ni, nj) != (i, j);
        (i, j, best) = (ni, nj, nb);
        if !moved {
            break;
        }
    }
    ((i, j), best)
}

/// The clusters a large surface is fitted on: in each cell of a
/// [`SURFACE_GRID`]² grid over (u, s^¼) the member of median σ, the
/// [`SURFACE_PEAK`] brightest clusters, and both boundary axes. Errors are still
/// measured on every cluster.
pub(crate) fn representative_clusters(ch: &ChannelData) -> Vec<usize> {
    let n = ch.clusters.len();
    if n <= SURFACE_FULL_MAX {
        return (0..n).collect();
    }
    let g = SURFACE_GRID;
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); g * g];
    for (k, cl) in ch.clusters.iter().enumerate() {
        let u = contract(cl.r, cl.s).clamp(0.0, 1.0);
        let w = cl.s.clamp(0.0, 1.0).powf(0.25);
        let iu = ((u * g as f64) as usize).min(g - 1);
        let iw = ((w * g as f64) as usize).min(g - 1);
        cells[iu * g + iw].push(k);
    }
    let mut out: Vec<usize> = Vec::new();
    for mut members in cells {
        if members.is_empty() {
            continue;
        }
        // The median by σ (ties to the lower index), as a sort would place it.
        let mid = members.len() / 2;
        let (_, &mut median, _) = members.select_nth_unstable_by(mid, |&a, &b| {
            ch.clusters[a]
                .sigma
                .total_cmp(&ch.clusters[b].sigma)
                .then(a.cmp(&b))
        });
        out.push(median);
    }
    // The brightest SURFACE_PEAK (ties to the lower index), without sorting the rest.
    let mut by_sigma: Vec<usize> = (0..n).collect();
    let brighter = |a: &usize, b: &usize| {
        ch.clusters[*b]
            .sigma
            .total_cmp(&ch.clusters[*a].sigma)
            .then(a.cmp(b))
    };
    if SURFACE_PEAK < n {
        by_sigma.select_nth_unstable_by(SURFACE_PEAK, brighter);
    }
    out.extend(by_sigma.into_iter().take(SURFACE_PEAK));
    out.extend(ch.r_axis.iter().chain(&ch.s_axis).map(|&id| id as usize));
    out.sort_unstable();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_relative_at_the_peak_and_absolute_in_the_tail() {
        // A peak of σ = 100 at normal incidence: w ≈ σ, a relative error.
        let peak = render_weight(1.0, 100.0, 100.0);
        assert!((peak - 1.01).abs() < 1e-12);
        // A dark grazing sample: w is held at cos 80° (in units of the scale).
        let tail = render_weight(0.0, 0.0, 100.0);
        assert!((tail - 80f64.to_radians().cos() / 100.0).abs() < 1e-12);
        // Never below the floor.
        assert_eq!(render_weight(0.0, 0.0, 1e6), WEIGHT_FLOOR);
    }
}
