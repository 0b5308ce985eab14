//! The DCA against answers known in closed form: exact rationals, the minimax line of
//! eˣ, Chebyshev equioscillation of a best rational approximation, and the constraints.

use std::ops::ControlFlow;

use brdf::basis::Basis;
use brdf::dca::{
    self, DcaObserver, DcaSettings, IterationRecord, NoObserver, RationalProblem, StopReason,
};
use brdf::lp::LpBackend;
use brdf::model::Rational1;

fn grid(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
}

fn problem(basis: Basis, degrees: (u32, u32), f: impl Fn(f64) -> f64, n: usize) -> RationalProblem {
    let xs = grid(n);
    let values: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
    RationalProblem::new_1d(basis, degrees, &xs, &values, &grid(1025))
}

fn errors(
    p: &RationalProblem,
    out: &dca::DcaOutcome,
    f: impl Fn(f64) -> f64,
    n: usize,
) -> Vec<f64> {
    let rat = Rational1 {
        basis: p.basis,
        numerator: out.p.clone(),
        denominator: out.q.clone(),
        kappa: 1.0,
    };
    grid(n).iter().map(|&x| f(x) - rat.eval(x)).collect()
}

#[test]
fn an_exact_rational_is_recovered() {
    let f = |x: f64| (1.0 + 2.0 * x) / (1.0 + 0.5 * x) / 3.0;
    for basis in [Basis::Chebyshev, Basis::Bernstein, Basis::Monomial] {
        let p = problem(basis, (1, 1), f, 200);
        let out = dca::solve(&p, &DcaSettings::default(), &NoObserver).expect("fit");
        assert!(out.delta < 1e-7, "{basis:?}: delta {}", out.delta);
        // At δ ≈ 1e-8 the LP solver's own tolerance decides between `exact`,
        // `converged` and `no_improvement`; running out of iterations would be wrong.
        assert!(
            !matches!(
                out.stopped_because,
                StopReason::IterationCap | StopReason::TimeBudget
            ),
            "{basis:?}: {:?}",
            out.stopped_because
        );
    }
}

#[test]
fn the_minimax_line_of_exp_is_found() {
    // For convex f on [0, 1] the best line has slope f(1) − f(0) = e − 1 and error
    // (1 − (e − 1) + (e − 1)·ln(e − 1))/2.
    let e1 = std::f64::consts::E - 1.0;
    let want = (1.0 - e1 + e1 * e1.ln()) / 2.0;
    for backend in LpBackend::available() {
        let p = problem(Basis::Chebyshev, (1, 0), f64::exp, 4001);
        let settings = DcaSettings {
            backend,
            ..DcaSettings::default()
        };
        let out = dca::solve(&p, &settings, &NoObserver).expect("fit");
        assert!(
            (out.delta - want).abs() < 1e-6,
            "{backend:?}: {} vs {want}",
            out.delta
        );
    }
}

#[test]
fn a_best_rational_equioscillates() {
    // Best L∞ approximations of degrees (m, n), non-degenerate, equioscillate at
    // m + n + 2 points (Chebyshev's theorem for rationals). The DCA reaches it.
    for (f, degrees) in [
        (f64::exp as fn(f64) -> f64, (2u32, 1u32)),
        (|x: f64| (3.0 * x).sin() + 1.5, (3, 2)),
    ] {
        let n = 2001;
        let p = problem(Basis::Chebyshev, degrees, f, n);
        let out = dca::solve(&p, &DcaSettings::default(), &NoObserver).expect("fit");
        let e = errors(&p, &out, f, n);
        let delta = e.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!((delta - out.delta).abs() < 1e-12);
        // Signs of the extremal points, in order.
        let mut signs: Vec<f64> = Vec::new();
        for (k, v) in e.iter().enumerate() {
            let local =
                (k == 0 || v.abs() >= e[k - 1].abs()) && (k == n - 1 || v.abs() >= e[k + 1].abs());
            if local
                && v.abs() >= delta * (1.0 - 1e-4)
                && signs.last().is_none_or(|s| s.signum() != v.signum())
            {
                signs.push(*v);
            }
        }
        let want = (degrees.0 + degrees.1 + 2) as usize;
        assert!(
            signs.len() >= want,
            "{degrees:?}: {} alternations, want {want} (delta {delta})",
            signs.len()
        );
    }
}

#[test]
fn constraints_hold_on_the_whole_domain() {
    // A kink at 0.5 that touches zero: the best unconstrained fit dips below 0.
    let f = |x: f64| (x - 0.5).max(0.0);
    let p = problem(Basis::Chebyshev, (3, 2), f, 400);
    let settings = DcaSettings::default();
    let out = dca::solve(&p, &settings, &NoObserver).expect("fit");
    let rat = Rational1 {
        basis: Basis::Chebyshev,
        numerator: out.p.clone(),
        denominator: out.q.clone(),
        kappa: 1.0,
    };
    for x in grid(1025) {
        let (num, den) = rat.parts(x);
        assert!(num >= -1e-8, "P({x}) = {num}");
        assert!(den >= settings.eps_q - 1e-8, "Q({x}) = {den}");
    }
    assert!(out.q.iter().all(|q| q.abs() <= 1.0 + 1e-9));
}

#[test]
fn equalities_are_met() {
    // P(0) − 0.5·Q(0) = 0 and P(1) = 0, as the curves form imposes.
    let f = |x: f64| 0.5 * (1.0 - x) * (1.0 + x);
    let mut p = problem(Basis::Chebyshev, (2, 1), f, 100);
    let (mut phi0, mut psi0, mut phi1) = (vec![0.0; 3], vec![0.0; 2], vec![0.0; 3]);
    brdf::basis::eval_1d(Basis::Chebyshev, 2, 0.0, &mut phi0);
    brdf::basis::eval_1d(Basis::Chebyshev, 1, 0.0, &mut psi0);
    brdf::basis::eval_1d(Basis::Chebyshev, 2, 1.0, &mut phi1);
    p.equalities.push((
        [phi0, psi0.iter().map(|v| -0.5 * v).collect()].concat(),
        0.0,
    ));
    p.equalities.push(([phi1, vec![0.0; 2]].concat(), 0.0));
    let out = dca::solve(&p, &DcaSettings::default(), &NoObserver).expect("fit");
    let rat = Rational1 {
        basis: Basis::Chebyshev,
        numerator: out.p,
        denominator: out.q,
        kappa: 1.0,
    };
    assert!((rat.eval(0.0) - 0.5).abs() < 1e-7 && rat.eval(1.0).abs() < 1e-7);
    assert!(out.delta < 1e-7);
}

struct StopAfter(u32);
impl DcaObserver for StopAfter {
    fn on_iteration(&self, r: &IterationRecord) -> ControlFlow<()> {
        if r.iteration >= self.0 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

#[test]
fn stops_early_with_the_best_iterate_and_says_why() {
    let f = |x: f64| (5.0 * x).sin().abs() + 0.1;
    let p = problem(Basis::Chebyshev, (4, 3), f, 500);
    let settings = DcaSettings {
        papamarkos: false,
        ..DcaSettings::default()
    };
    let full = dca::solve(&p, &settings, &NoObserver).expect("fit");
    let cancelled = dca::solve(&p, &settings, &StopAfter(1)).expect("fit");
    assert_eq!(cancelled.stopped_because, StopReason::Cancelled);
    assert!(cancelled.delta >= full.delta && cancelled.delta.is_finite());
    let capped = dca::solve(
        &p,
        &DcaSettings {
            max_iterations: 1,
            ..settings
        },
        &NoObserver,
    )
    .expect("fit");
    assert!(matches!(
        capped.stopped_because,
        StopReason::IterationCap | StopReason::Converged
    ));
    // δ never increases along the kept iterates, and the best one is returned.
    let best = full
        .history
        .iter()
        .map(|h| h.delta)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(best, full.delta);
}

#[test]
fn papamarkos_starts_closer() {
    let f = |x: f64| (x + 0.01).sqrt();
    let p = problem(Basis::Chebyshev, (2, 2), f, 500);
    let with = dca::solve(&p, &DcaSettings::default(), &NoObserver).expect("fit");
    let without = dca::solve(
        &p,
        &DcaSettings {
            papamarkos: false,
            ..DcaSettings::default()
        },
        &NoObserver,
    )
    .expect("fit");
    assert!(with.history[0].delta < without.history[0].delta);
    assert!(
        (with.delta - without.delta).abs() <= 1e-4 * without.delta,
        "{} {}",
        with.delta,
        without.delta
    );
}

#[test]
fn an_infeasible_warm_start_is_ignored() {
    let f = |x: f64| (x + 0.01).sqrt();
    let p = problem(Basis::Chebyshev, (2, 2), f, 300);
    let cold = dca::solve(&p, &DcaSettings::default(), &NoObserver).expect("fit");
    // Q ≡ −1 violates Q ≥ ε_Q everywhere: the run must start as if cold.
    let bad = dca::WarmStart {
        p: vec![0.0; 3],
        q: vec![-1.0, 0.0, 0.0],
        rows: Default::default(),
    };
    let out = dca::solve_from(&p, &DcaSettings::default(), &NoObserver, Some(&bad)).expect("fit");
    assert_eq!(out.p, cold.p);
    // A feasible warm start (the cold optimum itself) converges at once.
    let good = dca::WarmStart {
        p: cold.p.clone(),
        q: cold.q.clone(),
        rows: cold.rows.clone(),
    };
    let again =
        dca::solve_from(&p, &DcaSettings::default(), &NoObserver, Some(&good)).expect("fit");
    assert!(again.delta <= cold.delta * (1.0 + 1e-9));
    assert!(again.lp_solves <= 3, "{}", again.lp_solves);
}

#[test]
fn weighted_dca_finds_the_minimax_relative_constant_of_exp() {
    // The best constant c for max |eˣ − c|/eˣ on [0, 1] equioscillates at both ends:
    // c − 1 = 1 − c/e, so c = 2e/(e + 1) and the relative error is (e − 1)/(e + 1).
    let e = std::f64::consts::E;
    let f = |x: f64| x.exp() / e;
    let mut p = problem(Basis::Chebyshev, (0, 0), f, 101);
    p.weights = p.values.clone();
    let out = dca::solve(&p, &DcaSettings::default(), &NoObserver).expect("fit");
    let expected = (e - 1.0) / (e + 1.0);
    assert!(
        (out.delta - expected).abs() < 1e-6,
        "delta {} against {expected}",
        out.delta
    );
    let c = out.p[0] / out.q[0] * e;
    assert!((c - 2.0 * e / (e + 1.0)).abs() < 1e-5, "c = {c}");
}

#[test]
fn weighted_dca_line_equioscillates_in_relative_error() {
    // A line p(x) against f = 1/(1 + 4x) in relative error |f − p|/f: the best line
    // has n + 2 = 3 alternation points of equal weighted error and alternating sign.
    let f = |x: f64| 1.0 / (1.0 + 4.0 * x);
    let n = 401;
    let mut p = problem(Basis::Chebyshev, (1, 0), f, n);
    p.weights = p.values.clone();
    let out = dca::solve(&p, &DcaSettings::default(), &NoObserver).expect("fit");
    let relative: Vec<f64> = errors(&p, &out, f, n)
        .iter()
        .zip(grid(n))
        .map(|(d, x)| d / f(x))
        .collect();
    let max = relative.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(
        (max - out.delta).abs() < 1e-6 * max.max(1.0),
        "{max} vs {}",
        out.delta
    );
    // Walk the extremal points: signs must alternate at least twice.
    let mut signs: Vec<f64> = Vec::new();
    for &v in &relative {
        if v.abs() >= 0.999 * max {
            let s = v.signum();
            if signs.last() != Some(&s) {
                signs.push(s);
            }
        }
    }
    assert!(signs.len() >= 3, "alternation {signs:?} (max {max})");
    // The unweighted (absolute) best line has a different, larger relative error.
    let plain = problem(Basis::Chebyshev, (1, 0), f, n);
    let abs_out = dca::solve(&plain, &DcaSettings::default(), &NoObserver).expect("fit");
    let abs_relative = errors(&plain, &abs_out, f, n)
        .iter()
        .zip(grid(n))
        .fold(0.0f64, |a, (d, x)| a.max((d / f(x)).abs()));
    assert!(abs_relative > max * 1.05, "{abs_relative} vs {max}");
}
