// The Phong lobe about the normal (`render::sampling::Lobe::Phong`, Blinn–Phong and
// Ashikhmin–Shirley): p(h) = (e + 1)/(2π)·cos^e θ_h, e = specula_sampling_shape();
// cos θ_h = u^(1/(e + 1)), φ_h uniform.

fn specula_lobe_sample_h(v: vec3<f32>, u: vec2<f32>) -> vec3<f32> {
    let e = specula_sampling_shape();
    let ct = pow(max(u.x, 1e-30), 1.0 / (e + 1.0));
    let st = sqrt(max(1.0 - ct * ct, 0.0));
    let phi = 2.0 * SPECULA_SAMPLING_PI * u.y;
    return vec3<f32>(st * cos(phi), st * sin(phi), ct);
}

// p(l) = (e + 1)/(2π)·cos^e θ_h/(4 v·h).
fn specula_lobe_pdf(v: vec3<f32>, h: vec3<f32>, vh: f32) -> f32 {
    let e = specula_sampling_shape();
    let p_h = (e + 1.0) / (2.0 * SPECULA_SAMPLING_PI) * pow(h.z, e);
    return p_h / (4.0 * vh);
}
