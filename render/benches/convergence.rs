//! Preview convergence: RMSE (8-bit sRGB) of a sphere under the procedural sky against
//! a 16k-samples-per-pixel reference, for light sampling alone ("before") and for BSDF
//! plus light sampling under MIS ("after", with the renderer's split for the material),
//! at 64, 256 and 1024 samples per pixel, with
//! the wall time of each render, side by side in one run. Materials: a mirror-like
//! chrome (GGX α = 0.008), a Cook–Torrance plastic and a MERL table, each as the
//! analytic model, its default ISF fit and the measured table where it applies, and RGL
//! paper from `../shared/data` (measured and fitted) when that file is there. A second
//! table compares, for analytic materials, MIS with the model's own sampling routine
//! (GGX visible normals, Beckmann, Phong) against MIS with the tabulated θ_h lobe that
//! every other material uses.
//! `cargo bench -p specula-render --bench convergence`; `SPECULA_BENCH_SIZE` sets the
//! side (default 128), `SPECULA_BENCH_CPU=1` renders on the CPU reference instead.

use std::sync::Arc;
use std::time::Instant;

use brdf::analytic::{AnalyticModel, Brdf as _};
use brdf::merl::MerlBrdf;
use proto::{Camera, Geometry, Light, MaterialRef, Scene, SceneObject};
use render::gpu::GpuRenderer;
use render::material::RenderMaterial;
use render::scene::{FileAccess, PreparedScene, SingleMaterial};

fn scene(size: u32, spp: u32) -> Scene {
    Scene {
        width_px: size,
        height_px: size,
        camera: Camera::default(),
        lights: vec![Light::Environment {
            map: Default::default(),
            intensity: 1.0,
            samples_per_pixel: Some(spp),
            visible: true,
        }],
        objects: vec![SceneObject {
            geometry: Geometry::Sphere,
            material: MaterialRef::Library {
                id: "m".into(),
                version: None,
            },
            translate_world: [0.0; 3],
            scale: 1.0,
        }],
        background_rgb: [0.0; 3],
    }
}

fn default_fit(model: &AnalyticModel) -> RenderMaterial {
    let merl = MerlBrdf::tabulate(|l, v| model.eval(l, v));
    let no_progress = |_: &brdf::fit::FitEvent| std::ops::ControlFlow::Continue(());
    let options = brdf::fit::FitOptions::default();
    match brdf::fit::fit_measurement(&brdf::Measurement::Merl(merl), &options, &no_progress) {
        Ok((_, out)) => RenderMaterial::Isf(Box::new(out.model)),
        Err(e) => panic!("fit: {e}"),
    }
}

enum Renderer {
    Gpu(Box<GpuRenderer>),
    Cpu,
}

/// The default preview: 512² under the sky with no sample count (progressive).
fn default_preview(renderer: &render::Renderer, material: &Arc<RenderMaterial>) -> String {
    let mut s = scene(512, 1);
    if let Light::Environment {
        samples_per_pixel, ..
    } = &mut s.lights[0]
    {
        *samples_per_pixel = None;
    }
    let p =
        render::prepare(&s, &SingleMaterial(material.clone()), FileAccess::Denied).expect("scene");
    let frame = renderer.render(&p).expect("render");
    format!(
        "{:.0} ms, {} spp, noise {:.2}",
        frame.stats.render_ms,
        frame.stats.samples_per_pixel,
        frame.stats.noise_srgb8.unwrap_or(f64::NAN)
    )
}

impl Renderer {
    fn render(&self, prepared: &PreparedScene) -> (Vec<[f32; 4]>, f64) {
        let t = Instant::now();
        let pixels = match self {
            Renderer::Gpu(g) => g.render(prepared).expect("render").0,
            Renderer::Cpu => render::cpu::render(prepared),
        };
        (pixels, t.elapsed().as_secs_f64() * 1e3)
    }
}

fn srgb8(pixels: &[[f32; 4]]) -> Vec<[f32; 3]> {
    pixels
        .iter()
        .map(|p| std::array::from_fn(|c| (render::post::srgb_encode(p[c]) * 255.0).round()))
        .collect()
}

/// RMSE over all channels and the count of "sparkle" pixels (a channel off by more
/// than 64/255), in 8-bit sRGB.
fn rmse(a: &[[f32; 3]], b: &[[f32; 3]]) -> (f64, usize) {
    let mut sum = 0.0f64;
    let mut sparkles = 0;
    for (p, q) in a.iter().zip(b) {
        let mut sparkle = false;
        for c in 0..3 {
            let d = (p[c] - q[c]) as f64;
            sum += d * d;
            sparkle |= d.abs() > 64.0;
        }
        sparkles += sparkle as usize;
    }
    ((sum / (3 * a.len()) as f64).sqrt(), sparkles)
}

fn prepared(material: &Arc<RenderMaterial>, size: u32, light: u32, bsdf: u32) -> PreparedScene {
    let resolver = SingleMaterial(material.clone());
    let mut p = render::prepare(
        &scene(size, (light + bsdf).min(4096)),
        &resolver,
        FileAccess::Denied,
    )
    .expect("scene");
    p.env
        .as_mut()
        .expect("env")
        .set_samples_per_pixel(light, bsdf);
    p
}

/// The bench's renderer: the GPU path, or the CPU reference with `SPECULA_BENCH_CPU` or
/// without an adapter.
fn bench_renderer() -> Renderer {
    if std::env::var("SPECULA_BENCH_CPU").is_ok() {
        Renderer::Cpu
    } else {
        match GpuRenderer::new() {
            Ok(g) => {
                println!("adapter: {}", g.description());
                Renderer::Gpu(Box::new(g))
            }
            Err(e) => {
                println!("no adapter ({e}): CPU reference");
                Renderer::Cpu
            }
        }
    }
}

/// The materials of the tables: analytic, their default ISF fits and a MERL table, and
/// RGL paper (raw and fitted) where the shared data is beside the repository.
fn materials() -> Vec<(&'static str, Arc<RenderMaterial>)> {
    let chrome = AnalyticModel::Ggx {
        kd: [0.0; 3],
        ks: [1.0; 3],
        alpha: 0.008,
        f0: 0.9,
    };
    let plastic = AnalyticModel::CookTorrance {
        kd: [0.5, 0.05, 0.05],
        ks: [0.4; 3],
        roughness: 0.15,
        f0: 0.04,
    };
    let merl_plastic = MerlBrdf::tabulate(|l, v| plastic.eval(l, v));
    let materials: Vec<(&str, RenderMaterial)> = vec![
        (
            "chrome GGX α 0.008, analytic",
            RenderMaterial::Analytic(vec![chrome.clone()]),
        ),
        ("chrome GGX α 0.008, default ISF fit", default_fit(&chrome)),
        (
            "Cook–Torrance plastic, analytic",
            RenderMaterial::Analytic(vec![plastic.clone()]),
        ),
        (
            "Cook–Torrance plastic, default ISF fit",
            default_fit(&plastic),
        ),
        (
            "Cook–Torrance plastic, measured MERL table",
            RenderMaterial::Measured(Arc::new(merl_plastic)),
        ),
    ];
    let mut materials: Vec<(&str, Arc<RenderMaterial>)> = materials
        .into_iter()
        .map(|(n, m)| (n, Arc::new(m)))
        .collect();
    // A real measurement, where the shared data is beside the repository: RGL paper on
    // the MERL grid, raw and as its default ISF fit.
    let paper = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/paper_white_rgb.bsdf");
    match brdf::Measurement::open(&paper) {
        Ok(m @ brdf::Measurement::Merl(_)) => {
            let no_progress = |_: &brdf::fit::FitEvent| std::ops::ControlFlow::Continue(());
            let options = brdf::fit::FitOptions::default();
            let fit = brdf::fit::fit_measurement(&m, &options, &no_progress)
                .map(|(_, out)| out.model)
                .unwrap_or_else(|e| panic!("fit of paper: {e}"));
            if let brdf::Measurement::Merl(merl) = m {
                materials.push((
                    "RGL paper_white, measured (MERL grid)",
                    Arc::new(RenderMaterial::Measured(Arc::new(merl))),
                ));
            }
            materials.push((
                "RGL paper_white, default ISF fit",
                Arc::new(RenderMaterial::Isf(Box::new(fit))),
            ));
        }
        _ => eprintln!(
            "{} not found: no real measurement in this run",
            paper.display()
        ),
    }
    materials
}

fn main() {
    let size: u32 = std::env::var("SPECULA_BENCH_SIZE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(128);
    let renderer = bench_renderer();
    let materials = materials();
    let preview_renderer = match &renderer {
        Renderer::Gpu(_) => render::Renderer::new(),
        Renderer::Cpu => render::Renderer::cpu("SPECULA_BENCH_CPU"),
    };
    println!("| material | default 512² preview (progressive, 1 s budget) |");
    println!("|---|---|");
    for (name, material) in &materials {
        // Twice: the first builds the pipelines.
        let _ = default_preview(&preview_renderer, material);
        println!(
            "| {name} | {} |",
            default_preview(&preview_renderer, material)
        );
    }
    println!();
    println!(
        "{size}x{size} sphere, procedural sky; RMSE in 8-bit sRGB against 8192 light + 8192 BSDF samples (MIS)\n"
    );
    println!(
        "| material | spp | before: light only RMSE | sparkles | ms | after: MIS RMSE | sparkles | ms |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, material) in materials {
        let (reference, ref_ms) = renderer.render(&prepared(&material, size, 8192, 8192));
        let reference = srgb8(&reference);
        for spp in [64u32, 256, 1024] {
            let (before, before_ms) = renderer.render(&prepared(&material, size, spp, 0));
            // The renderer's own split between light and BSDF samples for this material.
            let mut own = prepared(&material, size, spp, 0);
            let env = own.env.as_mut().expect("env");
            let bsdf = env.bsdf_share_of(spp);
            env.set_samples_per_pixel(spp - bsdf, bsdf);
            let (after, after_ms) = renderer.render(&own);
            let (b_rmse, b_sparkles) = rmse(&srgb8(&before), &reference);
            let (a_rmse, a_sparkles) = rmse(&srgb8(&after), &reference);
            println!(
                "| {name} | {spp} | {b_rmse:.2} | {b_sparkles} | {before_ms:.0} | {a_rmse:.2} | {a_sparkles} | {after_ms:.0} |"
            );
        }
        eprintln!("{name}: reference {ref_ms:.0} ms");
    }
    lobe_comparison(&renderer, size);
}

/// MIS with each analytic model's own lobe against MIS with the θ_h table, at the
/// renderer's own split, side by side.
fn lobe_comparison(renderer: &Renderer, size: u32) {
    use render::sampling::Lobe;
    let models = [
        (
            "chrome GGX α 0.008",
            AnalyticModel::Ggx {
                kd: [0.0; 3],
                ks: [1.0; 3],
                alpha: 0.008,
                f0: 0.9,
            },
        ),
        (
            "gold GGX α 0.1",
            AnalyticModel::Ggx {
                kd: [0.0; 3],
                ks: [1.0, 0.78, 0.34],
                alpha: 0.1,
                f0: 0.9,
            },
        ),
        (
            "Cook–Torrance plastic m 0.15",
            AnalyticModel::CookTorrance {
                kd: [0.5, 0.05, 0.05],
                ks: [0.4; 3],
                roughness: 0.15,
                f0: 0.04,
            },
        ),
        (
            "Blinn–Phong n 300",
            AnalyticModel::BlinnPhong {
                kd: [0.1, 0.2, 0.4],
                ks: [0.6; 3],
                exponent: 300.0,
                f0: 0.04,
            },
        ),
    ];
    println!(
        "\n{size}x{size} sphere, procedural sky, MIS at the renderer's split; RMSE in 8-bit sRGB against 8192 + 8192 samples\n"
    );
    println!("| material | lobe | spp | θ_h table RMSE | ms | model's lobe RMSE | ms |");
    println!("|---|---|---|---|---|---|---|");
    for (name, model) in models {
        let material = Arc::new(RenderMaterial::Analytic(vec![model]));
        let (reference, _) = renderer.render(&prepared(&material, size, 8192, 8192));
        let reference = srgb8(&reference);
        for spp in [64u32, 256, 1024] {
            let mut by_lobe = Vec::new();
            for table in [true, false] {
                let mut p = prepared(&material, size, spp, 0);
                let env = p.env.as_mut().expect("env");
                let bsdf = env.bsdf_share_of(spp);
                env.set_samples_per_pixel(spp - bsdf, bsdf);
                if table {
                    env.bsdf_samplers = std::mem::take(&mut env.bsdf_samplers)
                        .into_iter()
                        .map(|s| s.with_lobe(Lobe::Table))
                        .collect();
                }
                let lobe = env.bsdf_samplers[0].lobe();
                let (pixels, ms) = renderer.render(&p);
                by_lobe.push((rmse(&srgb8(&pixels), &reference).0, ms, lobe));
            }
            let [(t_rmse, t_ms, _), (m_rmse, m_ms, lobe)] = by_lobe[..] else {
                unreachable!("two renders")
            };
            println!(
                "| {name} | {lobe:?} | {spp} | {t_rmse:.2} | {t_ms:.0} | {m_rmse:.2} | {m_ms:.0} |"
            );
        }
    }
}
