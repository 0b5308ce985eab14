//! A view refined pass by pass: the scene prepared once, each pass continuing the sample
//! sequences, the host passes added to a running mean.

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
/// environment's and the BSDF's samplers), and the running sum of the host passes.
pub struct Refining {
    pub(super) prepared: render::PreparedScene,
    /// Σ n_i·m_i over the passes so far: each pass's per-pixel mean m_i times its
    /// samples n_i (linear RGBA).
    sum: Vec<[f32; 4]>,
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
        let pixels = (prepared.width_px * prepared.height_px) as usize;
        Ok(Refining {
            prepared,
            sum: vec![[0.0; 4]; pixels],
            samples: 0,
        })
    }

    /// The scene of the next host pass: the samples from those drawn so far up to
    /// `total_spp`, continuing the sample sequences.
    pub(super) fn next_pass(&self, total_spp: u32) -> render::PreparedScene {
        let mut scene = self.prepared.clone();
        let more = total_spp.saturating_sub(self.samples).max(1);
        render::progressive::continue_sequences(&mut scene, self.samples, more);
        scene
    }

    /// The whole render to `total_spp`, from the first sample (a device pass).
    pub(super) fn whole(&self, total_spp: u32) -> render::PreparedScene {
        let mut scene = self.prepared.clone();
        render::progressive::continue_sequences(&mut scene, 0, total_spp.max(1));
        scene
    }

    /// Adds a pass drawn by [`Refining::next_pass`] up to `total_spp`; the mean of
    /// every pass so far, M = Σ n_i·m_i / Σ n_i.
    pub(super) fn add(
        &mut self,
        pass: &render::post::LinearImage,
        total_spp: u32,
    ) -> render::post::LinearImage {
        let n = total_spp.saturating_sub(self.samples).max(1);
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
