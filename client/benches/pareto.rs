//! Error against run time for every method on a synthetic suite: ISF curves at 5 and 10
//! coefficients per curve and the one-lobe analytic fits, on MERL tabulations of analytic
//! materials with known answers. Prints a table, writes `target/pareto.csv` and
//! `target/pareto.png` (E∞ against wall time; `docs/benchmarks.md` shows a copy).
//! `cargo bench -p specula-client --bench pareto`.

use std::ops::ControlFlow;

use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf as _, LafortuneLobe};
use brdf::analytic_fit::ModelKind;
use brdf::compare::{CompareOptions, compare};
use brdf::fit::Source;
use brdf::merl::MerlBrdf;

fn suite() -> Vec<(&'static str, AnalyticModel)> {
    vec![
        (
            "ggx a=0.05",
            AnalyticModel::Ggx {
                kd: [0.05; 3],
                ks: [1.0, 0.8, 0.4],
                alpha: 0.05,
                f0: 0.9,
            },
        ),
        (
            "ggx a=0.3",
            AnalyticModel::Ggx {
                kd: [0.3, 0.2, 0.1],
                ks: [0.5; 3],
                alpha: 0.3,
                f0: 0.04,
            },
        ),
        (
            "cook-torrance",
            AnalyticModel::CookTorrance {
                kd: [0.5, 0.05, 0.05],
                ks: [0.4; 3],
                roughness: 0.12,
                f0: 0.04,
            },
        ),
        (
            "blinn n=200",
            AnalyticModel::BlinnPhong {
                kd: [0.2, 0.3, 0.4],
                ks: [0.6; 3],
                exponent: 200.0,
                f0: 0.5,
            },
        ),
        (
            "ward a=0.1",
            AnalyticModel::Ward {
                kd: [0.2; 3],
                ks: [0.3; 3],
                alpha: 0.1,
            },
        ),
        (
            "lafortune retro",
            AnalyticModel::Lafortune {
                kd: [0.1; 3],
                lobes: vec![
                    LafortuneLobe {
                        c_xy: -1.0,
                        c_z: 1.0,
                        exponent: 30.0,
                        weight: [2.0; 3],
                    },
                    LafortuneLobe {
                        c_xy: 1.0,
                        c_z: 1.0,
                        exponent: 10.0,
                        weight: [0.5; 3],
                    },
                ],
            },
        ),
    ]
}

struct Row {
    material: &'static str,
    method: String,
    coefficients: usize,
    e2: f64,
    einf: f64,
    wall_ms: f64,
}

fn main() {
    let mut rows = Vec::new();
    let options = CompareOptions {
        budgets: vec![5, 10],
        models: vec![
            ModelKind::Ggx,
            ModelKind::CookTorrance,
            ModelKind::BlinnPhong,
            ModelKind::Ward,
            ModelKind::AshikhminShirley,
            ModelKind::Lafortune,
        ],
        ..Default::default()
    };
    for (name, model) in suite() {
        let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| model.eval(l, v)));
        let source = Source {
            sha256: String::new(),
            format: "merl_binary".into(),
            name: Some(name.into()),
            conversion: None,
        };
        let outcome = compare(&m, &source, &options, &brdf::fit::no_observer, &|_| {
            ControlFlow::Continue(())
        })
        .expect("comparison");
        for r in outcome.rows {
            rows.push(Row {
                material: name,
                method: r.method.replace("isf curves", "isf"),
                coefficients: r.coefficients as usize,
                e2: r.e2,
                einf: r.einf,
                wall_ms: r.wall_ms,
            });
        }
    }
    println!("| material | method | coefficients | E2 | Einf | wall ms |");
    println!("|---|---|---|---|---|---|");
    let mut csv = String::from("material,method,coefficients,e2,einf,wall_ms\n");
    for r in &rows {
        println!(
            "| {} | {} | {} | {:.3e} | {:.3e} | {:.0} |",
            r.material, r.method, r.coefficients, r.e2, r.einf, r.wall_ms
        );
        csv.push_str(&format!(
            "{},{},{},{},{},{}\n",
            r.material, r.method, r.coefficients, r.e2, r.einf, r.wall_ms
        ));
    }
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target");
    let _ = std::fs::create_dir_all(&dir);
    std::fs::write(dir.join("pareto.csv"), csv).expect("csv");
    // One series per method, its materials as points, named in a legend.
    let chart = render::plot::pareto_chart(
        &rows
            .iter()
            .map(|r| (r.method.clone(), r.wall_ms, r.einf))
            .collect::<Vec<_>>(),
    )
    .expect("chart");
    std::fs::write(
        dir.join("pareto.png"),
        render::post::encode_png(&chart).expect("png"),
    )
    .expect("png");
    // Where each method wins: per material, the lowest E∞ and the fastest fit within 2× of it.
    println!();
    for (name, _) in suite() {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.material == name).collect();
        let best = mine
            .iter()
            .min_by(|a, b| a.einf.total_cmp(&b.einf))
            .expect("rows");
        let fastest = mine
            .iter()
            .filter(|r| r.einf <= 2.0 * best.einf)
            .min_by(|a, b| a.wall_ms.total_cmp(&b.wall_ms))
            .expect("rows");
        println!(
            "{name}: lowest Einf {} ({:.3e}); fastest within 2x of it: {} ({:.0} ms)",
            best.method, best.einf, fastest.method, fastest.wall_ms
        );
    }
    println!("\nwrote target/pareto.csv and target/pareto.png");
}
