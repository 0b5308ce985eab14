//! The Differential Correction Algorithm (Barrodale, Powell & Roberts 1972; SPEC §5)
//! for best L∞ rational approximation P/Q, with the thesis's constraints: P ≥ 0, Q ≥ ε_Q
//! on a dense set of the whole domain (no pole anywhere) and linear equalities.
//!
//! The problem (`RationalProblem`: basis values at data and domain points) is kept
//! separate from the solver (`solve`), and an observer sees every iteration. Each DCA
//! step is one LP with few columns and very many rows, of which only about as many as
//! columns are active: it is solved by an active set (cutting planes) over data points
//! and domain points alike, and the working set carries over from step to step.

use std::ops::ControlFlow;
use std::time::Instant;

pub use proto::{IterationRecord, StopReason};

use crate::basis::{self, Basis};
use crate::error::{BrdfError, Result};
use crate::lp::LpBackend;

mod active_set;

use active_set::{ROW_TOL, Step, WorkingSet, matvec, solve_step};

/// Basis values at the data and domain points, with the data values.
#[derive(Debug, Clone)]
pub struct RationalProblem {
    /// Numerator and denominator term counts.
    pub m: usize,
    pub n: usize,
    /// K×M numerator basis at the data, row-major.
    pub data_num: Vec<f64>,
    /// K×N denominator basis at the data.
    pub data_den: Vec<f64>,
    /// The K values f_k to approximate (normalised by the caller; SPEC §5 "scale matters").
    pub values: Vec<f64>,
    /// D×M and D×N bases at the domain points where P ≥ 0 and Q ≥ ε_Q must hold.
    pub domain_num: Vec<f64>,
    pub domain_den: Vec<f64>,
    /// Linear equalities a·(p, q) = b over the M + N coefficients.
    pub equalities: Vec<(Vec<f64>, f64)>,
    /// Weights w_k > 0 of the weighted error max_k |f_k − P/Q(x_k)|/w_k (SPEC §10);
    /// empty for w_k = 1, the thesis's absolute L∞.
    pub weights: Vec<f64>,
    /// The q that makes Q ≡ 1 in this basis (the fallback start).
    pub q_one: Vec<f64>,
    pub basis: Basis,
}

impl RationalProblem {
    /// A 1-D problem of degrees (m, n) at abscissae `xs` ∈ [0, 1] with domain points `domain`.
    pub fn new_1d(
        basis: Basis,
        degrees: (u32, u32),
        xs: &[f64],
        values: &[f64],
        domain: &[f64],
    ) -> Self {
        let (m, n) = (degrees.0 as usize + 1, degrees.1 as usize + 1);
        let fill = |pts: &[f64], deg: u32, len: usize| {
            let mut out = vec![0.0; pts.len() * len];
            for (row, &x) in out.chunks_exact_mut(len).zip(pts) {
                basis::eval_1d(basis, deg, x, row);
            }
            out
        };
        RationalProblem {
            m,
            n,
            data_num: fill(xs, degrees.0, m),
            data_den: fill(xs, degrees.1, n),
            values: values.to_vec(),
            domain_num: fill(domain, degrees.0, m),
            domain_den: fill(domain, degrees.1, n),
            equalities: Vec::new(),
            weights: Vec::new(),
            q_one: q_one(basis, n),
            basis,
        }
    }

    /// A 2-D problem of total degrees (m, n) at points `pts` of the triangle.
    pub fn new_2d(
        basis: Basis,
        degrees: (u32, u32),
        pts: &[[f64; 2]],
        values: &[f64],
        domain: &[[f64; 2]],
    ) -> Self {
        let (m, n) = (basis::count_2d(degrees.0), basis::count_2d(degrees.1));
        let fill = |pts: &[[f64; 2]], deg: u32, len: usize| {
            let mut out = vec![0.0; pts.len() * len];
            for (row, p) in out.chunks_exact_mut(len).zip(pts) {
                basis::eval_2d(basis, deg, p[0], p[1], row);
            }
            out
        };
        let n_one = if basis == Basis::Bernstein {
            vec![1.0; n]
        } else {
            q_one(basis, n)
        };
        RationalProblem {
            m,
            n,
            data_num: fill(pts, degrees.0, m),
            data_den: fill(pts, degrees.1, n),
            values: values.to_vec(),
            domain_num: fill(domain, degrees.0, m),
            domain_den: fill(domain, degrees.1, n),
            equalities: Vec::new(),
            weights: Vec::new(),
            q_one: n_one,
            basis,
        }
    }

    fn data_len(&self) -> usize {
        self.values.len()
    }
    /// w_k, 1 when the problem is unweighted.
    fn weight(&self, k: usize) -> f64 {
        self.weights.get(k).copied().unwrap_or(1.0)
    }
    /// The largest |f_k|/w_k: the weighted error of P ≡ 0, which bounds the LP's z.
    fn weighted_scale(&self) -> f64 {
        (0..self.data_len())
            .map(|k| self.values[k].abs() / self.weight(k))
            .fold(0.0f64, f64::max)
    }
    fn domain_len(&self) -> usize {
        self.domain_den.len() / self.n
    }
}

/// Q ≡ 1: e_0 for Chebyshev and monomials, all ones for Bernstein (a partition of unity).
fn q_one(basis: Basis, n: usize) -> Vec<f64> {
    match basis {
        Basis::Bernstein => vec![1.0; n],
        Basis::Chebyshev | Basis::Monomial => {
            let mut q = vec![0.0; n];
            q[0] = 1.0;
            q
        }
    }
}

/// Settings of one DCA run.
#[derive(Debug, Clone, Copy)]
pub struct DcaSettings {
    pub max_iterations: u32,
    /// Stop when the LP optimum z ≥ −tolerance·δ.
    pub tolerance: f64,
    /// Q ≥ ε_Q on the domain points (and at the data).
    pub eps_q: f64,
    /// Stop (keeping the best iterate) once this instant passes.
    pub deadline: Option<Instant>,
    /// Start from the Papamarkos-style LP instead of Q = 1.
    pub papamarkos: bool,
    pub backend: LpBackend,
}

impl Default for DcaSettings {
    fn default() -> Self {
        DcaSettings {
            max_iterations: 60,
            tolerance: 1e-6,
            eps_q: 1e-4,
            deadline: None,
            papamarkos: true,
            backend: LpBackend::default(),
        }
    }
}

/// Receives every DCA iteration; `Break` stops the run (it keeps its best iterate).
pub trait DcaObserver: Sync {
    fn on_iteration(&self, record: &IterationRecord) -> ControlFlow<()>;
}

/// An observer that watches nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl DcaObserver for NoObserver {
    fn on_iteration(&self, _: &IterationRecord) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// The result of a DCA run: the best iterate and how the run went.
#[derive(Debug, Clone, PartialEq)]
pub struct DcaOutcome {
    pub p: Vec<f64>,
    pub q: Vec<f64>,
    /// max_k |f_k − P/Q(x_k)|/w_k, in the units of the problem's values (divided by
    /// the weights of a weighted problem).
    pub delta: f64,
    pub iterations: u32,
    pub history: Vec<IterationRecord>,
    pub stopped_because: StopReason,
    pub lp_solves: u64,
    /// Largest working set seen (data points, domain points).
    pub working_set: (usize, usize),
    /// The final working set: point indices per row kind, for a warm start.
    pub rows: [Vec<usize>; 4],
}

// The LP optimum of a step at the L∞ optimum is 0 up to the solvers' feasibility
// tolerance (values are normalised to max 1): below this it is noise, not progress.
const LP_NOISE: f64 = 1e-8;
// δ below this fraction of max |f| counts as an exact match.
const EXACT_RELATIVE: f64 = 1e-9;

/// δ = max_k |f_k − P/Q(x_k)|/w_k, or ∞ when Q ≤ 0 at a data point.
fn max_error(problem: &RationalProblem, p: &[f64], q: &[f64], q_at: &mut Vec<f64>) -> f64 {
    let mut p_at = Vec::new();
    matvec(&problem.data_num, problem.m, p, &mut p_at);
    matvec(&problem.data_den, problem.n, q, q_at);
    let mut delta = 0.0f64;
    for k in 0..problem.data_len() {
        if q_at[k] <= 0.0 || !q_at[k].is_finite() {
            return f64::INFINITY;
        }
        delta = delta.max((problem.values[k] - p_at[k] / q_at[k]).abs() / problem.weight(k));
    }
    delta
}

/// A known feasible iterate to start from, and the rows that were active for it.
/// A neighbouring degree split's result, padded to these degrees, is one: a rational
/// of degrees (m − 1, n) is one of degrees (m, n) whose top coefficient is 0.
#[derive(Debug, Clone, PartialEq)]
pub struct WarmStart {
    pub p: Vec<f64>,
    pub q: Vec<f64>,
    /// Point indices of the working set per row kind (`DcaOutcome::rows`).
    pub rows: [Vec<usize>; 4],
}

/// Runs the DCA to its stopping rule and returns the best iterate.
pub fn solve(
    problem: &RationalProblem,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
) -> Result<DcaOutcome> {
    solve_from(problem, settings, observer, None)
}

/// `solve`, starting from `warm` when it is given and feasible for this problem
/// (P ≥ 0 and Q ≥ ε_Q at every point, the equalities met); otherwise from the
/// Papamarkos LP or Q = 1.
pub fn solve_from(
    problem: &RationalProblem,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
    warm: Option<&WarmStart>,
) -> Result<DcaOutcome> {
    let mut run = DcaRun {
        problem,
        settings,
        started: Instant::now(),
        ws: WorkingSet::new(problem),
        backend: settings.backend,
        lp_solves: 0,
        q_at: Vec::new(),
        iterations: 0,
        working_set: (0, 0),
    };
    let warm = warm.filter(|w| warm_start_is_feasible(problem, w, settings.eps_q));
    if let Some(w) = warm {
        for (kind, rows) in w.rows.iter().enumerate() {
            for &i in rows {
                if i < run.ws.member[kind].len() {
                    run.ws.add(kind, i);
                }
            }
        }
    }
    let (p, q, delta, start_feasible) = run.start(warm);
    let mut history = vec![IterationRecord {
        iteration: 0,
        delta,
        lp_value: 0.0,
        elapsed_ms: run.elapsed_ms(),
    }];
    let mut best: Option<Iterate> = start_feasible.then(|| (p.clone(), q.clone(), delta));
    run.working_set = run.ws.sizes();
    let stopped = if observer.on_iteration(&history[0]).is_break() {
        StopReason::Cancelled
    } else if delta <= run.exact_delta() && start_feasible {
        StopReason::Exact
    } else {
        run.iterate(observer, delta, &mut best, &mut history)?
    };
    let (p, q, delta) =
        best.ok_or_else(|| BrdfError::Lp("no DCA iterate satisfied the constraints".into()))?;
    Ok(DcaOutcome {
        p,
        q,
        delta,
        iterations: run.iterations,
        history,
        stopped_because: stopped,
        lp_solves: run.lp_solves,
        working_set: run.working_set,
        rows: run.ws.rows,
    })
}

/// An iterate: P's and Q's coefficients and its δ.
type Iterate = (Vec<f64>, Vec<f64>, f64);

/// The state of one DCA run between its LPs.
struct DcaRun<'a> {
    problem: &'a RationalProblem,
    settings: &'a DcaSettings,
    started: Instant,
    ws: WorkingSet,
    /// The LP backend in use; a failing one hands over to the other.
    backend: LpBackend,
    lp_solves: u64,
    /// Q of the current iterate at the data points (the next step's weights).
    q_at: Vec<f64>,
    iterations: u32,
    /// The largest working set seen (data rows, domain rows).
    working_set: (usize, usize),
}

impl DcaRun<'_> {
    fn elapsed_ms(&self) -> f64 {
        self.started.elapsed().as_secs_f64() * 1e3
    }

    /// δ at this level is the LP solvers' own precision: the data are matched exactly.
    fn exact_delta(&self) -> f64 {
        EXACT_RELATIVE * self.problem.weighted_scale()
    }

    /// The start: the warm start, else Papamarkos's single LP (feasible, pole-free),
    /// else P = 0, Q = 1. Returns it with its δ and whether it is feasible.
    fn start(&mut self, warm: Option<&WarmStart>) -> (Vec<f64>, Vec<f64>, f64, bool) {
        let (problem, settings) = (self.problem, self.settings);
        let mut current: Option<Iterate> = None;
        let mut start_feasible = false;
        if let Some(w) = warm {
            let delta = max_error(problem, &w.p, &w.q, &mut self.q_at);
            start_feasible = true;
            current = Some((w.p.clone(), w.q.clone(), delta));
        } else if settings.papamarkos
            && let Ok((p, q, _)) = solve_step(
                problem,
                Step::Papamarkos,
                settings.eps_q,
                &mut self.ws,
                &mut self.backend,
                &mut self.lp_solves,
                settings.deadline,
            )
        {
            let scale = q.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if scale > 0.0 {
                let (p, q): (Vec<f64>, Vec<f64>) = (
                    p.iter().map(|v| v / scale).collect(),
                    q.iter().map(|v| v / scale).collect(),
                );
                let delta = max_error(problem, &p, &q, &mut self.q_at);
                if delta.is_finite() {
                    start_feasible = 1.0 / scale >= settings.eps_q;
                    current = Some((p, q, delta));
                }
            }
        }
        let (p, q, delta) = match current {
            Some(c) => c,
            None => {
                // P = 0, Q = 1 meets P ≥ 0 and Q ≥ ε_Q; it is a feasible (if poor) model
                // unless the form adds equalities it breaks.
                let p = vec![0.0; problem.m];
                let q = problem.q_one.clone();
                let delta = max_error(problem, &p, &q, &mut self.q_at);
                start_feasible = problem.equalities.iter().all(|(a, b)| {
                    let lhs: f64 = a[problem.m..].iter().zip(&q).map(|(u, v)| u * v).sum();
                    (lhs - b).abs() <= 1e-12
                });
                (p, q, delta)
            }
        };
        max_error(problem, &p, &q, &mut self.q_at);
        (p, q, delta, start_feasible)
    }

    /// DCA steps from δ until the stopping rule; `best` and `history` collect the
    /// iterates. Returns why it stopped.
    fn iterate(
        &mut self,
        observer: &dyn DcaObserver,
        mut delta: f64,
        best: &mut Option<Iterate>,
        history: &mut Vec<IterationRecord>,
    ) -> Result<StopReason> {
        let (problem, settings) = (self.problem, self.settings);
        let exact = self.exact_delta();
        let mut polish = LpBackend::available()
            .into_iter()
            .find(|b| *b != self.backend);
        let mut stopped = StopReason::IterationCap;
        for it in 1..=settings.max_iterations {
            if settings.deadline.is_some_and(|d| Instant::now() >= d) {
                stopped = StopReason::TimeBudget;
                break;
            }
            if let Some((bp, bq, bd)) = best.as_ref() {
                self.ws.prune(problem, bp, bq, *bd, settings.eps_q);
            }
            let step = Step::Dca {
                delta,
                q_prev_at_data: &self.q_at,
            };
            let solved = solve_step(
                problem,
                step,
                settings.eps_q,
                &mut self.ws,
                &mut self.backend,
                &mut self.lp_solves,
                settings.deadline,
            );
            let sizes = self.ws.sizes();
            self.working_set = (
                self.working_set.0.max(sizes.0),
                self.working_set.1.max(sizes.1),
            );
            let (p_new, q_new, z) = match solved {
                Ok(x) => x,
                Err(_)
                    if settings.deadline.is_some_and(|d| Instant::now() >= d) && best.is_some() =>
                {
                    stopped = StopReason::TimeBudget;
                    break;
                }
                Err(e) if best.is_none() && polish.is_none() => return Err(e),
                Err(_) => {
                    if let Some(other) = polish.take() {
                        self.backend = other;
                        continue;
                    }
                    stopped = StopReason::NoImprovement;
                    break;
                }
            };
            self.iterations = it;
            let mut q_at_new = Vec::new();
            let delta_new = max_error(problem, &p_new, &q_new, &mut q_at_new);
            let record = IterationRecord {
                iteration: it,
                delta: delta_new,
                lp_value: z,
                elapsed_ms: self.elapsed_ms(),
            };
            history.push(record);
            let improved = delta_new.is_finite() && best.as_ref().is_none_or(|b| delta_new < b.2);
            if improved {
                *best = Some((p_new.clone(), q_new.clone(), delta_new));
                (delta, self.q_at) = (delta_new, q_at_new);
            }
            if observer.on_iteration(&record).is_break() {
                stopped = StopReason::Cancelled;
                break;
            }
            // The LP cannot lower δ by more than −z·max(Q_i/Q): at the solver's
            // tolerance z hovers near −1e-9, so the test is relative to δ.
            if delta <= exact {
                stopped = StopReason::Exact;
                break;
            }
            if z >= -(settings.tolerance * delta + LP_NOISE) {
                stopped = StopReason::Converged;
                break;
            }
            if !improved {
                // A step that does not improve is the LP solver's precision talking:
                // polish with the other backend once before giving up.
                if let Some(other) = polish.take() {
                    self.backend = other;
                    continue;
                }
                stopped = StopReason::NoImprovement;
                break;
            }
        }
        Ok(stopped)
    }
}

/// A warm start must be a valid iterate: the right sizes, |q_j| ≤ 1, Q ≥ ε_Q and P ≥ 0 at
/// every data and domain point (to the row tolerance), and the equalities met.
fn warm_start_is_feasible(problem: &RationalProblem, w: &WarmStart, eps_q: f64) -> bool {
    if w.p.len() != problem.m || w.q.len() != problem.n || w.q.iter().any(|v| v.abs() > 1.0 + 1e-12)
    {
        return false;
    }
    let (mut p_at, mut q_at) = (Vec::new(), Vec::new());
    for (num, den) in [
        (&problem.data_num, &problem.data_den),
        (&problem.domain_num, &problem.domain_den),
    ] {
        matvec(num, problem.m, &w.p, &mut p_at);
        matvec(den, problem.n, &w.q, &mut q_at);
        if p_at
            .iter()
            .zip(&q_at)
            .any(|(p, q)| *p < -ROW_TOL || *q < eps_q - ROW_TOL || !p.is_finite())
        {
            return false;
        }
    }
    problem.equalities.iter().all(|(a, b)| {
        let lhs: f64 = a
            .iter()
            .zip(w.p.iter().chain(&w.q))
            .map(|(u, v)| u * v)
            .sum();
        (lhs - b).abs() <= 1e-7
    })
}
