//! Reading speed of both measurement formats on a full-size (35 MB) MERL file and a
//! text file of the same samples. Prints a table; run with `cargo bench -p specula-brdf --bench io`.

use std::time::Instant;

use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf};
use brdf::merl::MerlBrdf;

fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> f64 {
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let model = AnalyticModel::Ggx {
        kd: [0.1; 3],
        ks: [1.0; 3],
        alpha: 0.1,
        f0: 0.04,
    };
    let merl = MerlBrdf::tabulate(|l, v| model.eval(l, v));
    let mut bytes = Vec::new();
    merl.write(&mut bytes).expect("write");
    let mut text = Vec::new();
    let mut samples = Vec::new();
    Measurement::Merl(merl.clone()).for_each_sample(|l, v, rgb| {
        if samples.len() < 500_000 && rgb[0] >= 0.0 {
            let (ti, pi) = l.to_spherical();
            let (to, po) = v.to_spherical();
            samples.push(brdf::text::Sample {
                theta_in_rad: ti,
                phi_in_rad: pi,
                theta_out_rad: to,
                phi_out_rad: po,
                rgb,
            });
        }
    });
    brdf::text::SampleSet { samples }
        .write(&mut text)
        .expect("write");
    println!("| what | size | best of 5 (ms) |");
    println!("|---|---|---|");
    let ms = best_of(5, || MerlBrdf::read(bytes.as_slice()).expect("read"));
    println!(
        "| MERL read | {:.1} MB | {ms:.1} |",
        bytes.len() as f64 / 1e6
    );
    let ms = best_of(5, || {
        let mut out = Vec::with_capacity(bytes.len());
        merl.write(&mut out).expect("write");
        out
    });
    println!(
        "| MERL write | {:.1} MB | {ms:.1} |",
        bytes.len() as f64 / 1e6
    );
    let ms = best_of(5, || Measurement::read(text.as_slice()).expect("read"));
    println!(
        "| text read | {:.1} MB | {ms:.1} |",
        text.len() as f64 / 1e6
    );
    let ms = best_of(5, || brdf::cluster::IsfData::from_merl(&merl));
    println!(
        "| MERL project + cluster | {} bins | {ms:.1} |",
        brdf::merl::SAMPLES
    );
}
