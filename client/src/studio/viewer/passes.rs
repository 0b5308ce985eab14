//! A view refined pass by pass: the scene prepared once, each pass continuing the sample
//! sequences and added to a running mean (on the host, or on the window's device).

use std::sync::Arc;
use std::time::Instant;

use eframe::egui;
use proto::Scene;

use super::super::{Msg, Worker, renderer};
use super::GpuView;

/// What a worker does with a view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Job {
    /// Draws the next pass, up to `total_spp` samples per pixel in all.
    Pass { total_spp: u32 },
    /// Shows the mean so far again at the view's (new) exposure: no new samples.
    Reexpose,
}

/// Runs `job` on the view `from` on a worker thread: on the window's device when `gpu`
/// is set (the frame stays there as a texture registered with egui), else through
/// `render::Renderer` on the host (the frame comes back as an image).
pub(super) fn spawn(
    worker: &Worker,
    gpu: Option<&GpuView>,
    from: Result<Refining, (Scene, Arc<render::RenderMaterial>)>,
    job: Job,
) {
    let reexposed = job == Job::Reexpose;
    if let Some(gpu) = gpu {
        let (renderer, egui_renderer, device, previous) = (
            Arc::clone(&gpu.renderer),
            Arc::clone(&gpu.egui),
            gpu.device.clone(),
            gpu.texture,
        );
        let description = gpu.description();
        worker.spawn_local(move || {
            let start = Instant::now();
            let result = Refining::start(from)
                .and_then(|mut refining| {
                    let texture = match job {
                        // On the device too a pass draws only the samples the last one
                        // had not, added to the running mean kept on the device.
                        Job::Pass { total_spp } => refining.device_pass(&renderer, total_spp)?,
                        Job::Reexpose => refining
                            .device_redisplay(&renderer)?
                            .ok_or_else(nothing_to_show)?,
                    };
                    renderer.wait_idle()?;
                    Ok((texture, refining))
                })
                .map(|(texture, refining)| {
                    let view = texture.create_view(&Default::default());
                    let filter = eframe::egui_wgpu::wgpu::FilterMode::Linear;
                    let mut r = egui_renderer.write();
                    let id = match previous {
                        Some(id) => {
                            r.update_egui_texture_from_wgpu_texture(&device, &view, filter, id);
                            id
                        }
                        None => r.register_native_texture(&device, &view, filter),
                    };
                    ViewPass {
                        shown: id,
                        ms: start.elapsed().as_secs_f64() * 1e3,
                        renderer: description,
                        refining,
                        reexposed,
                    }
                })
                .map_err(|e| e.to_string());
            Msg::ViewedOnDevice(result)
        });
        return;
    }
    worker.spawn_local(move || {
        let start = Instant::now();
        let r = renderer();
        let result = Refining::start(from)
            .and_then(|mut refining| {
                // On the host a pass draws only the samples the last one had not: the
                // shown image is the running mean of every pass so far (a re-exposure
                // shows it again as it is).
                if let Job::Pass { total_spp } = job {
                    let frame = r.render(&refining.next_pass(total_spp))?;
                    refining.add(&frame.image, total_spp);
                }
                let mean = refining.host_mean().ok_or_else(nothing_to_show)?;
                Ok((mean.to_srgb8(refining.exposure_ev()), refining))
            })
            .map(|(img, refining)| {
                let size = [img.width() as usize, img.height() as usize];
                ViewPass {
                    shown: egui::ColorImage::from_rgba_unmultiplied(size, img.as_raw()),
                    ms: start.elapsed().as_secs_f64() * 1e3,
                    renderer: r.description(),
                    refining,
                    reexposed,
                }
            })
            .map_err(|e| e.to_string());
        Msg::Viewed(result)
    });
}

/// Why a view with no pass drawn yet cannot be shown at a new exposure (the viewer
/// starts it again instead, so this is not expected to show).
fn nothing_to_show() -> render::RenderError {
    render::RenderError::Scene("no pass of this view has been drawn yet".into())
}

/// A pass of the view, drawn: what to show (an image, or a texture on the window's
/// device), how long it took, on what, and the view's state for the next pass.
#[derive(Debug)]
pub struct ViewPass<T> {
    pub shown: T,
    pub ms: f64,
    pub renderer: String,
    pub refining: Refining,
    /// Whether this is the mean so far shown at a new exposure, with no new samples.
    pub reexposed: bool,
}

/// A view refined pass by pass: its scene, prepared once (mesh, materials, the
/// environment's and the BSDF's samplers), and the running mean of its passes: a sum on
/// the host, or a texture on the window's device.
pub struct Refining {
    pub(super) prepared: render::PreparedScene,
    /// Σ n_i·m_i over the host passes so far: each pass's per-pixel mean m_i times its
    /// samples n_i (linear RGBA); allocated by the first host pass.
    sum: Vec<[f32; 4]>,
    /// The mean of the device passes so far, M = Σ n_i·m_i / Σ n_i.
    device_mean: Option<render::gpu::DeviceMean>,
    pub(super) samples: u32,
}

impl std::fmt::Debug for Refining {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Refining")
            .field("samples", &self.samples)
            .finish_non_exhaustive()
    }
}

impl Refining {
    /// The view carried over from the last pass, or the scene and material of a new
    /// view, prepared now.
    pub(super) fn start(
        from: Result<Refining, (Scene, Arc<render::RenderMaterial>)>,
    ) -> render::Result<Refining> {
        let (scene, material) = match from {
            Ok(refining) => return Ok(refining),
            Err(new) => new,
        };
        let prepared = render::prepare(
            &scene,
            &render::SingleMaterial(material),
            render::FileAccess::Allowed,
        )?;
        Ok(Refining {
            prepared,
            sum: Vec::new(),
            device_mean: None,
            samples: 0,
        })
    }

    /// The scene of the next pass: the samples from those drawn so far up to
    /// `total_spp`, continuing the sample sequences.
    pub(super) fn next_pass(&self, total_spp: u32) -> render::PreparedScene {
        let mut scene = self.prepared.clone();
        render::progressive::continue_sequences(&mut scene, self.samples, self.pass_spp(total_spp));
        scene
    }

    /// Samples per pixel of the pass up to `total_spp` (at least one).
    fn pass_spp(&self, total_spp: u32) -> u32 {
        total_spp.saturating_sub(self.samples).max(1)
    }

    /// Draws the next pass up to `total_spp` on `gpu`'s device and adds it to the mean
    /// kept there: the display texture of the new mean, which stays on the device.
    pub(super) fn device_pass(
        &mut self,
        gpu: &render::gpu::GpuRenderer,
        total_spp: u32,
    ) -> render::Result<eframe::egui_wgpu::wgpu::Texture> {
        let scene = self.next_pass(total_spp);
        let n = self.pass_spp(total_spp);
        let (texture, mean, _) =
            gpu.render_display_pass(&scene, n, self.device_mean.take(), scene.exposure_ev)?;
        self.samples = mean.samples();
        self.device_mean = Some(mean);
        Ok(texture)
    }

    /// Adds a pass drawn by [`Refining::next_pass`] up to `total_spp` to the sum of
    /// the host passes ([`Refining::host_mean`] is then their mean).
    pub(super) fn add(&mut self, pass: &render::post::LinearImage, total_spp: u32) {
        let n = self.pass_spp(total_spp);
        if self.sum.is_empty() {
            self.sum = vec![[0.0; 4]; pass.pixels.len()];
        }
        for (s, p) in self.sum.iter_mut().zip(&pass.pixels) {
            for c in 0..4 {
                s[c] += n as f32 * p[c];
            }
        }
        self.samples += n;
    }

    /// The mean of the host passes so far, M = Σ n_i·m_i / Σ n_i (none before the first).
    pub(super) fn host_mean(&self) -> Option<render::post::LinearImage> {
        if self.sum.is_empty() || self.samples == 0 {
            return None;
        }
        let inv = 1.0 / self.samples as f32;
        Some(render::post::LinearImage {
            width: self.prepared.width_px,
            height: self.prepared.height_px,
            pixels: self.sum.iter().map(|s| s.map(|v| v * inv)).collect(),
        })
    }

    /// The linear mean shown so far, wherever it is kept: read back from the device
    /// when the passes ran there (one copy of the view), else the host mean.
    pub(super) fn linear_mean(
        &self,
        gpu: Option<&render::gpu::GpuRenderer>,
    ) -> Option<render::post::LinearImage> {
        match (&self.device_mean, gpu) {
            (Some(mean), Some(gpu)) => {
                gpu.read_mean(mean)
                    .ok()
                    .map(|pixels| render::post::LinearImage {
                        width: self.prepared.width_px,
                        height: self.prepared.height_px,
                        pixels,
                    })
            }
            _ => self.host_mean(),
        }
    }

    /// The exposure of what is shown, and of the passes to come.
    pub(super) fn exposure_ev(&self) -> f32 {
        self.prepared.exposure_ev
    }

    /// Shows the view at `exposure_ev` from now on: its passes so far are kept.
    pub(super) fn set_exposure(&mut self, exposure_ev: f32) {
        self.prepared.exposure_ev = exposure_ev;
    }

    /// The device passes' mean so far, display-encoded again at the current exposure
    /// (none before the first device pass).
    pub(super) fn device_redisplay(
        &self,
        gpu: &render::gpu::GpuRenderer,
    ) -> render::Result<Option<eframe::egui_wgpu::wgpu::Texture>> {
        self.device_mean
            .as_ref()
            .map(|mean| gpu.display_mean(mean, self.prepared.exposure_ev))
            .transpose()
    }
}
