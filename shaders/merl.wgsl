// A measured MERL BRDF as the reference: `material_data` holds the R, G and B blocks of
// 90·90·180 BRDF values (sr⁻¹, unmeasured bins as −1), interpolated trilinearly between
// the grid's nodes exactly as `brdf::merl::MerlBrdf::eval_trilinear` does, with φ_d
// folded into [0, π).

@group(1) @binding(0) var<storage, read> material_data: array<f32>;

const MERL_SAMPLES: u32 = 1458000u;
const MERL_PI: f32 = 3.14159265358979;

fn merl_theta_phi(w: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(atan2(length(w.xy), w.z), atan2(w.y, w.x));
}

fn specula_brdf(l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    if (l.z <= 0.0 || v.z <= 0.0) {
        return vec3<f32>(0.0);
    }
    // Half vector and the difference vector d = R_y(−θ_h)·R_z(−φ_h)·l.
    let h = normalize(l + v);
    let th = merl_theta_phi(h);
    let cz = cos(-th.y);
    let sz = sin(-th.y);
    let l1 = vec3<f32>(cz * l.x - sz * l.y, sz * l.x + cz * l.y, l.z);
    let cy = cos(-th.x);
    let sy = sin(-th.x);
    let d = vec3<f32>(cy * l1.x + sy * l1.z, l1.y, -sy * l1.x + cy * l1.z);
    let td = merl_theta_phi(d);
    var phi_d = td.y;
    if (phi_d < 0.0) {
        phi_d = phi_d + MERL_PI;
    }
    // Trilinear over the grid, whose values sit at the bins' lower edges
    // (`brdf::merl::trilinear_nodes`): continuous indices, φ_d periodic in π, θ_h and θ_d
    // held at their last node; unmeasured nodes (negative) are left out.
    let ti = clamp(sqrt(max(th.x, 0.0) / (MERL_PI / 2.0)) * 90.0, 0.0, 89.0);
    let tj = clamp(max(td.x, 0.0) / (MERL_PI / 2.0) * 90.0, 0.0, 89.0);
    let tk = phi_d / MERL_PI * 180.0;
    let i0 = min(u32(floor(ti)), 89u);
    let j0 = min(u32(floor(tj)), 89u);
    let k0 = u32(floor(tk)) % 180u;
    let f = vec3<f32>(ti - f32(i0), tj - f32(j0), tk - floor(tk));
    let i1 = min(i0 + 1u, 89u);
    let j1 = min(j0 + 1u, 89u);
    let k1 = (k0 + 1u) % 180u;
    var sum = vec3<f32>(0.0);
    var weight = vec3<f32>(0.0);
    for (var n = 0u; n < 8u; n = n + 1u) {
        let bi = (n >> 2u) & 1u;
        let bj = (n >> 1u) & 1u;
        let bk = n & 1u;
        let w = select(1.0 - f.x, f.x, bi == 1u) * select(1.0 - f.y, f.y, bj == 1u)
            * select(1.0 - f.z, f.z, bk == 1u);
        if (w <= 0.0) {
            continue;
        }
        let idx = select(k0, k1, bk == 1u) + 180u * (select(j0, j1, bj == 1u) + 90u * select(i0, i1, bi == 1u));
        let value = vec3<f32>(material_data[idx], material_data[idx + MERL_SAMPLES], material_data[idx + 2u * MERL_SAMPLES]);
        let valid = vec3<f32>(value >= vec3<f32>(0.0));
        sum = sum + w * valid * value;
        weight = weight + w * valid;
    }
    return select(vec3<f32>(0.0), sum / max(weight, vec3<f32>(1e-30)), weight > vec3<f32>(0.0));
}

fn specula_cos_weighted(l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    return specula_brdf(l, v) * max(l.z, 0.0);
}
