//! Which LP backend the DCA should use: the same fits, side by side, with every
//! backend compiled in (`--features lp-highs` adds HiGHS). Ratios in one run are what
//! count on a noisy machine. `cargo bench -p specula-brdf --bench lp_backends`.

use std::time::Instant;

use brdf::analytic::{AnalyticModel, Brdf};
use brdf::basis::Basis;
use brdf::cluster::IsfData;
use brdf::dca::{self, DcaSettings, NoObserver, RationalProblem};
use brdf::fit::{self, FitOptions};
use brdf::lp::{DenseLp, LpBackend};
use brdf::merl::MerlBrdf;
use proto::Form;

fn main() {
    let backends = LpBackend::available();
    let model = AnalyticModel::Ggx {
        kd: [0.1; 3],
        ks: [1.0; 3],
        alpha: 0.1,
        f0: 0.04,
    };
    let merl = MerlBrdf::tabulate(|l, v| model.eval(l, v));
    let data = IsfData::from_merl(&merl);
    let (lp, cols) = dense_lp(&data);
    dense_table(&lp, cols, &backends);
    if backends.contains(&LpBackend::Microlp) {
        working_set_table(&lp, cols);
    }
    dca_table(&data, &backends);
}

/// 1. One dense LP of the size the issue measured (26 columns, 20k rows), built from a
///    DCA step of a surface fit: the cost without an active set. The LP and its columns.
fn dense_lp(data: &IsfData) -> (DenseLp, usize) {
    let ch = &data.channels[0];
    let max = ch.clusters.iter().fold(0.0f64, |a, k| a.max(k.sigma));
    let step = ch.clusters.len() / 10_000;
    let pts: Vec<[f64; 2]> = ch
        .clusters
        .iter()
        .step_by(step)
        .map(|k| [k.r, k.s])
        .collect();
    let vals: Vec<f64> = ch
        .clusters
        .iter()
        .step_by(step)
        .map(|k| k.sigma / max)
        .collect();
    let problem = RationalProblem::new_2d(Basis::Chebyshev, (4, 2), &pts, &vals, &[]);
    let (m, n) = (problem.m, problem.n);
    let cols = m + n + 1;
    let mut lp = DenseLp::new(
        [vec![-1e3; m], vec![-1.0; n], vec![-1e3]].concat(),
        [vec![1e3; m], vec![1.0; n], vec![1e3]].concat(),
        [vec![0.0; m + n], vec![1.0]].concat(),
    );
    let delta = 0.05;
    for k in 0..vals.len() {
        let (phi, psi, f) = (
            &problem.data_num[k * m..(k + 1) * m],
            &problem.data_den[k * n..(k + 1) * n],
            vals[k],
        );
        let plus: Vec<f64> = phi
            .iter()
            .map(|v| -v)
            .chain(psi.iter().map(|v| (f - delta) * v))
            .chain([-1.0])
            .collect();
        let minus: Vec<f64> = phi
            .iter()
            .copied()
            .chain(psi.iter().map(|v| -(f + delta) * v))
            .chain([-1.0])
            .collect();
        lp.rows_le.push((plus, 0.0));
        lp.rows_le.push((minus, 0.0));
    }
    (lp, cols)
}

fn dense_table(lp: &DenseLp, cols: usize, backends: &[LpBackend]) {
    println!(
        "One dense DCA LP: {cols} columns, {} rows",
        lp.rows_le.len()
    );
    println!("| backend | time (ms) | objective |");
    println!("|---|---|---|");
    for &b in backends {
        let t = Instant::now();
        let result = lp.solve(b, None);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let z = result
            .map(|x| format!("{:.10}", x[cols - 1]))
            .unwrap_or_else(|e| format!("failed: {e}"));
        println!("| {} | {ms:.1} | {z} |", b.name());
    }
}

/// 2. microlp on LPs of an active set's size (a subset of the rows of `lp`): as given,
///    and through the dual (`DenseLp::solve`, which recovers x and checks it).
fn working_set_table(lp: &DenseLp, cols: usize) {
    println!();
    println!("microlp on working-set LPs ({cols} columns): as given against through the dual");
    println!(
        "| rows | as given (ms) | through the dual (ms) | ratio | objective as given | through the dual |"
    );
    println!("|---|---|---|---|---|---|");
    for per_col in [4, 8, 16] {
        let want = per_col * cols;
        let step = (lp.rows_le.len() / want).max(1);
        let mut small = lp.clone();
        small.rows_le = lp
            .rows_le
            .iter()
            .step_by(step)
            .take(want)
            .cloned()
            .collect();
        const REPEATS: usize = 20;
        let time = |f: &dyn Fn() -> Option<f64>| {
            let t = Instant::now();
            let mut z = None;
            for _ in 0..REPEATS {
                z = f();
            }
            (t.elapsed().as_secs_f64() * 1e3 / REPEATS as f64, z)
        };
        let (primal_ms, zp) = time(&|| {
            small
                .solve_primal(LpBackend::Microlp, None)
                .ok()
                .map(|x| x[cols - 1])
        });
        let (dual_ms, zd) = time(&|| {
            small
                .solve(LpBackend::Microlp, None)
                .ok()
                .map(|x| x[cols - 1])
        });
        let show = |z: Option<f64>| z.map_or("failed".into(), |z| format!("{z:.10}"));
        println!(
            "| {} | {primal_ms:.2} | {dual_ms:.2} | {:.2} | {} | {} |",
            small.rows_le.len(),
            primal_ms / dual_ms,
            show(zp),
            show(zd)
        );
    }
}

/// 3. Whole DCA runs with the active set (small LPs), and whole fits.
fn dca_table(data: &IsfData, backends: &[LpBackend]) {
    println!();
    println!("Active-set DCA and whole fits (GGX alpha = 0.1)");
    println!(
        "| backend | 1-D DCA (ms) | LP solves | delta | curves 10 fit (ms) | surface 10 fit (ms) | surface E_inf (r) |"
    );
    println!("|---|---|---|---|---|---|---|");
    let xs: Vec<f64> = (0..90).map(|i| i as f64 / 89.0).collect();
    let fs: Vec<f64> = xs.iter().map(|&x| 1.0 / (0.02 + x) / 50.0).collect();
    let grid: Vec<f64> = (0..4097).map(|i| i as f64 / 4096.0).collect();
    let p1 = RationalProblem::new_1d(Basis::Chebyshev, (4, 4), &xs, &fs, &grid);
    for &b in backends {
        let settings = DcaSettings {
            backend: b,
            ..DcaSettings::default()
        };
        let t = Instant::now();
        let out = dca::solve(&p1, &settings, &NoObserver);
        let dca_ms = t.elapsed().as_secs_f64() * 1e3;
        let (solves, delta) = out
            .as_ref()
            .map_or((0, f64::NAN), |o| (o.lp_solves, o.delta));
        let mut times = Vec::new();
        let mut einf = f64::NAN;
        for form in [Form::Curves, Form::Surface] {
            let opts = FitOptions {
                form,
                coefficients: 10,
                backend: b,
                ..FitOptions::default()
            };
            let t = Instant::now();
            let res = fit::fit(data, &opts, &fit::no_observer);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            if let (Form::Surface, Ok(o)) = (form, &res) {
                einf = o.report.channels[0].einf;
            }
        }
        println!(
            "| {} | {dca_ms:.1} | {solves} | {delta:.3e} | {:.0} | {:.0} | {einf:.4} |",
            b.name(),
            times[0],
            times[1]
        );
    }
}
