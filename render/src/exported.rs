//! Runs exported material code on the device, the check that what users paste computes
//! our values: `specula_brdf` (or BRDF Explorer's `BRDF(L, V, N, X, Y)` entry with
//! N = z, X = x, Y = y), `specula_pdf` and `specula_sample`, each in a compute shader
//! over a list of input pairs. Used by the render tests.

use wgpu::util::DeviceExt;

use crate::codegen::ExportTarget;
use crate::error::{RenderError, Result};
use crate::gpu::GpuRenderer;

/// Which exported function a run calls, on input pairs (a, b).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Probe {
    /// ρ = specula_brdf(l = a, v = b), in xyz.
    Brdf,
    /// specula_pdf(l = a, v = b), in x.
    Pdf,
    /// specula_sample(v = b, u = a): (l, valid).
    Sample,
}

/// `specula_brdf` of exported `code` at each (l, v): ρ per direction pair.
pub fn eval_exported(
    gpu: &GpuRenderer,
    code: &str,
    target: ExportTarget,
    dirs: &[(brdf::geometry::Vec3, brdf::geometry::Vec3)],
) -> Result<Vec<[f32; 3]>> {
    let pairs: Vec<([f32; 3], [f32; 3])> = dirs
        .iter()
        .map(|(l, v)| {
            (
                [l.x as f32, l.y as f32, l.z as f32],
                [v.x as f32, v.y as f32, v.z as f32],
            )
        })
        .collect();
    let values = run(gpu, code, target, Probe::Brdf, &pairs)?;
    Ok(values.into_iter().map(|v| [v[0], v[1], v[2]]).collect())
}

/// Calls `probe` of exported `code` at each pair (a, b) and returns the four lanes.
pub fn run(
    gpu: &GpuRenderer,
    code: &str,
    target: ExportTarget,
    probe: Probe,
    pairs: &[([f32; 3], [f32; 3])],
) -> Result<Vec<[f32; 4]>> {
    let device = &gpu.device;
    let source = shader_source(code, target, probe)?;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("exported code"),
        source,
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("exported code"),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(RenderError::Pipeline(e.to_string()));
    }
    let input: Vec<[f32; 4]> = pairs
        .iter()
        .flat_map(|(a, b)| [[a[0], a[1], a[2], 0.0], [b[0], b[1], b[2], 0.0]])
        .collect();
    let input_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("inputs"),
        contents: bytemuck::cast_slice(&input),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (pairs.len() * 16) as u64;
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("results"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("exported code"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: input_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups(pairs.len() as u32, 1, 1);
    }
    encoder.copy_buffer_to_buffer(&output, 0, &readback, 0, size);
    gpu.queue.submit([encoder.finish()]);
    Ok(bytemuck::pod_collect_to_vec(&gpu.read_back(&readback)?))
}

/// The compute shader around `code`: inputs at binding 0 (a, b interleaved), one vec4
/// result per pair at binding 1.
fn shader_source(
    code: &str,
    target: ExportTarget,
    probe: Probe,
) -> Result<wgpu::ShaderSource<'static>> {
    Ok(match target {
        ExportTarget::Wgsl => {
            let call = match probe {
                Probe::Brdf => "vec4<f32>(specula_brdf(a, b), 0.0)",
                Probe::Pdf => "vec4<f32>(specula_pdf(a, b), 0.0, 0.0, 0.0)",
                Probe::Sample => "specula_sample(b, a)",
            };
            wgpu::ShaderSource::Wgsl(
                format!(
                    "{code}\n@group(0) @binding(0) var<storage, read> inputs: array<vec4<f32>>;\n\
                     @group(0) @binding(1) var<storage, read_write> results: array<vec4<f32>>;\n\
                     @compute @workgroup_size(1)\nfn main(@builtin(global_invocation_id) id: vec3<u32>) {{\n\
                     let i = id.x;\n let a = inputs[2u * i].xyz;\n let b = inputs[2u * i + 1u].xyz;\n\
                     results[i] = {call};\n}}\n"
                )
                .into(),
            )
        }
        ExportTarget::Glsl | ExportTarget::BrdfExplorer => {
            let (body, call) = if target == ExportTarget::BrdfExplorer {
                if probe != Probe::Brdf {
                    return Err(RenderError::Material(
                        "a BRDF Explorer file has no sampling functions".into(),
                    ));
                }
                let start = code
                    .find("::begin shader")
                    .ok_or_else(|| RenderError::Material("no ::begin shader".into()))?
                    + "::begin shader".len();
                let end = code
                    .find("::end shader")
                    .ok_or_else(|| RenderError::Material("no ::end shader".into()))?;
                (
                    code[start..end].to_string(),
                    "vec4(BRDF(a, b, vec3(0.0, 0.0, 1.0), vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0)), 0.0)",
                )
            } else {
                let call = match probe {
                    Probe::Brdf => "vec4(specula_brdf(a, b), 0.0)",
                    Probe::Pdf => "vec4(specula_pdf(a, b), 0.0, 0.0, 0.0)",
                    Probe::Sample => "specula_sample(b, a)",
                };
                (code.to_string(), call)
            };
            wgpu::ShaderSource::Glsl {
                shader: format!(
                    "#version 450\nlayout(local_size_x = 1) in;\n\
                     layout(set = 0, binding = 0) readonly buffer Inputs {{ vec4 inputs[]; }};\n\
                     layout(set = 0, binding = 1) buffer Results {{ vec4 results[]; }};\n{body}\n\
                     void main() {{\n uint i = gl_GlobalInvocationID.x;\n vec3 a = inputs[2 * i].xyz;\n\
                     vec3 b = inputs[2 * i + 1].xyz;\n results[i] = {call};\n}}\n"
                )
                .into(),
                stage: naga::ShaderStage::Compute,
                defines: &[],
            }
        }
        ExportTarget::Hlsl => {
            return Err(RenderError::Material("HLSL cannot be compiled here".into()));
        }
    })
}
