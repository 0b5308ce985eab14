//! The CPU reference renderer (rayon). It rasterizes the same triangles with the same
//! camera matrix, interpolates perspective-correctly, and shades every pixel with the
//! `brdf` crate's f64 evaluation of each material: an implementation independent of the
//! generated WGSL, so that comparing the two checks the shader code. It is also the
//! fallback when no GPU adapter exists.

use brdf::geometry::Vec3;
use rayon::prelude::*;

use crate::env::{pdf_of_direction, pool_index};
use crate::math::{V3, cross, dot, normalize, scale, sub, tangent_frame, transform_point};
use crate::sampling::{mis_weight_over_pdf, pixel_random};
use crate::scene::PreparedScene;

/// One clip-space vertex with the attributes the fragment stage reads.
#[derive(Debug, Clone, Copy)]
struct ClipVertex {
    clip: [f32; 4],
    world: V3,
    normal: V3,
}

fn lerp_vertex(a: &ClipVertex, b: &ClipVertex, t: f32) -> ClipVertex {
    let mix = |x: f32, y: f32| x + (y - x) * t;
    ClipVertex {
        clip: std::array::from_fn(|k| mix(a.clip[k], b.clip[k])),
        world: std::array::from_fn(|k| mix(a.world[k], b.world[k])),
        normal: std::array::from_fn(|k| mix(a.normal[k], b.normal[k])),
    }
}

/// Clips a triangle against the near plane z ≥ 0 (wgpu's clip volume), giving 0–2
/// triangles. The other planes are handled by the pixel loop's bounds.
fn clip_near(tri: [ClipVertex; 3]) -> Vec<[ClipVertex; 3]> {
    let inside = |v: &ClipVertex| v.clip[2] >= 0.0;
    if tri.iter().all(inside) {
        return vec![tri];
    }
    let mut poly: Vec<ClipVertex> = Vec::with_capacity(4);
    for k in 0..3 {
        let (a, b) = (&tri[k], &tri[(k + 1) % 3]);
        if inside(a) {
            poly.push(*a);
        }
        if inside(a) != inside(b) {
            let t = a.clip[2] / (a.clip[2] - b.clip[2]);
            poly.push(lerp_vertex(a, b, t));
        }
    }
    (1..poly.len().saturating_sub(1))
        .map(|k| [poly[0], poly[k], poly[k + 1]])
        .collect()
}

/// A triangle in screen space: pixel coordinates, depth, 1/w and attributes over w.
#[derive(Debug, Clone, Copy)]
struct ScreenTriangle {
    xy: [[f32; 2]; 3],
    depth: [f32; 3],
    inv_w: [f32; 3],
    world_over_w: [V3; 3],
    normal_over_w: [V3; 3],
    material: usize,
    min_y: f32,
    max_y: f32,
}

/// What the visibility pass leaves at a pixel.
#[derive(Debug, Clone, Copy)]
struct Fragment {
    depth: f32,
    world: V3,
    normal: V3,
    material: usize,
}

/// Renders linear RGBA (alpha 1) in row-major order, top row first.
pub fn render(scene: &PreparedScene) -> Vec<[f32; 4]> {
    render_pixels(scene, &crate::Cancel::default())
}

/// [`render`], called off by `cancel`, which every pixel's shading checks first: a
/// cancelled render stops within a pixel per thread and returns `Err(Cancelled)`.
pub fn render_cancellable(
    scene: &PreparedScene,
    cancel: &crate::Cancel,
) -> crate::Result<Vec<[f32; 4]>> {
    cancel.check()?;
    let pixels = render_pixels(scene, cancel);
    cancel.check()?;
    Ok(pixels)
}

/// The image, with the pixels shaded after `cancel` was set left black.
fn render_pixels(scene: &PreparedScene, cancel: &crate::Cancel) -> Vec<[f32; 4]> {
    let (w, h) = (scene.width_px, scene.height_px);
    let view_proj = scene.camera.view_proj();
    let mut triangles = Vec::new();
    for object in &scene.objects {
        let mesh = &object.mesh;
        let vertex = |i: u32| ClipVertex {
            clip: transform_point(&view_proj, mesh.positions[i as usize]),
            world: mesh.positions[i as usize],
            normal: mesh.normals[i as usize],
        };
        for tri in mesh.indices.chunks_exact(3) {
            for clipped in clip_near([vertex(tri[0]), vertex(tri[1]), vertex(tri[2])]) {
                if let Some(st) = to_screen(&clipped, object.material, w, h) {
                    triangles.push(st);
                }
            }
        }
    }

    // Visibility: bands of rows in parallel, each testing the triangles overlapping it.
    const BAND: u32 = 8;
    let bands: Vec<Vec<Option<Fragment>>> = (0..h.div_ceil(BAND))
        .into_par_iter()
        .map(|band| {
            let (y0, y1) = (band * BAND, ((band + 1) * BAND).min(h));
            let mut frags: Vec<Option<Fragment>> = vec![None; ((y1 - y0) * w) as usize];
            for t in &triangles {
                if t.max_y < y0 as f32 || t.min_y > y1 as f32 {
                    continue;
                }
                raster(t, y0, y1, w, &mut frags);
            }
            frags
        })
        .collect();
    let frags: Vec<Option<Fragment>> = bands.into_iter().flatten().collect();

    // Shading, per pixel in parallel.
    frags
        .par_iter()
        .enumerate()
        .map(|(idx, frag)| {
            if cancel.is_cancelled() {
                return [0.0, 0.0, 0.0, 1.0];
            }
            let (x, y) = (idx as u32 % w, idx as u32 / w);
            match frag {
                Some(f) => {
                    let c = shade(scene, f, x, y);
                    [c[0], c[1], c[2], 1.0]
                }
                None => {
                    let c = background(scene, x, y);
                    [c[0], c[1], c[2], 1.0]
                }
            }
        })
        .collect()
}

fn to_screen(tri: &[ClipVertex; 3], material: usize, w: u32, h: u32) -> Option<ScreenTriangle> {
    if tri.iter().any(|v| v.clip[3] <= 1e-9) {
        return None;
    }
    let mut xy = [[0.0f32; 2]; 3];
    let mut depth = [0.0f32; 3];
    let mut inv_w = [0.0f32; 3];
    let mut world_over_w = [[0.0f32; 3]; 3];
    let mut normal_over_w = [[0.0f32; 3]; 3];
    for (k, v) in tri.iter().enumerate() {
        let iw = 1.0 / v.clip[3];
        // NDC → pixels: x right, y down; pixel centres at integer + ½.
        xy[k] = [
            (v.clip[0] * iw + 1.0) * 0.5 * w as f32,
            (1.0 - v.clip[1] * iw) * 0.5 * h as f32,
        ];
        depth[k] = v.clip[2] * iw;
        inv_w[k] = iw;
        world_over_w[k] = scale(v.world, iw);
        normal_over_w[k] = scale(v.normal, iw);
    }
    let area = edge(xy[0], xy[1], xy[2]);
    if area.abs() < 1e-12 {
        return None;
    }
    let min_y = xy.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
    let max_y = xy.iter().map(|p| p[1]).fold(f32::NEG_INFINITY, f32::max);
    Some(ScreenTriangle {
        xy,
        depth,
        inv_w,
        world_over_w,
        normal_over_w,
        material,
        min_y,
        max_y,
    })
}

fn edge(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> f32 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

fn raster(t: &ScreenTriangle, y0: u32, y1: u32, w: u32, frags: &mut [Option<Fragment>]) {
    let min_x =
        t.xy.iter()
            .map(|p| p[0])
            .fold(f32::INFINITY, f32::min)
            .floor()
            .max(0.0) as u32;
    let max_x = (t
        .xy
        .iter()
        .map(|p| p[0])
        .fold(f32::NEG_INFINITY, f32::max)
        .ceil() as i64)
        .clamp(0, w as i64) as u32;
    let py0 = (t.min_y.floor().max(y0 as f32)) as u32;
    let py1 = (t.max_y.ceil().min(y1 as f32)) as u32;
    let area = edge(t.xy[0], t.xy[1], t.xy[2]);
    for py in py0..py1 {
        for px in min_x..max_x {
            let p = [px as f32 + 0.5, py as f32 + 0.5];
            // Barycentrics from the edge functions; either winding is drawn.
            let b0 = edge(t.xy[1], t.xy[2], p) / area;
            let b1 = edge(t.xy[2], t.xy[0], p) / area;
            let b2 = edge(t.xy[0], t.xy[1], p) / area;
            if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
                continue;
            }
            let depth = b0 * t.depth[0] + b1 * t.depth[1] + b2 * t.depth[2];
            if !(0.0..=1.0).contains(&depth) {
                continue;
            }
            let slot = &mut frags[((py - y0) * w + px) as usize];
            if slot.is_some_and(|f| f.depth <= depth) {
                continue;
            }
            // Perspective-correct: interpolate a/w and 1/w, divide.
            let iw = b0 * t.inv_w[0] + b1 * t.inv_w[1] + b2 * t.inv_w[2];
            let mix = |a: &[V3; 3]| -> V3 {
                std::array::from_fn(|k| (b0 * a[0][k] + b1 * a[1][k] + b2 * a[2][k]) / iw)
            };
            *slot = Some(Fragment {
                depth,
                world: mix(&t.world_over_w),
                normal: mix(&t.normal_over_w),
                material: t.material,
            });
        }
    }
}

fn to_vec3(w: V3, t: V3, b: V3, n: V3) -> Vec3 {
    Vec3::new(dot(w, t) as f64, dot(w, b) as f64, dot(w, n) as f64)
}

/// The fragment shader of `shaders/main.wgsl`, in Rust.
fn shade(scene: &PreparedScene, f: &Fragment, x: u32, y: u32) -> [f32; 3] {
    let material = &scene.materials[f.material];
    let mut n = normalize(f.normal);
    let v_world = normalize(sub(scene.camera.position, f.world));
    if dot(n, v_world) < 0.0 {
        n = scale(n, -1.0);
    }
    let (t, b) = tangent_frame(n);
    debug_assert!(dot(cross(n, t), b) > 0.99);
    let v = to_vec3(v_world, t, b, n);
    let mut sum = [0.0f64; 3];
    let mut add_light = |l: Vec3, e: [f32; 3]| {
        let fcos = material.cos_weighted(l, v);
        for c in 0..3 {
            sum[c] += fcos[c] * e[c] as f64;
        }
    };
    for (dir, e) in &scene.directional {
        add_light(to_vec3(*dir, t, b, n), *e);
    }
    for (pos, i) in &scene.point {
        let d = sub(*pos, f.world);
        let dist2 = dot(d, d).max(1e-8);
        let l = scale(d, 1.0 / dist2.sqrt());
        add_light(to_vec3(l, t, b, n), i.map(|v| v / dist2));
    }
    if let Some(env) = &scene.env {
        let c = env_mis(env, f.material, x, y, [t, b, n], v, |l| {
            material.cos_weighted(l, v)
        });
        (0..3).for_each(|k| sum[k] += c[k]);
    }
    sum.map(|v| v as f32)
}

/// The environment light at one pixel by multiple importance sampling, as
/// `light_env` in `shaders/light_env.wgsl`: n_l pool samples and n_b BSDF samples, each
/// weighted by the power heuristic; `frame` is (t, b, n) in world space.
fn env_mis(
    env: &crate::scene::PreparedEnv,
    material: usize,
    x: u32,
    y: u32,
    frame: [V3; 3],
    v: Vec3,
    cos_weighted: impl Fn(Vec3) -> [f64; 3],
) -> [f64; 3] {
    let [t, b, n] = frame;
    let sampler = &env.bsdf_samplers[material];
    let (n_l, n_b) = (env.light_samples_per_pixel, env.bsdf_samples_per_pixel);
    let (light_first, bsdf_first) = (env.light_sample_offset, env.bsdf_sample_offset);
    let v32 = [v.x as f32, v.y as f32, v.z as f32];
    let pool = env.samples.len() as u32;
    let mut sum = [0.0f64; 3];
    let mut add = |l: Vec3, radiance: [f32; 4], weight_over_pdf: f32| {
        let fcos = cos_weighted(l);
        for c in 0..3 {
            sum[c] += fcos[c] * (radiance[c] * weight_over_pdf) as f64;
        }
    };
    // Light samples: f·cos·L·w_l/(n_l p_l).
    for k in 0..n_l {
        let s = &env.samples[pool_index(x, y, light_first.wrapping_add(k), pool) as usize];
        let d = s.dir_pdf_world;
        let l = to_vec3([d[0], d[1], d[2]], t, b, n);
        if l.z > 0.0 {
            let l32 = [l.x as f32, l.y as f32, l.z as f32];
            let p_b = if n_b > 0 { sampler.pdf(l32, v32) } else { 0.0 };
            add(
                l,
                s.radiance_rgb,
                mis_weight_over_pdf(n_l as f32, d[3], n_b as f32, p_b),
            );
        }
    }
    // BSDF samples: f·cos·L·w_b/(n_b p_b).
    for k in 0..n_b {
        let Some(l) = sampler.sample(v32, pixel_random(x, y, bsdf_first.wrapping_add(k))) else {
            continue;
        };
        let d = normalize(std::array::from_fn(|c| {
            t[c] * l[0] + b[c] * l[1] + n[c] * l[2]
        }));
        let texel = env.map.lookup(d);
        let radiance = [
            texel[0] * env.intensity,
            texel[1] * env.intensity,
            texel[2] * env.intensity,
            0.0,
        ];
        let p_l = pdf_of_direction(&env.map, &env.texel_density, d);
        let p_b = sampler.pdf(l, v32);
        let l64 = Vec3::new(l[0] as f64, l[1] as f64, l[2] as f64);
        add(
            l64,
            radiance,
            mis_weight_over_pdf(n_b as f32, p_b, n_l as f32, p_l),
        );
    }
    sum
}

fn background(scene: &PreparedScene, x: u32, y: u32) -> [f32; 3] {
    match &scene.env {
        Some(env) if env.visible => {
            let d = scene.camera.ray_dir(
                x as f32 + 0.5,
                y as f32 + 0.5,
                scene.width_px,
                scene.height_px,
            );
            env.map.lookup(d)
        }
        _ => scene.background_rgb,
    }
}
