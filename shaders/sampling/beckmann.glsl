// The Beckmann lobe: normals with p(h) = D(h) cos(theta_h),
// D = exp(-tan^2(theta_h)/m^2) / (pi m^2 cos^4(theta_h)), m = SPECULA_SAMPLING_SHAPE;
// tan^2(theta_h) = -m^2 ln(1 - u), phi_h uniform (Walter 2005).

VEC3 specula_lobe_sample_h(VEC3 v, VEC2 u) {
    float m = SPECULA_SAMPLING_SHAPE;
    float tan2 = -m * m * log(max(1.0 - u.x, 1e-30));
    float ct = 1.0 / sqrt(1.0 + tan2);
    float st = sqrt(max(1.0 - ct * ct, 0.0));
    float phi = 2.0 * SPECULA_SAMPLING_PI * u.y;
    return VEC3(st * cos(phi), st * sin(phi), ct);
}

// p(l) = exp(-tan^2(theta_h)/m^2) / (pi m^2 cos^3(theta_h)) / (4 v.h).
float specula_lobe_pdf(VEC3 v, VEC3 h, float vh) {
    float m = SPECULA_SAMPLING_SHAPE;
    float m2 = m * m;
    float tan2 = (h.x * h.x + h.y * h.y) / (h.z * h.z);
    float p_h = exp(-tan2 / m2) / (SPECULA_SAMPLING_PI * m2 * h.z * h.z * h.z);
    return p_h / (4.0 * vh);
}
