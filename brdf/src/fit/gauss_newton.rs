//! Refinement of the boundary curves on raw samples for `Elog` (SPEC §10): a
//! Gauss–Newton fit of the separable σ̃(r, s) = σ_s(s)·σ_r(u)/σ(0, 0) to the log
//! residuals ln(1 + σ̃ ψ cosθ_i) − ln(1 + ρ cosθ_i) of the scorer's samples.
//!
//! With one curve fixed, σ̃ is a_k·C(x_k) for the other curve C = P/Q. Linearising the
//! log residual around the current σ̂ gives the working response
//! y_k = σ̂_k + (T_k − ln(1 + σ̂_k F_k))·(1 + σ̂_k F_k)/F_k and the weight
//! g_k = F_k/(1 + σ̂_k F_k) (F_k = ψ_ε(t) cosθ_i, T_k = ln(1 + ρ_k cosθ_i)); the rational
//! fit a·P/Q ≈ y is made linear as Sanathanan–Koerner do, dividing each row by the
//! previous Q: Σ_k (g_k (a_k P(x_k) − y_k Q(x_k)) / Q_i(x_k))² → min, subject to the
//! curves form's equalities (C(0) = σ(0, 0), C(1) = 0) and Q(0) = 1, one small KKT
//! system per step. A step is kept only if the result is pole-free and non-negative on a
//! dense grid and lowers `Elog`; otherwise the DCA's curves stand.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::basis;
use crate::model::{Rational1, Rational2, homography};

use super::objective::{ChannelScorer, chunks};

/// Alternations (r-curve, then s-curve) and SK steps per curve.
const ROUNDS: usize = 3;
/// Gauss–Newton steps on the Lambertian base per round.
const KD_STEPS: usize = 4;
const SK_STEPS: usize = 3;
/// Validation grid of a refined curve (as the DCA's check set).
const CHECK_POINTS: usize = 16385;
/// A fixed factor below this (relative to σ(0, 0)) cannot move σ̃: the row is dropped.
const MIN_FACTOR: f64 = 1e-4;
/// Points and weight (a share of the data's) of the pull toward the DCA's curve.
const REG_POINTS: usize = 65;
const REG_TRIANGLE_STEPS: usize = 24;
const REG_SHARE: f64 = 0.01;
/// Pinning rounds per step, points pinned per round, and the grids they are chosen on.
const PIN_ROUNDS: usize = 4;
const PINS_PER_ROUND: usize = 3;
pub(super) const PIN_GRID: usize = 2049;
const PIN_TRIANGLE_STEPS: usize = 128;
/// SK steps of a surface refit, and its validation grid (as the DCA's check set).
const SURFACE_STEPS: usize = 4;
const CHECK_TRIANGLE_STEPS: usize = 512;

/// Refines the pair over the scorer's Lambertian base ρ_d, and ρ_d with it when it is
/// not 0; returns the pair and ρ_d (unchanged when no step helped) and its mean square.
pub(crate) fn refine(
    scorer: &ChannelScorer,
    sigma00: f64,
    r_curve: Rational1,
    s_curve: Rational1,
    eps_q: f64,
) -> (Rational1, Rational1, f64, f64) {
    // The scorer over the current base: replaced only when ρ_d moves.
    let mut scorer = std::borrow::Cow::Borrowed(scorer);
    let lobe_at = |r: &Rational1, s: &Rational1, scorer: &ChannelScorer, k: usize| {
        s.eval(scorer.s[k]) * r.eval(scorer.u[k]) / sigma00
    };
    let mut best = scorer.mean_sq_curves(&r_curve, &s_curve, sigma00, scorer.diffuse_per_sr());
    let (mut r_curve, mut s_curve) = (r_curve, s_curve);
    if sigma00 <= 0.0 || scorer.len() < 64 {
        return (r_curve, s_curve, scorer.diffuse_per_sr(), best);
    }
    for _ in 0..ROUNDS {
        let mut improved = false;
        // The base first: with the lobe fixed, ρ_d is one number (`refine_diffuse`).
        if scorer.diffuse_per_sr() > 0.0 {
            let lobe: Vec<f64> = (0..scorer.len())
                .into_par_iter()
                .map(|k| lobe_at(&r_curve, &s_curve, &scorer, k))
                .collect();
            if let Some((kd, e)) = refine_diffuse(&scorer, &lobe, best) {
                scorer = std::borrow::Cow::Owned(scorer.with_diffuse(kd));
                best = e;
                improved = true;
            }
        }
        let scorer: &ChannelScorer = &scorer;
        let score = |r: &Rational1, s: &Rational1| {
            scorer.mean_sq_curves(r, s, sigma00, scorer.diffuse_per_sr())
        };
        for refit_r in [true, false] {
            let (fixed, moving) = if refit_r {
                (&s_curve, &r_curve)
            } else {
                (&r_curve, &s_curve)
            };
            let (factor, x): (Vec<f64>, Vec<f64>) = (0..scorer.len())
                .map(|k| {
                    if refit_r {
                        (fixed.eval(scorer.s[k]) / sigma00, scorer.u[k])
                    } else {
                        (fixed.eval(scorer.u[k]) / sigma00, scorer.s[k])
                    }
                })
                .unzip();
            let Some(new) = refit_curve(scorer, &factor, &x, moving, sigma00, eps_q) else {
                continue;
            };
            let (r_try, s_try) = if refit_r {
                (new, s_curve.clone())
            } else {
                (r_curve.clone(), new)
            };
            let e = score(&r_try, &s_try);
            if e < best * (1.0 - 1e-9) {
                best = e;
                (r_curve, s_curve) = (r_try, s_try);
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
    (r_curve, s_curve, scorer.diffuse_per_sr(), best)
}

/// Gauss–Newton on ρ_d alone, the lobe σ_L fixed: the residual
/// e_k = ln(1 + (σ_L,k + ρ_d t_k) F_k) − T_k has ∂e_k/∂ρ_d = t_k F_k/(1 + σ̂_k F_k), so
/// the step is −Σ e_k d_k / Σ d_k², halved until it lowers the mean square; ρ_d ≥ 0.
/// Returns the new ρ_d and mean square, or `None` when no step helped.
fn refine_diffuse(scorer: &ChannelScorer, lobe: &[f64], start: f64) -> Option<(f64, f64)> {
    let mut kd = scorer.diffuse_per_sr();
    let mut best = start;
    let mut moved = false;
    for _ in 0..KD_STEPS {
        let (num, den) = chunks(scorer.len())
            .into_par_iter()
            .map(|range| {
                let (mut num, mut den) = (0.0, 0.0);
                for k in range {
                    let f = scorer.factor_at(k);
                    let sigma_hat = (lobe[k] + kd * scorer.t_at(k)).max(0.0);
                    let e = (sigma_hat * f).ln_1p() - scorer.target_at(k);
                    let d = scorer.t_at(k) * f / (1.0 + sigma_hat * f);
                    num += e * d;
                    den += d * d;
                }
                (num, den)
            })
            .collect::<Vec<(f64, f64)>>()
            .into_iter()
            .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        if !(den > 0.0 && num.is_finite()) {
            break;
        }
        let mut step = -num / den;
        let mut accepted = false;
        for _ in 0..4 {
            let trial = (kd + step).max(0.0);
            let e = scorer.mean_sq_over(&|k| lobe[k], trial);
            if e < best * (1.0 - 1e-9) {
                (kd, best, accepted, moved) = (trial, e, true, true);
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    moved.then_some((kd, best))
}

/// One Sanathanan–Koerner step, shared by curves and surfaces: `row_at(k, row)` fills
/// the weighted row g_k (a_k φ(x_k), −y_k ψ(x_k))/Q_i(x_k) of sample `k` (false skips
/// it); `reg` holds (φ, ψ, P₀, Q₀) at the regularisation points, the start's values
/// in the units fixed by the last equality; `eqs` the equalities a·(p, q) = b.
/// Returns the minimiser of the weighted squares plus the pull toward the start.
fn sk_step(
    samples: usize,
    (lm, ln): (usize, usize),
    row_at: &(dyn Fn(usize, &mut [f64]) -> bool + Sync),
    reg: &[(Vec<f64>, Vec<f64>, f64, f64)],
    eqs: &[(Vec<f64>, f64)],
) -> Option<Vec<f64>> {
    let dim = lm + ln;
    let partial: Vec<Vec<f64>> = chunks(samples)
        .into_par_iter()
        .map(|range| {
            let mut h = vec![0.0f64; dim * dim];
            let mut row = vec![0.0f64; dim];
            for k in range {
                if !row_at(k, &mut row) {
                    continue;
                }
                for i in 0..dim {
                    let ri = row[i];
                    if ri == 0.0 {
                        continue;
                    }
                    // Zipped slices, so that the row update vectorises.
                    let upper = &mut h[i * dim + i..(i + 1) * dim];
                    for (v, rj) in upper.iter_mut().zip(&row[i..]) {
                        *v += ri * rj;
                    }
                }
            }
            h
        })
        .collect();
    // Summed in chunk order, so the refit is deterministic.
    let mut normal = vec![0.0f64; dim * dim];
    for h in &partial {
        for (u, v) in normal.iter_mut().zip(h) {
            *u += v;
        }
    }
    // Beyond the samples (θ > 80° never counts) nothing holds Q away from 0: a light
    // Tikhonov term pulls (P, Q) toward the DCA's model on a grid of the whole domain,
    // with a small share of the data's weight, so the refit keeps its shape there.
    let (mut h_reg, mut b_reg) = (vec![0.0f64; dim * dim], vec![0.0f64; dim]);
    for (phi, psi, p0, q0) in reg {
        for (offset, values, target) in [(0, phi, *p0), (lm, psi, *q0)] {
            for a in 0..values.len() {
                b_reg[offset + a] += values[a] * target;
                for b in 0..values.len() {
                    h_reg[(offset + a) * dim + offset + b] += values[a] * values[b];
                }
            }
        }
    }
    let trace_of = |h: &[f64]| (0..dim).map(|i| h[i * dim + i]).sum::<f64>();
    let data_trace = trace_of(&normal);
    if !(data_trace.is_finite() && data_trace > 0.0) {
        return None;
    }
    let alpha = REG_SHARE * data_trace / trace_of(&h_reg).max(1e-300);
    let ridge = 1e-12 * data_trace / dim as f64;
    let size = dim + eqs.len();
    let mut kkt = DMatrix::<f64>::zeros(size, size);
    let mut rhs = DVector::<f64>::zeros(size);
    for i in 0..dim {
        for j in 0..dim {
            let (a, b) = (i.min(j), i.max(j));
            kkt[(i, j)] = normal[a * dim + b] + alpha * h_reg[i * dim + j];
        }
        kkt[(i, i)] += ridge;
        rhs[i] = alpha * b_reg[i];
    }
    for (e, (row, b)) in eqs.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            kkt[(dim + e, j)] = *v;
            kkt[(j, dim + e)] = *v;
        }
        rhs[dim + e] = *b;
    }
    let solution = kkt.lu().solve(&rhs)?;
    let out: Vec<f64> = solution.rows(0, dim).iter().copied().collect();
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// P ≥ 0 and Q ≥ ε are linear in the coefficients and the equalities hold at both
/// ends, so a step from the last valid model toward the solution stays valid when it is
/// short enough: the step is halved until `make` gives a valid model (a line search on
/// feasibility). Coefficients are rescaled to |q_j| ≤ 1, as the DCA stores them.
fn line_search<M>(
    current: &[f64],
    target: &[f64],
    lm: usize,
    make: &dyn Fn(Vec<f64>, Vec<f64>) -> M,
    valid: &dyn Fn(&M) -> bool,
) -> Option<M> {
    let mut step = 1.0;
    for _ in 0..6 {
        let blend: Vec<f64> = current
            .iter()
            .zip(target)
            .map(|(a, b)| a + step * (b - a))
            .collect();
        let q_max = blend[lm..].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if q_max > 0.0 {
            let trial = make(
                blend[..lm].iter().map(|v| v / q_max).collect(),
                blend[lm..].iter().map(|v| v / q_max).collect(),
            );
            if valid(&trial) {
                return Some(trial);
            }
        }
        step *= 0.5;
    }
    None
}

/// A step toward the SK solution that stays valid. While the line search finds none,
/// the solution's worst violations on a grid are pinned as equalities (P(y) = 0 where
/// P went negative, Q(y) = the current Q(y) where Q fell below ε) and it is solved
/// again: an active set for the constraints the least-squares system cannot hold.
/// A linear equality a·(p, q) = b.
pub(super) type Equality = (Vec<f64>, f64);

fn constrained_step<M>(
    solve: &dyn Fn(&[Equality]) -> Option<Vec<f64>>,
    current: &[f64],
    lm: usize,
    make: &dyn Fn(Vec<f64>, Vec<f64>) -> M,
    valid: &dyn Fn(&M) -> bool,
    violations: &dyn Fn(&[f64]) -> Vec<Equality>,
) -> Option<M> {
    let mut extra: Vec<(Vec<f64>, f64)> = Vec::new();
    for _ in 0..PIN_ROUNDS {
        let target = solve(&extra)?;
        if let Some(m) = line_search(current, &target, lm, make, valid) {
            return Some(m);
        }
        let pinned = violations(&target);
        if pinned.is_empty() {
            return None;
        }
        extra.extend(pinned);
    }
    None
}

/// The equalities that pin the worst violations of `target` at `points` (basis values
/// (φ, ψ) per point), at most [`PINS_PER_ROUND`], in the units of `current`.
pub(super) fn pins(
    target: &[f64],
    current: &[f64],
    lm: usize,
    points: &[(Vec<f64>, Vec<f64>)],
    eps_q: f64,
) -> Vec<(Vec<f64>, f64)> {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>();
    let q_max = target[lm..].iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if q_max <= 0.0 {
        return Vec::new();
    }
    let values: Vec<(f64, f64)> = points
        .iter()
        .map(|(phi, psi)| (dot(phi, &target[..lm]), dot(psi, &target[lm..])))
        .collect();
    let max = values
        .iter()
        .map(|(p, q)| (p / q).abs())
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    // (violation, point, is a Q violation)
    let mut bad: Vec<(f64, usize, bool)> = Vec::new();
    for (i, &(p, q)) in values.iter().enumerate() {
        if q < eps_q * q_max {
            bad.push((eps_q * q_max - q, i, true));
        } else if p < -1e-7 * max * q {
            bad.push((-p / q, i, false));
        }
    }
    bad.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let dim = target.len();
    let mut out: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut used: Vec<usize> = Vec::new();
    for (_, i, is_q) in bad {
        // Neighbours of a pinned point are the same violation.
        if used.iter().any(|&u| u.abs_diff(i) <= 2) {
            continue;
        }
        let (phi, psi) = &points[i];
        let mut row = vec![0.0; dim];
        if is_q {
            row[lm..].copy_from_slice(psi);
            out.push((row, dot(psi, &current[lm..])));
        } else {
            row[..lm].copy_from_slice(phi);
            out.push((row, 0.0));
        }
        used.push(i);
        if out.len() == PINS_PER_ROUND {
            break;
        }
    }
    out
}

/// (φ, ψ) of degrees (m, n) at `count` evenly spaced points of [0, 1] (x' itself): the
/// grid a curve's pins are chosen on and its steps are checked on.
pub(super) fn basis_points(
    basis: basis::Basis,
    (m, n): (u32, u32),
    count: usize,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    (0..count)
        .map(|i| {
            let y = i as f64 / (count - 1) as f64;
            let (mut phi, mut psi) = (vec![0.0; m as usize + 1], vec![0.0; n as usize + 1]);
            basis::eval_1d(basis, m, y, &mut phi);
            basis::eval_1d(basis, n, y, &mut psi);
            (phi, psi)
        })
        .collect()
}

/// The working response and weight of sample `k` at the current σ̂ (module docs).
fn linearised(scorer: &ChannelScorer, k: usize, sigma_hat: f64) -> (f64, f64) {
    let sigma_hat = sigma_hat.max(0.0);
    let f = scorer.factor_at(k);
    let t = scorer.target_at(k);
    let lin = 1.0 + sigma_hat * f;
    let y = sigma_hat + (t - (sigma_hat * f).ln_1p()) * lin / f.max(1e-300);
    (y, f / lin)
}

/// SK steps for one curve with the other's factor `a_k` at abscissae `x_k`.
fn refit_curve(
    scorer: &ChannelScorer,
    factor: &[f64],
    x: &[f64],
    start: &Rational1,
    sigma00: f64,
    eps_q: f64,
) -> Option<Rational1> {
    let basis = start.basis;
    let (m, n) = start.degrees();
    let (lm, ln) = (m as usize + 1, n as usize + 1);
    let kappa = start.kappa;
    let xp: Vec<f64> = x.iter().map(|&v| homography(v, kappa)).collect();
    // The start in the mapped variable x' (κ = 1 evaluates at x' itself), scaled so
    // that Q(x' = 0) = 1, the refit's normalisation.
    let mapped = |c: &Rational1| Rational1 {
        kappa: 1.0,
        ..c.clone()
    };
    let q0 = mapped(start).parts(0.0).1;
    let (mut phi, mut psi) = (vec![0.0; lm], vec![0.0; ln]);
    let reg: Vec<(Vec<f64>, Vec<f64>, f64, f64)> = (0..REG_POINTS)
        .map(|i| {
            let y = i as f64 / (REG_POINTS - 1) as f64;
            basis::eval_1d(basis, m, y, &mut phi);
            basis::eval_1d(basis, n, y, &mut psi);
            let (p, q) = mapped(start).parts(y);
            (phi.clone(), psi.clone(), p / q0, q / q0)
        })
        .collect();
    // Equalities: P(0) − σ00·Q(0) = 0, P(1) = 0, Q(0) = 1 (x' = 0 and 1 are the ends).
    let (mut phi0, mut psi0) = (vec![0.0; lm], vec![0.0; ln]);
    basis::eval_1d(basis, m, 0.0, &mut phi0);
    basis::eval_1d(basis, n, 0.0, &mut psi0);
    let mut phi1 = vec![0.0; lm];
    basis::eval_1d(basis, m, 1.0, &mut phi1);
    let eqs = [
        (
            phi0.iter()
                .copied()
                .chain(psi0.iter().map(|v| -sigma00 * v))
                .collect::<Vec<f64>>(),
            0.0,
        ),
        (phi1.iter().copied().chain(vec![0.0; ln]).collect(), 0.0),
        (vec![0.0; lm].into_iter().chain(psi0.clone()).collect(), 1.0),
    ];
    let points = basis_points(basis, (m, n), PIN_GRID);
    let mut curve = start.clone();
    for _ in 0..SK_STEPS {
        let row_at = |k: usize, row: &mut [f64]| -> bool {
            let a = factor[k];
            if !(a.is_finite() && a > MIN_FACTOR) {
                return false;
            }
            let (p_prev, q_prev) = curve.parts(x[k]);
            if !(q_prev > 0.0 && p_prev.is_finite()) {
                return false;
            }
            // σ̂ = a·C + b with the base b fixed: the curve's response is y − b.
            let b = scorer.base_at(k);
            let (y, g) = linearised(scorer, k, a * p_prev / q_prev + b);
            let g = g / q_prev;
            let (phi, psi) = row.split_at_mut(lm);
            basis::eval_1d(basis, m, xp[k], phi);
            basis::eval_1d(basis, n, xp[k], psi);
            phi.iter_mut().for_each(|v| *v *= g * a);
            psi.iter_mut().for_each(|v| *v *= -g * (y - b));
            true
        };
        let current = in_units_of_q(&curve, mapped(&curve).parts(0.0).1);
        let make = |numerator: Vec<f64>, denominator: Vec<f64>| Rational1 {
            basis,
            numerator,
            denominator,
            kappa,
        };
        let solve = |extra: &[(Vec<f64>, f64)]| {
            let all: Vec<(Vec<f64>, f64)> =
                eqs.iter().cloned().chain(extra.iter().cloned()).collect();
            sk_step(scorer.len(), (lm, ln), &row_at, &reg, &all)
        };
        let next = constrained_step(
            &solve,
            &current,
            lm,
            &make,
            &|c| valid_on(c, &points, eps_q),
            &|target| pins(target, &current, lm, &points, eps_q),
        );
        match next {
            Some(next) => curve = next,
            None => break,
        }
    }
    // The line search checked the coarser pin grid; the result must pass the dense one.
    (curve != *start && valid_curve(&curve, eps_q)).then_some(curve)
}

/// The numerator's and denominator's basis values at one (r, s) point, and the point.
type BasisAt = (Vec<f64>, Vec<f64>, (f64, f64));

/// The numerator's and denominator's basis values of `rat`'s degrees at the points
/// (i/steps, j/steps), i + j ≤ steps, of the (r, s) triangle, with each point.
fn triangle_basis(rat: &Rational2, steps: usize) -> Vec<BasisAt> {
    let (m, n) = (rat.num_degree, rat.den_degree);
    let (lm, ln) = (basis::count_2d(m), basis::count_2d(n));
    let mut out = Vec::new();
    for i in 0..=steps {
        for j in 0..=steps - i {
            let (r, s) = (i as f64 / steps as f64, j as f64 / steps as f64);
            let (mut phi, mut psi) = (vec![0.0; lm], vec![0.0; ln]);
            basis::eval_2d(rat.basis, m, r, s, &mut phi);
            basis::eval_2d(rat.basis, n, r, s, &mut psi);
            out.push((phi, psi, (r, s)));
        }
    }
    out
}

/// Refines a surface P/Q on the raw samples the same way (no fixed factor; the only
/// equality is the normalisation Q(0, 0) = 1). Returns it, unchanged when no step
/// helped, and its mean square.
pub(crate) fn refine_surface(
    scorer: &ChannelScorer,
    start: Rational2,
    eps_q: f64,
) -> (Rational2, f64) {
    let score = |rat: &Rational2| scorer.mean_sq(&|k| rat.eval(scorer.r[k], scorer.s[k]));
    let mut best = score(&start);
    // Each step starts from the last iterate; `kept` is the best one.
    if scorer.len() < 64 {
        return (start, best);
    }
    let basis = start.basis;
    let (m, n) = (start.num_degree, start.den_degree);
    let (lm, ln) = (basis::count_2d(m), basis::count_2d(n));
    let q0 = start.parts(0.0, 0.0).1;
    if q0.is_nan() || q0 <= 0.0 {
        return (start, best);
    }
    // The regulariser pulls P and Q towards the start's on a triangle grid, in units of
    // Q(0, 0); the one equality is Q(0, 0) = 1.
    let reg: Vec<_> = triangle_basis(&start, REG_TRIANGLE_STEPS)
        .into_iter()
        .map(|(phi, psi, (r, s))| {
            let (p, q) = start.parts(r, s);
            (phi, psi, p / q0, q / q0)
        })
        .collect();
    let mut psi = vec![0.0; ln];
    basis::eval_2d(basis, n, 0.0, 0.0, &mut psi);
    let eqs = [(
        vec![0.0; lm]
            .into_iter()
            .chain(psi.iter().copied())
            .collect::<Vec<f64>>(),
        1.0,
    )];
    let pin_points: Vec<(Vec<f64>, Vec<f64>)> = triangle_basis(&start, PIN_TRIANGLE_STEPS)
        .into_iter()
        .map(|(phi, psi, _)| (phi, psi))
        .collect();
    let mut surface = start.clone();
    let mut kept = start.clone();
    for _ in 0..SURFACE_STEPS {
        let row_at = |k: usize, row: &mut [f64]| -> bool {
            let (r, s) = (scorer.r[k], scorer.s[k]);
            let (p_prev, q_prev) = surface.parts(r, s);
            if !(q_prev > 0.0 && p_prev.is_finite()) {
                return false;
            }
            let (y, g) = linearised(scorer, k, p_prev / q_prev);
            let g = g / q_prev;
            let (phi, psi) = row.split_at_mut(lm);
            basis::eval_2d(basis, m, r, s, phi);
            basis::eval_2d(basis, n, r, s, psi);
            phi.iter_mut().for_each(|v| *v *= g);
            psi.iter_mut().for_each(|v| *v *= -g * y);
            true
        };
        let current = in_units_of_q(&surface, surface.parts(0.0, 0.0).1);
        let make = |numerator: Vec<f64>, denominator: Vec<f64>| Rational2 {
            basis,
            num_degree: m,
            den_degree: n,
            numerator,
            denominator,
        };
        let solve = |extra: &[(Vec<f64>, f64)]| {
            let all: Vec<(Vec<f64>, f64)> =
                eqs.iter().cloned().chain(extra.iter().cloned()).collect();
            sk_step(scorer.len(), (lm, ln), &row_at, &reg, &all)
        };
        let Some(next) = constrained_step(
            &solve,
            &current,
            lm,
            &make,
            &|r| valid_on(r, &pin_points, eps_q),
            &|target| pins(target, &current, lm, &pin_points, eps_q),
        ) else {
            break;
        };
        let e = score(&next);
        surface = next;
        if e >= best {
            break;
        }
        best = e;
        kept = surface.clone();
    }
    // The line search checked the coarser pin grid; the result must pass the dense one.
    if valid_surface(&kept, eps_q) {
        (kept, best)
    } else {
        let e = score(&start);
        (start, e)
    }
}

/// Raises a polished surface's degrees one at a time by Gauss–Newton alone: each
/// neighbour (m + 1, n) or (m, n + 1) within `budget` coefficients starts from the
/// current surface padded with zero coefficients (the same function: graded terms of a
/// higher degree come after those of a lower one) and is refined; the best neighbour is
/// kept while it lowers `Elog` by at least 0.5 %. `score` is the start's mean square.
pub(crate) fn climb_surface(
    scorer: &ChannelScorer,
    start: Rational2,
    score: f64,
    budget: usize,
    eps_q: f64,
) -> (Rational2, f64) {
    let (mut current, mut best) = (start, score);
    loop {
        let (m, n) = (current.num_degree, current.den_degree);
        let neighbours: Vec<(u32, u32)> = [(m + 1, n), (m, n + 1)]
            .into_iter()
            .filter(|&(a, b)| {
                a <= basis::MAX_DEGREE
                    && b <= basis::MAX_DEGREE
                    && basis::count_2d(a) + basis::count_2d(b) <= budget
            })
            .collect();
        let tried: Vec<(Rational2, f64)> = neighbours
            .iter()
            .map(|&(a, b)| {
                let mut padded = current.clone();
                padded.num_degree = a;
                padded.den_degree = b;
                padded.numerator.resize(basis::count_2d(a), 0.0);
                padded.denominator.resize(basis::count_2d(b), 0.0);
                refine_surface(scorer, padded, eps_q)
            })
            .collect();
        let Some((next, e)) = tried.into_iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
            break;
        };
        // Elog is the square root of the mean square: 0.5 % of Elog is ~1 % of it.
        if e < best * 0.99 {
            (current, best) = (next, e);
        } else {
            break;
        }
    }
    (current, best)
}

/// Pole-free (Q ≥ ε_Q/2) and non-negative (to 1e-6 of the curve's maximum) on the
/// dense check grid, as every fitted curve must be.
pub(super) fn valid_curve(curve: &Rational1, eps_q: f64) -> bool {
    let parts: Vec<(f64, f64)> = (0..CHECK_POINTS)
        .into_par_iter()
        .map(|i| curve.parts(i as f64 / (CHECK_POINTS - 1) as f64))
        .collect();
    valid_parts(&parts, eps_q)
}

/// The same on the DCA's dense triangle check grid.
fn valid_surface(rat: &Rational2, eps_q: f64) -> bool {
    let steps = CHECK_TRIANGLE_STEPS;
    let parts: Vec<(f64, f64)> = (0..=steps)
        .into_par_iter()
        .flat_map_iter(|i| {
            (0..=steps - i)
                .map(move |j| rat.parts(i as f64 / steps as f64, j as f64 / steps as f64))
        })
        .collect();
    valid_parts(&parts, eps_q)
}

/// Coefficients of a model as (p, q) slices, for checks on precomputed basis values.
pub(super) trait Coefficients {
    fn pq(&self) -> (&[f64], &[f64]);
}

impl Coefficients for Rational1 {
    fn pq(&self) -> (&[f64], &[f64]) {
        (&self.numerator, &self.denominator)
    }
}

impl Coefficients for Rational2 {
    fn pq(&self) -> (&[f64], &[f64]) {
        (&self.numerator, &self.denominator)
    }
}

/// The coefficients (p, q) divided by `q0`: in the units where the refit's
/// normalisation (Q = 1 at its reference point) holds.
pub(super) fn in_units_of_q<M: Coefficients>(model: &M, q0: f64) -> Vec<f64> {
    let (p, q) = model.pq();
    p.iter().chain(q).map(|v| v / q0).collect()
}

/// The validity test at `points` (basis values (φ, ψ) per point, in the model's own
/// variable): the coarse check of the line search.
pub(super) fn valid_on<M: Coefficients>(
    model: &M,
    points: &[(Vec<f64>, Vec<f64>)],
    eps_q: f64,
) -> bool {
    let (p, q) = model.pq();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>();
    let parts: Vec<(f64, f64)> = points
        .iter()
        .map(|(phi, psi)| (dot(phi, p), dot(psi, q)))
        .collect();
    valid_parts(&parts, eps_q)
}

fn valid_parts(parts: &[(f64, f64)], eps_q: f64) -> bool {
    let max = parts
        .iter()
        .map(|(p, q)| (p / q).abs())
        .fold(0.0f64, f64::max);
    max.is_finite()
        && parts
            .iter()
            .all(|&(p, q)| q >= eps_q / 2.0 && p.is_finite() && p >= -1e-6 * max * q)
}
