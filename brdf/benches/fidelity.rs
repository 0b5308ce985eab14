//! How fits render (SPEC §10): Elog, E₂, E∞ and wall time, side by side in one run, for
//! the default ISF fit (render objective, form chosen by Elog), the thesis's absolute L∞
//! fit (`--objective absolute`, curves), surface-16 and one- and two-lobe GGX, with the
//! (r, s) floor of each measurement, on the real measurements of `shared/data` and a
//! synthetic suite. Prints a table and writes `target/fidelity.csv`.
//!
//! `cargo bench -p specula-brdf --bench fidelity`; `SPECULA_DATA` names another folder
//! of measurements (every file in it is read), `SPECULA_SUITE=real` skips the synthetic
//! suite, `SPECULA_FIDELITY_GGX=0` skips the analytic fits, `SPECULA_FIDELITY_ONLY` and
//! `SPECULA_FIDELITY_METHODS` keep the materials and ISF methods whose names hold them.

use std::io::Write;
use std::time::Instant;

use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf, LafortuneLobe};
use brdf::analytic_fit::{AnalyticFitOptions, ModelKind, fit_analytic};
use brdf::fidelity::ElogSamples;
use brdf::fit::{self, FitOptions, Objective};
use brdf::merl::MerlBrdf;
use proto::Form;

fn tab(m: &AnalyticModel) -> Measurement {
    Measurement::Merl(MerlBrdf::tabulate(|l, v| m.eval(l, v)))
}

fn ggx(alpha: f64, kd: f64) -> AnalyticModel {
    AnalyticModel::Ggx {
        kd: [kd, kd * 1.5, kd * 2.0],
        ks: [1.0; 3],
        alpha,
        f0: 0.04,
    }
}

fn synthetic() -> Vec<(String, Measurement)> {
    let mut out = vec![
        (
            "plastic (Cook–Torrance m 0.1)".to_string(),
            tab(&AnalyticModel::CookTorrance {
                kd: [0.4, 0.05, 0.05],
                ks: [0.5; 3],
                roughness: 0.1,
                f0: 0.04,
            }),
        ),
        ("ggx α 0.3".into(), tab(&ggx(0.3, 0.1))),
        ("ggx α 0.05".into(), tab(&ggx(0.05, 0.05))),
        ("chrome (ggx α 0.008)".into(), tab(&ggx(0.008, 0.0))),
        (
            "blinn n 5000".into(),
            tab(&AnalyticModel::BlinnPhong {
                kd: [0.05; 3],
                ks: [0.9; 3],
                exponent: 5000.0,
                f0: 0.05,
            }),
        ),
        (
            "retro (Lafortune)".into(),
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
            "two-lobe metal (Lafortune)".into(),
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
            "chromatic (Ashikhmin–Shirley)".into(),
            tab(&AnalyticModel::AshikhminShirley {
                rd: [0.1, 0.3, 0.6],
                rs: [0.9, 0.5, 0.1],
                exponent: 200.0,
            }),
        ),
    ];
    let mut noisy = MerlBrdf::tabulate(|l, v| ggx(0.1, 0.1).eval(l, v));
    noisy.perturb(brdf::merl::Perturbation {
        missing: 0.3,
        noise: 0.05,
        outliers: 0.001,
        seed: 7,
    });
    out.push((
        "ggx α 0.1, 30 % missing, 5 % noise".into(),
        Measurement::Merl(noisy),
    ));
    out
}

fn real() -> Vec<(String, Measurement)> {
    let dir = std::env::var("SPECULA_DATA")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data").into());
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    paths.sort();
    paths
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e != "md"))
        .filter_map(|p| {
            let bytes = std::fs::read(&p).ok()?;
            let m = brdf::measured::read(&bytes, Default::default()).ok()?;
            let mut name = p.file_name()?.to_string_lossy().into_owned();
            // Which import read an RGL file: figures from before v2 are of the wrong BRDF.
            if m.format == brdf::measured::Format::RglBsdf {
                name = format!(
                    "{name} (rgl import v{})",
                    brdf::measured::rgl::IMPORT_VERSION
                );
            }
            Some((name, m.data))
        })
        .collect()
}

struct Row {
    material: String,
    method: &'static str,
    coefficients: usize,
    elog: f64,
    floor: f64,
    e2: f64,
    einf: f64,
    wall_ms: f64,
    note: String,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0), |(s, n), x| (s + x, n + 1));
    s / f64::from(n.max(1))
}

/// The ISF fits the bench compares: the default and what each of its parts buys.
fn isf_methods() -> [(&'static str, FitOptions); 5] {
    [
        ("isf default", FitOptions::default()),
        (
            "isf no correction",
            FitOptions {
                correction: false,
                ..FitOptions::default()
            },
        ),
        (
            "isf lobes alone",
            FitOptions {
                diffuse_base: false,
                ..FitOptions::default()
            },
        ),
        (
            "isf absolute (thesis)",
            FitOptions {
                objective: Objective::Absolute,
                auto_form: false,
                ..FitOptions::default()
            },
        ),
        (
            "isf surface-16",
            FitOptions {
                form: Form::Surface,
                coefficients: 16,
                // 16 coefficients in all, as the thesis's surface budget.
                correction: false,
                ..FitOptions::default()
            },
        ),
    ]
}

fn print_row(r: &Row) {
    println!(
        "| {} | {} | {} | {:.4} | {:.2} | {:.3e} | {:.3e} | {:.0} | {} |",
        r.material,
        r.method,
        r.coefficients,
        r.elog,
        r.elog / r.floor.max(1e-12),
        r.e2,
        r.einf,
        r.wall_ms,
        r.note
    );
}

/// The row of a fit that failed.
fn failed_row(
    material: &str,
    method: &'static str,
    floor: f64,
    started: Instant,
    e: impl std::fmt::Display,
) -> Row {
    Row {
        material: material.to_string(),
        method,
        coefficients: 0,
        elog: f64::NAN,
        floor,
        e2: f64::NAN,
        einf: f64::NAN,
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        note: format!("failed: {e}"),
    }
}

/// One ISF fit's row; `None` with `SPECULA_FIDELITY_DEBUG`, which prints the report's
/// stages and channels instead.
fn isf_row(
    name: &str,
    m: &Measurement,
    method: &'static str,
    opts: &FitOptions,
    floor: f64,
) -> Option<Row> {
    let started = Instant::now();
    let out = match fit::fit_measurement(m, opts, &fit::no_observer) {
        Ok((_, out)) => out,
        Err(e) => return Some(failed_row(name, method, floor, started, e)),
    };
    if std::env::var("SPECULA_FIDELITY_DEBUG").is_ok() {
        let r = &out.report;
        eprintln!(
            "{name} {method}: stages {:?}, lp solves {}",
            r.stages, r.lp_solves
        );
        for c in &r.channels {
            eprintln!(
                "  {:?} {:?} iters {} stop {:?} fitted {} rejected {} {:?} elog {:?}",
                c.channel,
                c.degrees,
                c.iterations,
                c.stopped_because,
                c.candidates_fitted,
                c.candidates_rejected,
                c.rejections.first(),
                c.elog
            );
        }
        return None;
    }
    Some(Row {
        material: name.to_string(),
        method,
        coefficients: out.report.coefficients as usize,
        elog: out.report.elog.unwrap_or(f64::NAN),
        floor,
        e2: mean(out.report.channels.iter().map(|c| c.e2_raw)),
        einf: mean(out.report.channels.iter().map(|c| c.einf_raw)),
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        note: format!(
            "{:?}{}",
            out.report.form,
            out.report
                .form_note
                .as_deref()
                .map(|n| format!(": {n}"))
                .unwrap_or_default()
        )
        .to_lowercase(),
    })
}

/// One GGX fit's row, its Elog on `samples`.
fn ggx_row(
    name: &str,
    m: &Measurement,
    samples: &ElogSamples,
    method: &'static str,
    lobes: u32,
    floor: f64,
) -> Row {
    let opts = AnalyticFitOptions {
        model: ModelKind::Ggx,
        lobes,
        ..AnalyticFitOptions::default()
    };
    let started = Instant::now();
    match fit_analytic(m, &opts) {
        Ok(f) => Row {
            material: name.to_string(),
            method,
            coefficients: f.parameter_count,
            elog: samples
                .elog_of_brdf(&|l, v| f.eval(l, v))
                .map_or(f64::NAN, |e| e.overall),
            floor,
            e2: mean(f.errors.iter().map(|e| e.e2)),
            einf: mean(f.errors.iter().map(|e| e.einf)),
            wall_ms: started.elapsed().as_secs_f64() * 1e3,
            note: String::new(),
        },
        Err(e) => failed_row(name, method, floor, started, e),
    }
}

/// Writes every row to `fidelity.csv` in the target directory.
fn write_csv(rows: &[Row]) {
    let target = std::env::var("CARGO_TARGET_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../target").into());
    let path = std::path::Path::new(&target).join("fidelity.csv");
    if let Ok(mut csv) = std::fs::File::create(&path) {
        writeln!(
            csv,
            "material,method,coefficients,elog,floor,e2,einf,wall_ms"
        )
        .ok();
        for r in rows {
            writeln!(
                csv,
                "{:?},{},{},{},{},{},{},{}",
                r.material, r.method, r.coefficients, r.elog, r.floor, r.e2, r.einf, r.wall_ms
            )
            .ok();
        }
        println!("\nwrote {}", path.display());
    }
}

fn main() {
    let only_real = std::env::var("SPECULA_SUITE").is_ok_and(|v| v == "real");
    let analytic = std::env::var("SPECULA_FIDELITY_GGX").map_or(true, |v| v != "0");
    let mut materials = real();
    if !only_real {
        materials.extend(synthetic());
    }
    let isf_methods = isf_methods();
    let mut rows: Vec<Row> = Vec::new();
    println!(
        "| material | method | coeffs | Elog | Elog / floor | E2 (raw) | Einf (raw) | wall ms | note |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let only = std::env::var("SPECULA_FIDELITY_ONLY").unwrap_or_default();
    let methods = std::env::var("SPECULA_FIDELITY_METHODS").unwrap_or_default();
    for (name, m) in materials.iter().filter(|(n, _)| n.contains(&only)) {
        let samples = ElogSamples::from_measurement(m);
        let floor = samples.floor().overall;
        for (method, opts) in isf_methods.iter().filter(|(m, _)| m.contains(&methods)) {
            if let Some(row) = isf_row(name, m, method, opts, floor) {
                print_row(&row);
                rows.push(row);
            }
        }
        if analytic {
            for (method, lobes) in [("ggx 1 lobe", 1), ("ggx 2 lobes", 2)] {
                let row = ggx_row(name, m, &samples, method, lobes, floor);
                print_row(&row);
                rows.push(row);
            }
        }
        println!("| {name} | (r, s) floor | 65536 cells | {floor:.4} | 1 | | | | |");
    }
    write_csv(&rows);
}
