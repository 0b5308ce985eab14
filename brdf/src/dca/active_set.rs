//! The LP of one DCA step and the active set that solves it: the rows of every data
//! and domain point, of which only those the iterate violates enter the LP (cutting
//! planes), with the bounds that keep each working-set LP bounded and well scaled.

use std::time::Instant;

use super::RationalProblem;
use crate::basis::Basis;
use crate::error::{BrdfError, Result};
use crate::lp::{DenseLp, LpBackend};

// Bounds that keep every working-set LP bounded and well scaled. With values ≤ 1 and
// |q_j| ≤ 1, |P| ≤ (1 + δ)·|Q| on the data, so numerator coefficients stay small in a
// well-conditioned basis (Chebyshev coefficients of a function bounded by B are ≤ 2B);
// monomials need far more room. The Papamarkos LP scales Q ≥ 1 instead of |q| ≤ 1.
const Z_BOUND: f64 = 1e3;
const Q_BOUND_PAPAMARKOS: f64 = 1e3;

fn p_bound(basis: Basis) -> f64 {
    match basis {
        Basis::Chebyshev => 1e3,
        Basis::Bernstein => 1e4,
        Basis::Monomial => 1e7,
    }
}
// A row counts as violated past this (values are normalised to max 1).
pub(super) const ROW_TOL: f64 = 1e-9;
const MAX_ROUNDS: usize = 500;
// Working-set rows kept between DCA steps: data rows whose error is at least this share
// of δ, positivity rows within this share of their bound. Pruning made paper's default
// fit 1.4–1.9× faster in its DCA stage with the same result (docs/benchmarks.md).
const PRUNE_ERROR: f64 = 0.3;
const PRUNE_POSITIVE: f64 = 0.05;
// One active-set LP takes about a millisecond; a simplex stalled on a degenerate LP is
// cut off here and the other backend gets the LP.
const LP_TIME_LIMIT: std::time::Duration = std::time::Duration::from_millis(500);

pub(super) fn matvec(a: &[f64], cols: usize, x: &[f64], out: &mut Vec<f64>) {
    out.clear();
    out.extend(
        a.chunks_exact(cols)
            .map(|row| row.iter().zip(x).map(|(u, v)| u * v).sum::<f64>()),
    );
}

/// Which LP a round builds.
#[derive(Debug, Clone, Copy)]
pub(super) enum Step<'a> {
    /// minimise z: |f Q − P| ≤ z, Q ≥ 1 on the domain (linearised L∞; Papamarkos-style start).
    Papamarkos,
    /// minimise z: |f Q − P| − δ Q ≤ z Q_i (one DCA step).
    Dca {
        delta: f64,
        q_prev_at_data: &'a [f64],
    },
}

/// The kinds of row: two error rows per data point, and the positivity rows P ≥ 0,
/// Q ≥ floor at data and domain points.
const KINDS: usize = 4;
const DATA_ERROR: usize = 0;
const DATA_POSITIVE: usize = 1;
const DOMAIN_P: usize = 2;
const DOMAIN_Q: usize = 3;

/// The active set: which rows of each kind are in the LP, in insertion order.
#[derive(Debug, Clone, Default)]
pub(super) struct WorkingSet {
    pub(super) rows: [Vec<usize>; KINDS],
    pub(super) member: [Vec<bool>; KINDS],
}

impl WorkingSet {
    pub(super) fn new(problem: &RationalProblem) -> Self {
        let (k, d) = (problem.data_len(), problem.domain_len());
        let mut ws = WorkingSet {
            rows: Default::default(),
            member: [
                vec![false; k],
                vec![false; k],
                vec![false; d],
                vec![false; d],
            ],
        };
        // Start from evenly spread points, the ends included. (Putting a whole small
        // data set in from the start saves rounds but makes every LP larger: slower
        // with microlp, measured on the curves of a MERL fit.)
        let want = problem.m + problem.n + 1;
        for i in spread(k, 2 * want) {
            ws.add(DATA_ERROR, i);
        }
        for i in spread(d, want) {
            ws.add(DOMAIN_Q, i);
            ws.add(DOMAIN_P, i);
        }
        ws
    }
    pub(super) fn add(&mut self, kind: usize, i: usize) {
        if !self.member[kind][i] {
            self.member[kind][i] = true;
            self.rows[kind].push(i);
        }
    }
    /// Drops the rows far from active at the iterate (p, q) with error δ: data rows whose
    /// weighted error is below `PRUNE_ERROR`·δ, positivity rows whose P or Q is well
    /// clear of its bound. The next LP is then smaller; a dropped row that the LP would
    /// violate comes back through the scan of every row.
    pub(super) fn prune(
        &mut self,
        problem: &RationalProblem,
        p: &[f64],
        q: &[f64],
        delta: f64,
        q_floor: f64,
    ) {
        let (m, n) = (problem.m, problem.n);
        let (mut p_at, mut q_at) = (Vec::new(), Vec::new());
        matvec(&problem.data_num, m, p, &mut p_at);
        matvec(&problem.data_den, n, q, &mut q_at);
        let keep_data = |k: usize| {
            let err = (problem.values[k] - p_at[k] / q_at[k]).abs() / problem.weight(k);
            // A NaN error (Q = 0 at a data point) keeps its row.
            err.is_nan() || err >= PRUNE_ERROR * delta
        };
        let p_scale = p_at.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let near_p = |v: f64| v <= PRUNE_POSITIVE * p_scale;
        let near_q = |v: f64| v <= (1.0 + PRUNE_POSITIVE) * q_floor;
        let data_pos: Vec<bool> = (0..problem.data_len())
            .map(|k| near_p(p_at[k]) || near_q(q_at[k]))
            .collect();
        let data_keep: Vec<bool> = (0..problem.data_len()).map(keep_data).collect();
        matvec(&problem.domain_num, m, p, &mut p_at);
        matvec(&problem.domain_den, n, q, &mut q_at);
        let filters: [&dyn Fn(usize) -> bool; KINDS] = [
            &|k| data_keep[k],
            &|k| data_pos[k],
            &|d| near_p(p_at[d]),
            &|d| near_q(q_at[d]),
        ];
        for kind in 0..KINDS {
            let rows = std::mem::take(&mut self.rows[kind]);
            for i in rows {
                if filters[kind](i) {
                    self.rows[kind].push(i);
                } else {
                    self.member[kind][i] = false;
                }
            }
        }
    }
    pub(super) fn sizes(&self) -> (usize, usize) {
        (
            self.rows[DATA_ERROR].len() + self.rows[DATA_POSITIVE].len(),
            self.rows[DOMAIN_P].len() + self.rows[DOMAIN_Q].len(),
        )
    }
}

fn spread(len: usize, want: usize) -> Vec<usize> {
    if len == 0 {
        return Vec::new();
    }
    if len <= want {
        return (0..len).collect();
    }
    (0..want)
        .map(|i| i * (len - 1) / (want - 1).max(1))
        .collect()
}

/// Solves one LP of `step` over the whole row set by an active set.
pub(super) fn solve_step(
    problem: &RationalProblem,
    step: Step<'_>,
    eps_q: f64,
    ws: &mut WorkingSet,
    backend: &mut LpBackend,
    lp_solves: &mut u64,
    deadline: Option<Instant>,
) -> Result<(Vec<f64>, Vec<f64>, f64)> {
    let (m, n) = (problem.m, problem.n);
    let cols = m + n + 1;
    let lp_step = LpStep::new(problem, step, eps_q);
    let batch = (2 * cols).max(8);
    for _round in 0..MAX_ROUNDS {
        let lp = lp_step.build(ws);
        *lp_solves += 1;
        // An interior-point solve can stall on a degenerate working set; a simplex
        // backend, where compiled in, gets the same LP before the step is given up.
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return Err(BrdfError::Lp(
                "the time budget ran out inside a DCA step".into(),
            ));
        }
        let x = solve_with_fallback(&lp, backend, lp_solves)?;
        let (p, rest) = x.split_at(m);
        let (q, z) = (&rest[..n], rest[n]);
        let mut worst = lp_step.violations(ws, p, q, z);
        if worst.iter().all(Vec::is_empty) {
            return Ok((p.to_vec(), q.to_vec(), z));
        }
        for (kind, list) in worst.iter_mut().enumerate() {
            list.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            for &(_, i) in list.iter().take(batch) {
                ws.add(kind, i);
            }
        }
    }
    Err(BrdfError::Lp(format!(
        "the active set did not settle within {MAX_ROUNDS} rounds"
    )))
}

/// A backend that fails (or stalls past LP_TIME_LIMIT) hands this LP, and the rest of
/// the run, to the other backend.
fn solve_with_fallback(
    lp: &DenseLp,
    backend: &mut LpBackend,
    lp_solves: &mut u64,
) -> Result<Vec<f64>> {
    match lp.solve(*backend, Some(LP_TIME_LIMIT)) {
        Ok(x) => Ok(x),
        Err(e) => match LpBackend::available().into_iter().find(|b| b != backend) {
            Some(other) => {
                *lp_solves += 1;
                let x = lp.solve(other, Some(LP_TIME_LIMIT)).map_err(|_| e)?;
                *backend = other;
                Ok(x)
            }
            None => Err(e),
        },
    }
}

/// One step's LP over (p, q, z): its bounds, and its rows for a working set.
struct LpStep<'a> {
    problem: &'a RationalProblem,
    step: Step<'a>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Q ≥ q_floor at every point: 1 for Papamarkos, ε_Q for a DCA step.
    q_floor: f64,
}

impl<'a> LpStep<'a> {
    fn new(problem: &'a RationalProblem, step: Step<'a>, eps_q: f64) -> LpStep<'a> {
        let (m, n) = (problem.m, problem.n);
        let (q_lo, q_hi, z_lo, q_floor, pb) = match step {
            Step::Papamarkos => (
                -Q_BOUND_PAPAMARKOS,
                Q_BOUND_PAPAMARKOS,
                0.0,
                1.0,
                p_bound(problem.basis) * Q_BOUND_PAPAMARKOS,
            ),
            Step::Dca { .. } => (-1.0, 1.0, f64::NEG_INFINITY, eps_q, p_bound(problem.basis)),
        };
        // Weighted errors can exceed the unweighted ones by max 1/w_k: z gets that room.
        let z_bound = Z_BOUND * problem.weighted_scale().max(1.0);
        let z_lo = z_lo.max(-z_bound);
        let mut lower = vec![-pb; m];
        lower.extend(std::iter::repeat_n(q_lo, n));
        lower.push(z_lo);
        let mut upper = vec![pb; m];
        upper.extend(std::iter::repeat_n(q_hi, n));
        upper.push(z_bound);
        LpStep {
            problem,
            step,
            lower,
            upper,
            q_floor,
        }
    }

    /// Row k: ±(f Q − P) − δ w_k Q ≤ z · w_k Q_i (SPEC §10); Papamarkos:
    /// |f Q − P| ≤ z w_k. Returns (δ w_k, the weight of z).
    fn weight(&self, k: usize) -> (f64, f64) {
        match self.step {
            Step::Papamarkos => (0.0, self.problem.weight(k)),
            Step::Dca {
                delta,
                q_prev_at_data,
            } => (
                delta * self.problem.weight(k),
                self.problem.weight(k) * q_prev_at_data[k],
            ),
        }
    }

    /// The LP over the working set's rows: minimise z.
    fn build(&self, ws: &WorkingSet) -> DenseLp {
        let problem = self.problem;
        let (m, n) = (problem.m, problem.n);
        let cols = m + n + 1;
        let mut objective = vec![0.0; cols];
        objective[cols - 1] = 1.0;
        let mut lp = DenseLp::new(self.lower.clone(), self.upper.clone(), objective);
        for &k in &ws.rows[DATA_ERROR] {
            let phi = &problem.data_num[k * m..(k + 1) * m];
            let psi = &problem.data_den[k * n..(k + 1) * n];
            let f = problem.values[k];
            // (f − δw_k)·Q − P ≤ z·w and P − (f + δw_k)·Q ≤ z·w, with w = w_k·Q_i(x_k)
            // (δ = 0, w = w_k for Papamarkos).
            let (delta, w) = self.weight(k);
            let mut plus = Vec::with_capacity(cols);
            plus.extend(phi.iter().map(|v| -v));
            plus.extend(psi.iter().map(|v| (f - delta) * v));
            plus.push(-w);
            lp.rows_le.push((plus, 0.0));
            let mut minus = Vec::with_capacity(cols);
            minus.extend_from_slice(phi);
            minus.extend(psi.iter().map(|v| -(f + delta) * v));
            minus.push(-w);
            lp.rows_le.push((minus, 0.0));
        }
        let positivity = [
            (DATA_POSITIVE, &problem.data_num, &problem.data_den),
            (DOMAIN_P, &problem.domain_num, &problem.domain_den),
            (DOMAIN_Q, &problem.domain_num, &problem.domain_den),
        ];
        for (kind, num, den) in positivity {
            for &i in &ws.rows[kind] {
                let mut row = vec![0.0; cols];
                if kind == DOMAIN_Q {
                    // −Q ≤ −floor
                    for (dst, v) in row[m..m + n].iter_mut().zip(&den[i * n..(i + 1) * n]) {
                        *dst = -v;
                    }
                    lp.rows_le.push((row, -self.q_floor));
                } else {
                    // −P ≤ 0, and at data points also −Q ≤ −floor
                    for (dst, v) in row[..m].iter_mut().zip(&num[i * m..(i + 1) * m]) {
                        *dst = -v;
                    }
                    lp.rows_le.push((row, 0.0));
                    if kind == DATA_POSITIVE {
                        let mut qrow = vec![0.0; cols];
                        for (dst, v) in qrow[m..m + n].iter_mut().zip(&den[i * n..(i + 1) * n]) {
                            *dst = -v;
                        }
                        lp.rows_le.push((qrow, -self.q_floor));
                    }
                }
            }
        }
        for (a, b) in &problem.equalities {
            let mut row = a.clone();
            row.push(0.0);
            lp.rows_eq.push((row, *b));
        }
        lp
    }

    /// Every row outside the working set that (p, q, z) violates, by kind, with its
    /// violation.
    fn violations(
        &self,
        ws: &WorkingSet,
        p: &[f64],
        q: &[f64],
        z: f64,
    ) -> [Vec<(f64, usize)>; KINDS] {
        let problem = self.problem;
        let (m, n) = (problem.m, problem.n);
        let (mut p_at, mut q_at) = (Vec::new(), Vec::new());
        let mut worst: [Vec<(f64, usize)>; KINDS] = Default::default();
        matvec(&problem.data_num, m, p, &mut p_at);
        matvec(&problem.data_den, n, q, &mut q_at);
        for k in 0..problem.data_len() {
            let (f, pk, qk) = (problem.values[k], p_at[k], q_at[k]);
            if !ws.member[DATA_ERROR][k] {
                let (delta, w) = self.weight(k);
                let v = ((f - delta) * qk - pk - z * w).max(pk - (f + delta) * qk - z * w);
                if v > ROW_TOL {
                    worst[DATA_ERROR].push((v, k));
                }
            }
            if !ws.member[DATA_POSITIVE][k] {
                let v = (-pk).max(self.q_floor - qk);
                if v > ROW_TOL {
                    worst[DATA_POSITIVE].push((v, k));
                }
            }
        }
        matvec(&problem.domain_num, m, p, &mut p_at);
        matvec(&problem.domain_den, n, q, &mut q_at);
        for d in 0..problem.domain_len() {
            if !ws.member[DOMAIN_P][d] && -p_at[d] > ROW_TOL {
                worst[DOMAIN_P].push((-p_at[d], d));
            }
            if !ws.member[DOMAIN_Q][d] && self.q_floor - q_at[d] > ROW_TOL {
                worst[DOMAIN_Q].push((self.q_floor - q_at[d], d));
            }
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::super::max_error;
    use super::*;

    #[test]
    fn pruning_keeps_the_rows_near_active_and_the_membership_in_step() {
        // f(x) = √(x + 0.01) against the line P = 0.1 + x (Q = 1): the error is largest at
        // the ends, and P, Q are far from their bounds everywhere.
        let xs: Vec<f64> = (0..200).map(|i| i as f64 / 199.0).collect();
        let fs: Vec<f64> = xs.iter().map(|x| (x + 0.01).sqrt()).collect();
        let domain: Vec<f64> = (0..1025).map(|i| i as f64 / 1024.0).collect();
        let problem = RationalProblem::new_1d(Basis::Monomial, (1, 0), &xs, &fs, &domain);
        let (p, q) = (vec![0.1, 1.0], vec![1.0]);
        let mut q_at = Vec::new();
        let delta = max_error(&problem, &p, &q, &mut q_at);
        let mut ws = WorkingSet::new(&problem);
        for k in 0..problem.data_len() {
            ws.add(DATA_ERROR, k);
            ws.add(DATA_POSITIVE, k);
        }
        ws.prune(&problem, &p, &q, delta, 1e-4);
        let err = |k: usize| (fs[k] - (0.1 + xs[k])).abs();
        let worst = (0..xs.len())
            .max_by(|&a, &b| err(a).total_cmp(&err(b)))
            .unwrap();
        assert!(ws.member[DATA_ERROR][worst], "the worst point stays");
        assert!(!ws.rows[DATA_ERROR].is_empty() && ws.rows[DATA_ERROR].len() < xs.len());
        for &k in &ws.rows[DATA_ERROR] {
            assert!(
                err(k) >= PRUNE_ERROR * delta * (1.0 - 1e-12),
                "row {k} kept"
            );
        }
        // P ≥ 0.1 and Q = 1 are far from P ≥ 0 and Q ≥ ε_Q: no positivity row is kept.
        for kind in [DATA_POSITIVE, DOMAIN_P, DOMAIN_Q] {
            assert!(ws.rows[kind].is_empty(), "kind {kind}: {:?}", ws.rows[kind]);
        }
        for kind in 0..KINDS {
            let members = ws.member[kind].iter().filter(|&&m| m).count();
            assert_eq!(members, ws.rows[kind].len(), "kind {kind}");
        }
    }
}
