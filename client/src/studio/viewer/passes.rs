//! A view refined pass by pass: the scene prepared once, each pass continuing the sample
//! sequences and added to a running mean (on the host, or on the window's device).

use std::sync::Arc;

use proto::Scene;

/// A pass of the view, drawn: what to show (an image, or a texture on the window's
/// device), how long it took, on what, and the view's state for the next pass.
#[derive(Debug)]
pub struct ViewPass<T> {
    pub shown: T,
    pub ms: f64,
    pub renderer: String,
    pub refining: Refining,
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

    /// Adds a pass drawn by [`Refining::next_pass`] up to `total_spp`; the mean of
    /// every pass so far, M = Σ n_i·m_i / Σ n_i.
    pub(super) fn add(
        &mut self,
        pass: &render::post::LinearImage,
        total_spp: u32,
    ) -> render::post::LinearImage {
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
        let inv = 1.0 / self.samples as f32;
        render::post::LinearImage {
            width: pass.width,
            height: pass.height,
            pixels: self.sum.iter().map(|s| s.map(|v| v * inv)).collect(),
        }
    }
}
