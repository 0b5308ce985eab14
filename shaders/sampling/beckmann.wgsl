// The Beckmann lobe (`render::sampling::Lobe::Beckmann`, Cook–Torrance and Ward):
// normals with p(h) = D(h)·cos θ_h, D = exp(−tan²θ_h/m²)/(π m² cos⁴θ_h),
// m = specula_sampling_shape(); tan²θ_h = −m² ln(1 − u), φ_h uniform (Walter 2005).

fn specula_lobe_sample_h(v: vec3<f32>, u: vec2<f32>) -> vec3<f32> {
    let m = specula_sampling_shape();
    let tan2 = -m * m * log(max(1.0 - u.x, 1e-30));
    let ct = 1.0 / sqrt(1.0 + tan2);
    let st = sqrt(max(1.0 - ct * ct, 0.0));
    let phi = 2.0 * SPECULA_SAMPLING_PI * u.y;
    return vec3<f32>(st * cos(phi), st * sin(phi), ct);
}

// p(l) = exp(−tan²θ_h/m²)/(π m² cos³θ_h)/(4 v·h).
fn specula_lobe_pdf(v: vec3<f32>, h: vec3<f32>, vh: f32) -> f32 {
    let m = specula_sampling_shape();
    let m2 = m * m;
    let tan2 = (h.x * h.x + h.y * h.y) / (h.z * h.z);
    let p_h = exp(-tan2 / m2) / (SPECULA_SAMPLING_PI * m2 * h.z * h.z * h.z);
    return p_h / (4.0 * vh);
}
