//! The render pass of one scene, in stages: its uniform block, light list, environment
//! pool and texture (`scene_resources`), one pipeline and bind groups per material, with
//! its sampling table under an environment (`material_bindings`), the sky behind
//! (`background`), the meshes (`mesh_buffers`), and the colour and depth targets they
//! are drawn into (`targets`).

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::sync::Arc;

use wgpu::util::DeviceExt as _;

use super::{CachedPipeline, DEPTH_FORMAT, Globals, GpuRenderer, GpuStats, LightGpu, Vertex};
use crate::env::EnvSample;
use crate::error::Result;
use crate::scene::PreparedScene;
use crate::shaders::{self, LightLayout};

/// The scene-wide resources: the uniform block, the light list and the environment's
/// sample pool and texture (with whether the sky is drawn behind the objects).
struct SceneResources {
    globals: wgpu::Buffer,
    lights: Option<wgpu::Buffer>,
    env: Option<(wgpu::Buffer, wgpu::TextureView, bool)>,
    layout: LightLayout,
}

/// A material's pipeline and its two bind groups (scene, material).
type MaterialBinding = (Arc<CachedPipeline>, wgpu::BindGroup, wgpu::BindGroup);

/// A mesh's vertex and index buffers, index count and material index.
type MeshBuffers = (wgpu::Buffer, wgpu::Buffer, u32, usize);

impl GpuRenderer {
    /// Records the scene's render pass into a new encoder: the linear HDR colour
    /// texture (the renderer's colour format) it draws into, and the statistics.
    pub(super) fn encode(
        &self,
        scene: &PreparedScene,
    ) -> Result<(wgpu::CommandEncoder, wgpu::Texture, GpuStats)> {
        let resources = self.scene_resources(scene);
        let mut stats = GpuStats::default();
        let materials = self.material_bindings(scene, &resources, &mut stats)?;
        let background = self.background(&resources, &mut stats)?;
        let meshes = self.mesh_buffers(scene);
        let (color, color_view, depth_view) = self.targets(scene.width_px, scene.height_px);
        let bg = scene.background_rgb;
        let mut encoder = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("preview"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0] as f64,
                            g: bg[1] as f64,
                            b: bg[2] as f64,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if let Some((pipeline, group)) = &background {
                pass.set_pipeline(&pipeline.pipeline);
                pass.set_bind_group(0, group, &[]);
                pass.draw(0..3, 0..1);
            }
            for (vb, ib, count, material) in &meshes {
                let (pipeline, group0, group1) = &materials[*material];
                pass.set_pipeline(&pipeline.pipeline);
                pass.set_bind_group(0, group0, &[]);
                pass.set_bind_group(1, group1, &[]);
                pass.set_vertex_buffer(0, vb.slice(..));
                pass.set_index_buffer(ib.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..*count, 0, 0..1);
            }
        }
        Ok((encoder, color, stats))
    }

    /// The uniform block (camera, sample counts and offsets), the point and directional
    /// lights, and the environment's sample pool and map, whose alpha holds the
    /// sampling density p(u, v) of each texel.
    fn scene_resources(&self, scene: &PreparedScene) -> SceneResources {
        let device = &self.device;
        let (w, h) = (scene.width_px, scene.height_px);
        let cam = &scene.camera;
        let (env_w, env_h, light_spp, bsdf_spp, (light_first, bsdf_first), pool, intensity) =
            match &scene.env {
                Some(e) => (
                    e.map.width,
                    e.map.height,
                    e.light_samples_per_pixel,
                    e.bsdf_samples_per_pixel,
                    (e.light_sample_offset, e.bsdf_sample_offset),
                    e.samples.len() as u32,
                    e.intensity,
                ),
                None => (1, 1, 0, 0, (0, 0), 1, 0.0),
            };
        let globals = Globals {
            view_proj: cam.view_proj(),
            camera_pos: [cam.position[0], cam.position[1], cam.position[2], 1.0],
            cam_forward: [cam.forward[0], cam.forward[1], cam.forward[2], 0.0],
            cam_right: [cam.right[0], cam.right[1], cam.right[2], 0.0],
            cam_up: [cam.up[0], cam.up[1], cam.up[2], 0.0],
            view: [cam.tan_half_fov_y, cam.aspect, w as f32, h as f32],
            counts: [light_spp, pool, env_w, env_h],
            bsdf_counts: [bsdf_spp, bsdf_first, light_first, 0],
            env_scale: [intensity, 0.0, 0.0, 0.0],
        };
        let globals = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("globals"),
            contents: bytemuck::bytes_of(&globals),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let layout = LightLayout {
            directional: scene.directional.len() as u32,
            point: scene.point.len() as u32,
            env: scene.env.is_some(),
        };
        let mut light_data: Vec<LightGpu> = Vec::new();
        for (d, e) in &scene.directional {
            light_data.push(LightGpu {
                pos_or_dir: [d[0], d[1], d[2], 0.0],
                color: [e[0], e[1], e[2], 0.0],
            });
        }
        for (p, i) in &scene.point {
            light_data.push(LightGpu {
                pos_or_dir: [p[0], p[1], p[2], 1.0],
                color: [i[0], i[1], i[2], 0.0],
            });
        }
        let lights = (!light_data.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("lights"),
                contents: bytemuck::cast_slice(&light_data),
                usage: wgpu::BufferUsages::STORAGE,
            })
        });
        let env = scene.env.as_ref().map(|env| {
            let samples = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("env samples"),
                contents: bytemuck::cast_slice::<EnvSample, u8>(&env.samples),
                usage: wgpu::BufferUsages::STORAGE,
            });
            // rgb: radiance; a: the sampling density p(u, v) of the texel.
            let texels: Vec<[f32; 4]> = env
                .map
                .texels
                .iter()
                .zip(&env.texel_density)
                .map(|(t, p)| [t[0], t[1], t[2], *p])
                .collect();
            let texture = self.sampled_texture(
                "env map",
                [env.map.width, env.map.height, 1],
                wgpu::TextureFormat::Rgba32Float,
                bytemuck::cast_slice(&texels),
            );
            let view = texture.create_view(&Default::default());
            (samples, view, env.visible)
        });
        SceneResources {
            globals,
            lights,
            env,
            layout,
        }
    }

    /// One pipeline per distinct material module under the scene's light layout, and
    /// each material's bind groups; `stats` counts the distinct modules.
    fn material_bindings(
        &self,
        scene: &PreparedScene,
        resources: &SceneResources,
        stats: &mut GpuStats,
    ) -> Result<Vec<MaterialBinding>> {
        let mut bindings = Vec::with_capacity(scene.materials.len());
        let mut seen_sources: Vec<u64> = Vec::new();
        for (material_index, material) in scene.materials.iter().enumerate() {
            let module = material.shader_module()?;
            let sampler = scene
                .env
                .as_ref()
                .map(|env| &env.bsdf_samplers[material_index]);
            let lobe = sampler.map_or(crate::sampling::Lobe::Table, |s| s.lobe());
            let source = shaders::object_shader(&module.code, resources.layout, lobe.wgsl());
            let pipeline = self.pipeline(&source, false, &mut stats.pipelines_created)?;
            let mut hasher = DefaultHasher::new();
            source.hash(&mut hasher);
            let key = hasher.finish();
            if !seen_sources.contains(&key) {
                seen_sources.push(key);
                stats.pipelines += 1;
                stats.shader_bytes += pipeline.shader_bytes as u64;
            }
            let measured = matches!(**material, crate::material::RenderMaterial::Measured(_));
            let table = sampler.map(|s| s.gpu_block());
            let group1 = self.material_group(&pipeline, module, measured, table.as_deref());
            let group0 = self.scene_group(&pipeline, resources);
            bindings.push((pipeline, group0, group1));
        }
        Ok(bindings)
    }

    /// Group 1: the material's numbers (a uniform block, or storage for a measured
    /// table), its sampling table under an environment, and a highlight's textures.
    fn material_group(
        &self,
        pipeline: &CachedPipeline,
        module: crate::codegen::Generated,
        measured: bool,
        sampling_table: Option<&[f32]>,
    ) -> wgpu::BindGroup {
        let device = &self.device;
        let mut numbers = module.numbers;
        // Uniform blocks are read as whole vec4s.
        numbers.resize(numbers.len().div_ceil(4).max(1) * 4, 0.0);
        let data = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("material data"),
            contents: bytemuck::cast_slice(&numbers),
            usage: if measured {
                wgpu::BufferUsages::STORAGE
            } else {
                wgpu::BufferUsages::UNIFORM
            },
        });
        let texture_views = module.textures.as_ref().map(|t| self.material_textures(t));
        let table = sampling_table.map(|block| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("bsdf sampling table"),
                contents: bytemuck::cast_slice(block),
                usage: wgpu::BufferUsages::UNIFORM,
            })
        });
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: data.as_entire_binding(),
        }];
        if let Some(table) = &table {
            entries.push(wgpu::BindGroupEntry {
                binding: 4,
                resource: table.as_entire_binding(),
            });
        }
        if let Some((curves, layers, sampler)) = &texture_views {
            entries.extend([
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(curves),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(layers),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::Sampler(sampler),
                },
            ]);
        }
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("material"),
            layout: &pipeline.pipeline.get_bind_group_layout(1),
            entries: &entries,
        })
    }

    /// Group 0: the uniform block, the lights and the environment.
    fn scene_group(
        &self,
        pipeline: &CachedPipeline,
        resources: &SceneResources,
    ) -> wgpu::BindGroup {
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: resources.globals.as_entire_binding(),
        }];
        if let Some(buf) = &resources.lights {
            entries.push(wgpu::BindGroupEntry {
                binding: 1,
                resource: buf.as_entire_binding(),
            });
        }
        if let Some((samples, map, _)) = &resources.env {
            entries.extend([
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: samples.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(map),
                },
            ]);
        }
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scene"),
            layout: &pipeline.pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// The sky behind the objects, when the environment is visible.
    fn background(
        &self,
        resources: &SceneResources,
        stats: &mut GpuStats,
    ) -> Result<Option<(Arc<CachedPipeline>, wgpu::BindGroup)>> {
        let Some((_, view, true)) = &resources.env else {
            return Ok(None);
        };
        let pipeline = self.pipeline(
            &shaders::background_shader(),
            true,
            &mut stats.pipelines_created,
        )?;
        stats.pipelines += 1;
        stats.shader_bytes += pipeline.shader_bytes as u64;
        let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("background"),
            layout: &pipeline.pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: resources.globals.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(view),
                },
            ],
        });
        Ok(Some((pipeline, group)))
    }

    /// Each object's vertex and index buffers.
    fn mesh_buffers(&self, scene: &PreparedScene) -> Vec<MeshBuffers> {
        scene
            .objects
            .iter()
            .map(|o| {
                let vertices: Vec<Vertex> = o
                    .mesh
                    .positions
                    .iter()
                    .zip(&o.mesh.normals)
                    .map(|(p, n)| Vertex {
                        position: *p,
                        normal: *n,
                    })
                    .collect();
                let vb = self
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("vertices"),
                        contents: bytemuck::cast_slice(&vertices),
                        usage: wgpu::BufferUsages::VERTEX,
                    });
                let ib = self
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("indices"),
                        contents: bytemuck::cast_slice(&o.mesh.indices),
                        usage: wgpu::BufferUsages::INDEX,
                    });
                (vb, ib, o.mesh.indices.len() as u32, o.material)
            })
            .collect()
    }

    /// The colour texture (the renderer's colour format, copied out afterwards) and
    /// the views of it and of a depth buffer of the same size.
    fn targets(&self, w: u32, h: u32) -> (wgpu::Texture, wgpu::TextureView, wgpu::TextureView) {
        let extent = wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        };
        let texture = |label, format, usage| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: extent,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = texture(
            "color",
            self.color_format,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let depth = texture(
            "depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let (color_view, depth_view) = (
            color.create_view(&Default::default()),
            depth.create_view(&Default::default()),
        );
        (color, color_view, depth_view)
    }
}
