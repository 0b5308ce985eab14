// The scene's directional and point lights: N_DIRECTIONAL directional lights first, then
// N_POINT point lights. Included only when the scene has either kind.
struct LightGpu {
    // xyz: direction to the light (directional) or position (point)
    pos_or_dir: vec4<f32>,
    // rgb: irradiance (directional) or intensity (point)
    color: vec4<f32>,
};

@group(0) @binding(1) var<storage, read> lights: array<LightGpu>;
