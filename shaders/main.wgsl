// The object fragment shader's entry: interpolated normal (flipped towards the viewer),
// local frame, and the sum over the light kinds the scene has (the placeholder below is
// replaced by one call per kind present).

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    let v_world = normalize(globals.camera_pos.xyz - in.world_pos);
    if (dot(n, v_world) < 0.0) {
        n = -n;
    }
    let t = tangent_of(n);
    let b = cross(n, t);
    let v = to_local(v_world, t, b, n);
    let pixel = vec2<u32>(u32(in.clip.x), u32(in.clip.y));
    var sum = vec3<f32>(0.0);
    SHADE_LIGHTS
    return vec4<f32>(sum, 1.0);
}
