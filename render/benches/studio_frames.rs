//! What one Specula Studio interaction costs to show: the viewer's 256² frame (sun
//! light) on the host path (render, read back, encode on the CPU, as a window-less
//! Studio does) and on the device path (`render_display`: encode on the device, no
//! read-back, as the Studio on a wgpu window does), side by side in one run; the curve
//! editor's fitted | edited strip and the highlight editor's result (160² panels); and
//! the CPU reference for scale; and a view refined under the sky in the Studio's passes
//! (8, 32, 128, 512 samples per pixel), each pass a whole render (as the device path did
//! before its passes added up) or continuing the last one. Median of repeated warm
//! frames, milliseconds.
//! `cargo bench -p specula-render --bench studio_frames`.

use std::sync::Arc;
use std::time::Instant;

use proto::{Camera, Geometry, Light, MaterialRef, Scene, SceneObject};
use render::gpu::GpuRenderer;
use render::material::RenderMaterial;
use render::scene::{FileAccess, SingleMaterial, prepare};
use render::{LinearImage, Renderer, fixtures};

fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// The viewer's default view: the camera at yaw 0, pitch 11°, distance 4.3, the sun.
fn viewer_scene() -> Scene {
    Scene {
        width_px: 256,
        height_px: 256,
        camera: Camera {
            position: [0.0, 0.82, 4.22],
            target: [0.0; 3],
            fov_y_deg: 34.0,
            ..Camera::default()
        },
        lights: vec![Light::Directional {
            dir_to_light_world: [0.6, 0.7, 0.8],
            irradiance_rgb: [3.0; 3],
        }],
        objects: vec![SceneObject {
            geometry: Geometry::Sphere,
            material: MaterialRef::Library {
                id: "viewer".into(),
                version: None,
            },
            translate_world: [0.0; 3],
            scale: 1.0,
        }],
        background_rgb: [0.02, 0.02, 0.025],
    }
}

/// What the Studio shows: a fitted and an edited ISF, a highlight and an analytic GGX.
fn materials() -> Vec<(&'static str, Arc<RenderMaterial>)> {
    let fitted = fixtures::fitted_ggx(&fixtures::ggx_measurement());
    let edited = fitted.to_bezier().expect("curves are editable");
    let highlight = brdf::highlight_asset::preset("clover", 40).expect("clover");
    vec![
        (
            "ISF curves (GGX fit)",
            Arc::new(RenderMaterial::Isf(Box::new(fitted))),
        ),
        (
            "ISF Bézier (edited)",
            Arc::new(RenderMaterial::Isf(Box::new(edited))),
        ),
        (
            "highlight (clover)",
            Arc::new(RenderMaterial::Highlight(Arc::new(highlight))),
        ),
        (
            "analytic GGX",
            Arc::new(RenderMaterial::Analytic(vec![fixtures::ggx_reference()])),
        ),
    ]
}

fn main() {
    let runs: usize = std::env::var("SPECULA_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(15);
    let materials = materials();
    let renderer = Renderer::new();
    let gpu = GpuRenderer::new().ok();
    println!("renderer: {}", renderer.description());
    println!("median of {runs} warm frames, ms\n");
    println!(
        "| frame | host path (render + read back + encode) | device path (render_display) | device / host | CPU reference |"
    );
    println!("|---|---:|---:|---:|---:|");
    let scene = viewer_scene();
    for (name, m) in &materials {
        let prepared =
            prepare(&scene, &SingleMaterial(Arc::clone(m)), FileAccess::Denied).expect("scene");
        let host = median_ms(runs, || {
            let frame = renderer.render(&prepared).expect("render");
            std::hint::black_box(frame.image.to_srgb8(frame.exposure_ev));
        });
        let device = gpu.as_ref().map(|g| {
            median_ms(runs, || {
                let (t, _) = g
                    .render_display(&prepared, prepared.exposure_ev)
                    .expect("display render");
                g.wait_idle().expect("idle");
                std::hint::black_box(t);
            })
        });
        let cpu = median_ms(runs.min(5), || {
            let img = LinearImage {
                width: prepared.width_px,
                height: prepared.height_px,
                pixels: render::cpu::render(&prepared),
            };
            std::hint::black_box(img.to_srgb8(prepared.exposure_ev));
        });
        match device {
            Some(d) => println!(
                "| viewer 256², {name} | {host:.1} | {d:.1} | {:.2} | {cpu:.1} |",
                d / host
            ),
            None => println!("| viewer 256², {name} | {host:.1} | - | - | {cpu:.1} |"),
        }
    }
    let strip = median_ms(runs, || {
        std::hint::black_box(
            renderer
                .strip(
                    &[Arc::clone(&materials[0].1), Arc::clone(&materials[1].1)],
                    proto::ScenePreset::Sphere,
                    proto::LightPreset::Sun,
                    160,
                )
                .expect("strip"),
        );
    });
    let result = median_ms(runs, || {
        std::hint::black_box(
            renderer
                .strip(
                    &[Arc::clone(&materials[2].1)],
                    proto::ScenePreset::Sphere,
                    proto::LightPreset::Sun,
                    160,
                )
                .expect("strip"),
        );
    });
    // One orbit step as the viewer runs it: prepare the scene (mesh, material) and
    // render on the device.
    let step = gpu.as_ref().map(|g| {
        median_ms(runs, || {
            let prepared = prepare(
                &scene,
                &SingleMaterial(Arc::clone(&materials[0].1)),
                FileAccess::Denied,
            )
            .expect("scene");
            let (t, _) = g
                .render_display(&prepared, prepared.exposure_ev)
                .expect("display render");
            g.wait_idle().expect("idle");
            std::hint::black_box(t);
        })
    });
    println!("\n| editor preview | ms |\n|---|---:|");
    if let Some(step) = step {
        println!("| viewer orbit step: prepare + device frame, ISF curves | {step:.1} |");
    }
    println!("| curve editor: fitted \\| edited, 2 × 160² | {strip:.1} |");
    println!("| highlight editor: 3-D result, 160² | {result:.1} |");
    if let Some(g) = &gpu {
        println!("\n| sky view 256², passes to 512 spp | ms | / added up on the device |");
        println!("|---|---:|---:|");
        for k in [3, 0] {
            let (name, material) = &materials[k];
            refinement(g, &renderer, name, material, runs.min(3));
        }
    }
}

/// The viewer's passes under the sky to 512 samples per pixel, on one device: every pass
/// a whole render from the first sample (680 samples in all), or each continuing the
/// last and added to the mean (512), on the device and on the host; and what a new
/// exposure then costs, the converged mean encoded again.
fn refinement(
    g: &GpuRenderer,
    renderer: &Renderer,
    name: &str,
    material: &Arc<RenderMaterial>,
    runs: usize,
) {
    const PASSES_SPP: [u32; 4] = [8, 32, 128, 512];
    let mut scene = viewer_scene();
    scene.lights = vec![Light::Environment {
        map: Default::default(),
        intensity: 1.0,
        samples_per_pixel: Some(512),
        visible: true,
    }];
    let prepared = prepare(
        &scene,
        &SingleMaterial(Arc::clone(material)),
        FileAccess::Denied,
    )
    .expect("scene");
    let pass = |done: u32, n: u32| {
        let mut p = prepared.clone();
        render::progressive::continue_sequences(&mut p, done, n);
        p
    };
    let whole = median_ms(runs, || {
        for spp in PASSES_SPP {
            let (t, _) = g
                .render_display(&pass(0, spp), prepared.exposure_ev)
                .expect("display render");
            g.wait_idle().expect("idle");
            std::hint::black_box(t);
        }
    });
    let mut converged = None;
    let accumulated = median_ms(runs, || {
        let (mut mean, mut done) = (None, 0);
        for spp in PASSES_SPP {
            let (t, m, _) = g
                .render_display_pass(
                    &pass(done, spp - done),
                    spp - done,
                    mean.take(),
                    prepared.exposure_ev,
                )
                .expect("display pass");
            g.wait_idle().expect("idle");
            std::hint::black_box(t);
            (mean, done) = (Some(m), spp);
        }
        converged = mean;
    });
    // A new exposure on the converged view: its mean encoded again, no new samples.
    let converged = converged.expect("the passes ran");
    let reexposed = median_ms(15, || {
        let t = g
            .display_mean(&converged, prepared.exposure_ev + 1.0)
            .expect("display mean");
        g.wait_idle().expect("idle");
        std::hint::black_box(t);
    });
    let host = median_ms(runs, || {
        let (mut sum, mut done) = (vec![[0.0f32; 4]; 256 * 256], 0);
        for spp in PASSES_SPP {
            let frame = renderer.render(&pass(done, spp - done)).expect("render");
            for (s, p) in sum.iter_mut().zip(&frame.image.pixels) {
                for c in 0..4 {
                    s[c] += (spp - done) as f32 * p[c];
                }
            }
            std::hint::black_box(&sum);
            done = spp;
        }
    });

    println!(
        "| {name}: device, whole render per pass (680 spp) | {whole:.0} | {:.2} |",
        whole / accumulated
    );
    println!("| {name}: device, passes added up there (512 spp) | {accumulated:.0} | 1.00 |");
    println!(
        "| {name}: device, the converged mean at a new exposure (0 new spp) | {reexposed:.1} | {:.4} |",
        reexposed / accumulated
    );
    println!(
        "| {name}: host, passes added up there (512 spp) | {host:.0} | {:.2} |",
        host / accumulated
    );
}
