// Directional lights: E·f(l, v)·cos θ_l summed over the scene's N_DIRECTIONAL lights.
fn light_directional(t: vec3<f32>, b: vec3<f32>, n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    var sum = vec3<f32>(0.0);
    for (var i = 0u; i < N_DIRECTIONAL; i = i + 1u) {
        let light = lights[i];
        let l = to_local(normalize(light.pos_or_dir.xyz), t, b, n);
        sum = sum + specula_cos_weighted(l, v) * light.color.rgb;
    }
    return sum;
}
