// The GGX lobe: visible normals (Heitz 2018) by the spherical-cap construction of
// Dupuy & Benyoub (2023), alpha = SPECULA_SAMPLING_SHAPE.
// p(l) = G1(v) D(h) / (4 n.v) = D(h) / (2 (v_z + sqrt(alpha^2 (v_x^2 + v_y^2) + v_z^2))).

VEC3 specula_lobe_sample_h(VEC3 v, VEC2 u) {
    float alpha = SPECULA_SAMPLING_SHAPE;
    // The view in the stretched configuration, where the microsurface is a unit sphere.
    VEC3 vs = normalize(VEC3(alpha * v.x, alpha * v.y, v.z));
    // A direction on the cap of the sphere visible from vs: z uniform in [-vs_z, 1].
    float phi = 2.0 * SPECULA_SAMPLING_PI * u.x;
    float z = (1.0 - u.y) * (1.0 + vs.z) - vs.z;
    float st = sqrt(clamp(1.0 - z * z, 0.0, 1.0));
    VEC3 hs = VEC3(st * cos(phi), st * sin(phi), z) + vs;
    // Unstretch the normal.
    return normalize(VEC3(alpha * hs.x, alpha * hs.y, max(hs.z, 0.0)));
}

// D(h) = alpha^2 / (pi (alpha^2 h_z^2 + h_x^2 + h_y^2)^2).
float specula_lobe_pdf(VEC3 v, VEC3 h, float vh) {
    float alpha = SPECULA_SAMPLING_SHAPE;
    float a2 = alpha * alpha;
    float q = a2 * h.z * h.z + h.x * h.x + h.y * h.y;
    float d = a2 / (SPECULA_SAMPLING_PI * q * q);
    float lambda_root = sqrt(a2 * (v.x * v.x + v.y * v.y) + v.z * v.z);
    return d / (2.0 * (v.z + lambda_root));
}
