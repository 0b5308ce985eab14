//! The Elog-against-time Pareto chart of the fidelity benchmark: reads the CSV that
//! `cargo bench -p specula-brdf --bench fidelity` writes (`target/fidelity.csv`, or the
//! path given as the first argument) and draws every fit's Elog divided by the one-lobe
//! GGX fit's Elog on the same material (below 1: the fit renders better than GGX) against
//! its wall time, to `target/fidelity.png`.
//! `cargo bench -p specula-render --bench fidelity_chart`.
//!
//! Given the Pareto bench's CSV instead (`material,method,coefficients,e2,einf,wall_ms`,
//! e.g. `docs/pareto.csv`), it redraws that chart, to `target/pareto.png`, without
//! refitting.

use std::collections::HashMap;

struct Row {
    material: String,
    method: String,
    elog: f64,
    wall_ms: f64,
}

/// `"material",method,coefficients,elog,floor,e2,einf,wall_ms`; the material is quoted.
fn parse(line: &str) -> Option<Row> {
    let rest = line.strip_prefix('"')?;
    let end = rest.find("\",")?;
    let material = rest[..end].to_string();
    let fields: Vec<&str> = rest[end + 2..].split(',').collect();
    Some(Row {
        material,
        method: fields.first()?.to_string(),
        elog: fields.get(2)?.parse().ok()?,
        wall_ms: fields.get(6)?.parse().ok()?,
    })
}

fn main() {
    let target = std::env::var("CARGO_TARGET_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../target").into());
    let csv_path = std::env::args()
        .nth(1)
        .filter(|a| !a.starts_with('-'))
        .unwrap_or_else(|| format!("{target}/fidelity.csv"));
    let Ok(text) = std::fs::read_to_string(&csv_path) else {
        println!("no {csv_path}: run `cargo bench -p specula-brdf --bench fidelity` first");
        return;
    };
    if text.starts_with("material,method,coefficients,e2,einf,wall_ms") {
        return pareto(&text, &target);
    }
    let rows: Vec<Row> = text.lines().skip(1).filter_map(parse).collect();
    let ggx: HashMap<&str, f64> = rows
        .iter()
        // A synthetic GGX material is fitted exactly (Elog ~1e-16): no ratio to read there.
        .filter(|r| r.method == "ggx 1 lobe" && r.elog.is_finite() && r.elog > 1e-9)
        .map(|r| (r.material.as_str(), r.elog))
        .collect();
    // One series per method, one point per material: the legend names the methods.
    let series = render::plot::Series::by_name(
        rows.iter()
            .filter(|r| r.method != "ggx 1 lobe" && r.elog.is_finite())
            .filter_map(|r| {
                let reference = ggx.get(r.material.as_str())?;
                let point = (r.wall_ms.max(0.1), (r.elog / reference).max(1e-3));
                Some((r.method.clone(), point))
            }),
        false,
    );
    let chart = render::plot::scatter(
        &series,
        &render::plot::Axes {
            title: "Rendering error against fit time, relative to a one-lobe GGX fit".into(),
            x_name: "wall time of the fit, ms (log)".into(),
            y_name: "Elog / Elog of GGX (below 1: renders better)".into(),
            log_x: true,
            y_reference: Some((1.0, "GGX, one lobe".into())),
        },
        860,
        440,
    );
    let out = format!("{target}/fidelity.png");
    match chart.and_then(|c| render::post::encode_png(&c)) {
        Ok(png) if std::fs::write(&out, &png).is_ok() => println!("wrote {out}"),
        _ => println!("could not write {out}"),
    }
}

/// The Pareto chart from the Pareto bench's CSV: (method, wall ms, E∞) per line.
fn pareto(text: &str, target: &str) {
    let rows: Vec<(String, f64, f64)> = text
        .lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            Some((
                f.get(1)?.to_string(),
                f.get(5)?.parse().ok()?,
                f.get(4)?.parse().ok()?,
            ))
        })
        .collect();
    let out = format!("{target}/pareto.png");
    match render::plot::pareto_chart(&rows).and_then(|c| render::post::encode_png(&c)) {
        Ok(png) if std::fs::write(&out, &png).is_ok() => println!("wrote {out}"),
        _ => println!("could not write {out}"),
    }
}
