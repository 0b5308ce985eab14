//! A small dense linear program and the backends that solve it through `good_lp`.
//! The DCA builds one of these per active-set round; which backend runs is a runtime
//! choice among the ones compiled in (see `docs/benchmarks.md` for why microlp is the
//! default).

use std::time::Duration;

use good_lp::{
    Expression, ProblemVariables, Solution, Solver, SolverModel, Variable, WithTimeLimit, variable,
};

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

    /// The backends this build can run, the default first: microlp, which is the
    /// fastest on the DCA's small active-set LPs (docs/benchmarks.md), then Clarabel,
    /// which also serves as the fallback when an LP fails.
    pub fn available() -> Vec<LpBackend> {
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
        let secs = time_limit.map(|d| d.as_secs_f64().max(1e-3));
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
