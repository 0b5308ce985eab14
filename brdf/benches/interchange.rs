//! What an export costs: the OpenPBR approximation's fit (the once-per-version part)
//! and the writing of each file, with its size, for analytic materials (with and
//! without a measurement: the measured case fits on the measurement's directions and
//! judges against all of it) and the shared real files when `../shared/data` is there.
//! Prints a table; run with `cargo bench -p specula-brdf --bench interchange`.

use std::time::Instant;

use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf};
use brdf::interchange::{Format, Hint, Source, approximate, mtlx::Shader};
use brdf::merl::MerlBrdf;

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn row(name: &str, source: &Source) {
    let t = Instant::now();
    let approx = approximate(source);
    let fit_ms = ms(t);
    let mut cells = Vec::new();
    for format in [Format::Mtlx(Shader::OpenPbr), Format::Gltf, Format::Usd] {
        // Best of 5: writing is the per-request part.
        let mut best = f64::INFINITY;
        let mut size = 0;
        for _ in 0..5 {
            let t = Instant::now();
            let bytes = std::hint::black_box(format.write(name, "bench", &approx));
            best = best.min(ms(t));
            size = bytes.len();
        }
        cells.push(format!("{best:.2} ms, {size} B"));
    }
    println!(
        "| {name} | {:?} | {fit_ms:.0} | {} | {} | {} | {} |",
        approx.mapping,
        approx.elog.map_or("-".into(), |e| format!("{e:.4}")),
        cells[0],
        cells[1],
        cells[2]
    );
}

fn main() {
    println!("| material | mapping | fit (ms) | Elog vs measurement | .mtlx | .glb | .usda |");
    println!("|---|---|---|---|---|---|---|");
    let models = [
        ("lambert", AnalyticModel::Lambert { kd: [0.8; 3] }),
        (
            "ggx gold",
            AnalyticModel::Ggx {
                kd: [0.0; 3],
                ks: [1.0, 0.78, 0.34],
                alpha: 0.15,
                f0: 0.9,
            },
        ),
        (
            "cook-torrance plastic",
            AnalyticModel::CookTorrance {
                kd: [0.5, 0.05, 0.05],
                ks: [0.4; 3],
                roughness: 0.12,
                f0: 0.04,
            },
        ),
    ];
    for (name, model) in &models {
        let brdf = |l, v| model.eval(l, v);
        let hint = Hint::of_terms(std::slice::from_ref(model));
        row(
            name,
            &Source::Material {
                brdf: &brdf,
                measurement: None,
                own_elog: None,
                hint,
            },
        );
        // The same material fitted from a full MERL table of itself.
        let merl = Measurement::Merl(MerlBrdf::tabulate(|l, v| model.eval(l, v)));
        row(
            &format!("{name}, with its MERL table"),
            &Source::Material {
                brdf: &brdf,
                measurement: Some(&merl),
                own_elog: Some(0.0),
                hint,
            },
        );
    }
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    let mut files: Vec<_> = std::fs::read_dir(&data)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    for path in files {
        if let Ok(m) = Measurement::open(&path) {
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("?");
            row(name, &Source::Measurement(&m));
        }
    }
}
