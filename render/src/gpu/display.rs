//! Frames that stay on the device, for a viewer sharing it (the Studio on eframe's
//! device): the linear target display-encoded into a [`DISPLAY_FORMAT`] texture by
//! `shaders/display.wgsl`, and a viewer's refinement passes added up on the device into
//! a running mean ([`DeviceMean`]), so that a view refines there as it does on the host.

use std::sync::Arc;

use wgpu::util::DeviceExt as _;

use super::{GpuRenderer, GpuStats};
use crate::error::{RenderError, Result};
use crate::scene::PreparedScene;
use crate::shaders;

/// The format of [`GpuRenderer::render_display`]'s textures: 8-bit, holding
/// sRGB-encoded (gamma) values, as egui's textures do.
pub const DISPLAY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// The mean of a view's passes so far, kept on the device: M = Σ n_i·m_i / Σ n_i, linear
/// RGBA in the renderer's colour format, and the samples per pixel Σ n_i behind it.
#[derive(Debug)]
pub struct DeviceMean {
    texture: wgpu::Texture,
    samples: u32,
}

impl DeviceMean {
    /// Samples per pixel behind the mean.
    pub fn samples(&self) -> u32 {
        self.samples
    }
}

/// A fragment entry point of `shaders/display.wgsl`.
#[derive(Debug, Clone, Copy)]
enum FullScreen {
    /// Scale by 2^ev and sRGB-encode, into [`DISPLAY_FORMAT`].
    Display,
    /// Add a pass to a running mean, into the colour format.
    Accumulate,
}

impl FullScreen {
    fn entry_point(self) -> &'static str {
        match self {
            FullScreen::Display => "fs_display",
            FullScreen::Accumulate => "fs_accumulate",
        }
    }
}

impl GpuRenderer {
    /// Renders into a texture of [`DISPLAY_FORMAT`] (scaled by 2^`exposure_ev`, sRGB
    /// encoded by `shaders/display.wgsl`) that stays on the device: a viewer on the same
    /// device draws it as it is. The work is submitted, not waited for.
    pub fn render_display(
        &self,
        scene: &PreparedScene,
        exposure_ev: f32,
    ) -> Result<(wgpu::Texture, GpuStats)> {
        // A first pass, whose mean (and so its count) is not kept.
        self.render_display_pass(scene, 1, None, exposure_ev)
            .map(|(texture, _, stats)| (texture, stats))
    }

    /// Renders a pass of `pass_spp` samples per pixel (`scene` set for it, e.g. by
    /// `progressive::continue_sequences`), adds it to `before` (the mean of the passes
    /// so far; none for a first pass) and display-encodes the new mean, all on the
    /// device: the display texture, the new mean for the next pass, and what the render
    /// did. The work is submitted, not waited for.
    pub fn render_display_pass(
        &self,
        scene: &PreparedScene,
        pass_spp: u32,
        before: Option<DeviceMean>,
        exposure_ev: f32,
    ) -> Result<(wgpu::Texture, DeviceMean, GpuStats)> {
        let pass_spp = pass_spp.max(1);
        self.validated(|| {
            let (mut encoder, pass, stats) = self.encode(scene)?;
            let mean = match before {
                // Sizes differ when the view was resized: the pass starts a new mean.
                Some(before) if before.texture.size() == pass.size() => {
                    // M' = M + (m − M)·w, w = n/(N + n) (`fs_accumulate`).
                    let samples = before.samples + pass_spp;
                    let weight = pass_spp as f32 / samples as f32;
                    let texture = self.target(
                        "mean",
                        pass.size(),
                        self.color_format,
                        wgpu::TextureUsages::COPY_SRC,
                    );
                    self.full_screen(
                        &mut encoder,
                        FullScreen::Accumulate,
                        (&pass, Some(&before.texture)),
                        [0.0, weight, 0.0, 0.0],
                        &texture,
                    )?;
                    DeviceMean { texture, samples }
                }
                _ => DeviceMean {
                    texture: pass,
                    samples: pass_spp,
                },
            };
            let out = self.encode_display(&mut encoder, &mean.texture, exposure_ev)?;
            self.queue.submit([encoder.finish()]);
            Ok((out, mean, stats))
        })
    }

    /// Display-encodes `mean` again at `exposure_ev`, with no new samples: what a change
    /// of exposure alone shows. The work is submitted, not waited for.
    pub fn display_mean(&self, mean: &DeviceMean, exposure_ev: f32) -> Result<wgpu::Texture> {
        self.validated(|| {
            let mut encoder = self.device.create_command_encoder(&Default::default());
            let out = self.encode_display(&mut encoder, &mean.texture, exposure_ev)?;
            self.queue.submit([encoder.finish()]);
            Ok(out)
        })
    }

    /// Appends the display encoding of a linear texture (2^ev, sRGB) to `encoder`.
    fn encode_display(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        linear: &wgpu::Texture,
        exposure_ev: f32,
    ) -> Result<wgpu::Texture> {
        let out = self.target(
            "display",
            linear.size(),
            DISPLAY_FORMAT,
            wgpu::TextureUsages::COPY_SRC,
        );
        self.full_screen(
            encoder,
            FullScreen::Display,
            (linear, None),
            [exposure_ev.exp2(), 0.0, 0.0, 0.0],
            &out,
        )?;
        Ok(out)
    }

    /// Reads a [`DISPLAY_FORMAT`] texture back as RGBA8 rows (for tests and checks).
    pub fn read_display(&self, texture: &wgpu::Texture) -> Result<Vec<u8>> {
        let encoder = self.device.create_command_encoder(&Default::default());
        self.copy_out(encoder, texture, 4)
    }

    /// Reads a mean back as linear RGBA, row-major, top row first (for tests and checks).
    pub fn read_mean(&self, mean: &DeviceMean) -> Result<Vec<[f32; 4]>> {
        let encoder = self.device.create_command_encoder(&Default::default());
        self.read_linear(encoder, &mean.texture)
    }

    /// A texture that a full-screen pass renders into and later passes read.
    fn target(
        &self,
        label: &'static str,
        size: wgpu::Extent3d,
        format: wgpu::TextureFormat,
        extra: wgpu::TextureUsages,
    ) -> wgpu::Texture {
        self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | extra,
            view_formats: &[],
        })
    }

    /// Appends one full-screen triangle of `kind` to `encoder`: it reads `inputs` (the
    /// `hdr` texture, and `mean_before` for an accumulation) and the uniform `scale`,
    /// and writes every texel of `out`.
    fn full_screen(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        kind: FullScreen,
        inputs: (&wgpu::Texture, Option<&wgpu::Texture>),
        scale: [f32; 4],
        out: &wgpu::Texture,
    ) -> Result<()> {
        let pipeline = self.full_screen_pipeline(kind, out.format())?;
        let uniform = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(kind.entry_point()),
                contents: bytemuck::cast_slice(&scale),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let views: Vec<wgpu::TextureView> = std::iter::once(inputs.0)
            .chain(inputs.1)
            .map(|t| t.create_view(&Default::default()))
            .collect();
        let mut entries = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&views[0]),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: uniform.as_entire_binding(),
            },
        ];
        if let Some(view) = views.get(1) {
            entries.push(wgpu::BindGroupEntry {
                binding: 2,
                resource: wgpu::BindingResource::TextureView(view),
            });
        }
        let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(kind.entry_point()),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let out_view = out.create_view(&Default::default());
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(kind.entry_point()),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &out_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.draw(0..3, 0..1);
        Ok(())
    }

    /// The pipeline of `kind` into `format`, built once per entry point and format.
    fn full_screen_pipeline(
        &self,
        kind: FullScreen,
        format: wgpu::TextureFormat,
    ) -> Result<Arc<wgpu::RenderPipeline>> {
        let entry_point = kind.entry_point();
        if let Some(p) = self
            .display
            .lock()
            .ok()
            .and_then(|p| p.get(&(entry_point, format)).cloned())
        {
            return Ok(p);
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("specula display"),
                source: wgpu::ShaderSource::Wgsl(shaders::DISPLAY.into()),
            });
        let pipeline = Arc::new(self.device.create_render_pipeline(
            &wgpu::RenderPipelineDescriptor {
                label: Some(entry_point),
                layout: None,
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs_display"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: Default::default(),
                depth_stencil: None,
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(entry_point),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            },
        ));
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Pipeline(e.to_string()));
        }
        if let Ok(mut p) = self.display.lock() {
            p.insert((entry_point, format), Arc::clone(&pipeline));
        }
        Ok(pipeline)
    }
}
