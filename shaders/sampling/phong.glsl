// The Phong lobe about the normal: p(h) = (e + 1)/(2 pi) cos^e(theta_h),
// e = SPECULA_SAMPLING_SHAPE; cos(theta_h) = u^(1/(e + 1)), phi_h uniform.

VEC3 specula_lobe_sample_h(VEC3 v, VEC2 u) {
    float e = SPECULA_SAMPLING_SHAPE;
    float ct = pow(max(u.x, 1e-30), 1.0 / (e + 1.0));
    float st = sqrt(max(1.0 - ct * ct, 0.0));
    float phi = 2.0 * SPECULA_SAMPLING_PI * u.y;
    return VEC3(st * cos(phi), st * sin(phi), ct);
}

// p(l) = (e + 1)/(2 pi) cos^e(theta_h) / (4 v.h).
float specula_lobe_pdf(VEC3 v, VEC3 h, float vh) {
    float e = SPECULA_SAMPLING_SHAPE;
    float p_h = (e + 1.0) / (2.0 * SPECULA_SAMPLING_PI) * pow(h.z, e);
    return p_h / (4.0 * vh);
}
