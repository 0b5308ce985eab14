//! The wgpu path against the CPU reference, on whatever adapter the machine has (Mesa's
//! lavapipe in CI, which `scripts/test.sh` installs). Set `SPECULA_SKIP_GPU_TESTS=1` to
//! skip on a machine with no Vulkan or GL driver at all; otherwise a missing adapter
//! fails the tests.

use std::sync::{Arc, OnceLock};

use brdf::geometry::Vec3;
use proto::{Camera, Geometry, Light, MaterialRef, Scene, SceneObject};
use render::gpu::GpuRenderer;
use render::material::RenderMaterial;
use render::scene::{FileAccess, MaterialResolver, PreparedScene};
use render::{LinearImage, Result, fixtures};

fn gpu() -> Option<&'static GpuRenderer> {
    static GPU: OnceLock<Option<GpuRenderer>> = OnceLock::new();
    GPU.get_or_init(|| match GpuRenderer::new() {
        Ok(g) => {
            eprintln!("adapter: {}", g.description());
            // A run for the GL backend must not quietly test another one.
            if std::env::var("WGPU_BACKEND").is_ok_and(|b| b == "gl") {
                assert!(g.description().contains("(Gl"), "{}", g.description());
            }
            Some(g)
        }
        Err(e) if std::env::var("SPECULA_SKIP_GPU_TESTS").is_ok_and(|v| v == "1") => {
            eprintln!("skipping GPU tests: {e}");
            None
        }
        Err(e) => panic!(
            "no wgpu adapter ({e}); install mesa-vulkan-drivers or set SPECULA_SKIP_GPU_TESTS=1"
        ),
    })
    .as_ref()
}

/// Resolves `Library { id }` to test fixtures by name.
struct Fixtures {
    fitted: Arc<RenderMaterial>,
    edited: Arc<RenderMaterial>,
    measured: Arc<RenderMaterial>,
}

impl MaterialResolver for Fixtures {
    fn resolve(&self, r: &MaterialRef) -> Result<Arc<RenderMaterial>> {
        match r {
            MaterialRef::Library { id, .. } if id == "fitted" => Ok(self.fitted.clone()),
            MaterialRef::Library { id, .. } if id == "edited" => Ok(self.edited.clone()),
            MaterialRef::Measured { .. } => Ok(self.measured.clone()),
            other => render::scene::resolve_inline(other).expect("inline material"),
        }
    }
}

fn fixtures() -> &'static Fixtures {
    static F: OnceLock<Fixtures> = OnceLock::new();
    F.get_or_init(|| {
        let merl = fixtures::ggx_measurement();
        let fitted = fixtures::fitted_ggx(&merl);
        let edited = fitted.to_bezier().expect("a curves fit is editable");
        Fixtures {
            fitted: Arc::new(RenderMaterial::Isf(Box::new(fitted))),
            edited: Arc::new(RenderMaterial::Isf(Box::new(edited))),
            measured: Arc::new(RenderMaterial::Measured(Arc::new(merl))),
        }
    })
}

fn object(
    geometry: Geometry,
    material: MaterialRef,
    translate: [f32; 3],
    scale: f32,
) -> SceneObject {
    SceneObject {
        geometry,
        material,
        translate_world: translate,
        scale,
    }
}

fn env(spp: u32) -> Light {
    Light::Environment {
        map: Default::default(),
        intensity: 1.0,
        samples_per_pixel: Some(spp),
        visible: true,
    }
}

fn ggx() -> MaterialRef {
    MaterialRef::Analytic {
        model: "ggx".into(),
        params: [
            ("alpha", "0.25"),
            ("kd", "0.2,0.1,0.05"),
            ("ks", "0.8"),
            ("f0", "0.5"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect(),
    }
}

fn scenes() -> Vec<(&'static str, Scene)> {
    let size = 96;
    let base = |objects, lights| Scene {
        width_px: size,
        height_px: size,
        camera: Camera::default(),
        lights,
        objects,
        background_rgb: [0.02, 0.02, 0.025],
    };
    let fitted = MaterialRef::Library {
        id: "fitted".into(),
        version: None,
    };
    let measured = MaterialRef::Measured {
        material_id: "fitted".into(),
    };
    let edited = MaterialRef::Library {
        id: "edited".into(),
        version: None,
    };
    // An octahedron as a user OBJ mesh (no normals: they are computed).
    let obj = "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n\
               f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n";
    // The thesis's highlight scenarios, as assets (their layers are 8-bit PNGs).
    let highlight = |preset: &str| MaterialRef::InlineHighlight {
        asset: Box::new(
            brdf::highlight_asset::to_asset(
                &brdf::highlight_asset::preset(preset, 40).expect("preset"),
                Some(preset.into()),
            )
            .expect("asset"),
        ),
    };
    let sun = |dir: [f32; 3]| Light::Directional {
        dir_to_light_world: dir,
        irradiance_rgb: [2.0; 3],
    };
    vec![
        (
            "highlight-clover-sun",
            base(
                vec![object(Geometry::Sphere, highlight("clover"), [0.0; 3], 1.0)],
                vec![sun([0.3, 0.5, 1.0])],
            ),
        ),
        (
            "highlight-dispersion-grazing",
            base(
                vec![object(
                    Geometry::Sphere,
                    highlight("dispersion"),
                    [0.0; 3],
                    1.0,
                )],
                vec![sun([1.0, 0.3, 0.4])],
            ),
        ),
        (
            "highlight-smiley-sun-point",
            base(
                vec![object(Geometry::Sphere, highlight("smiley"), [0.0; 3], 1.0)],
                vec![
                    sun([0.0, 0.2, 1.0]),
                    Light::Point {
                        position_world: [-1.5, 1.0, 2.5],
                        intensity_rgb: [6.0; 3],
                    },
                ],
            ),
        ),
        (
            "obj-octahedron-point",
            base(
                vec![object(
                    Geometry::Obj {
                        obj_text: obj.into(),
                    },
                    ggx(),
                    [0.0; 3],
                    1.0,
                )],
                vec![Light::Point {
                    position_world: [1.0, 2.0, 3.0],
                    intensity_rgb: [20.0; 3],
                }],
            ),
        ),
        (
            "edited-bezier-sphere-sun",
            base(
                vec![object(Geometry::Sphere, edited, [0.0; 3], 1.0)],
                vec![Light::Directional {
                    dir_to_light_world: [0.4, 0.9, 0.7],
                    irradiance_rgb: [2.0; 3],
                }],
            ),
        ),
        (
            "fitted-sphere-env",
            base(
                vec![object(Geometry::Sphere, fitted.clone(), [0.0; 3], 1.0)],
                vec![env(64)],
            ),
        ),
        (
            "measured-sphere-env",
            base(
                vec![object(Geometry::Sphere, measured, [0.0; 3], 1.0)],
                vec![env(64)],
            ),
        ),
        (
            "ggx-ball-sun-point",
            base(
                vec![object(Geometry::ShaderBall, ggx(), [0.0; 3], 1.0)],
                vec![
                    Light::Directional {
                        dir_to_light_world: [0.5, 0.8, 0.6],
                        irradiance_rgb: [2.0, 2.0, 2.0],
                    },
                    Light::Point {
                        position_world: [-1.5, 1.0, 2.0],
                        intensity_rgb: [10.0, 8.0, 6.0],
                    },
                ],
            ),
        ),
        (
            "two-materials-plane-and-sphere",
            base(
                vec![
                    object(Geometry::Plane, ggx(), [0.0, -0.5, 0.0], 2.0),
                    object(Geometry::Sphere, fitted, [0.0, 0.1, 0.0], 0.6),
                ],
                vec![
                    env(32),
                    Light::Directional {
                        dir_to_light_world: [0.3, 1.0, 0.2],
                        irradiance_rgb: [1.0; 3],
                    },
                ],
            ),
        ),
    ]
}

fn prepare(scene: &Scene) -> PreparedScene {
    render::prepare(scene, fixtures(), FileAccess::Denied).expect("scene")
}

fn save(name: &str, img: &LinearImage) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("render-tests");
    let _ = std::fs::create_dir_all(&dir);
    let png = render::post::encode_png(&img.to_srgb8(0.0)).expect("png");
    let _ = std::fs::write(dir.join(format!("{name}.png")), png);
}

/// The tolerance: |gpu − cpu| ≤ 2 % of the pixel plus 0.5 % of the image's mean, on all
/// but 1 % of the pixels (silhouette pixels, where rasterization rules differ, and MERL
/// bin boundaries, where f32 and f64 angles round to neighbouring bins); and the mean
/// absolute difference under 1 % of the mean.
#[test]
fn gpu_matches_the_cpu_reference() {
    let Some(gpu) = gpu() else { return };
    for (name, scene) in scenes() {
        let prepared = prepare(&scene);
        let (gpu_pixels, stats) = gpu.render(&prepared).expect("gpu render");
        let cpu_pixels = render::cpu::render(&prepared);
        let (w, h) = (scene.width_px, scene.height_px);
        save(
            &format!("{name}-gpu"),
            &LinearImage {
                width: w,
                height: h,
                pixels: gpu_pixels.clone(),
            },
        );
        save(
            &format!("{name}-cpu"),
            &LinearImage {
                width: w,
                height: h,
                pixels: cpu_pixels.clone(),
            },
        );
        let mean: f64 = cpu_pixels
            .iter()
            .flat_map(|p| &p[..3])
            .map(|v| *v as f64)
            .sum::<f64>()
            / (3 * cpu_pixels.len()) as f64;
        let mut bad = 0usize;
        let mut abs_sum = 0.0f64;
        for (g, c) in gpu_pixels.iter().zip(&cpu_pixels) {
            let mut pixel_bad = false;
            for k in 0..3 {
                let d = (g[k] - c[k]).abs() as f64;
                abs_sum += d;
                if d > 0.02 * c[k].abs() as f64 + 0.005 * mean {
                    pixel_bad = true;
                }
            }
            bad += pixel_bad as usize;
        }
        let bad_fraction = bad as f64 / gpu_pixels.len() as f64;
        let mean_abs = abs_sum / (3 * gpu_pixels.len()) as f64;
        eprintln!(
            "{name}: {stats:?}, {:.3} % pixels outside, mean |d| / mean = {:.2e}",
            100.0 * bad_fraction,
            mean_abs / mean
        );
        assert!(mean > 1e-3, "{name}: the image is black");
        assert!(
            bad_fraction < 0.01,
            "{name}: {:.2} % of pixels differ",
            100.0 * bad_fraction
        );
        assert!(
            mean_abs < 0.01 * mean,
            "{name}: mean difference {mean_abs} vs mean {mean}"
        );
    }
}

/// A pipeline the device refuses renders that request on the CPU, says so in the
/// frame's statistics, and is not built again for the next request; other materials
/// stay on the GPU.
#[test]
fn a_failed_pipeline_falls_back_to_the_cpu_for_that_render() {
    let Some(_) = gpu() else { return };
    // Its own device: the refusal must not leak into the other tests' renderer.
    let renderer = render::Renderer::new();
    let Some(g) = renderer.gpu() else {
        panic!("no GPU: {}", renderer.description())
    };
    g.refuse_pipelines_containing("fn hl_layer");
    let highlight_scene = prepare(
        &scenes()
            .into_iter()
            .find(|(n, _)| *n == "highlight-clover-sun")
            .expect("scene")
            .1,
    );
    let first = renderer.render(&highlight_scene).expect("render");
    assert_eq!(first.stats.renderer, "cpu");
    assert!(
        first.stats.device.contains("fn hl_layer"),
        "{}",
        first.stats.device
    );
    assert_eq!(g.failed_pipeline_count(), 1);
    // The CPU path drew it: the image is the CPU reference's.
    assert_eq!(first.image.pixels, render::cpu::render(&highlight_scene));
    let second = renderer.render(&highlight_scene).expect("render");
    assert_eq!(second.stats.renderer, "cpu");
    assert!(
        second.stats.device.contains("not retried"),
        "{}",
        second.stats.device
    );
    assert_eq!(g.failed_pipeline_count(), 1);
    let other = prepare(
        &scenes()
            .into_iter()
            .find(|(n, _)| *n == "ggx-ball-sun-point")
            .expect("scene")
            .1,
    );
    assert_eq!(
        renderer.render(&other).expect("render").stats.renderer,
        "gpu"
    );
}

#[test]
fn pipelines_are_built_for_the_scene_and_cached() {
    let Some(gpu) = gpu() else { return };
    let all = scenes();
    let by_name = |name: &str| {
        &all.iter()
            .find(|(n, _)| *n == name)
            .unwrap_or_else(|| panic!("no scene {name}"))
            .1
    };
    let two = prepare(by_name("two-materials-plane-and-sphere"));
    let (_, first) = gpu.render(&two).expect("render");
    // Two materials under one light layout, plus the visible sky.
    assert_eq!(first.pipelines, 3, "{first:?}");
    let (_, again) = gpu.render(&two).expect("render");
    assert_eq!(again.pipelines_created, 0, "{again:?}");
    assert_eq!(again.shader_bytes, first.shader_bytes);
    // A scene lit by one sun has no environment code: smaller shaders, no background.
    let sun = prepare(by_name("ggx-ball-sun-point"));
    let (_, s) = gpu.render(&sun).expect("render");
    assert_eq!(s.pipelines, 1);
}

/// Runs `specula_brdf` from exported code in a compute shader on the device, at a set of
/// directions, and compares with the `brdf` crate's evaluation (what `specula eval`
/// prints).
#[test]
fn exported_code_evaluates_to_the_brdf_values() {
    let Some(gpu) = gpu() else { return };
    let mut dirs = Vec::new();
    for &(tl, pl, tv, pv) in &[
        (0.3, 0.0, 0.5, 3.0),
        (0.1, 1.0, 0.1, -2.0),
        (1.2, 0.3, 0.4, 0.5),
        (0.7, 2.0, 1.4, -1.0),
        (0.0, 0.0, 0.0, 0.0),
        (0.9, 0.1, 0.9, 3.2),
    ] {
        dirs.push((Vec3::from_spherical(tl, pl), Vec3::from_spherical(tv, pv)));
    }
    let mut materials: Vec<(String, RenderMaterial)> = Vec::new();
    for form in [
        proto::Form::Curves,
        proto::Form::Surface,
        proto::Form::Bezier,
    ] {
        for basis in [
            brdf::basis::Basis::Chebyshev,
            brdf::basis::Basis::Bernstein,
            brdf::basis::Basis::Monomial,
        ] {
            materials.push((
                format!("{form:?} {basis:?}"),
                RenderMaterial::Isf(Box::new(fixtures::random_isf(form, basis, 11))),
            ));
        }
    }
    materials.push(("fitted ggx".into(), (*fixtures().fitted).clone()));
    for m in fixtures::analytic_models() {
        materials.push((m.name().into(), RenderMaterial::Analytic(vec![m])));
    }
    materials.push((
        "two-lobe ggx".into(),
        RenderMaterial::Analytic(fixtures::two_lobe_ggx()),
    ));
    for (name, m) in &materials {
        let expected: Vec<[f64; 3]> = dirs
            .iter()
            .map(|(l, v)| match m {
                RenderMaterial::Isf(isf) => isf.eval_brdf(*l, *v),
                RenderMaterial::Analytic(terms) => terms.iter().fold([0.0; 3], |acc, a| {
                    let rho = brdf::analytic::Brdf::eval(a, *l, *v);
                    [acc[0] + rho[0], acc[1] + rho[1], acc[2] + rho[2]]
                }),
                RenderMaterial::Measured(_) | RenderMaterial::Highlight(_) => unreachable!(),
            })
            .collect();
        for target in [
            render::codegen::ExportTarget::Wgsl,
            render::codegen::ExportTarget::Glsl,
            render::codegen::ExportTarget::BrdfExplorer,
        ] {
            let code = m.export(target, name).expect("export");
            let got = render::exported::eval_exported(gpu, &code, target, &dirs)
                .expect("eval on the device");
            for (k, (g, e)) in got.iter().zip(&expected).enumerate() {
                for c in 0..3 {
                    let tol = 1e-4 * e[c].abs().max(1.0) + 2e-4 * e[c].abs();
                    assert!(
                        (g[c] as f64 - e[c]).abs() <= tol.max(e[c].abs() * 2e-3),
                        "{name} {target:?} direction {k} channel {c}: device {} vs brdf {}",
                        g[c],
                        e[c]
                    );
                }
            }
        }
    }
}

/// The exported `specula_pdf` and `specula_sample` (WGSL and GLSL, run on the device)
/// compute what the renderer's `BsdfSampler` computes, for a mirror-like, a glossy and
/// a fitted material and each analytic sampling lobe.
#[test]
fn exported_sampling_matches_the_renderers_sampler() {
    use render::exported::{Probe, run};
    use render::sampling::{BsdfSampler, pixel_random};
    let Some(gpu) = gpu() else { return };
    let chrome = brdf::analytic::AnalyticModel::Ggx {
        kd: [0.0; 3],
        ks: [1.0; 3],
        alpha: 0.008,
        f0: 0.9,
    };
    let materials = [
        ("chrome", RenderMaterial::Analytic(vec![chrome])),
        (
            "two-lobe ggx",
            RenderMaterial::Analytic(fixtures::two_lobe_ggx()),
        ),
        ("fitted ggx", (*fixtures().fitted).clone()),
    ];
    // One material per sampling lobe: GGX visible normals (chrome), the table (two
    // lobes, the fit), and Beckmann and Phong from the fixtures' models.
    let lobed = fixtures::analytic_models()
        .into_iter()
        .filter(|m| matches!(m.name(), "cook-torrance" | "blinn-phong"))
        .map(|m| (m.name(), RenderMaterial::Analytic(vec![m])));
    let materials: Vec<(&str, RenderMaterial)> = materials.into_iter().chain(lobed).collect();
    let dir = |t: f32, p: f32| [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
    let views = [dir(0.2, 0.0), dir(0.9, 2.0), dir(1.3, -1.0)];
    for (name, m) in &materials {
        let sampler = BsdfSampler::new(m);
        // Sample at R₃ points; pdf at those samples and at fixed directions.
        let mut sample_inputs = Vec::new();
        for (j, v) in views.iter().enumerate() {
            for k in 0..16 {
                sample_inputs.push((pixel_random(j as u32, 5, k), *v));
            }
        }
        let mut pdf_inputs: Vec<([f32; 3], [f32; 3])> = Vec::new();
        for v in &views {
            for l in [
                dir(0.3, 3.0),
                dir(0.2, 3.1),
                dir(1.0, 1.0),
                [-v[0], -v[1], v[2]],
            ] {
                pdf_inputs.push((l, *v));
            }
        }
        for target in [
            render::codegen::ExportTarget::Wgsl,
            render::codegen::ExportTarget::Glsl,
        ] {
            let code = m.export(target, name).expect("export");
            let got = run(gpu, &code, target, Probe::Sample, &sample_inputs).expect("sample");
            for ((u, v), g) in sample_inputs.iter().zip(&got) {
                match sampler.sample(*v, *u) {
                    Some(l) => {
                        assert_eq!(g[3], 1.0, "{name} {target:?}: u {u:?} v {v:?}");
                        for c in 0..3 {
                            assert!(
                                (g[c] - l[c]).abs() < 2e-3,
                                "{name} {target:?}: {g:?} vs {l:?}"
                            );
                        }
                    }
                    None => assert_eq!(g[3], 0.0, "{name} {target:?}: u {u:?} v {v:?}"),
                }
            }
            let got = run(gpu, &code, target, Probe::Pdf, &pdf_inputs).expect("pdf");
            for ((l, v), g) in pdf_inputs.iter().zip(&got) {
                let p = sampler.pdf(*l, *v);
                assert!(
                    (g[0] - p).abs() <= 2e-3 * p.abs() + 1e-6,
                    "{name} {target:?}: pdf({l:?}, {v:?}) device {} vs {p}",
                    g[0]
                );
            }
        }
    }
}

/// The viewer path (`render_display`, the frame kept on the device and encoded there)
/// gives the pixels the host path gives after `to_srgb8`, to within one 8-bit step.
#[test]
fn the_display_texture_matches_host_encoding() {
    let Some(g) = gpu() else { return };
    for (name, scene) in scenes().into_iter().take(3) {
        let prepared = prepare(&scene);
        let (linear, _) = g.render(&prepared).expect("render");
        let host = LinearImage {
            width: prepared.width_px,
            height: prepared.height_px,
            pixels: linear,
        }
        .to_srgb8(prepared.exposure_ev);
        let (texture, _) = g
            .render_display(&prepared, prepared.exposure_ev)
            .expect("display render");
        assert_eq!(texture.format(), render::gpu::DISPLAY_FORMAT);
        let device = g.read_display(&texture).expect("read back");
        assert_eq!(device.len(), host.as_raw().len(), "{name}");
        let worst = max_step(&device, host.as_raw());
        assert!(worst <= 1, "{name}: differs by {worst} steps");
    }
}

/// A view's passes added up on the device (`render_display_pass`) are the host's
/// sample-weighted mean of the same passes, Σ n_i·m_i / Σ n_i, and the display texture
/// shows that mean, at a new exposure too (`display_mean`); a pass of another size starts
/// a new mean.
#[test]
fn display_passes_add_up_on_the_device() {
    let Some(g) = gpu() else { return };
    let (name, scene) = scenes()
        .into_iter()
        .find(|(_, s)| {
            s.lights
                .iter()
                .any(|l| matches!(l, Light::Environment { .. }))
        })
        .expect("a scene lit by an environment");
    let prepared = prepare(&scene);
    let pixels = (prepared.width_px * prepared.height_px) as usize;
    let (mut host_sum, mut mean, mut done) = (vec![[0.0f32; 4]; pixels], None, 0u32);
    let mut shown = Vec::new();
    for pass_spp in [2u32, 6, 24] {
        let mut pass = prepared.clone();
        render::progressive::continue_sequences(&mut pass, done, pass_spp);
        let (linear, _) = g.render(&pass).expect("host pass");
        for (s, p) in host_sum.iter_mut().zip(&linear) {
            for c in 0..4 {
                s[c] += pass_spp as f32 * p[c];
            }
        }
        let (texture, next, _) = g
            .render_display_pass(&pass, pass_spp, mean.take(), prepared.exposure_ev)
            .expect("device pass");
        done += pass_spp;
        assert_eq!(next.samples(), done, "{name}");
        shown = g.read_display(&texture).expect("read display");
        mean = Some(next);
    }
    let mean = mean.expect("passes");
    let device = g.read_mean(&mean).expect("read mean");
    let host: Vec<[f32; 4]> = host_sum
        .iter()
        .map(|s| s.map(|v| v / done as f32))
        .collect();
    // Rgba16Float (GL) holds 11 significant bits.
    let (mut diff, mut sum) = (0.0f32, 0.0f32);
    for (d, h) in device.iter().zip(&host) {
        for c in 0..3 {
            let err = (d[c] - h[c]).abs();
            assert!(err <= 2e-3 * h[c].abs() + 1e-4, "{name}: {d:?} vs {h:?}");
            diff += err;
            sum += h[c].abs();
        }
    }
    assert!(sum > 0.0 && diff <= 1e-3 * sum, "{name}: {diff} of {sum}");
    let encoded_at = |ev: f32| {
        LinearImage {
            width: prepared.width_px,
            height: prepared.height_px,
            pixels: host.clone(),
        }
        .to_srgb8(ev)
    };
    let encoded = encoded_at(prepared.exposure_ev);
    let worst = max_step(&shown, encoded.as_raw());
    assert!(worst <= 1, "{name}: the display differs by {worst} steps");

    // A change of exposure alone re-encodes the mean, with no new samples.
    let brighter = g
        .display_mean(&mean, prepared.exposure_ev + 1.0)
        .expect("re-exposed");
    let shown = g.read_display(&brighter).expect("read display");
    let encoded = encoded_at(prepared.exposure_ev + 1.0);
    let worst = max_step(&shown, encoded.as_raw());
    assert!(
        worst <= 1,
        "{name}: the re-exposed display differs by {worst} steps"
    );
    assert_eq!(mean.samples(), done);

    // A pass of another size (a resized view) starts a new mean.
    let smaller = {
        let mut s = scene.clone();
        s.width_px /= 2;
        s.height_px /= 2;
        prepare(&s)
    };
    let (_, restarted, _) = g
        .render_display_pass(&smaller, 4, Some(mean), smaller.exposure_ev)
        .expect("resized pass");
    assert_eq!(restarted.samples(), 4);
}

/// The largest difference between two 8-bit images, in steps.
fn max_step(a: &[u8], b: &[u8]) -> u8 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0)
}
