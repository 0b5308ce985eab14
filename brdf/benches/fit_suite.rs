//! Error against run time on the synthetic suite: every material, both forms, budgets
//! 5, 10 and 20, with the Papamarkos start on and off. Prints a table and writes
//! `target/fit_suite.csv`. `cargo bench -p specula-brdf --bench fit_suite`; set
//! `SPECULA_SUITE=quick` for budgets 5 and 10 and the surface form at 5 only, or
//! `SPECULA_SUITE=medium` for every curves budget and the surface form at 5 and 10.
//! Every fit has a 60 s time budget.

use std::io::Write;
use std::time::Instant;

use brdf::analytic::{AnalyticModel, Brdf, LafortuneLobe};
use brdf::cluster::IsfData;
use brdf::fit::{self, FitOptions};
use brdf::merl::{MerlBrdf, Perturbation};
use proto::Form;

fn ggx(alpha: f64) -> AnalyticModel {
    AnalyticModel::Ggx {
        kd: [0.05, 0.08, 0.1],
        ks: [1.0; 3],
        alpha,
        f0: 0.04,
    }
}

fn perturbed(mut m: MerlBrdf, seed: u64, missing: f64, noise: f64, outliers: f64) -> MerlBrdf {
    m.perturb(Perturbation {
        missing,
        noise,
        outliers,
        seed,
    });
    m
}

fn tab(m: &AnalyticModel) -> MerlBrdf {
    MerlBrdf::tabulate(|l, v| m.eval(l, v))
}

/// The synthetic suite: diffuse, glossy to mirror-like, retro-reflective, two lobes,
/// chromatic, noisy, missing samples and near-black.
fn suite() -> Vec<(&'static str, MerlBrdf)> {
    vec![
        (
            "diffuse",
            tab(&AnalyticModel::Lambert {
                kd: [0.6, 0.4, 0.2],
            }),
        ),
        (
            "plastic",
            tab(&AnalyticModel::CookTorrance {
                kd: [0.4, 0.05, 0.05],
                ks: [0.5; 3],
                roughness: 0.1,
                f0: 0.04,
            }),
        ),
        ("ggx-0.3", tab(&ggx(0.3))),
        ("ggx-0.1", tab(&ggx(0.1))),
        ("ggx-0.02", tab(&ggx(0.02))),
        ("ggx-0.005", tab(&ggx(0.005))),
        (
            "blinn-5000",
            tab(&AnalyticModel::BlinnPhong {
                kd: [0.05; 3],
                ks: [0.9; 3],
                exponent: 5000.0,
                f0: 0.05,
            }),
        ),
        (
            "retro",
            tab(&AnalyticModel::Lafortune {
                kd: [0.1; 3],
                lobes: vec![LafortuneLobe {
                    c_xy: 1.0,
                    c_z: 1.0,
                    exponent: 30.0,
                    weight: [2.0; 3],
                }],
            }),
        ),
        (
            "two-lobe",
            tab(&AnalyticModel::Lafortune {
                kd: [0.1; 3],
                lobes: vec![
                    LafortuneLobe {
                        c_xy: -1.0,
                        c_z: 1.0,
                        exponent: 300.0,
                        weight: [40.0; 3],
                    },
                    LafortuneLobe {
                        c_xy: -1.0,
                        c_z: 1.0,
                        exponent: 10.0,
                        weight: [0.5; 3],
                    },
                ],
            }),
        ),
        (
            "chromatic",
            tab(&AnalyticModel::AshikhminShirley {
                rd: [0.1, 0.3, 0.6],
                rs: [0.9, 0.5, 0.1],
                exponent: 200.0,
            }),
        ),
        (
            "noisy-outliers",
            perturbed(tab(&ggx(0.1)), 1, 0.0, 0.05, 0.001),
        ),
        ("missing-30%", perturbed(tab(&ggx(0.05)), 2, 0.3, 0.0, 0.0)),
        (
            "near-black",
            tab(&AnalyticModel::Ggx {
                kd: [1e-7; 3],
                ks: [1e-6; 3],
                alpha: 0.2,
                f0: 0.04,
            }),
        ),
    ]
}

/// One fit of the suite as a CSV row.
fn fit_row(name: &str, data: &IsfData, form: Form, budget: u32, papamarkos: bool) -> String {
    let opts = FitOptions {
        form,
        coefficients: budget,
        papamarkos,
        time_budget: std::time::Duration::from_secs(60),
        ..FitOptions::default()
    };
    let t = Instant::now();
    match fit::fit(data, &opts, &fit::no_observer) {
        Ok(out) => {
            let r = &out.report;
            let c0 = &r.channels[0];
            format!(
                "{name},{form:?},{budget},{papamarkos},{},{:.4e},{:.4e},{:.4e},{},{},{:.0},{:.0},{:?}",
                r.coefficients,
                c0.e2,
                c0.einf,
                r.channels.iter().map(|c| c.einf).fold(0.0f64, f64::max),
                r.channels.iter().map(|c| c.iterations).sum::<u32>(),
                r.lp_solves,
                t.elapsed().as_secs_f64() * 1e3,
                r.stages.fit_ms,
                r.stopped_because
            )
        }
        Err(e) => format!(
            "{name},{form:?},{budget},{papamarkos},0,,,,,,{:.0},,error: {}",
            t.elapsed().as_secs_f64() * 1e3,
            e.to_string().replace(',', ";")
        ),
    }
}

fn main() {
    let suite_kind = std::env::var("SPECULA_SUITE").unwrap_or_default();
    let quick = suite_kind == "quick";
    let surface_max = match suite_kind.as_str() {
        "quick" => 5,
        "medium" => 10,
        _ => 20,
    };
    let suite = suite();
    let budgets: &[u32] = if quick { &[5, 10] } else { &[5, 10, 20] };
    let target = std::env::var("CARGO_TARGET_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../target").into());
    let path = std::path::Path::new(&target).join("fit_suite.csv");
    // Rows are written as they finish, so a long run can be read while it goes on.
    let mut csv = std::fs::File::create(&path).expect("create the CSV");
    writeln!(csv, "material,form,budget,papamarkos,coefficients,e2_r,einf_r,einf_max,iterations,lp_solves,wall_ms,fit_ms,stopped_because").ok();
    println!(
        "| material | form | budget | papamarkos | coeffs | E2 (r) | Einf (r) | max Einf | iterations | LP solves | wall ms | fit ms | stopped |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, m) in &suite {
        let data = IsfData::from_merl(m);
        for form in [Form::Curves, Form::Surface] {
            for &budget in budgets {
                if form == Form::Surface && budget > surface_max {
                    continue;
                }
                for papamarkos in [true, false] {
                    let row = fit_row(name, &data, form, budget, papamarkos);
                    println!("| {} |", row.replace(',', " | "));
                    std::io::stdout().flush().ok();
                    writeln!(csv, "{row}").ok();
                }
            }
        }
    }
    println!("\nwrote {}", path.display());
}
