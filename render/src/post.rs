//! From linear radiance to what people look at: exposure, display encoding (sRGB), PNG,
//! and the side-by-side comparison of a reference and a fit with the absolute-difference
//! heat map between them (the thesis's Fig. 3.8).

use image::{ImageEncoder as _, Rgba, RgbaImage};

use crate::error::{RenderError, Result};

/// A rendered image in linear RGB.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearImage {
    pub width: u32,
    pub height: u32,
    /// Row-major, top row first; alpha is 1.
    pub pixels: Vec<[f32; 4]>,
}

/// The sRGB transfer function of a linear value in [0, 1].
pub fn srgb_encode(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

impl LinearImage {
    /// Scales by 2^ev, clamps to [0, 1] and encodes as 8-bit sRGB.
    pub fn to_srgb8(&self, exposure_ev: f32) -> RgbaImage {
        self.to_srgb8_toned(exposure_ev, ToneMap::Clamp)
    }

    /// Scales by 2^ev and encodes as 8-bit sRGB, bringing a colour brighter than 1 back
    /// into range as `tone` says: each channel clamped, or (keeping the hue) the colour
    /// divided by its largest channel, c / max c, so that a bright gold stays gold.
    pub fn to_srgb8_toned(&self, exposure_ev: f32, tone: ToneMap) -> RgbaImage {
        let k = exposure_ev.exp2();
        let mut img = RgbaImage::new(self.width, self.height);
        for (dst, src) in img.pixels_mut().zip(&self.pixels) {
            let v = [src[0] * k, src[1] * k, src[2] * k];
            let peak = v[0].max(v[1]).max(v[2]);
            let over = match tone {
                ToneMap::KeepHue if peak > 1.0 => 1.0 / peak,
                _ => 1.0,
            };
            for c in 0..3 {
                dst[c] = (srgb_encode(v[c] * over) * 255.0 + 0.5) as u8;
            }
            dst[3] = 255;
        }
        img
    }
}

/// How a colour brighter than white is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ToneMap {
    /// Each channel clamped to 1 (a bright gold turns white): the previews' default.
    #[default]
    Clamp,
    /// The colour scaled down by its largest channel (a bright gold stays gold).
    KeepHue,
}

impl ToneMap {
    /// How a scene is shown: a scene whose every object is a highlight asset keeps its
    /// hue, as the Studio's highlight editor shows it (a gold highlight brighter than
    /// white stays gold in its library thumbnail); every other scene is clamped.
    pub fn for_scene(scene: &proto::Scene) -> ToneMap {
        let highlight = |m: &proto::MaterialRef| {
            matches!(
                m,
                proto::MaterialRef::Highlight { .. } | proto::MaterialRef::InlineHighlight { .. }
            )
        };
        if !scene.objects.is_empty() && scene.objects.iter().all(|o| highlight(&o.material)) {
            ToneMap::KeepHue
        } else {
            ToneMap::Clamp
        }
    }
}

/// PNG bytes of an 8-bit image.
pub fn encode_png(img: &RgbaImage) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgba8,
        )
        .map_err(|e| RenderError::Encode(e.to_string()))?;
    Ok(out)
}

/// The linear radiance as an OpenEXR file (RGB, 32-bit float, no exposure applied):
/// what a reference renderer's image is compared with, pixel for pixel.
pub fn encode_exr(img: &LinearImage) -> Result<Vec<u8>> {
    let rgb: Vec<u8> = img
        .pixels
        .iter()
        .flat_map(|p| p[..3].iter().flat_map(|c| c.to_ne_bytes()))
        .collect();
    let mut out = std::io::Cursor::new(Vec::new());
    image::codecs::openexr::OpenExrEncoder::new(&mut out)
        .write_image(
            &rgb,
            img.width,
            img.height,
            image::ExtendedColorType::Rgb32F,
        )
        .map_err(|e| RenderError::Encode(e.to_string()))?;
    Ok(out.into_inner())
}

/// A perceptual dark-to-bright ramp (black, purple, orange, yellow, white) for t in [0, 1].
pub fn heat(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.0, 0.0, 0.02],
        [0.35, 0.05, 0.45],
        [0.85, 0.3, 0.15],
        [0.98, 0.8, 0.2],
        [1.0, 1.0, 0.95],
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let k = (t as usize).min(STOPS.len() - 2);
    let f = t - k as f32;
    std::array::from_fn(|c| {
        ((STOPS[k][c] + (STOPS[k + 1][c] - STOPS[k][c]) * f) * 255.0 + 0.5) as u8
    })
}

/// What a comparison measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Difference {
    /// Mean over pixels of |a − b| (luminance, after exposure).
    pub mean_abs: f32,
    /// Largest |a − b|.
    pub max_abs: f32,
    /// The |a − b| that maps to the top of the heat ramp.
    pub heat_scale: f32,
}

fn lum(p: [f32; 4]) -> f32 {
    0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
}

/// Height in pixels of the colour bar under a comparison of panels `panel_px` wide:
/// font pixels of k = ⌈panel/128⌉, a ramp of 4k rows and a line of labels (5k) with
/// k of padding around each.
pub fn colour_bar_rows(panel_px: u32) -> u32 {
    12 * panel_px.div_ceil(128).max(1)
}

/// Reference | fit | |reference − fit| side by side, with the difference panel's colour
/// bar underneath (0 on the left, the heat map's top on the right, both in exposed
/// linear luminance). The heat map's top is the larger of the 99th-percentile
/// difference and 5 % of the reference's 99th-percentile brightness, so that a good fit
/// shows dark rather than amplified noise.
pub fn side_by_side(
    reference: &LinearImage,
    fit: &LinearImage,
    exposure_ev: f32,
) -> Result<(RgbaImage, Difference)> {
    if (reference.width, reference.height) != (fit.width, fit.height) {
        return Err(RenderError::Scene("the two images differ in size".into()));
    }
    let (w, h) = (reference.width, reference.height);
    let k = exposure_ev.exp2();
    let diffs: Vec<f32> = reference
        .pixels
        .iter()
        .zip(&fit.pixels)
        .map(|(a, b)| (lum(*a) - lum(*b)).abs() * k)
        .collect();
    let percentile = |mut v: Vec<f32>, q: f32| -> f32 {
        v.sort_by(f32::total_cmp);
        v.get(((v.len() as f32 - 1.0) * q) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let p99_diff = percentile(diffs.clone(), 0.99);
    let p99_ref = percentile(reference.pixels.iter().map(|p| lum(*p) * k).collect(), 0.99);
    let heat_scale = p99_diff.max(0.05 * p99_ref).max(1e-6);
    let mut out = RgbaImage::from_pixel(3 * w, h + colour_bar_rows(w), Rgba([0, 0, 0, 255]));
    let left = reference.to_srgb8(exposure_ev);
    let middle = fit.to_srgb8(exposure_ev);
    for y in 0..h {
        for x in 0..w {
            out.put_pixel(x, y, *left.get_pixel(x, y));
            out.put_pixel(w + x, y, *middle.get_pixel(x, y));
            let c = heat(diffs[(y * w + x) as usize] / heat_scale);
            out.put_pixel(2 * w + x, y, Rgba([c[0], c[1], c[2], 255]));
        }
    }
    draw_colour_bar(&mut out, 2 * w, h, w, heat_scale);
    let n = diffs.len().max(1) as f32;
    Ok((
        out,
        Difference {
            mean_abs: diffs.iter().sum::<f32>() / n,
            max_abs: diffs.iter().copied().fold(0.0, f32::max),
            heat_scale,
        },
    ))
}

/// The ramp 0 → `top` under the panel that starts at column `x0` (`panel_px` wide), from
/// row `y0`: the ramp spans the panel less k on each side; "0" sits under its left end
/// and `top` (3 significant digits) under its right end.
fn draw_colour_bar(img: &mut RgbaImage, x0: u32, y0: u32, panel_px: u32, top: f32) {
    let k = panel_px.div_ceil(128).max(1);
    let (ramp_x0, ramp_w) = (x0 + k, panel_px.saturating_sub(2 * k).max(1));
    for dx in 0..ramp_w {
        let c = heat(dx as f32 / (ramp_w - 1).max(1) as f32);
        for dy in 0..4 * k {
            img.put_pixel(ramp_x0 + dx, y0 + k + dy, Rgba([c[0], c[1], c[2], 255]));
        }
    }
    let white = Rgba([235, 235, 235, 255]);
    let text_y = (y0 + 6 * k) as i32;
    text(img, ramp_x0 as i32, text_y, "0", k as i32, white);
    let top = label(f64::from(top));
    // Font cells are 4k wide (3 lit, 1 gap).
    let top_w = (4 * top.chars().count() as u32 - 1) * k;
    let top_x = (ramp_x0 + ramp_w).saturating_sub(top_w);
    text(img, top_x as i32, text_y, &top, k as i32, white);
}

// The colour bar's two labels, in a 3×5 pixel font (charts use plotters and a TTF).

/// 3×5 glyphs, one row per entry, bit 2 = left column.
fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        ',' => [0, 0, 0, 2, 4],
        '=' => [0, 7, 0, 7, 0],
        ':' => [0, 2, 0, 2, 0],
        '|' => [2, 2, 2, 2, 2],
        'a' => [0, 6, 1, 7, 7],
        'c' => [0, 7, 4, 4, 7],
        'd' => [1, 1, 7, 5, 7],
        'e' => [2, 5, 7, 4, 3],
        'f' => [3, 4, 6, 4, 4],
        'g' => [7, 5, 7, 1, 6],
        'h' => [4, 4, 7, 5, 5],
        'i' => [2, 0, 2, 2, 2],
        'l' => [6, 2, 2, 2, 7],
        'm' => [0, 7, 7, 5, 5],
        'n' => [0, 6, 5, 5, 5],
        'o' => [0, 7, 5, 5, 7],
        'p' => [7, 5, 7, 4, 4],
        'r' => [0, 5, 6, 4, 4],
        's' => [3, 4, 2, 1, 6],
        't' => [4, 7, 4, 4, 3],
        'u' => [0, 5, 5, 5, 7],
        'v' => [0, 5, 5, 5, 2],
        'x' => [0, 5, 2, 2, 5],
        'k' => [4, 5, 6, 5, 5],
        'w' => [0, 5, 5, 7, 7],
        'b' => [4, 4, 6, 5, 6],
        'j' => [1, 0, 1, 1, 6],
        'q' => [7, 5, 7, 1, 1],
        'z' => [0, 7, 2, 4, 7],
        '/' => [1, 1, 2, 4, 4],
        '_' => [0, 0, 0, 0, 7],
        'y' => [5, 5, 7, 1, 6],
        'E' => [7, 4, 7, 4, 7],
        'R' => [6, 5, 6, 5, 5],
        'G' => [7, 4, 5, 5, 7],
        'B' => [6, 5, 6, 5, 6],
        _ => [0; 5],
    }
}

/// Draws `text` with its top-left at (x, y), each font pixel `k`×`k`.
fn text(img: &mut RgbaImage, x: i32, y: i32, text: &str, k: i32, color: Rgba<u8>) {
    for (n, c) in text.chars().enumerate() {
        let rows = glyph(c);
        for (row, bits) in rows.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    fill(
                        img,
                        x + (n as i32 * 4 + col) * k,
                        y + row as i32 * k,
                        k,
                        k,
                        color,
                    );
                }
            }
        }
    }
}

fn fill(img: &mut RgbaImage, x: i32, y: i32, w: i32, h: i32, color: Rgba<u8>) {
    for yy in y.max(0)..(y + h).min(img.height() as i32) {
        for xx in x.max(0)..(x + w).min(img.width() as i32) {
            img.put_pixel(xx as u32, yy as u32, color);
        }
    }
}

/// A short number label: 3 significant digits, exponent form outside [1e-2, 1e3).
pub fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e3).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_short_and_every_label_character_has_a_glyph() {
        assert_eq!(label(0.5), "0.5");
        assert_eq!(label(1.0), "1");
        assert_eq!(label(2.5e-5), "2.5e-5");
        assert_eq!(label(1234.0), "1.2e3");
        for c in "0123456789.-+e".chars() {
            assert!(glyph(c) != [0; 5], "no glyph for {c:?}");
        }
    }

    /// Linear EXR keeps every value, HDR ones included, in place and unchanged.
    #[test]
    fn exr_round_trips_linear_radiance() {
        let pixels: Vec<[f32; 4]> = (0..6)
            .map(|i| {
                [
                    i as f32 * 0.37,
                    12.5 / (1.0 + i as f32),
                    1e-4 * i as f32,
                    1.0,
                ]
            })
            .collect();
        let img = LinearImage {
            width: 3,
            height: 2,
            pixels: pixels.clone(),
        };
        let exr = encode_exr(&img).expect("exr");
        let back = image::load_from_memory(&exr).expect("decode").to_rgb32f();
        assert_eq!(back.dimensions(), (3, 2));
        for (got, want) in back.pixels().zip(&pixels) {
            assert_eq!(got.0, [want[0], want[1], want[2]]);
        }
    }

    #[test]
    fn srgb_endpoints_and_png_round_trip() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_encode(0.2140) - 0.5).abs() < 1e-3);
        let img = LinearImage {
            width: 3,
            height: 2,
            pixels: vec![[0.5, 0.25, 1.0, 1.0]; 6],
        };
        let png = encode_png(&img.to_srgb8(0.0)).expect("png");
        let back = image::load_from_memory(&png).expect("decode").to_rgba8();
        assert_eq!(back.dimensions(), (3, 2));
        assert_eq!(back.get_pixel(1, 1).0, [188, 137, 255, 255]);
    }

    #[test]
    fn a_bright_colour_keeps_its_hue() {
        let img = LinearImage {
            width: 1,
            height: 1,
            // Gold, four times too bright.
            pixels: vec![[4.0, 2.8, 0.4, 1.0]],
        };
        // Clamped, red and green both saturate: a pale yellow, nearly white.
        assert_eq!(img.to_srgb8(0.0).get_pixel(0, 0).0, [255, 255, 170, 255]);
        let kept = img.to_srgb8_toned(0.0, ToneMap::KeepHue).get_pixel(0, 0).0;
        // (1, 0.7, 0.1) in sRGB.
        assert_eq!(kept[0], 255);
        assert!((i32::from(kept[1]) - 218).abs() <= 1, "{kept:?}");
        assert!((i32::from(kept[2]) - 89).abs() <= 1, "{kept:?}");
        // In range, the two agree.
        let dim = LinearImage {
            width: 1,
            height: 1,
            pixels: vec![[0.5, 0.25, 0.1, 1.0]],
        };
        assert_eq!(dim.to_srgb8(0.0), dim.to_srgb8_toned(0.0, ToneMap::KeepHue));
    }

    #[test]
    fn identical_images_have_a_dark_difference_panel() {
        let img = LinearImage {
            width: 4,
            height: 4,
            pixels: vec![[0.3, 0.3, 0.3, 1.0]; 16],
        };
        let (out, d) = side_by_side(&img, &img, 0.0).expect("compare");
        assert_eq!(out.dimensions(), (12, 4 + colour_bar_rows(4)));
        assert_eq!(d.max_abs, 0.0);
        assert_eq!(out.get_pixel(10, 2).0[..3], heat(0.0));
    }

    /// Under the difference panel: a ramp from the heat map's bottom to its top, and
    /// its two ends labelled, "0" and the heat scale.
    #[test]
    fn the_difference_panel_has_a_labelled_colour_bar() {
        let (w, h) = (256u32, 64u32);
        let flat = |v: f32| LinearImage {
            width: w,
            height: h,
            pixels: vec![[v, v, v, 1.0]; (w * h) as usize],
        };
        let (out, d) = side_by_side(&flat(0.5), &flat(0.25), 0.0).expect("compare");
        let k = 2; // ⌈256/128⌉
        assert_eq!(colour_bar_rows(w), 12 * k);
        assert_eq!(out.dimensions(), (3 * w, h + 12 * k));
        let ramp_y = h + k + 1;
        assert_eq!(out.get_pixel(2 * w + k, ramp_y).0[..3], heat(0.0));
        assert_eq!(out.get_pixel(3 * w - k - 1, ramp_y).0[..3], heat(1.0));
        assert_eq!(
            out.get_pixel(w / 2, ramp_y).0[..3],
            [0, 0, 0],
            "only under the difference"
        );
        // The labels' rows hold light text at both ends of the ramp.
        let lit = |x0: u32, x1: u32| {
            (x0..x1).any(|x| (h + 6 * k..h + 11 * k).any(|y| out.get_pixel(x, y).0[0] > 200))
        };
        assert!(lit(2 * w + k, 2 * w + 5 * k), "a 0 on the left");
        let top = label(f64::from(d.heat_scale));
        assert_eq!(top, "0.25", "the difference is 0.25 everywhere");
        assert!(lit(3 * w - 20 * k, 3 * w - k), "the top on the right");
    }

    #[test]
    fn only_a_scene_of_highlights_keeps_its_hue() {
        let object = |material| proto::SceneObject {
            geometry: proto::Geometry::Sphere,
            material,
            translate_world: [0.0; 3],
            scale: 1.0,
        };
        let scene = |objects| proto::Scene {
            width_px: 8,
            height_px: 8,
            camera: proto::Camera::default(),
            lights: Vec::new(),
            objects,
            background_rgb: [0.0; 3],
        };
        let highlight = || proto::MaterialRef::Highlight {
            id: "h".to_string().into(),
            version: None,
        };
        let material = || proto::MaterialRef::Library {
            id: "m".to_string().into(),
            version: None,
        };
        assert_eq!(
            ToneMap::for_scene(&scene(vec![object(highlight())])),
            ToneMap::KeepHue
        );
        assert_eq!(
            ToneMap::for_scene(&scene(vec![object(highlight()), object(material())])),
            ToneMap::Clamp
        );
        assert_eq!(ToneMap::for_scene(&scene(Vec::new())), ToneMap::Clamp);
    }
}
