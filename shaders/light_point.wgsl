// Point lights: irradiance I/d² from each of the N_POINT lights that follow the
// directional ones in `lights`.
fn light_point(p: vec3<f32>, t: vec3<f32>, b: vec3<f32>, n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    var sum = vec3<f32>(0.0);
    for (var i = 0u; i < N_POINT; i = i + 1u) {
        let light = lights[N_DIRECTIONAL + i];
        let d = light.pos_or_dir.xyz - p;
        let dist2 = max(dot(d, d), 1.0e-8);
        let l = to_local(d / sqrt(dist2), t, b, n);
        sum = sum + specula_cos_weighted(l, v) * light.color.rgb / dist2;
    }
    return sum;
}
