//! A small dense linear program and the backends that solve it through `good_lp`.
//! The DCA builds one of these per active-set round; which backend runs is a runtime
//! choice among the ones compiled in (see `docs/benchmarks.md` for why microlp is the
//! default).
//!
//! The DCA's LPs have about ten columns and ten to fifty times as many rows. A revised
//! simplex keeps a basis as large as the row count, so microlp is given the *dual* of
//! such an LP instead (one equality row per primal column, one column per primal row:
//! a basis of ten), and the primal solution is recovered from the rows the dual makes
//! active, then checked against the primal rows and the dual's objective. Whatever the
//! check refuses (a degenerate dual, too few independent active rows) is solved as given.

use std::sync::OnceLock;
use std::time::Duration;

#[cfg(any(feature = "lp-microlp", feature = "lp-highs"))]
use good_lp::WithTimeLimit;
use good_lp::{Expression, ProblemVariables, Solution, Solver, SolverModel, Variable, variable};

use crate::error::{BrdfError, Result};

/// An LP backend compiled into this build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LpBackend {
    /// Clarabel: pure-Rust interior point.
    Clarabel,
    /// microlp: pure-Rust simplex.
    Microlp,
    /// HiGHS: C++ (feature `lp-highs`).
    Highs,
}

impl LpBackend {
    pub fn name(self) -> &'static str {
        match self {
            LpBackend::Clarabel => "clarabel",
            LpBackend::Microlp => "microlp",
            LpBackend::Highs => "highs",
        }
    }

    /// The backends this process can run, the default first: microlp, which is the
    /// fastest on the DCA's small active-set LPs (docs/benchmarks.md), then Clarabel,
    /// which also serves as the fallback when an LP fails. These are the ones compiled in,
    /// narrowed by [`BACKENDS_ENV`] where it is set.
    pub fn available() -> Vec<LpBackend> {
        Self::available_here().to_vec()
    }

    /// Whether this process may run the backend (see [`LpBackend::available`]).
    pub fn is_available(self) -> bool {
        Self::available_here().contains(&self)
    }

    fn available_here() -> &'static [LpBackend] {
        static AVAILABLE: OnceLock<Vec<LpBackend>> = OnceLock::new();
        AVAILABLE.get_or_init(|| {
            let only = std::env::var(BACKENDS_ENV).ok();
            narrowed(Self::compiled(), only.as_deref())
        })
    }

    /// The backends compiled into this build, the default first.
    pub fn compiled() -> Vec<LpBackend> {
        let mut out = Vec::new();
        if cfg!(feature = "lp-microlp") {
            out.push(LpBackend::Microlp);
        }
        if cfg!(feature = "lp-clarabel") {
            out.push(LpBackend::Clarabel);
        }
        if cfg!(feature = "lp-highs") {
            out.push(LpBackend::Highs);
        }
        out
    }

    /// Parses a backend name, refusing one that is not compiled in.
    pub fn parse(name: &str) -> Result<LpBackend> {
        let all = Self::available();
        all.iter()
            .copied()
            .find(|b| b.name() == name)
            .ok_or_else(|| {
                let names: Vec<_> = all.iter().map(|b| b.name()).collect();
                BrdfError::param(
                    "lp-backend",
                    format!(
                        "{name:?} is not available; this build has {}",
                        names.join(", ")
                    ),
                )
            })
    }
}

/// `SPECULA_LP_BACKENDS=microlp` (a comma-separated list of names) makes the process run
/// as a build with only those backends would: [`LpBackend::available`] lists no other, so
/// neither the default, nor the fallback, nor a solve asks for one. The test command runs
/// the library's and the DCA's tests so with each backend alone, on the build it has.
pub const BACKENDS_ENV: &str = "SPECULA_LP_BACKENDS";

/// `compiled` narrowed to the names in `only` (all of them where `only` is unset or blank).
fn narrowed(compiled: Vec<LpBackend>, only: Option<&str>) -> Vec<LpBackend> {
    let Some(only) = only.map(str::trim).filter(|s| !s.is_empty()) else {
        return compiled;
    };
    let names: Vec<&str> = only.split(',').map(str::trim).collect();
    compiled
        .into_iter()
        .filter(|b| names.contains(&b.name()))
        .collect()
}

impl Default for LpBackend {
    fn default() -> Self {
        Self::available()
            .first()
            .copied()
            .unwrap_or(LpBackend::Clarabel)
    }
}

/// minimise c·x subject to A_le·x ≤ b_le, A_eq·x = b_eq, lower ≤ x ≤ upper.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DenseLp {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub objective: Vec<f64>,
    pub rows_le: Vec<(Vec<f64>, f64)>,
    pub rows_eq: Vec<(Vec<f64>, f64)>,
}

impl DenseLp {
    /// An LP in `cols` variables with the given bounds and objective and no rows.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>, objective: Vec<f64>) -> Self {
        DenseLp {
            lower,
            upper,
            objective,
            rows_le: Vec::new(),
            rows_eq: Vec::new(),
        }
    }

    /// Solves it with `backend`; returns x. `time_limit` bounds one solve: a simplex
    /// can stall on a degenerate LP, and the caller then falls back or stops.
    pub fn solve(&self, backend: LpBackend, time_limit: Option<Duration>) -> Result<Vec<f64>> {
        if backend == LpBackend::Microlp
            && self.rows_le.len() >= DUAL_ROW_RATIO * self.objective.len()
            && let Some(x) = self.solve_dual(backend, time_limit)
        {
            return Ok(x);
        }
        self.solve_primal(backend, time_limit)
    }

    /// Solves the LP as given.
    pub fn solve_primal(
        &self,
        backend: LpBackend,
        time_limit: Option<Duration>,
    ) -> Result<Vec<f64>> {
        // Clarabel has its own iteration cap and takes no time limit.
        #[cfg(any(feature = "lp-microlp", feature = "lp-highs"))]
        let secs = time_limit.map(|d| d.as_secs_f64().max(1e-3));
        #[cfg(not(any(feature = "lp-microlp", feature = "lp-highs")))]
        let _ = time_limit;
        if !backend.is_available() {
            return Err(BrdfError::Lp(format!(
                "backend {} is not available in this process ({BACKENDS_ENV})",
                backend.name()
            )));
        }
        match backend {
            #[cfg(feature = "lp-clarabel")]
            LpBackend::Clarabel => {
                // An interior point method has its own iteration cap (200); it cannot cycle.
                let (model, xs) = self.build(good_lp::solvers::clarabel::clarabel);
                solve_model(model, &xs)
            }
            #[cfg(feature = "lp-microlp")]
            LpBackend::Microlp => {
                let (model, xs) = self.build(good_lp::solvers::microlp::microlp);
                match secs {
                    Some(t) => solve_model(model.with_time_limit(t), &xs),
                    None => solve_model(model, &xs),
                }
            }
            #[cfg(feature = "lp-highs")]
            LpBackend::Highs => {
                let (model, xs) = self.build(good_lp::solvers::highs::highs);
                match secs {
                    Some(t) => solve_model(model.with_time_limit(t), &xs),
                    None => solve_model(model, &xs),
                }
            }
            #[allow(unreachable_patterns)]
            other => Err(BrdfError::Lp(format!(
                "backend {} is not compiled in",
                other.name()
            ))),
        }
    }

    /// The dual of this LP (`DualLp::of`) solved by `backend`, and x recovered from it; `None`
    /// where the dual fails or x does not check out against this LP.
    fn solve_dual(&self, backend: LpBackend, time_limit: Option<Duration>) -> Option<Vec<f64>> {
        let dual = DualLp::of(self);
        let y = dual.lp.solve_primal(backend, time_limit).ok()?;
        let x = dual.recover(self, &y)?;
        self.accepts(&x, -dot(&dual.lp.objective, &y)).then_some(x)
    }

    /// Whether `x` is feasible for this LP and its objective is `bound` (the dual's), both
    /// to a relative [`CHECK_TOL`]: weak duality makes such an x optimal.
    fn accepts(&self, x: &[f64], bound: f64) -> bool {
        let near = |lhs: f64, rhs: f64, size: f64| lhs - rhs <= CHECK_TOL * (1.0 + size);
        let size = |row: &[f64]| row.iter().zip(x).map(|(a, v)| (a * v).abs()).sum::<f64>();
        let bounds = x
            .iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(&v, (&lo, &hi))| near(lo, v, lo.abs()) && near(v, hi, hi.abs()));
        let le = self
            .rows_le
            .iter()
            .all(|(row, b)| near(dot(row, x), *b, size(row) + b.abs()));
        let eq = self.rows_eq.iter().all(|(row, b)| {
            let (lhs, scale) = (dot(row, x), size(row) + b.abs());
            near(lhs, *b, scale) && near(*b, lhs, scale)
        });
        let objective = dot(&self.objective, x);
        let gap =
            (objective - bound).abs() <= CHECK_TOL * (1.0 + size(&self.objective) + bound.abs());
        x.iter().all(|v| v.is_finite()) && bounds && le && eq && gap
    }

    fn build<S: Solver>(&self, solver: S) -> (S::Model, Vec<Variable>) {
        let mut vars = ProblemVariables::new();
        let xs: Vec<Variable> = self
            .lower
            .iter()
            .zip(&self.upper)
            .map(|(&lo, &hi)| {
                let mut def = variable();
                if lo.is_finite() {
                    def = def.min(lo);
                }
                if hi.is_finite() {
                    def = def.max(hi);
                }
                vars.add(def)
            })
            .collect();
        let expr = |coeffs: &[f64]| {
            let mut e = Expression::with_capacity(coeffs.len());
            for (c, x) in coeffs.iter().zip(&xs) {
                if *c != 0.0 {
                    e.add_mul(*c, *x);
                }
            }
            e
        };
        let mut model = vars.minimise(expr(&self.objective)).using(solver);
        for (row, rhs) in &self.rows_le {
            model.add_constraint(expr(row).leq(*rhs));
        }
        for (row, rhs) in &self.rows_eq {
            model.add_constraint(expr(row).eq(*rhs));
        }
        (model, xs)
    }
}

/// The dual is used where the LP has at least this many `≤` rows per column.
const DUAL_ROW_RATIO: usize = 4;
/// Relative tolerance of the check of a primal solution recovered from the dual.
const CHECK_TOL: f64 = 1e-7;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// What a dual variable stands for in the primal.
#[derive(Debug, Clone, Copy)]
enum DualOf {
    /// the `≤` row i (y_i ≥ 0)
    Le(usize),
    /// the equality row k (μ_k free)
    Eq(usize),
    /// x_j ≤ upper_j (α_j ≥ 0)
    Upper(usize),
    /// x_j ≥ lower_j (β_j ≥ 0)
    Lower(usize),
}

/// The dual of `min c·x : A x ≤ b, E x = e, l ≤ x ≤ u`, from its Lagrangian
/// c·x + y·(A x − b) + μ·(E x − e) + α·(x − u) + β·(l − x):
///
///   min b·y + e·μ + u·α − l·β   subject to   Aᵀy + Eᵀμ + α − β = −c,   y, α, β ≥ 0
///
/// (the negative of the dual's maximisation), with α_j or β_j left out where that bound
/// is infinite.
struct DualLp {
    lp: DenseLp,
    of: Vec<DualOf>,
}

impl DualLp {
    fn of(primal: &DenseLp) -> DualLp {
        let cols = primal.objective.len();
        let mut of: Vec<DualOf> = (0..primal.rows_le.len()).map(DualOf::Le).collect();
        of.extend((0..primal.rows_eq.len()).map(DualOf::Eq));
        of.extend(
            (0..cols)
                .filter(|&j| primal.upper[j].is_finite())
                .map(DualOf::Upper),
        );
        of.extend(
            (0..cols)
                .filter(|&j| primal.lower[j].is_finite())
                .map(DualOf::Lower),
        );
        let mut lower = Vec::with_capacity(of.len());
        let mut objective = Vec::with_capacity(of.len());
        for &d in &of {
            let (lo, cost) = match d {
                DualOf::Le(i) => (0.0, primal.rows_le[i].1),
                DualOf::Eq(k) => (f64::NEG_INFINITY, primal.rows_eq[k].1),
                DualOf::Upper(j) => (0.0, primal.upper[j]),
                DualOf::Lower(j) => (0.0, -primal.lower[j]),
            };
            lower.push(lo);
            objective.push(cost);
        }
        let mut lp = DenseLp::new(lower, vec![f64::INFINITY; of.len()], objective);
        // Row j: Σ_i A_ij y_i + Σ_k E_kj μ_k + α_j − β_j = −c_j.
        for j in 0..cols {
            let row: Vec<f64> = of
                .iter()
                .map(|&d| match d {
                    DualOf::Le(i) => primal.rows_le[i].0[j],
                    DualOf::Eq(k) => primal.rows_eq[k].0[j],
                    DualOf::Upper(jj) => f64::from(u8::from(jj == j)),
                    DualOf::Lower(jj) => -f64::from(u8::from(jj == j)),
                })
                .collect();
            lp.rows_eq.push((row, -primal.objective[j]));
        }
        DualLp { lp, of }
    }

    /// x from complementary slackness: every equality row, and every row or bound whose
    /// dual variable is positive, holds with equality at the optimum. Taken in order of
    /// decreasing dual value, the first `cols` independent ones fix x; `None` where fewer
    /// than `cols` are independent (a degenerate dual).
    fn recover(&self, primal: &DenseLp, y: &[f64]) -> Option<Vec<f64>> {
        let cols = primal.objective.len();
        let largest = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // Equality rows always hold: they rank first.
        let mut tight: Vec<(f64, DualOf)> = self
            .of
            .iter()
            .zip(y)
            .map(|(&d, &v)| match d {
                DualOf::Eq(_) => (f64::INFINITY, d),
                _ => (v, d),
            })
            .filter(|&(v, _)| v > 1e-12 * largest)
            .collect();
        tight.sort_by(|a, b| b.0.total_cmp(&a.0));
        let unit =
            |j: usize| -> Vec<f64> { (0..cols).map(|i| f64::from(u8::from(i == j))).collect() };
        let equations = tight.into_iter().map(|(_, d)| match d {
            DualOf::Le(i) => (primal.rows_le[i].0.clone(), primal.rows_le[i].1),
            DualOf::Eq(k) => (primal.rows_eq[k].0.clone(), primal.rows_eq[k].1),
            DualOf::Upper(j) => (unit(j), primal.upper[j]),
            DualOf::Lower(j) => (unit(j), primal.lower[j]),
        });
        solve_independent(equations, cols)
    }
}

/// Solves the first `cols` linearly independent equations a·x = b of `equations` by
/// Gaussian elimination with partial pivoting (each new row is reduced against the
/// pivots taken so far, and kept only if something of it remains).
fn solve_independent(
    equations: impl Iterator<Item = (Vec<f64>, f64)>,
    cols: usize,
) -> Option<Vec<f64>> {
    // Reduced rows (a, b) with their pivot column.
    let mut pivots: Vec<(usize, Vec<f64>, f64)> = Vec::with_capacity(cols);
    for (mut a, mut b) in equations {
        if pivots.len() == cols {
            break;
        }
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale == 0.0 || !scale.is_finite() {
            continue;
        }
        for (p, pa, pb) in &pivots {
            let f = a[*p] / pa[*p];
            if f != 0.0 {
                for (v, w) in a.iter_mut().zip(pa) {
                    *v -= f * w;
                }
                b -= f * pb;
            }
        }
        let (p, top) = a.iter().enumerate().fold((0, 0.0f64), |(bi, bv), (i, v)| {
            if v.abs() > bv { (i, v.abs()) } else { (bi, bv) }
        });
        if top > 1e-10 * scale {
            pivots.push((p, a, b));
        }
    }
    if pivots.len() < cols {
        return None;
    }
    // Back substitution, last pivot first: each row has zeros in the earlier pivots' columns.
    let mut x = vec![0.0; cols];
    for k in (0..cols).rev() {
        let (p, a, b) = &pivots[k];
        let rest: f64 = pivots[k + 1..].iter().map(|(q, _, _)| a[*q] * x[*q]).sum();
        x[*p] = (b - rest) / a[*p];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

fn solve_model<M: SolverModel>(model: M, xs: &[Variable]) -> Result<Vec<f64>>
where
    M::Error: std::fmt::Display,
{
    let solution = model.solve().map_err(|e| BrdfError::Lp(e.to_string()))?;
    let x: Vec<f64> = xs.iter().map(|v| solution.value(*v)).collect();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(BrdfError::Lp(
            "the solver returned a non-finite solution".into(),
        ));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min z : |f(x_k) − Σ_j a_j x_k^j| ≤ z, |a_j| ≤ 10 (discrete Chebyshev fit of eˣ by
    /// a cubic at 80 points), and its equality-constrained variant a_0 = 1: many more rows
    /// than columns, so microlp gets the dual.
    fn chebyshev_lp(pinned: bool) -> DenseLp {
        let cols = 5;
        let mut lower = vec![-10.0; cols];
        lower[cols - 1] = f64::NEG_INFINITY;
        let mut upper = vec![10.0; cols];
        upper[cols - 1] = f64::INFINITY;
        let mut objective = vec![0.0; cols];
        objective[cols - 1] = 1.0;
        let mut lp = DenseLp::new(lower, upper, objective);
        for k in 0..80 {
            let x = -1.0 + 2.0 * k as f64 / 79.0;
            let powers: Vec<f64> = (0..cols - 1).map(|j| x.powi(j as i32)).collect();
            let mut plus: Vec<f64> = powers.iter().map(|v| -v).collect();
            plus.push(-1.0);
            lp.rows_le.push((plus, -x.exp()));
            let mut minus = powers.clone();
            minus.push(-1.0);
            lp.rows_le.push((minus, x.exp()));
        }
        if pinned {
            lp.rows_eq.push((vec![1.0, 0.0, 0.0, 0.0, 0.0], 1.0));
        }
        lp
    }

    #[test]
    fn the_dual_path_matches_the_primal_solve() {
        let Some(&backend) = LpBackend::available().first() else {
            return;
        };
        for pinned in [false, true] {
            let lp = chebyshev_lp(pinned);
            let primal = lp.solve_primal(backend, None).expect("primal solvable");
            let via_dual = if backend == LpBackend::Microlp {
                lp.solve_dual(backend, None).expect("the dual recovers x")
            } else {
                lp.solve(backend, None).expect("solvable")
            };
            let (zp, zd) = (primal[4], via_dual[4]);
            // The minimax error of a cubic to eˣ on [−1, 1] is about 5.5e-3.
            assert!(zp > 1e-3 && zp < 1e-2, "{zp}");
            assert!((zp - zd).abs() <= 1e-9 * (1.0 + zp), "{zp} vs {zd}");
            for (row, b) in &lp.rows_le {
                assert!(dot(row, &via_dual) <= b + 1e-9, "row violated");
            }
            if pinned {
                assert!((via_dual[0] - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn an_lp_the_check_refuses_is_solved_as_given() {
        // Infeasible: x ≤ −1 and x ≥ 1 (as −x ≤ −1), repeated past the dual's row ratio.
        let mut lp = DenseLp::new(vec![-5.0], vec![5.0], vec![1.0]);
        for _ in 0..4 {
            lp.rows_le.push((vec![1.0], -1.0));
            lp.rows_le.push((vec![-1.0], -1.0));
        }
        for backend in LpBackend::available() {
            assert!(lp.solve(backend, None).is_err(), "{backend:?}");
        }
        // Degenerate: every row the same, so one independent active row fixes x.
        let mut lp = DenseLp::new(vec![0.0, 0.0], vec![3.0, 3.0], vec![-1.0, -1.0]);
        for _ in 0..10 {
            lp.rows_le.push((vec![1.0, 1.0], 2.0));
        }
        for backend in LpBackend::available() {
            let x = lp.solve(backend, None).expect("solvable");
            assert!((x[0] + x[1] - 2.0).abs() < 1e-7, "{backend:?} {x:?}");
        }
    }

    #[test]
    fn the_environment_narrows_the_backends_by_name() {
        let all = vec![LpBackend::Microlp, LpBackend::Clarabel];
        assert_eq!(narrowed(all.clone(), None), all);
        assert_eq!(narrowed(all.clone(), Some(" ")), all);
        assert_eq!(
            narrowed(all.clone(), Some("clarabel")),
            vec![LpBackend::Clarabel]
        );
        assert_eq!(
            narrowed(all.clone(), Some("clarabel, microlp")),
            all,
            "the order stays the build's: microlp is the default"
        );
        assert!(narrowed(all, Some("highs")).is_empty());
    }

    #[test]
    fn the_process_runs_only_the_backends_it_is_given() {
        let only = std::env::var(BACKENDS_ENV).ok();
        let available = LpBackend::available();
        assert_eq!(available, narrowed(LpBackend::compiled(), only.as_deref()));
        let lp = DenseLp::new(vec![0.0], vec![1.0], vec![1.0]);
        for backend in LpBackend::compiled() {
            let solved = lp.solve(backend, None);
            assert_eq!(solved.is_ok(), available.contains(&backend), "{backend:?}");
        }
    }

    #[test]
    fn every_backend_solves_a_small_lp() {
        // min −x − y  s.t.  x + 2y ≤ 4, 3x + y ≤ 6, x = y·1.5 − 0.5 … optimum at (1.6, 1.2)
        for backend in LpBackend::available() {
            let mut lp = DenseLp::new(vec![0.0, 0.0], vec![f64::INFINITY; 2], vec![-1.0, -1.0]);
            lp.rows_le.push((vec![1.0, 2.0], 4.0));
            lp.rows_le.push((vec![3.0, 1.0], 6.0));
            let x = lp.solve(backend, None).expect("solvable");
            assert!(
                (x[0] - 1.6).abs() < 1e-6 && (x[1] - 1.2).abs() < 1e-6,
                "{backend:?} {x:?}"
            );
            lp.rows_eq.push((vec![1.0, -1.0], 0.0));
            let x = lp.solve(backend, None).expect("solvable");
            assert!(
                (x[0] - 4.0 / 3.0).abs() < 1e-6 && (x[1] - 4.0 / 3.0).abs() < 1e-6,
                "{backend:?} {x:?}"
            );
        }
    }
}
