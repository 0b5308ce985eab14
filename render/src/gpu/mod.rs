//! The headless wgpu renderer: one device on whatever adapter exists (a GPU, or Mesa's
//! lavapipe / llvmpipe on the CPU; `WGPU_BACKEND` picks the backend), pipelines built
//! from exactly what a scene contains and cached by their WGSL, rendering into an
//! `Rgba32Float` texture that is copied back to the host (after wgpu's
//! `render_to_texture` example). A viewer that shares its device with the renderer
//! ([`GpuRenderer::with_device`], e.g. the Studio on eframe's device) gets the frame as
//! a display-encoded texture instead ([`GpuRenderer::render_display`]): no read-back;
//! its passes add up on the device ([`GpuRenderer::render_display_pass`]).

use std::collections::HashMap;
use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

use wgpu::util::DeviceExt as _;

use crate::error::{RenderError, Result};
use crate::scene::PreparedScene;

mod display;
mod encode;

pub use display::{DISPLAY_FORMAT, DeviceMean};

/// The colour target: 32-bit float where the adapter can render to it, else 16-bit
/// (GL backends cannot render to `Rgba32Float`).
fn color_format_for(adapter: &wgpu::Adapter) -> wgpu::TextureFormat {
    let f32_ok = adapter
        .get_texture_format_features(wgpu::TextureFormat::Rgba32Float)
        .allowed_usages
        .contains(wgpu::TextureUsages::RENDER_ATTACHMENT);
    if f32_ok {
        wgpu::TextureFormat::Rgba32Float
    } else {
        wgpu::TextureFormat::Rgba16Float
    }
}

/// IEEE half to f32.
fn f16_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let frac = (h & 0x3ff) as f32;
    match exp {
        0 => sign * frac * (2.0f32).powi(-24),
        31 => {
            if frac == 0.0 {
                sign * f32::INFINITY
            } else {
                f32::NAN
            }
        }
        _ => sign * (1.0 + frac / 1024.0) * (2.0f32).powi(exp - 15),
    }
}
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The uniform block `Globals` of `shaders/common.wgsl`.
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    camera_pos: [f32; 4],
    cam_forward: [f32; 4],
    cam_right: [f32; 4],
    cam_up: [f32; 4],
    view: [f32; 4],
    counts: [u32; 4],
    /// BSDF samples per pixel, the pass's first BSDF and first light sample index, 0.
    bsdf_counts: [u32; 4],
    /// The environment light's intensity, 0, 0, 0.
    env_scale: [f32; 4],
}

#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
struct LightGpu {
    pos_or_dir: [f32; 4],
    color: [f32; 4],
}

#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
struct Vertex {
    position: [f32; 3],
    normal: [f32; 3],
}

#[derive(Debug)]
struct CachedPipeline {
    pipeline: wgpu::RenderPipeline,
    shader_bytes: usize,
}

/// What one GPU render did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GpuStats {
    pub pipelines: u32,
    pub pipelines_created: u32,
    pub shader_bytes: u64,
}

/// A wgpu device with its pipeline cache.
#[derive(Debug)]
pub struct GpuRenderer {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    color_format: wgpu::TextureFormat,
    pipelines: Mutex<HashMap<u64, Arc<CachedPipeline>>>,
    /// Pipelines the device refused, by source hash, with its reason: not retried.
    failed: Mutex<HashMap<u64, String>>,
    /// Source fragments whose pipelines are refused (`refuse_pipelines_containing`).
    refused: Mutex<Vec<String>>,
    /// The full-screen pipelines of `shaders/display.wgsl`, by fragment entry point and
    /// target format.
    display: Mutex<HashMap<(&'static str, wgpu::TextureFormat), Arc<wgpu::RenderPipeline>>>,
}

impl GpuRenderer {
    /// A renderer on a device someone else opened (a window's), sharing its queue.
    pub fn with_device(
        adapter: &wgpu::Adapter,
        device: wgpu::Device,
        queue: wgpu::Queue,
    ) -> Result<GpuRenderer> {
        let info = adapter.get_info();
        let limits = device.limits();
        if limits.max_storage_buffers_per_shader_stage < 4 {
            return Err(RenderError::NoGpu(format!(
                "device on {} allows {} storage buffers per stage; previews need 4",
                info.name, limits.max_storage_buffers_per_shader_stage
            )));
        }
        Ok(GpuRenderer {
            device,
            queue,
            info,
            color_format: color_format_for(adapter),
            pipelines: Mutex::new(HashMap::new()),
            failed: Mutex::new(HashMap::new()),
            refused: Mutex::new(Vec::new()),
            display: Mutex::new(HashMap::new()),
        })
    }

    /// Opens the first adapter wgpu offers (any kind, software included).
    pub fn new() -> Result<GpuRenderer> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter =
            pollster::block_on(
                instance.request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::from_env()
                        .unwrap_or(wgpu::PowerPreference::HighPerformance),
                    force_fallback_adapter: false,
                    compatible_surface: None,
                    ..Default::default()
                }),
            )
            .map_err(|e| RenderError::NoGpu(e.to_string()))?;
        let info = adapter.get_info();
        let color_format = color_format_for(&adapter);
        let limits = adapter.limits();
        if limits.max_storage_buffers_per_shader_stage < 4 {
            return Err(RenderError::NoGpu(format!(
                "adapter {} offers {} storage buffers per stage; previews need 4",
                info.name, limits.max_storage_buffers_per_shader_stage
            )));
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("specula preview"),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoGpu(e.to_string()))?;
        // Errors are caught by error scopes around each render; anything that escapes
        // them is logged rather than aborting the process.
        device.on_uncaptured_error(Arc::new(|e| {
            eprintln!("specula-render: uncaptured wgpu error: {e}")
        }));
        Ok(GpuRenderer {
            device,
            queue,
            info,
            color_format,
            pipelines: Mutex::new(HashMap::new()),
            failed: Mutex::new(HashMap::new()),
            refused: Mutex::new(Vec::new()),
            display: Mutex::new(HashMap::new()),
        })
    }

    /// Waits for the submitted work, maps a `MAP_READ` buffer and copies its bytes out.
    pub(crate) fn read_back(&self, buffer: &wgpu::Buffer) -> Result<Vec<u8>> {
        let device_err = |e: &dyn std::fmt::Display| RenderError::Device(e.to_string());
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| device_err(&e))?;
        rx.recv()
            .map_err(|e| device_err(&e))?
            .map_err(|e| device_err(&e))?;
        let bytes = slice
            .get_mapped_range()
            .map_err(|e| device_err(&e))?
            .to_vec();
        buffer.unmap();
        Ok(bytes)
    }

    /// Renders an 8×8 lit sphere: an adapter that cannot run the preview pipeline is
    /// found at start, not on a user's request.
    pub fn self_test(&self) -> Result<()> {
        let scene = proto::Scene {
            width_px: 8,
            height_px: 8,
            camera: proto::Camera::default(),
            lights: vec![proto::Light::Directional {
                dir_to_light_world: [0.0, 1.0, 1.0],
                irradiance_rgb: [1.0; 3],
            }],
            objects: vec![proto::SceneObject {
                geometry: proto::Geometry::Sphere,
                material: proto::MaterialRef::Analytic {
                    model: "lambert".into(),
                    params: Default::default(),
                },
                translate_world: [0.0; 3],
                scale: 1.0,
            }],
            background_rgb: [0.0; 3],
        };
        let prepared = crate::scene::prepare(
            &scene,
            &crate::scene::InlineMaterials,
            crate::scene::FileAccess::Denied,
        )?;
        let (pixels, _) = self.render(&prepared)?;
        if pixels[4 * 8 + 4][0] > 0.0 {
            Ok(())
        } else {
            Err(RenderError::NoGpu(format!(
                "{}: the self-test render came back black",
                self.description()
            )))
        }
    }

    /// "name (backend, device type)".
    pub fn description(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

    /// Pipelines in the cache.
    pub fn cached_pipelines(&self) -> usize {
        self.pipelines.lock().map(|p| p.len()).unwrap_or(0)
    }

    fn pipeline(
        &self,
        source: &str,
        background: bool,
        created: &mut u32,
    ) -> Result<Arc<CachedPipeline>> {
        let mut hasher = DefaultHasher::new();
        source.hash(&mut hasher);
        background.hash(&mut hasher);
        let key = hasher.finish();
        if let Some(p) = self
            .pipelines
            .lock()
            .ok()
            .and_then(|m| m.get(&key).cloned())
        {
            return Ok(p);
        }
        if let Some(reason) = self.failed.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Err(RenderError::Pipeline(format!(
                "{reason} (refused before; not retried)"
            )));
        }
        let refused_by = self.refused.lock().ok().and_then(|r| {
            r.iter()
                .find(|needle| source.contains(needle.as_str()))
                .cloned()
        });
        if let Some(needle) = refused_by {
            return Err(
                self.remember_failure(key, format!("refused: its shader contains {needle:?}"))
            );
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = self.compile_pipeline(source, background);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(self.remember_failure(key, e.to_string()));
        }
        *created += 1;
        let entry = Arc::new(CachedPipeline {
            pipeline,
            shader_bytes: source.len(),
        });
        if let Ok(mut m) = self.pipelines.lock() {
            m.insert(key, entry.clone());
        }
        Ok(entry)
    }

    /// The object (or background) pipeline of `source`, with the layout wgpu derives
    /// from the shader; errors land in the caller's validation scope.
    fn compile_pipeline(&self, source: &str, background: bool) -> wgpu::RenderPipeline {
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("specula scene shader"),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
        let (vs, fs) = if background {
            ("vs_background", "fs_background")
        } else {
            ("vs_main", "fs_main")
        };
        let vertex_layout = [Some(wgpu::VertexBufferLayout {
            array_stride: size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
        })];
        self.device
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(if background { "background" } else { "object" }),
                layout: None,
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: if background { &[] } else { &vertex_layout },
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(!background),
                    depth_compare: Some(if background {
                        wgpu::CompareFunction::Always
                    } else {
                        wgpu::CompareFunction::Less
                    }),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: self.color_format,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
    }

    /// Records that the pipeline of source hash `key` failed, so that later renders
    /// fall back at once instead of compiling it again.
    fn remember_failure(&self, key: u64, reason: String) -> RenderError {
        if let Ok(mut m) = self.failed.lock() {
            m.insert(key, reason.clone());
        }
        RenderError::Pipeline(reason)
    }

    /// Refuses every pipeline whose WGSL contains `needle`, as if the device had
    /// rejected it: the switch that tests the CPU fallback, and an operator's way round a
    /// driver that miscompiles one kind of material.
    pub fn refuse_pipelines_containing(&self, needle: &str) {
        if let Ok(mut r) = self.refused.lock() {
            r.push(needle.to_string());
        }
    }

    /// Pipelines that failed and are not retried.
    pub fn failed_pipeline_count(&self) -> usize {
        self.failed.lock().map(|m| m.len()).unwrap_or(0)
    }

    /// A texture the shaders read (one mip level, layers in order), filled with `texels`.
    fn sampled_texture(
        &self,
        label: &str,
        [width, height, layers]: [u32; 3],
        format: wgpu::TextureFormat,
        texels: &[u8],
    ) -> wgpu::Texture {
        self.device.create_texture_with_data(
            &self.queue,
            &wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: layers,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            texels,
        )
    }

    /// A highlight's textures: the curves (`Rgba32Float`, read texel by texel), the
    /// layers (`Rgba8Unorm` array, filtered bilinearly) and their one sampler (u repeats
    /// for the polar layers' angle axis; the shader clamps u for the cartesian ones).
    fn material_textures(
        &self,
        t: &crate::codegen::MaterialTextures,
    ) -> (wgpu::TextureView, wgpu::TextureView, wgpu::Sampler) {
        let curves = self.sampled_texture(
            "highlight curves",
            [t.curve_width, t.curve_rows, 1],
            wgpu::TextureFormat::Rgba32Float,
            bytemuck::cast_slice(&t.curves),
        );
        // wgpu's GL backend makes a one-layer texture a GL_TEXTURE_2D, which then reads
        // as zeros through the shader's texture_2d_array: a one-key highlight gets its
        // layer twice, so that every backend has a real array (the shader reads layer 0).
        let (layer_count, layer_texels) = if t.layer_count == 1 {
            (2, [t.layers.as_slice(), t.layers.as_slice()].concat())
        } else {
            (t.layer_count, t.layers.clone())
        };
        let layers = self.sampled_texture(
            "highlight layers",
            [t.layer_size, t.layer_size, layer_count],
            wgpu::TextureFormat::Rgba8Unorm,
            bytemuck::cast_slice(&layer_texels),
        );
        // One sampler for the layers (GL binds each texture to one sampler): u repeats
        // for polar layers, whose θ wraps; Cartesian layers clamp u in the shader to the
        // edge texels' centres, which is exactly clamp-to-edge under linear filtering.
        let sampler = self.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("highlight layers"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        (
            curves.create_view(&Default::default()),
            layers.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            }),
            sampler,
        )
    }

    /// Renders linear RGBA, row-major, top row first.
    pub fn render(&self, scene: &PreparedScene) -> Result<(Vec<[f32; 4]>, GpuStats)> {
        self.validated(|| self.render_inner(scene))
    }

    /// Runs `work` inside a validation error scope: a validation error it caused is
    /// returned as [`RenderError::Device`] instead of reaching the uncaptured handler.
    fn validated<T>(&self, work: impl FnOnce() -> Result<T>) -> Result<T> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = work();
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Device(e.to_string()));
        }
        out
    }

    /// Waits until the device has finished the work submitted so far.
    pub fn wait_idle(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| RenderError::Device(e.to_string()))
    }

    /// Appends a copy of `texture` to `encoder`, submits it and returns the texels,
    /// row-major, top row first, without wgpu's row padding (rows are padded to
    /// `COPY_BYTES_PER_ROW_ALIGNMENT` in the buffer).
    fn copy_out(
        &self,
        mut encoder: wgpu::CommandEncoder,
        texture: &wgpu::Texture,
        texel_bytes: u64,
    ) -> Result<Vec<u8>> {
        let (w, h) = (texture.width(), texture.height());
        let unpadded = w as u64 * texel_bytes;
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as u64;
        let padded = unpadded.div_ceil(align) * align;
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded * h as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        encoder.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded as u32),
                    rows_per_image: Some(h),
                },
            },
            texture.size(),
        );
        self.queue.submit([encoder.finish()]);
        let bytes = self.read_back(&readback)?;
        Ok(bytes
            .chunks(padded as usize)
            .flat_map(|row| &row[..unpadded as usize])
            .copied()
            .collect())
    }

    fn render_inner(&self, scene: &PreparedScene) -> Result<(Vec<[f32; 4]>, GpuStats)> {
        let (encoder, color, stats) = self.encode(scene)?;
        Ok((self.read_linear(encoder, &color)?, stats))
    }

    /// Appends a copy of a colour-target texture (of `color_format`) to `encoder`,
    /// submits it and returns its linear RGBA texels, row-major, top row first.
    fn read_linear(
        &self,
        encoder: wgpu::CommandEncoder,
        color: &wgpu::Texture,
    ) -> Result<Vec<[f32; 4]>> {
        let f32_texels = self.color_format == wgpu::TextureFormat::Rgba32Float;
        let bytes = self.copy_out(encoder, color, if f32_texels { 16 } else { 8 })?;
        Ok(if f32_texels {
            bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&bytes)
        } else {
            bytes
                .chunks_exact(8)
                .map(|t| {
                    std::array::from_fn(|c| {
                        f16_to_f32(u16::from_le_bytes([t[2 * c], t[2 * c + 1]]))
                    })
                })
                .collect()
        })
    }
}
