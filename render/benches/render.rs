//! Preview rendering: a 512×512 sphere under the procedural sky at 256 and 1024 samples
//! per pixel, on the wgpu adapter the machine has and on the CPU reference, measured side
//! by side in one run. Also time to first frame (adapter + pipeline creation) and a warm
//! frame (pipelines from the cache). `cargo bench -p specula-render --bench render`.
//! `SPECULA_BENCH_SIZE` overrides the side.

use std::sync::Arc;
use std::time::Instant;

use proto::{Camera, Geometry, Light, MaterialRef, Scene, SceneObject};
use render::gpu::GpuRenderer;
use render::material::RenderMaterial;
use render::scene::{FileAccess, SingleMaterial};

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
                id: "fitted".into(),
                version: None,
            },
            translate_world: [0.0; 3],
            scale: 1.0,
        }],
        background_rgb: [0.0; 3],
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn main() {
    let size: u32 = std::env::var("SPECULA_BENCH_SIZE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512);
    let merl = render::fixtures::ggx_measurement();
    let fitted = SingleMaterial(Arc::new(RenderMaterial::Isf(Box::new(
        render::fixtures::fitted_ggx(&merl),
    ))));
    let t = Instant::now();
    let gpu = GpuRenderer::new();
    let adapter_ms = ms(t);
    let gpu = match gpu {
        Ok(g) => Some(g),
        Err(e) => {
            println!("no adapter ({e}): CPU only");
            None
        }
    };
    if let Some(g) = &gpu {
        println!(
            "adapter: {} (opened in {adapter_ms:.0} ms)",
            g.description()
        );
    }
    println!(
        "fitted GGX (ISF curves, 5 coefficients per curve), {size}x{size} sphere, procedural sky\n"
    );
    println!(
        "| samples/pixel | first GPU frame ms | warm GPU frame ms (best of 3) | CPU reference ms | CPU / GPU |"
    );
    println!("|---|---|---|---|---|");
    for spp in [256u32, 1024] {
        let prepared =
            render::prepare(&scene(size, spp), &fitted, FileAccess::Denied).expect("scene");
        let (first, warm) = match &gpu {
            Some(g) => {
                let t = Instant::now();
                g.render(&prepared).expect("render");
                let first = ms(t);
                let warm = (0..3)
                    .map(|_| {
                        let t = Instant::now();
                        g.render(&prepared).expect("render");
                        ms(t)
                    })
                    .fold(f64::INFINITY, f64::min);
                (first, warm)
            }
            None => (f64::NAN, f64::NAN),
        };
        let t = Instant::now();
        let _ = render::cpu::render(&prepared);
        let cpu = ms(t);
        println!(
            "| {spp} | {first:.0} | {warm:.0} | {cpu:.0} | {:.1}x |",
            cpu / warm
        );
    }
}
