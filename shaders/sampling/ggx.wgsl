// The GGX lobe (`render::sampling::Lobe::GgxVisible`): visible normals (Heitz 2018) by
// the spherical-cap construction of Dupuy & Benyoub (2023), α = specula_sampling_shape().
// D_v(h) = G₁(v)·max(0, v·h)·D(h)/(n·v), so p(l) = D_v(h)/(4 v·h) = G₁(v)·D(h)/(4 n·v)
// = D(h)/(2(v_z + sqrt(α²(v_x² + v_y²) + v_z²))), with
// D(h) = α²/(π(α² h_z² + h_x² + h_y²)²) (the denominator without cancellation at h = n).

fn specula_lobe_sample_h(v: vec3<f32>, u: vec2<f32>) -> vec3<f32> {
    let alpha = specula_sampling_shape();
    // The view in the stretched configuration, where the microsurface is a unit sphere.
    let vs = normalize(vec3<f32>(alpha * v.x, alpha * v.y, v.z));
    // A direction on the cap of the sphere visible from vs: z uniform in [−vs_z, 1].
    let phi = 2.0 * SPECULA_SAMPLING_PI * u.x;
    let z = (1.0 - u.y) * (1.0 + vs.z) - vs.z;
    let st = sqrt(clamp(1.0 - z * z, 0.0, 1.0));
    let hs = vec3<f32>(st * cos(phi), st * sin(phi), z) + vs;
    // Unstretch the normal.
    return normalize(vec3<f32>(alpha * hs.x, alpha * hs.y, max(hs.z, 0.0)));
}

fn specula_lobe_pdf(v: vec3<f32>, h: vec3<f32>, vh: f32) -> f32 {
    let alpha = specula_sampling_shape();
    let a2 = alpha * alpha;
    let q = a2 * h.z * h.z + h.x * h.x + h.y * h.y;
    let d = a2 / (SPECULA_SAMPLING_PI * q * q);
    let lambda_root = sqrt(a2 * (v.x * v.x + v.y * v.y) + v.z * v.z);
    return d / (2.0 * (v.z + lambda_root));
}
