//! Specula's renderer. It turns a `proto::Scene` into pixels, headlessly: on a wgpu
//! device when one exists (a GPU, or Mesa's lavapipe / llvmpipe on the CPU), and with the
//! CPU reference renderer otherwise. It also exports materials as shader code and draws
//! the comparison images.
//!
//! - [`scene`] validates a scene and resolves its materials ([`material`]) into a
//!   [`scene::PreparedScene`] that both renderers read.
//! - [`gpu`] composes each pipeline's WGSL from `shaders/` and [`codegen`], including
//!   only the light kinds, the material kinds, the basis and the degrees the scene uses,
//!   and caches pipelines by their source.
//! - [`cpu`] is the rayon reference: same triangles, same camera, materials evaluated
//!   in f64 by `brdf`.
//! - [`env`] and [`sampling`] importance-sample the environment and every material;
//!   both renderers combine the two by multiple importance sampling, and
//!   [`progressive`] renders a scene without a sample count until it has converged.
//! - [`post`] applies exposure and sRGB, writes PNG, and composes side-by-side
//!   comparisons; [`plot`] draws the ISF heat map, the boundary curves and the DCA's
//!   convergence; [`exported`] runs exported code on the device for the tests.

pub mod cancel;
pub mod codegen;
pub mod cpu;
pub mod env;
pub mod error;
pub mod exported;
pub mod fixtures;
pub mod geometry;
pub mod gpu;
pub mod material;
pub mod math;
pub mod plot;
pub mod post;
pub mod progressive;
pub mod sampling;
pub mod scene;
pub mod shaders;

use std::sync::Arc;
use std::time::Instant;

pub use cancel::Cancel;
pub use error::{RenderError, Result};
pub use material::RenderMaterial;
pub use post::{LinearImage, ToneMap};
pub use scene::{FileAccess, MaterialResolver, PreparedScene, SingleMaterial, prepare};

/// A finished render.
#[derive(Debug, Clone)]
pub struct Frame {
    pub image: LinearImage,
    pub exposure_ev: f32,
    pub stats: proto::RenderStats,
}

impl Frame {
    /// The display-encoded PNG.
    pub fn png(&self) -> Result<Vec<u8>> {
        self.png_toned(ToneMap::Clamp)
    }

    /// The display-encoded PNG, colours brighter than white shown as `tone` says.
    pub fn png_toned(&self, tone: ToneMap) -> Result<Vec<u8>> {
        post::encode_png(&self.image.to_srgb8_toned(self.exposure_ev, tone))
    }
}

/// The GPU renderer when an adapter exists, else the CPU reference.
#[derive(Debug)]
pub struct Renderer {
    gpu: Option<gpu::GpuRenderer>,
    cpu_reason: String,
}

impl Renderer {
    /// Opens a GPU device and renders a tiny scene on it, or falls back to the CPU (no
    /// adapter, or an adapter that cannot run the preview pipeline) and remembers why.
    /// `SPECULA_RENDERER=cpu` forces the CPU path.
    pub fn new() -> Renderer {
        if std::env::var("SPECULA_RENDERER").is_ok_and(|v| v == "cpu") {
            return Renderer::cpu("SPECULA_RENDERER=cpu");
        }
        match gpu::GpuRenderer::new().and_then(|g| g.self_test().map(|()| g)) {
            Ok(g) => Renderer {
                gpu: Some(g),
                cpu_reason: String::new(),
            },
            Err(e) => Renderer::cpu(&e.to_string()),
        }
    }

    /// The CPU reference only.
    pub fn cpu(reason: &str) -> Renderer {
        Renderer {
            gpu: None,
            cpu_reason: reason.to_string(),
        }
    }

    pub fn gpu(&self) -> Option<&gpu::GpuRenderer> {
        self.gpu.as_ref()
    }

    /// `gpu: <adapter>` or `cpu: <why>`.
    pub fn description(&self) -> String {
        match &self.gpu {
            Some(g) => format!("gpu: {}", g.description()),
            None => format!("cpu: {}", self.cpu_reason),
        }
    }

    /// Renders `scene`: in one pass when it gave a sample count, else progressively
    /// ([`progressive`]) until converged or out of time.
    pub fn render(&self, scene: &PreparedScene) -> Result<Frame> {
        self.render_cancellable(scene, &Cancel::default())
    }

    /// [`Renderer::render`], called off by `cancel`: it is checked before each pass
    /// (a progressive render stops between passes) and, on the CPU, per pixel. A GPU
    /// pass, once submitted, runs to its end; fixed passes are bounded by the caller's
    /// work budget and progressive ones by their time budget.
    pub fn render_cancellable(&self, scene: &PreparedScene, cancel: &Cancel) -> Result<Frame> {
        let start = Instant::now();
        let mut samples_per_pixel = scene.env.as_ref().map_or(0, |e| e.samples_per_pixel());
        let mut noise_srgb8 = None;
        let mut gpu_stats = gpu::GpuStats::default();
        // Set when a pipeline of this scene failed to build: the render is drawn on the
        // CPU instead, and says why.
        let mut fallback: Option<String> = None;
        let mut render_pass = |s: &PreparedScene| -> Result<Vec<[f32; 4]>> {
            cancel.check()?;
            match &self.gpu {
                Some(g) if fallback.is_none() => match g.render(s) {
                    Ok((pixels, stats)) => {
                        gpu_stats.pipelines = stats.pipelines;
                        gpu_stats.shader_bytes = stats.shader_bytes;
                        gpu_stats.pipelines_created += stats.pipelines_created;
                        Ok(pixels)
                    }
                    Err(RenderError::Pipeline(reason)) => {
                        fallback = Some(reason);
                        cpu::render_cancellable(s, cancel)
                    }
                    Err(e) => Err(e),
                },
                _ => cpu::render_cancellable(s, cancel),
            }
        };
        let pixels = match scene.env.as_ref().and_then(|e| e.progressive) {
            Some(settings) => {
                let done = progressive::render(scene, settings, &mut render_pass)?;
                samples_per_pixel = done.samples_per_pixel;
                noise_srgb8 = done.noise_srgb8;
                done.pixels
            }
            None => render_pass(scene)?,
        };
        let (renderer, device) = match (&self.gpu, &fallback) {
            (Some(g), Some(reason)) => (
                "cpu",
                format!("a pipeline failed on {}: {reason}", g.description()),
            ),
            (Some(g), None) => ("gpu", g.description()),
            (None, _) => ("cpu", self.cpu_reason.clone()),
        };
        let stats = proto::RenderStats {
            renderer: renderer.into(),
            device,
            pipelines: gpu_stats.pipelines,
            pipelines_created: gpu_stats.pipelines_created,
            shader_bytes: gpu_stats.shader_bytes,
            render_ms: start.elapsed().as_secs_f64() * 1e3,
            samples_per_pixel,
            noise_srgb8,
        };
        Ok(Frame {
            image: LinearImage {
                width: scene.width_px,
                height: scene.height_px,
                pixels,
            },
            exposure_ev: scene.exposure_ev,
            stats,
        })
    }

    /// Renders each material on the same preset scene (`scene`, `light`, `size_px`
    /// square) and puts the panels side by side, left to right, e.g. measured | best
    /// ISF | best analytic. Returns the strip and the summed render statistics.
    pub fn strip(
        &self,
        materials: &[Arc<RenderMaterial>],
        scene: proto::ScenePreset,
        light: proto::LightPreset,
        size_px: u32,
    ) -> Result<(image::RgbaImage, proto::RenderStats)> {
        self.strip_toned(
            materials,
            scene,
            light,
            size_px,
            ToneMap::Clamp,
            &Cancel::default(),
        )
    }

    /// [`Renderer::strip`] with a choice of how colours brighter than white are shown,
    /// called off by `cancel` (checked per panel, and within each panel as
    /// [`Renderer::render_cancellable`] does).
    pub fn strip_toned(
        &self,
        materials: &[Arc<RenderMaterial>],
        scene: proto::ScenePreset,
        light: proto::LightPreset,
        size_px: u32,
        tone: ToneMap,
        cancel: &Cancel,
    ) -> Result<(image::RgbaImage, proto::RenderStats)> {
        let preset = scene::preset(
            scene,
            light,
            size_px,
            proto::MaterialRef::Library {
                id: "panel".into(),
                version: None,
            },
        )?;
        let mut out = image::RgbaImage::new(size_px * materials.len() as u32, size_px);
        let mut total: Option<proto::RenderStats> = None;
        for (k, m) in materials.iter().enumerate() {
            let prepared = prepare(&preset, &SingleMaterial(Arc::clone(m)), FileAccess::Denied)?;
            let frame = self.render_cancellable(&prepared, cancel)?;
            let panel = frame.image.to_srgb8_toned(frame.exposure_ev, tone);
            image::imageops::replace(&mut out, &panel, (k as u32 * size_px) as i64, 0);
            total = Some(match total {
                None => frame.stats,
                Some(mut t) => {
                    t.render_ms += frame.stats.render_ms;
                    t.pipelines += frame.stats.pipelines;
                    t.pipelines_created += frame.stats.pipelines_created;
                    t.shader_bytes += frame.stats.shader_bytes;
                    t
                }
            });
        }
        let stats = total.ok_or_else(|| RenderError::Scene("a strip needs a material".into()))?;
        Ok((out, stats))
    }
}

impl Default for Renderer {
    fn default() -> Self {
        Renderer::new()
    }
}
