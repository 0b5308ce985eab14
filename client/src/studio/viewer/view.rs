//! What the viewer looks at and from where: its settings (orbit camera, light, lighting,
//! object, exposure), the scene they make, and picking on the sphere.

use brdf::highlight::Key;
use proto::{Camera, EnvironmentMap, Geometry, Light, MaterialRef, Scene, SceneObject};
use render::math::{CameraFrame, V3, dot, normalize, tangent_frame};

/// Samples per pixel reached by the viewer's passes under an environment: a first frame
/// fast, then refinements, each adding the samples that bring the view to 4× the one
/// before. A sun needs one pass: it is not sampled.
const ENV_PASSES_SPP: [u32; 4] = [8, 32, 128, 512];

/// How the scene is lit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Lighting {
    Sun,
    Sky,
    File,
}

/// The object the material is shown on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Shape {
    Sphere,
    ShaderBall,
    Plane,
}

/// The viewer's settings (kept between sessions).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ViewSettings {
    pub yaw_deg: f32,
    pub pitch_deg: f32,
    pub distance: f32,
    /// Unit vector towards the light, world frame (y up).
    pub dir_to_light_world: V3,
    pub lighting: Lighting,
    pub env_path: String,
    pub shape: Shape,
    /// Exposure in stops.
    pub exposure_ev: f32,
    /// Whether the environment shows behind the object.
    pub background: bool,
}

impl Default for ViewSettings {
    fn default() -> Self {
        ViewSettings {
            yaw_deg: 0.0,
            pitch_deg: 11.0,
            distance: 4.3,
            dir_to_light_world: normalize([0.6, 0.7, 0.8]),
            lighting: Lighting::Sun,
            env_path: String::new(),
            shape: Shape::Sphere,
            exposure_ev: 0.0,
            background: true,
        }
    }
}

impl ViewSettings {
    /// Camera on a sphere of radius `distance` around the origin:
    /// p = d·(cos φ sin θ, sin φ, cos φ cos θ), θ = yaw, φ = pitch.
    pub fn camera(&self) -> Camera {
        let (yaw, pitch) = (self.yaw_deg.to_radians(), self.pitch_deg.to_radians());
        let d = self.distance;
        Camera {
            position: [
                d * pitch.cos() * yaw.sin(),
                d * pitch.sin(),
                d * pitch.cos() * yaw.cos(),
            ],
            target: [0.0; 3],
            fov_y_deg: 34.0,
            exposure_ev: self.exposure_ev,
            ..Camera::default()
        }
    }

    pub fn frame(&self) -> CameraFrame {
        let c = self.camera();
        CameraFrame::new(c.position, c.target, c.up, c.fov_y_deg, 1.0)
    }

    /// The passes' samples per pixel under this lighting.
    pub fn passes_spp(&self) -> &'static [u32] {
        match self.lighting {
            Lighting::Sun => &[1],
            Lighting::Sky | Lighting::File => &ENV_PASSES_SPP,
        }
    }

    /// The scene the viewer renders at `spp` environment samples per pixel; every
    /// object reference resolves to the subject.
    pub fn scene(&self, size_px: u32, spp: u32) -> Scene {
        let l = self.dir_to_light_world;
        // The sky's sun: azimuth from +x towards +z, elevation above the horizon.
        let sky = |map| Light::Environment {
            map,
            intensity: 1.0,
            samples_per_pixel: Some(spp),
            visible: self.background,
        };
        let lights = match self.lighting {
            Lighting::Sun => vec![Light::Directional {
                dir_to_light_world: l,
                irradiance_rgb: [3.0; 3],
            }],
            Lighting::Sky => vec![sky(EnvironmentMap::Sky {
                sun_elevation_deg: l[1].clamp(-1.0, 1.0).asin().to_degrees(),
                sun_azimuth_deg: l[2].atan2(l[0]).to_degrees(),
            })],
            Lighting::File => vec![sky(EnvironmentMap::File {
                path: self.env_path.trim().to_string(),
            })],
        };
        let geometry = match self.shape {
            Shape::Sphere => Geometry::Sphere,
            Shape::ShaderBall => Geometry::ShaderBall,
            Shape::Plane => Geometry::Plane,
        };
        Scene {
            width_px: size_px,
            height_px: size_px,
            camera: self.camera(),
            lights,
            objects: vec![SceneObject {
                geometry,
                material: MaterialRef::Library {
                    id: "viewer".into(),
                    version: None,
                },
                translate_world: [0.0; 3],
                scale: 1.0,
            }],
            background_rgb: [0.02, 0.02, 0.025],
        }
    }

    /// The highlight's key weights where the primary ray through (x, y) (pixels of a
    /// `size_px` square) meets the unit sphere, with the light in that point's local
    /// frame (t, b, n) — the frame the renderers use. `None` off the sphere.
    pub fn pick(&self, x: f32, y: f32, size_px: u32) -> Option<Pick> {
        let frame = self.frame();
        let d = frame.ray_dir(x, y, size_px, size_px);
        let o = frame.position;
        // |o + t·d|² = 1: t² + 2(o·d)t + |o|² − 1 = 0, nearest root.
        let b = dot(o, d);
        let c = dot(o, o) - 1.0;
        let disc = b * b - c;
        if disc < 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        if t <= 0.0 {
            return None;
        }
        let n = normalize([o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]]);
        let (tangent, bitangent) = tangent_frame(n);
        let l = self.dir_to_light_world;
        let local = brdf::geometry::Vec3::new(
            f64::from(dot(l, tangent)),
            f64::from(dot(l, bitangent)),
            f64::from(dot(l, n)),
        );
        Some(Pick {
            normal_world: n,
            lit: local.z > 0.0,
            weights: Key::weights(local),
            dominant: brdf::highlight::Highlight::dominant_key(local),
        })
    }
}

/// What picking found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pick {
    pub normal_world: V3,
    /// Whether the light is above the surface there.
    pub lit: bool,
    /// (n, t, b) key weights.
    pub weights: [f64; 3],
    pub dominant: Key,
}

impl Pick {
    pub fn describe(&self) -> String {
        let [n, t, b] = self.weights.map(|w| w * 100.0);
        format!(
            "key {} dominates here (n {n:.0} %, t {t:.0} %, b {b:.0} %){}",
            self.dominant.name(),
            if self.lit {
                ""
            } else {
                "; the light is below the surface"
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studio::viewer::VIEW_PX;

    #[test]
    fn the_default_camera_matches_the_preview_preset() {
        let c = ViewSettings::default().camera();
        // The service's sphere preset sits at (0, 0.8, 4.2).
        assert!((c.position[0]).abs() < 1e-6);
        assert!((c.position[1] - 0.82).abs() < 0.02, "{:?}", c.position);
        assert!((c.position[2] - 4.22).abs() < 0.02, "{:?}", c.position);
    }

    #[test]
    fn picking_the_centre_facing_the_light_gives_key_n() {
        let s = ViewSettings {
            pitch_deg: 0.0,
            dir_to_light_world: [0.0, 0.0, 1.0],
            ..ViewSettings::default()
        };
        let p = s
            .pick(VIEW_PX as f32 / 2.0, VIEW_PX as f32 / 2.0, VIEW_PX)
            .expect("the centre is on the sphere");
        assert!((p.normal_world[2] - 1.0).abs() < 1e-3, "{p:?}");
        assert_eq!(p.dominant, Key::N);
        assert!(p.weights[0] > 0.99 && p.lit);
        // A grazing light at the centre: tangent keys dominate, the n weight vanishes.
        let grazing = ViewSettings {
            dir_to_light_world: [1.0, 0.0, 0.0],
            ..s.clone()
        };
        let p = grazing
            .pick(VIEW_PX as f32 / 2.0, VIEW_PX as f32 / 2.0, VIEW_PX)
            .expect("on the sphere");
        assert!(p.weights[0] < 1e-3 && p.dominant != Key::N, "{p:?}");
        assert!((p.weights.iter().sum::<f64>() - 1.0).abs() < 1e-6);
        assert!(
            s.pick(1.0, 1.0, VIEW_PX).is_none(),
            "a corner misses the sphere"
        );
    }

    #[test]
    fn the_sky_sun_follows_the_gizmo() {
        let s = ViewSettings {
            lighting: Lighting::Sky,
            dir_to_light_world: normalize([0.0, 1.0, 1.0]),
            ..ViewSettings::default()
        };
        match &s.scene(64, 8).lights[0] {
            Light::Environment {
                map:
                    EnvironmentMap::Sky {
                        sun_elevation_deg,
                        sun_azimuth_deg,
                    },
                ..
            } => {
                assert!((sun_elevation_deg - 45.0).abs() < 1e-3);
                assert!((sun_azimuth_deg - 90.0).abs() < 1e-3);
            }
            other => panic!("{other:?}"),
        }
    }
}
