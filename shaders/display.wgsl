// Display encoding on the GPU, for viewers that show a render without reading it back
// (Specula Studio draws it through egui_wgpu): the linear HDR target scaled by 2^ev,
// clamped to [0, 1] and sRGB-encoded into an Rgba8Unorm texture holding gamma values,
// which is what egui's textures hold. It mirrors `render::post::to_srgb8` texel for
// texel (up to the 8-bit rounding). `fs_accumulate` adds a pass to a running mean
// kept on the device, so that a viewer's refinement passes add up there.

struct Display {
    // x = 2^exposure_ev (fs_display); y = the new pass's weight n/(N + n) (fs_accumulate).
    scale: vec4<f32>,
}

@group(0) @binding(0) var hdr: texture_2d<f32>;
@group(0) @binding(1) var<uniform> display: Display;
// The mean of the passes before this one (fs_accumulate only).
@group(0) @binding(2) var mean_before: texture_2d<f32>;

// One triangle that covers the viewport: (−1, −1), (3, −1), (−1, 3).
@vertex
fn vs_display(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

// The sRGB transfer function of a linear value in [0, 1].
fn srgb_encode(v: f32) -> f32 {
    let c = clamp(v, 0.0, 1.0);
    if c <= 0.0031308 {
        return 12.92 * c;
    }
    return 1.055 * pow(c, 1.0 / 2.4) - 0.055;
}

@fragment
fn fs_display(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let c = textureLoad(hdr, vec2<i32>(p.xy), 0).rgb * display.scale.x;
    return vec4<f32>(srgb_encode(c.r), srgb_encode(c.g), srgb_encode(c.b), 1.0);
}

// The running mean of N samples M and a pass of n samples m (`hdr`):
// M' = (N·M + n·m) / (N + n) = M + (m − M)·n/(N + n).
@fragment
fn fs_accumulate(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let texel = vec2<i32>(p.xy);
    let before = textureLoad(mean_before, texel, 0);
    return before + (textureLoad(hdr, texel, 0) - before) * display.scale.y;
}
