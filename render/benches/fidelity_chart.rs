//! The Elog-against-time Pareto chart of the fidelity benchmark: reads the CSV that
//! `cargo bench -p specula-brdf --bench fidelity` writes (`target/fidelity.csv`, or the
//! path given as the first argument) and draws every fit's Elog divided by the one-lobe
//! GGX fit's Elog on the same material (below 1: the fit renders better than GGX) against
//! its wall time, to `target/fidelity.png`.
//! `cargo bench -p specula-render --bench fidelity_chart`.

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
    let rows: Vec<Row> = text.lines().skip(1).filter_map(parse).collect();
    let ggx: HashMap<&str, f64> = rows
        .iter()
        // A synthetic GGX material is fitted exactly (Elog ~1e-16): no ratio to read there.
        .filter(|r| r.method == "ggx 1 lobe" && r.elog.is_finite() && r.elog > 1e-9)
        .map(|r| (r.material.as_str(), r.elog))
        .collect();
    let points: Vec<render::plot::Point> = rows
        .iter()
        .filter(|r| r.method != "ggx 1 lobe" && r.elog.is_finite())
        .filter_map(|r| {
            let reference = ggx.get(r.material.as_str())?;
            let (series, label) = match r.method.as_str() {
                // Lower case: the plot font has no capital D, A, S or X.
                "isf default" => (0, "d"),
                "ggx 2 lobes" => (1, "g2"),
                "isf absolute (thesis)" => (2, "a"),
                "isf lobes alone" => (2, "l"),
                "isf no correction" => (2, "n"),
                _ => (2, "s16"),
            };
            Some(render::plot::Point {
                x: r.wall_ms,
                y: (r.elog / reference).max(1e-3),
                series,
                label: label.into(),
            })
        })
        .collect();
    let chart = render::plot::scatter(
        &points,
        "elog / elog(ggx 1) vs ms: d default, n uncorrected, l lobes, a absolute, s16, g2",
        "wall ms",
        "elog / ggx",
        900,
        420,
    );
    let out = format!("{target}/fidelity.png");
    match render::post::encode_png(&chart) {
        Ok(png) if std::fs::write(&out, &png).is_ok() => println!("wrote {out}"),
        _ => println!("could not write {out}"),
    }
}
