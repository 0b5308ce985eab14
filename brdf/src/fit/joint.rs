//! Joint polish of a curves channel for `Elog` (SPEC §10): Levenberg–Marquardt on both
//! boundary curves (and the Lambertian base, when the channel has one) at once, over the
//! scorer's raw samples.
//!
//! `gauss_newton::refine` moves one curve with the other fixed, through a
//! Sanathanan–Koerner linearisation pulled toward the DCA's curve; the pair it ends on is
//! a point where neither curve alone can improve, which is not where both together stop.
//! Here the unknowns are x = (p_r, q_r, p_s, q_s, ρ_d) and the residual of sample k is
//! e_k = ln(1 + σ̂_k F_k) − T_k with σ̂_k = C_s(s_k)·C_r(u_k)/σ(0, 0) + ρ_d t_k
//! (F_k = ψ_ε(t)·cosθ_i, T_k = ln(1 + ρ_k cosθ_i)). Its gradient is
//! ∂e/∂σ̂ = F/(1 + σ̂F) times
//!
//! ```text
//! ∂σ̂/∂p_r,i =  C_s/σ(0,0) · φ_i(u')/Q_r         ∂σ̂/∂q_r,j = −C_s/σ(0,0) · C_r ψ_j(u')/Q_r
//! ∂σ̂/∂p_s,i =  C_r/σ(0,0) · φ_i(s')/Q_s         ∂σ̂/∂q_s,j = −C_r/σ(0,0) · C_s ψ_j(s')/Q_s
//! ∂σ̂/∂ρ_d   =  t
//! ```
//!
//! Each step solves (JᵀJ + λ diag JᵀJ) δ = −Jᵀe under the curves form's linear
//! equalities (per curve C(0) = σ(0, 0), C(1) = 0 and the normalisation Q(0) = 1) as one
//! KKT system. A step must keep both curves pole-free and non-negative on a grid of the
//! whole domain, not only where the samples are: the data end at θ = 80°, and beyond
//! them (u near 1) nothing else holds the curves. A step that breaks this pins the worst
//! violation (Q or P kept at its current value there) as one more equality and is solved
//! again; a step that does not lower `Elog` raises λ. The result passes the same dense
//! check as every fitted curve, or the start stands.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::basis;
use crate::model::{Rational1, homography};

use super::gauss_newton::{
    Equality, PIN_GRID, basis_points, in_units_of_q, pins, valid_curve, valid_on,
};
use super::objective::{ChannelScorer, chunks};

/// Levenberg–Marquardt iterations, and λ's start, its factors and its tries per step.
const MAX_STEPS: usize = 30;
const LAMBDA_START: f64 = 1e-3;
const LAMBDA_DOWN: f64 = 3.0;
const LAMBDA_UP: f64 = 4.0;
const TRIES_PER_STEP: usize = 10;
/// Pinning rounds per try, and the most pins a polish may hold.
const PIN_ROUNDS: usize = 8;
const MAX_PINS: usize = 24;
/// A step that lowers the mean square by less than this share ends the polish.
const MIN_GAIN: f64 = 1e-3;

/// One curve's layout in the unknowns and its basis values at the samples.
struct CurveBlock {
    basis: basis::Basis,
    kappa: f64,
    lm: usize,
    ln: usize,
    offset: usize,
    /// φ (lm values) then ψ (ln values) per sample, at the sample's mapped abscissa.
    at_samples: Vec<f64>,
    /// (φ, ψ) at the pin grid of the mapped variable.
    grid: Vec<(Vec<f64>, Vec<f64>)>,
}

impl CurveBlock {
    fn new(curve: &Rational1, x: &[f64], offset: usize) -> CurveBlock {
        let (m, n) = curve.degrees();
        let (lm, ln) = (m as usize + 1, n as usize + 1);
        let mut at_samples = vec![0.0; x.len() * (lm + ln)];
        at_samples
            .par_chunks_mut(lm + ln)
            .zip(x.par_iter())
            .for_each(|(row, &v)| {
                let xp = homography(v, curve.kappa);
                let (phi, psi) = row.split_at_mut(lm);
                basis::eval_1d(curve.basis, m, xp, phi);
                basis::eval_1d(curve.basis, n, xp, psi);
            });
        let grid = basis_points(curve.basis, (m, n), PIN_GRID);
        CurveBlock {
            basis: curve.basis,
            kappa: curve.kappa,
            lm,
            ln,
            offset,
            at_samples,
            grid,
        }
    }

    fn len(&self) -> usize {
        self.lm + self.ln
    }

    fn coefficients<'a>(&self, x: &'a [f64]) -> &'a [f64] {
        &x[self.offset..self.offset + self.len()]
    }

    /// (P, Q) at sample `k`.
    fn parts(&self, x: &[f64], k: usize) -> (f64, f64) {
        let row = &self.at_samples[k * self.len()..(k + 1) * self.len()];
        let c = self.coefficients(x);
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>();
        (
            dot(&row[..self.lm], &c[..self.lm]),
            dot(&row[self.lm..], &c[self.lm..]),
        )
    }

    /// The curve these coefficients describe, rescaled to |q_j| ≤ 1 as the DCA stores it.
    fn curve(&self, x: &[f64]) -> Option<Rational1> {
        let c = self.coefficients(x);
        let q_max = c[self.lm..].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        (q_max > 0.0 && q_max.is_finite()).then(|| Rational1 {
            basis: self.basis,
            numerator: c[..self.lm].iter().map(|v| v / q_max).collect(),
            denominator: c[self.lm..].iter().map(|v| v / q_max).collect(),
            kappa: self.kappa,
        })
    }

    /// The curve's equalities in the whole unknown vector: P(0) − σ00·Q(0) = 0,
    /// P(1) = 0 and Q(0) = 1 (x' = 0 and 1 are the ends of the mapped variable).
    fn equalities(&self, sigma00: f64, dim: usize) -> Vec<Equality> {
        let (first, last) = (&self.grid[0], &self.grid[PIN_GRID - 1]);
        let mut ends = vec![0.0; dim];
        let mut zero = vec![0.0; dim];
        let mut norm = vec![0.0; dim];
        for i in 0..self.lm {
            ends[self.offset + i] = first.0[i];
            zero[self.offset + i] = last.0[i];
        }
        for j in 0..self.ln {
            ends[self.offset + self.lm + j] = -sigma00 * first.1[j];
            norm[self.offset + self.lm + j] = first.1[j];
        }
        vec![(ends, 0.0), (zero, 0.0), (norm, 1.0)]
    }

    /// Pins for the worst violations of `target` on the grid, in the whole vector,
    /// beside those `pinned` already. A point is not pinned twice, and a part holds at
    /// most as many pins as its equalities leave free (P: lm − 2, as P(0) and P(1) are
    /// fixed; Q: ln − 1, as Q(0) is): one more would make the system singular.
    fn pins(
        &self,
        target: &[f64],
        current: &[f64],
        pinned: &[Equality],
        eps_q: f64,
    ) -> Vec<Equality> {
        let dim = current.len();
        let numerator = self.offset..self.offset + self.lm;
        let denominator = self.offset + self.lm..self.offset + self.len();
        let in_part = |row: &[f64], part: &std::ops::Range<usize>| {
            row[part.clone()].iter().any(|v| *v != 0.0)
        };
        let count = |rows: &[Equality], part: &std::ops::Range<usize>| {
            rows.iter().filter(|(row, _)| in_part(row, part)).count()
        };
        let (mut free_p, mut free_q) = (
            (self.lm - 2).saturating_sub(count(pinned, &numerator)),
            (self.ln - 1).saturating_sub(count(pinned, &denominator)),
        );
        let mut out = Vec::new();
        for (row, b) in pins(
            self.coefficients(target),
            self.coefficients(current),
            self.lm,
            &self.grid,
            eps_q,
        ) {
            let mut full = vec![0.0; dim];
            full[self.offset..self.offset + self.len()].copy_from_slice(&row);
            if pinned.iter().any(|(r, _)| *r == full) {
                continue;
            }
            let free = if in_part(&full, &numerator) {
                &mut free_p
            } else {
                &mut free_q
            };
            if *free > 0 {
                *free -= 1;
                out.push((full, b));
            }
        }
        out
    }
}

/// A curve's unknowns in the units where Q(x' = 0) = 1; `None` where Q(0) is not positive.
fn in_q0_units(c: &Rational1) -> Option<Vec<f64>> {
    let q0 = Rational1 {
        kappa: 1.0,
        ..c.clone()
    }
    .parts(0.0)
    .1;
    (q0 > 0.0 && q0.is_finite()).then(|| in_units_of_q(c, q0))
}

/// Polishes the pair (and ρ_d when the scorer's base is not 0); returns the pair, ρ_d
/// and the mean square, the start unchanged when no step helped.
pub(crate) fn polish(
    scorer: &ChannelScorer,
    sigma00: f64,
    r_curve: Rational1,
    s_curve: Rational1,
    eps_q: f64,
) -> (Rational1, Rational1, f64, f64) {
    let kd_start = scorer.diffuse_per_sr();
    let start_e = scorer.mean_sq_curves(&r_curve, &s_curve, sigma00, kd_start);
    let unchanged = |r, s| (r, s, kd_start, start_e);
    if sigma00 <= 0.0 || scorer.len() < 64 {
        return unchanged(r_curve, s_curve);
    }
    let (Some(xr), Some(xs)) = (in_q0_units(&r_curve), in_q0_units(&s_curve)) else {
        return unchanged(r_curve, s_curve);
    };
    let r_block = CurveBlock::new(&r_curve, &scorer.u, 0);
    let s_block = CurveBlock::new(&s_curve, &scorer.s, xr.len());
    let with_base = kd_start > 0.0;
    let dim = xr.len() + xs.len() + usize::from(with_base);
    let mut x: Vec<f64> = xr.into_iter().chain(xs).collect();
    if with_base {
        x.push(kd_start);
    }
    let kd_of = |x: &[f64]| if with_base { x[dim - 1] } else { 0.0 };
    let mut eqs = r_block.equalities(sigma00, dim);
    eqs.extend(s_block.equalities(sigma00, dim));
    let score = |x: &[f64]| {
        scorer.mean_sq_over(
            &|k| {
                let (pr, qr) = r_block.parts(x, k);
                let (ps, qs) = s_block.parts(x, k);
                (pr / qr) * (ps / qs) / sigma00
            },
            kd_of(x),
        )
    };
    let valid = |x: &[f64]| {
        [&r_block, &s_block]
            .iter()
            .all(|b| b.curve(x).is_some_and(|c| valid_on(&c, &b.grid, eps_q)))
    };
    let mut best = score(&x);
    let mut lambda = LAMBDA_START;
    // Violations pinned so far, kept for the rest of the polish.
    let mut pinned: Vec<Equality> = Vec::new();
    let violations = |trial: &[f64], current: &[f64], pinned: &[Equality]| {
        let mut out = r_block.pins(trial, current, pinned, eps_q);
        out.extend(s_block.pins(trial, current, pinned, eps_q));
        out
    };
    'steps: for _ in 0..MAX_STEPS {
        let Some((normal, gradient)) =
            normal_equations(scorer, sigma00, &r_block, &s_block, &x, with_base)
        else {
            break;
        };
        for _ in 0..TRIES_PER_STEP {
            let step = Step {
                normal: &normal,
                gradient: &gradient,
                lambda,
            };
            let found = step.valid(&x, &eqs, &mut pinned, &valid, &|t, p| violations(t, &x, p));
            let Some(mut trial) = found else {
                lambda *= LAMBDA_UP;
                continue;
            };
            if with_base {
                // ρ_d ≥ 0: a Lambertian base never subtracts.
                trial[dim - 1] = trial[dim - 1].max(0.0);
            }
            let e = score(&trial);
            if e < best {
                let gain = (best - e) / best;
                (x, best) = (trial, e);
                lambda = (lambda / LAMBDA_DOWN).max(1e-12);
                if gain < MIN_GAIN {
                    break 'steps;
                }
                continue 'steps;
            }
            lambda *= LAMBDA_UP;
        }
        // No try lowered Elog.
        break;
    }
    match (r_block.curve(&x), s_block.curve(&x)) {
        (Some(r), Some(s))
            if best < start_e && valid_curve(&r, eps_q) && valid_curve(&s, eps_q) =>
        {
            (r, s, kd_of(&x), best)
        }
        _ => unchanged(r_curve, s_curve),
    }
}

/// JᵀJ (row-major, dim × dim) and Jᵀe over the scorer's samples at `x`, summed in
/// chunk order so that the same input gives the same bits.
fn normal_equations(
    scorer: &ChannelScorer,
    sigma00: f64,
    r_block: &CurveBlock,
    s_block: &CurveBlock,
    x: &[f64],
    with_base: bool,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let dim = x.len();
    let kd = if with_base { x[dim - 1] } else { 0.0 };
    let partial: Vec<(Vec<f64>, Vec<f64>)> = chunks(scorer.len())
        .into_par_iter()
        .map(|range| {
            let mut normal = vec![0.0f64; dim * dim];
            let mut gradient = vec![0.0f64; dim];
            let mut row = vec![0.0f64; dim];
            for k in range {
                let (pr, qr) = r_block.parts(x, k);
                let (ps, qs) = s_block.parts(x, k);
                let (cr, cs) = (pr / qr, ps / qs);
                let sigma_hat = cr * cs / sigma00 + kd * scorer.t_at(k);
                // A clamped σ̂ (≤ 0) has no gradient; a non-finite one no row.
                if !(sigma_hat.is_finite() && sigma_hat > 0.0) {
                    continue;
                }
                let f = scorer.factor_at(k);
                let e = (sigma_hat * f).ln_1p() - scorer.target_at(k);
                let g = f / (1.0 + sigma_hat * f);
                // ∂σ̂/∂(p, q) of each curve: the other curve's factor over Q (module docs).
                for (block, own, other, q) in [(r_block, cr, cs, qr), (s_block, cs, cr, qs)] {
                    let values = &block.at_samples[k * block.len()..(k + 1) * block.len()];
                    let scale = g * other / (sigma00 * q);
                    for i in 0..block.lm {
                        row[block.offset + i] = scale * values[i];
                    }
                    for j in 0..block.ln {
                        row[block.offset + block.lm + j] = -scale * own * values[block.lm + j];
                    }
                }
                if with_base {
                    row[dim - 1] = g * scorer.t_at(k);
                }
                // The upper triangle, row by row (zipped slices, so that it vectorises).
                for i in 0..dim {
                    let ri = row[i];
                    gradient[i] += ri * e;
                    let upper = &mut normal[i * dim + i..(i + 1) * dim];
                    for (h, rj) in upper.iter_mut().zip(&row[i..]) {
                        *h += ri * rj;
                    }
                }
            }
            (normal, gradient)
        })
        .collect();
    let mut normal = vec![0.0f64; dim * dim];
    let mut gradient = vec![0.0f64; dim];
    for (h, g) in &partial {
        normal.iter_mut().zip(h).for_each(|(a, b)| *a += b);
        gradient.iter_mut().zip(g).for_each(|(a, b)| *a += b);
    }
    for i in 0..dim {
        for j in 0..i {
            normal[i * dim + j] = normal[j * dim + i];
        }
    }
    (normal.iter().chain(&gradient).all(|v| v.is_finite())
        && (0..dim).any(|i| normal[i * dim + i] > 0.0))
    .then_some((normal, gradient))
}

/// The pins a rejected solution needs, given those held already.
type Violations<'a> = dyn Fn(&[f64], &[Equality]) -> Vec<Equality> + 'a;

/// One damped Gauss–Newton system: (JᵀJ + λ diag JᵀJ) δ = −Jᵀe.
struct Step<'a> {
    normal: &'a [f64],
    gradient: &'a [f64],
    lambda: f64,
}

impl Step<'_> {
    /// x + δ under the form's equalities `eqs` and the `pinned` violations, pinned
    /// further until the result is valid: the worst violations of a rejected solution
    /// become equalities (kept for the rest of the polish) and it is solved again.
    /// `None` when no valid solution was found within the pinning rounds.
    fn valid(
        &self,
        x: &[f64],
        eqs: &[Equality],
        pinned: &mut Vec<Equality>,
        valid: &dyn Fn(&[f64]) -> bool,
        violations: &Violations,
    ) -> Option<Vec<f64>> {
        for _ in 0..PIN_ROUNDS {
            let Some(trial) = self.solve(x, eqs.iter().chain(pinned.iter())) else {
                // More pins than a curve has free coefficients make the system
                // singular: start the pins again from this point.
                if pinned.is_empty() {
                    return None;
                }
                pinned.clear();
                continue;
            };
            if valid(&trial) {
                return Some(trial);
            }
            let more = violations(&trial, pinned);
            if more.is_empty() || pinned.len() + more.len() > MAX_PINS {
                return None;
            }
            pinned.extend(more);
        }
        None
    }

    /// The KKT system [H + λ diag H, Aᵀ; A, 0] (δ, μ) = (−Jᵀe, b − A x), so that the
    /// equalities hold at x + δ; returns x + δ.
    fn solve<'e>(&self, x: &[f64], eqs: impl Iterator<Item = &'e Equality>) -> Option<Vec<f64>> {
        let eqs: Vec<&Equality> = eqs.collect();
        let dim = x.len();
        let trace = (0..dim).map(|i| self.normal[i * dim + i]).sum::<f64>();
        // A small floor keeps directions the samples do not see (a zero diagonal) solvable.
        let floor = 1e-12 * trace / dim as f64;
        let size = dim + eqs.len();
        let mut kkt = DMatrix::<f64>::zeros(size, size);
        let mut rhs = DVector::<f64>::zeros(size);
        for i in 0..dim {
            for j in 0..dim {
                kkt[(i, j)] = self.normal[i * dim + j];
            }
            kkt[(i, i)] += self.lambda * self.normal[i * dim + i] + floor;
            rhs[i] = -self.gradient[i];
        }
        for (e, (row, b)) in eqs.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                kkt[(dim + e, j)] = *v;
                kkt[(j, dim + e)] = *v;
            }
            rhs[dim + e] = b - row.iter().zip(x).map(|(a, v)| a * v).sum::<f64>();
        }
        let delta = kkt.lu().solve(&rhs)?;
        let trial: Vec<f64> = x.iter().zip(delta.iter()).map(|(a, d)| a + d).collect();
        trial.iter().all(|v| v.is_finite()).then_some(trial)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::Basis;
    use crate::fidelity::ElogSamples;
    use crate::fit::SELECTION_SAMPLES;
    use crate::measurement::Measurement;
    use crate::merl::MerlBrdf;
    use crate::model::{ChannelSigma, IsfModel};
    use proto::Form;

    /// (1 − x)/(1 + d·x) times σ(0, 0) = 0.5: C(0) = σ(0, 0), C(1) = 0.
    fn curve(den: f64) -> Rational1 {
        Rational1 {
            basis: Basis::Monomial,
            numerator: vec![0.5, -0.5],
            denominator: vec![1.0, den],
            kappa: 1.0,
        }
    }

    /// The green channel's selection scorer of a curves material.
    fn scorer_of(r_den: f64, s_den: f64, diffuse_per_sr: f64) -> ChannelScorer {
        let channel = ChannelSigma::Curves {
            sigma00: 0.5,
            r_curve: curve(r_den),
            s_curve: curve(s_den),
            diffuse_per_sr,
        };
        let model = IsfModel::new(
            Form::Curves,
            Basis::Monomial,
            0.01,
            [channel.clone(), channel.clone(), channel],
        );
        let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| model.eval_brdf(l, v)));
        let select = ElogSamples::from_measurement(&m).subsample_of(SELECTION_SAMPLES, 1);
        ChannelScorer::new(&select, 1, model.epsilon)
    }

    fn ratio(c: &Rational1) -> f64 {
        c.denominator[1] / c.denominator[0]
    }

    #[test]
    fn both_curves_move_to_a_known_product() {
        // The truth is (1 − u)/(1 + 4u) · (1 − s)/(1 + 40s) · 0.5; the start has both
        // denominators off by 2×. Neither curve is right with the other fixed at its
        // start, so the joint step has to move both.
        let scorer = scorer_of(4.0, 40.0, 0.0);
        let start =
            scorer.mean_sq(&|k| curve(2.0).eval(scorer.u[k]) * curve(20.0).eval(scorer.s[k]) / 0.5);
        let (r, s, kd, e) = polish(&scorer, 0.5, curve(2.0), curve(20.0), 1e-4);
        assert_eq!(kd, 0.0, "no base was there to move");
        assert!(e < 1e-4 * start, "mean square {e} from {start}");
        assert!(
            (ratio(&r) - 4.0).abs() < 0.04,
            "r denominator {:?}",
            r.denominator
        );
        assert!(
            (ratio(&s) - 40.0).abs() < 0.4,
            "s denominator {:?}",
            s.denominator
        );
        // The form's equalities still hold: C(0) = σ(0, 0), C(1) = 0.
        for c in [&r, &s] {
            assert!((c.eval(0.0) - 0.5).abs() < 1e-9 && c.eval(1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn the_base_moves_with_the_lobe() {
        let truth = scorer_of(4.0, 40.0, 0.1);
        let scorer = truth.with_diffuse(0.05);
        let (r, s, kd, e) = polish(&scorer, 0.5, curve(3.0), curve(30.0), 1e-4);
        assert!((kd - 0.1).abs() < 2e-3, "ρ_d {kd}");
        assert!(e < 1e-6, "mean square {e}");
        assert!((ratio(&r) - 4.0).abs() < 0.1 && (ratio(&s) - 40.0).abs() < 1.0);
    }

    #[test]
    fn an_exact_start_stays() {
        let scorer = scorer_of(4.0, 40.0, 0.0);
        let (r, s, kd, e) = polish(&scorer, 0.5, curve(4.0), curve(40.0), 1e-4);
        // Nothing to gain: the same curves (up to rounding) and no base.
        assert_eq!(kd, 0.0);
        assert!((ratio(&r) - 4.0).abs() < 1e-6 && (ratio(&s) - 40.0).abs() < 1e-5);
        assert!(e < 1e-20, "{e}");
    }
}
