//! Small f32 vector and matrix helpers shared by the GPU setup and the CPU reference, so
//! that both see bit-identical camera matrices and geometry.

pub type V3 = [f32; 3];
/// Column-major 4×4 matrix (`m[col][row]`), the layout WGSL's `mat4x4<f32>` expects.
pub type Mat4 = [[f32; 4]; 4];

pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn scale(a: V3, k: f32) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}
pub fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub fn length(a: V3) -> f32 {
    dot(a, a).sqrt()
}
/// a/|a|, or +y for a zero vector.
pub fn normalize(a: V3) -> V3 {
    let len = length(a);
    if len > 0.0 {
        scale(a, 1.0 / len)
    } else {
        [0.0, 1.0, 0.0]
    }
}

/// An orthonormal camera basis and its projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraFrame {
    pub position: V3,
    pub forward: V3,
    pub right: V3,
    pub up: V3,
    /// tan(fov_y/2).
    pub tan_half_fov_y: f32,
    /// width/height.
    pub aspect: f32,
    pub near: f32,
    pub far: f32,
}

impl CameraFrame {
    pub fn new(position: V3, target: V3, up_hint: V3, fov_y_deg: f32, aspect: f32) -> Self {
        let forward = normalize(sub(target, position));
        let mut right = cross(forward, up_hint);
        if length(right) < 1e-6 {
            right = cross(forward, [1.0, 0.0, 0.0]);
        }
        let right = normalize(right);
        let up = cross(right, forward);
        CameraFrame {
            position,
            forward,
            right,
            up,
            tan_half_fov_y: (fov_y_deg.to_radians() * 0.5).tan(),
            aspect,
            near: 0.05,
            far: 100.0,
        }
    }

    /// World → clip: perspective (depth in [0, 1], as wgpu wants) times the view matrix.
    pub fn view_proj(&self) -> Mat4 {
        // View rows: right, up, −forward (camera looks down −z).
        let e = self.position;
        let (r, u, f) = (self.right, self.up, self.forward);
        let view: Mat4 = [
            [r[0], u[0], -f[0], 0.0],
            [r[1], u[1], -f[1], 0.0],
            [r[2], u[2], -f[2], 0.0],
            [-dot(r, e), -dot(u, e), dot(f, e), 1.0],
        ];
        let sy = 1.0 / self.tan_half_fov_y;
        let sx = sy / self.aspect;
        let (n, fa) = (self.near, self.far);
        // z_clip = fa/(n − fa)·z + n·fa/(n − fa), w = −z: depth 0 at near, 1 at far.
        let a = fa / (n - fa);
        let b = n * fa / (n - fa);
        let proj: Mat4 = [
            [sx, 0.0, 0.0, 0.0],
            [0.0, sy, 0.0, 0.0],
            [0.0, 0.0, a, -1.0],
            [0.0, 0.0, b, 0.0],
        ];
        mul(&proj, &view)
    }

    /// The primary ray through pixel centre (x + ½, y + ½), y down.
    pub fn ray_dir(&self, x: f32, y: f32, width: u32, height: u32) -> V3 {
        let ndc_x = 2.0 * x / width as f32 - 1.0;
        let ndc_y = 1.0 - 2.0 * y / height as f32;
        let d = add(
            self.forward,
            add(
                scale(self.right, ndc_x * self.tan_half_fov_y * self.aspect),
                scale(self.up, ndc_y * self.tan_half_fov_y),
            ),
        );
        normalize(d)
    }
}

pub fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut out = [[0.0f32; 4]; 4];
    for (c, col) in out.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    out
}

/// M·(p, 1).
pub fn transform_point(m: &Mat4, p: V3) -> [f32; 4] {
    let mut out = [0.0f32; 4];
    for (r, v) in out.iter_mut().enumerate() {
        *v = m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r];
    }
    out
}

/// A tangent frame (t, b, n) around a unit normal; any such frame will do for isotropic
/// materials, but GPU and CPU must pick the same one.
pub fn tangent_frame(n: V3) -> (V3, V3) {
    let helper = if n[1].abs() < 0.999 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let t = normalize(cross(helper, n));
    let b = cross(n, t);
    (t, b)
}

/// PCG-style integer hash, identical in WGSL (`shaders/common.wgsl`).
pub fn hash_u32(x: u32) -> u32 {
    let state = x.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28).wrapping_add(4))) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_proj_puts_the_target_at_the_centre() {
        let cam = CameraFrame::new([0.0, 1.0, 4.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 30.0, 1.5);
        let c = transform_point(&cam.view_proj(), [0.0, 0.0, 0.0]);
        assert!((c[0] / c[3]).abs() < 1e-6 && (c[1] / c[3]).abs() < 1e-6);
        let z = c[2] / c[3];
        assert!(z > 0.0 && z < 1.0, "{z}");
        // The centre ray points at the target.
        let d = cam.ray_dir(300.0, 200.0, 600, 400);
        let want = normalize([0.0, -1.0, -4.0]);
        assert!(dot(d, want) > 0.99999);
    }

    #[test]
    fn tangent_frames_are_orthonormal() {
        for n in [
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            normalize([1.0, 2.0, -3.0]),
        ] {
            let (t, b) = tangent_frame(n);
            assert!(dot(t, n).abs() < 1e-6 && dot(b, n).abs() < 1e-6 && dot(t, b).abs() < 1e-6);
            assert!((length(t) - 1.0).abs() < 1e-6 && (length(b) - 1.0).abs() < 1e-6);
        }
    }
}
