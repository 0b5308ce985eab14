// The visible environment behind the objects: one fullscreen triangle whose fragments
// look up the equirectangular map along the primary ray (nearest texel, as the CPU
// reference does, through `shaders/env_lookup.wgsl`, appended). Only scenes with a visible
// environment light include it.

struct Globals {
    view_proj: mat4x4<f32>,
    camera_pos: vec4<f32>,
    cam_forward: vec4<f32>,
    cam_right: vec4<f32>,
    cam_up: vec4<f32>,
    view: vec4<f32>,
    counts: vec4<u32>,
    bsdf_counts: vec4<u32>,
    env_scale: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;

@vertex
fn vs_background(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32((i << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(i & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 1.0, 1.0);
}

@fragment
fn fs_background(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    // The primary ray through the pixel centre (`render::math::CameraFrame::ray_dir`).
    let ndc_x = 2.0 * frag.x / globals.view.z - 1.0;
    let ndc_y = 1.0 - 2.0 * frag.y / globals.view.w;
    let tan_half = globals.view.x;
    let d = normalize(globals.cam_forward.xyz
        + globals.cam_right.xyz * (ndc_x * tan_half * globals.view.y)
        + globals.cam_up.xyz * (ndc_y * tan_half));
    return vec4<f32>(env_texel(d).rgb, 1.0);
}
