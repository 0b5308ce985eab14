//! Triangle meshes for the preview scenes: the built-in sphere, plane and shader ball, and
//! user OBJ files through `tobj`. Every mesh carries per-vertex normals; GPU and CPU
//! rasterize the very same triangles.

use crate::error::{RenderError, Result};
use crate::math::{V3, add, cross, length, normalize, scale, sub};

/// An indexed triangle mesh in world space.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<V3>,
    pub normals: Vec<V3>,
    /// Three indices per triangle.
    pub indices: Vec<u32>,
}

/// Most triangles a user mesh may have (keeps a preview request bounded).
pub const MAX_TRIANGLES: usize = 2_000_000;

impl Mesh {
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Applies p ↦ p·k + t (normals are unchanged by uniform scale and translation).
    pub fn transformed(mut self, k: f32, t: V3) -> Mesh {
        for p in &mut self.positions {
            *p = add(scale(*p, k), t);
        }
        self
    }

    fn append(&mut self, other: Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend(other.positions);
        self.normals.extend(other.normals);
        self.indices
            .extend(other.indices.into_iter().map(|i| i + base));
    }

    /// A surface of revolution about +y from a profile of (radius, height, normal_r,
    /// normal_y) points, with `segments` steps of azimuth.
    fn lathe(profile: &[(f32, f32, f32, f32)], segments: u32) -> Mesh {
        let mut mesh = Mesh::default();
        let ring = segments + 1;
        for &(radius, y, nr, ny) in profile {
            for k in 0..=segments {
                let phi = k as f32 / segments as f32 * std::f32::consts::TAU;
                let (s, c) = phi.sin_cos();
                mesh.positions.push([radius * c, y, radius * s]);
                mesh.normals.push(normalize([nr * c, ny, nr * s]));
            }
        }
        for row in 0..profile.len() as u32 - 1 {
            for k in 0..segments {
                let a = row * ring + k;
                let b = a + ring;
                // Counter-clockwise seen from outside.
                mesh.indices.extend([a, a + 1, b, a + 1, b + 1, b]);
            }
        }
        mesh
    }
}

/// A unit sphere at the origin: `rings` × `segments` quads.
pub fn sphere(rings: u32, segments: u32) -> Mesh {
    let profile: Vec<_> = (0..=rings)
        .map(|i| {
            // θ from the north pole; a point is (sin θ cos φ, cos θ, sin θ sin φ).
            let theta = i as f32 / rings as f32 * std::f32::consts::PI;
            let (s, c) = theta.sin_cos();
            (s, c, s, c)
        })
        .collect();
    Mesh::lathe(&profile, segments)
}

/// The square [−1, 1]² in y = 0, facing +y.
pub fn plane() -> Mesh {
    Mesh {
        positions: vec![
            [-1.0, 0.0, -1.0],
            [1.0, 0.0, -1.0],
            [1.0, 0.0, 1.0],
            [-1.0, 0.0, 1.0],
        ],
        normals: vec![[0.0, 1.0, 0.0]; 4],
        indices: vec![0, 2, 1, 0, 3, 2],
    }
}

/// A shader-ball-like shape within the unit sphere: a ball with a groove around its
/// equator, standing on a pedestal with a chamfered foot.
pub fn shader_ball() -> Mesh {
    let mut mesh = Mesh::default();
    // The ball (radius 0.62, centre y = 0.25) with a groove: the radius dips by 6 % over
    // a band around the equator, and the normal follows the dipped profile.
    let (rb, cy) = (0.62f32, 0.25f32);
    let rings = 96;
    let groove = |theta: f32| {
        let x = (theta - std::f32::consts::FRAC_PI_2) / 0.12;
        1.0 - 0.06 * (-x * x).exp()
    };
    let profile: Vec<_> = (0..=rings)
        .map(|i| {
            let theta = i as f32 / rings as f32 * std::f32::consts::PI;
            let rad = rb * groove(theta);
            let (s, c) = theta.sin_cos();
            // Normal of the profile (rad(θ) sin θ, rad(θ) cos θ): rotate its tangent.
            let h = 1e-3;
            let p = |t: f32| {
                let r = rb * groove(t);
                (r * t.sin(), cy + r * t.cos())
            };
            let (x0, y0) = p(theta - h);
            let (x1, y1) = p(theta + h);
            let (tx, ty) = (x1 - x0, y1 - y0);
            let len = (tx * tx + ty * ty).sqrt().max(1e-12);
            let (nr, ny) = if len > 1e-9 && theta > 1e-4 && theta < std::f32::consts::PI - 1e-4 {
                (ty / len, -tx / len)
            } else {
                (s, c)
            };
            (rad * s, cy + rad * c, nr, ny)
        })
        .collect();
    mesh.append(Mesh::lathe(&profile, 128));
    // The pedestal: a column under the ball and a foot disc, with hard edges.
    let column = [
        (0.22, -0.30, 1.0, 0.0),
        (0.22, -0.62, 1.0, 0.0),
        (0.0, -0.62, 0.0, 1.0),
    ];
    let top = [(0.0, -0.62, 0.0, 1.0), (0.55, -0.62, 0.0, 1.0)];
    let chamfer = [(0.55, -0.62, 0.7, 0.7), (0.62, -0.69, 0.7, 0.7)];
    let side = [(0.62, -0.69, 1.0, 0.0), (0.62, -0.80, 1.0, 0.0)];
    let bottom = [(0.62, -0.80, 0.0, -1.0), (0.0, -0.80, 0.0, -1.0)];
    for part in [&column[..2], &top[..], &chamfer[..], &side[..], &bottom[..]] {
        mesh.append(Mesh::lathe(part, 128));
    }
    mesh
}

/// Parses an OBJ file (triangulated; normals computed when absent), then centres it
/// and scales it into the unit sphere.
pub fn obj(text: &str) -> Result<Mesh> {
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::BufReader::new(text.as_bytes());
    let (models, _) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::MaterialParseError)
    })
    .map_err(|e| RenderError::Scene(format!("OBJ mesh: {e}")))?;
    let mut mesh = Mesh::default();
    for model in models {
        let m = model.mesh;
        if m.positions.len() % 3 != 0 || m.indices.len() % 3 != 0 {
            return Err(RenderError::Scene("OBJ mesh: malformed arrays".into()));
        }
        let positions: Vec<V3> = m.positions.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
        if let Some(bad) = m.indices.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(RenderError::Scene(format!(
                "OBJ mesh: index {bad} is past the {} vertices",
                positions.len()
            )));
        }
        let normals = if m.normals.len() == m.positions.len() {
            m.normals
                .chunks(3)
                .map(|n| normalize([n[0], n[1], n[2]]))
                .collect()
        } else {
            vertex_normals(&positions, &m.indices)
        };
        mesh.append(Mesh {
            positions,
            normals,
            indices: m.indices,
        });
    }
    if mesh.indices.is_empty() {
        return Err(RenderError::Scene("OBJ mesh: no faces".into()));
    }
    if mesh.triangle_count() > MAX_TRIANGLES {
        return Err(RenderError::Scene(format!(
            "OBJ mesh: {} triangles, at most {MAX_TRIANGLES}",
            mesh.triangle_count()
        )));
    }
    if mesh.positions.iter().flatten().any(|v| !v.is_finite()) {
        return Err(RenderError::Scene(
            "OBJ mesh: a vertex is not finite".into(),
        ));
    }
    // Centre on the bounding box and fit into the unit sphere.
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let centre = scale(add(lo, hi), 0.5);
    let radius = mesh
        .positions
        .iter()
        .map(|p| length(sub(*p, centre)))
        .fold(0.0f32, f32::max)
        .max(1e-12);
    for p in &mut mesh.positions {
        *p = scale(sub(*p, centre), 1.0 / radius);
    }
    Ok(mesh)
}

/// Area-weighted vertex normals.
fn vertex_normals(positions: &[V3], indices: &[u32]) -> Vec<V3> {
    let mut normals = vec![[0.0f32; 3]; positions.len()];
    for tri in indices.chunks(3) {
        let [a, b, c] = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
        let n = cross(
            sub(positions[b], positions[a]),
            sub(positions[c], positions[a]),
        );
        for i in [a, b, c] {
            normals[i] = add(normals[i], n);
        }
    }
    normals.into_iter().map(normalize).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::dot;

    #[test]
    fn sphere_normals_point_outwards_and_triangles_face_out() {
        let m = sphere(16, 32);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!((length(*p) - 1.0).abs() < 1e-5 && dot(*p, *n) > 0.999);
        }
        for tri in m.indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[tri[k] as usize]);
            let face = cross(sub(b, a), sub(c, a));
            if length(face) > 1e-6 {
                let centroid = scale(add(add(a, b), c), 1.0 / 3.0);
                assert!(dot(face, centroid) > 0.0, "inward triangle {tri:?}");
            }
        }
    }

    #[test]
    fn obj_cube_is_centred_and_scaled() {
        let text = "v 0 0 0\nv 2 0 0\nv 2 2 0\nv 0 2 0\nf 1 2 3\nf 1 3 4\n";
        let m = obj(text).expect("obj");
        assert_eq!(m.triangle_count(), 2);
        let max = m.positions.iter().map(|p| length(*p)).fold(0.0, f32::max);
        assert!((max - 1.0).abs() < 1e-6);
        assert!(m.normals.iter().all(|n| (n[2] - 1.0).abs() < 1e-6));
    }

    #[test]
    fn obj_errors_say_what_is_wrong() {
        assert!(obj("").is_err());
        let e = obj("v 0 0 0\nf 1 2 3\n").expect_err("bad index");
        assert!(e.to_string().contains("OBJ"), "{e}");
    }

    #[test]
    fn shader_ball_fits_the_unit_sphere() {
        let m = shader_ball();
        assert!(m.positions.iter().all(|p| length(*p) <= 1.05));
        assert!(m.triangle_count() > 10_000);
    }
}
