//! The highlight asset file (`proto::HighlightAsset`) to and from the model of
//! [`crate::highlight`]: layers as 8-bit PNG inside the JSON (base64), the edit
//! operations applied to a model, and the presets and thesis scenarios a new asset
//! starts from.

use base64::Engine as _;
use proto::{
    CurvePoint, FilterKind, GradientKind, GradientStop, HIGHLIGHT_FORMAT, HIGHLIGHT_VERSION,
    HighlightAsset, HighlightEdit, HighlightKey, HighlightLayers, LayerName, LayerParametrization,
    ShapePreset,
};

use crate::error::{BrdfError, Result};
use crate::highlight::{
    ColourStop, ControlPoint, Filter, Gradient, Highlight, Key, LayerKind, Layers, LightingConfig,
    Parametrization, PolarSpline,
};

/// Layer side of new assets, texels.
pub const DEFAULT_LAYER_SIZE: usize = 128;
/// Control points of new shapes.
pub const DEFAULT_POINTS: usize = 40;
/// Peak BRDF of new highlights, sr⁻¹.
pub const DEFAULT_SPECULAR_SCALE: f64 = 8.0;

fn bad(what: impl Into<String>, message: impl Into<String>) -> BrdfError {
    BrdfError::param(what, message)
}

/// Encodes pixels as an 8-bit PNG (RGB when `channels` = 3, grey when 1), base64.
fn png_base64(size: usize, channels: u8, bytes: Vec<u8>) -> Result<String> {
    let mut out = Vec::new();
    let colour = if channels == 3 {
        image::ExtendedColorType::Rgb8
    } else {
        image::ExtendedColorType::L8
    };
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new_with_quality(
            &mut out,
            image::codecs::png::CompressionType::Best,
            image::codecs::png::FilterType::Adaptive,
        ),
        &bytes,
        size as u32,
        size as u32,
        colour,
    )
    .map_err(|e| bad("layers", format!("encoding a PNG: {e}")))?;
    Ok(base64::engine::general_purpose::STANDARD.encode(out))
}

/// Largest image side a PNG inside an asset or an import may have, pixels.
pub const MAX_IMAGE_SIDE: u32 = 4096;

/// The bytes of a base64 PNG.
fn png_bytes(what: &str, b64: &str) -> Result<Vec<u8>> {
    base64::engine::general_purpose::STANDARD
        .decode(b64.trim())
        .map_err(|e| bad(what, format!("not base64: {e}")))
}

/// A PNG reader; `limited`: its decoder refuses images past [`MAX_IMAGE_SIDE`] (and
/// allocations past what such an image needs) before it allocates them.
fn png_reader(bytes: &[u8], limited: bool) -> image::ImageReader<std::io::Cursor<&[u8]>> {
    let mut reader =
        image::ImageReader::with_format(std::io::Cursor::new(bytes), image::ImageFormat::Png);
    if !limited {
        reader.no_limits();
        return reader;
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    // 16-bit RGBA at the largest side, and the 8-bit RGB copy made from it.
    limits.max_alloc = Some(u64::from(MAX_IMAGE_SIDE).pow(2) * (8 + 3));
    reader.limits(limits);
    reader
}

/// The size of a PNG, read from its header alone (nothing is decoded, so no limit
/// applies yet: the size is checked here, with its own message).
fn png_size(what: &str, bytes: &[u8]) -> Result<(usize, usize)> {
    let (w, h) = png_reader(bytes, false)
        .into_dimensions()
        .map_err(|e| bad(what, format!("not a readable PNG: {e}")))?;
    if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(bad(
            what,
            format!("{w}×{h}: images are 1 to {MAX_IMAGE_SIDE} pixels a side"),
        ));
    }
    Ok((w as usize, h as usize))
}

/// Decodes a base64 PNG to linear RGB in [0, 1], with its size. The size is read from
/// the header and checked before any pixel is decoded: a small file that claims a huge
/// image costs nothing.
pub fn decode_png(what: &str, b64: &str) -> Result<(usize, usize, Vec<[f32; 3]>)> {
    let bytes = png_bytes(what, b64)?;
    let (w, h) = png_size(what, &bytes)?;
    let img = png_reader(&bytes, true)
        .decode()
        .map_err(|e| bad(what, format!("not a readable PNG: {e}")))?;
    let rgb = img.to_rgb8();
    let px = rgb
        .pixels()
        .map(|p| p.0.map(|c| f32::from(c) / 255.0))
        .collect();
    Ok((w, h, px))
}

/// Texel operations `edit` costs on `h`, an upper estimate of its work for a server's
/// budget, computed without doing it: every edit copies and validates the whole model
/// (one operation per texel of every key), a filter passes its kernel twice over the
/// texels of its keys, a brush tests each texel against each dab, a gradient each
/// texel against each stop, and an import decodes its image (its size read from the
/// header) and resamples it into each key. An edit that is invalid costs its copy only
/// (it fails before its work).
pub fn edit_work(h: &Highlight, edit: &HighlightEdit) -> u64 {
    let texels = |key: &Option<String>| -> u64 {
        keys_of(key).map_or(0, |keys| {
            keys.iter()
                .map(|&k| (h.key(k).layers.size as u64).pow(2))
                .sum()
        })
    };
    let work = match edit {
        HighlightEdit::Filter { filter, size, key } => {
            let taps = filter_of(*filter, *size)
                .and_then(Filter::radius_px)
                .map_or(0, |r| 2 * r as u64 + 1);
            2 * taps * texels(key)
        }
        HighlightEdit::Brush { points, key, .. } => points.len() as u64 * texels(key),
        HighlightEdit::Gradient { stops, key, .. } => (stops.len() as u64 + 1) * texels(key),
        HighlightEdit::ImportLayer { png, key, .. } => {
            let pixels = png_bytes("png", png)
                .and_then(|b| png_size("png", &b))
                .map_or(0, |(w, h)| (w * h) as u64);
            pixels + 4 * texels(key)
        }
        HighlightEdit::FitStroke { points, .. } => {
            points.len() as u64 * crate::highlight::MAX_POINTS as u64
        }
        HighlightEdit::Scale { .. }
        | HighlightEdit::SetShape { .. }
        | HighlightEdit::SetParametrization { .. }
        | HighlightEdit::SetDiffuse { .. }
        | HighlightEdit::SetSpecularScale { .. } => 0,
    };
    texels(&None).saturating_add(work)
}

fn unorm(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The asset of a model.
pub fn to_asset(h: &Highlight, name: Option<String>) -> Result<HighlightAsset> {
    let keys = Key::ALL
        .iter()
        .map(|&key| {
            let c = h.key(key);
            let n = c.layers.size;
            Ok(HighlightKey {
                key: key.name().into(),
                curve: c
                    .curve
                    .points()
                    .iter()
                    .map(|p| CurvePoint {
                        theta_rad: p.theta_rad,
                        radius: p.radius,
                        tangent_left: p.tangent_left,
                        tangent_right: p.tangent_right,
                    })
                    .collect(),
                layers: HighlightLayers {
                    parametrization: match c.layers.parametrization {
                        Parametrization::Polar => LayerParametrization::Polar,
                        Parametrization::Cartesian => LayerParametrization::Cartesian,
                    },
                    size: n as u32,
                    colour_png: png_base64(
                        n,
                        3,
                        c.layers.colour.iter().flat_map(|p| p.map(unorm)).collect(),
                    )?,
                    intensity_png: png_base64(
                        n,
                        1,
                        c.layers.intensity.iter().map(|&v| unorm(v)).collect(),
                    )?,
                },
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(HighlightAsset {
        format: HIGHLIGHT_FORMAT.into(),
        version: HIGHLIGHT_VERSION,
        name,
        diffuse: h.kd,
        specular_scale: h.specular_scale,
        keys,
    })
}

/// The model of an asset, validated: format, version, the three keys in order, the
/// curves, and layers whose PNGs decode to the stated size.
pub fn from_asset(a: &HighlightAsset) -> Result<Highlight> {
    if a.format != HIGHLIGHT_FORMAT {
        return Err(bad(
            "format",
            format!("{:?}, expected {HIGHLIGHT_FORMAT:?}", a.format),
        ));
    }
    if a.version != HIGHLIGHT_VERSION {
        return Err(bad(
            "version",
            format!(
                "{} is not supported (this build reads {HIGHLIGHT_VERSION})",
                a.version
            ),
        ));
    }
    let names: Vec<&str> = a.keys.iter().map(|k| k.key.as_str()).collect();
    if names != ["n", "t", "b"] {
        return Err(bad(
            "keys",
            format!("{names:?}: expected exactly n, t, b in that order"),
        ));
    }
    let configs = a
        .keys
        .iter()
        .map(|k| {
            let at = |field: &str| format!("keys[{}].{field}", k.key);
            let curve = PolarSpline::new(
                k.curve
                    .iter()
                    .map(|p| ControlPoint {
                        theta_rad: p.theta_rad,
                        radius: p.radius,
                        tangent_left: p.tangent_left,
                        tangent_right: p.tangent_right,
                    })
                    .collect(),
            )
            .map_err(|e| bad(at("curve"), e.to_string()))?;
            let size = k.layers.size as usize;
            let (cw, ch, colour) = decode_png(&at("layers.colour_png"), &k.layers.colour_png)?;
            let (iw, ih, grey) = decode_png(&at("layers.intensity_png"), &k.layers.intensity_png)?;
            if (cw, ch) != (size, size) || (iw, ih) != (size, size) {
                return Err(bad(
                    at("layers"),
                    format!("size {size}, but the PNGs are {cw}×{ch} and {iw}×{ih}"),
                ));
            }
            let layers = Layers {
                size,
                parametrization: match k.layers.parametrization {
                    LayerParametrization::Polar => Parametrization::Polar,
                    LayerParametrization::Cartesian => Parametrization::Cartesian,
                },
                colour,
                intensity: grey.iter().map(|p| p[0]).collect(),
            };
            layers
                .validate()
                .map_err(|e| bad(at("layers"), e.to_string()))?;
            Ok(LightingConfig { curve, layers })
        })
        .collect::<Result<Vec<_>>>()?;
    let [n, t, b]: [LightingConfig; 3] = configs
        .try_into()
        .map_err(|_| bad("keys", "expected three keys"))?;
    let h = Highlight {
        keys: [n, t, b],
        kd: a.diffuse,
        specular_scale: a.specular_scale,
    };
    h.validate()?;
    Ok(h)
}

/// The spline of a preset shape.
pub fn shape(preset: &ShapePreset, points: usize) -> Result<PolarSpline> {
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 && v < 1.0 {
            Ok(v)
        } else {
            Err(bad(
                name,
                format!("{v} must be in (0, 1) (the plane's unit disk)"),
            ))
        }
    };
    match *preset {
        ShapePreset::Circle { radius } => PolarSpline::circle(positive("radius", radius)?, points),
        ShapePreset::Ellipse { a, b } => {
            PolarSpline::ellipse(positive("a", a)?, positive("b", b)?, points)
        }
        ShapePreset::Petals {
            petals,
            r_min,
            r_max,
        } => {
            if !(1..=32).contains(&petals) {
                return Err(bad("petals", format!("{petals} must be in 1..=32")));
            }
            PolarSpline::petals(
                petals,
                positive("r_min", r_min)?,
                positive("r_max", r_max)?,
                points,
            )
        }
        ShapePreset::Star {
            spikes,
            inner,
            outer,
        } => {
            if !(2..=32).contains(&spikes) {
                return Err(bad("spikes", format!("{spikes} must be in 2..=32")));
            }
            PolarSpline::star(
                spikes,
                positive("inner", inner)?,
                positive("outer", outer)?,
                points,
            )
        }
        ShapePreset::Rectangle { width, height } => PolarSpline::rectangle(
            positive("width", width)?,
            positive("height", height)?,
            points,
        ),
    }
}

/// The named presets and scenarios `POST /v1/highlights` and `specula highlight new` take.
pub const PRESETS: [&str; 8] = [
    "circle",
    "ellipse",
    "petals",
    "star",
    "rectangle",
    "clover",
    "dispersion",
    "smiley",
];

/// A white polar gradient (centre to black at the curve).
fn white_gradient(size: usize) -> Result<Layers> {
    let mut layers = Layers::uniform(size, Parametrization::Polar, [1.0; 3], 1.0)?;
    layers.paint_gradient(LayerKind::Intensity, &polar_fade([1.0; 3]))?;
    Ok(layers)
}

fn polar_fade(rgb: [f32; 3]) -> Gradient {
    Gradient::Polar(vec![
        ColourStop { at: 0.0, rgb },
        ColourStop {
            at: 1.0,
            rgb: [0.0; 3],
        },
    ])
}

/// A new highlight from a preset shape or a thesis scenario, with `points` control points.
pub fn preset(name: &str, points: usize) -> Result<Highlight> {
    match name {
        "circle" => one_curve(PolarSpline::circle(0.2, points)?),
        "ellipse" => one_curve(PolarSpline::ellipse(0.3, 0.15, points)?),
        "petals" => one_curve(PolarSpline::petals(4, 0.05, 0.25, points)?),
        "star" => one_curve(PolarSpline::star(5, 0.1, 0.3, points)?),
        "rectangle" => one_curve(PolarSpline::rectangle(0.4, 0.2, points)?),
        "clover" => clover(points),
        "dispersion" => dispersion(points),
        "smiley" => smiley(points),
        other => Err(bad(
            "preset",
            format!("{other:?}: expected one of {}", PRESETS.join(", ")),
        )),
    }
}

/// `curve` at every key, with a white gradient over a grey diffuse base.
fn one_curve(curve: PolarSpline) -> Result<Highlight> {
    Ok(Highlight::replicated(
        LightingConfig {
            curve,
            layers: white_gradient(DEFAULT_LAYER_SIZE)?,
        },
        [0.15, 0.15, 0.15],
        DEFAULT_SPECULAR_SCALE,
    ))
}

/// Fig. 2.6: a four-leaf clover, green at n, blue at t, red at b, larger at t, b.
fn clover(points: usize) -> Result<Highlight> {
    let mut h = one_curve(PolarSpline::petals(4, 0.05, 0.25, points)?)?;
    for (key, rgb, grow) in [
        (Key::N, [0.0, 1.0, 0.0], 1.0),
        (Key::T, [0.0, 0.0, 1.0], 1.4),
        (Key::B, [1.0, 0.0, 0.0], 1.4),
    ] {
        let c = h.key_mut(key);
        c.layers.paint_gradient(
            LayerKind::Colour,
            &Gradient::Polar(vec![
                ColourStop { at: 0.0, rgb },
                ColourStop { at: 1.0, rgb },
            ]),
        )?;
        c.curve = c.curve.scaled(grow)?;
    }
    Ok(h)
}

/// Fig. 2.8: round and white at normal incidence, rectangular and rainbow at grazing
/// (the t and b keys), cartesian layers.
fn dispersion(points: usize) -> Result<Highlight> {
    let mut h = one_curve(PolarSpline::circle(0.15, points)?)?;
    let rainbow = Gradient::Linear {
        angle_rad: 0.0,
        stops: [
            [1.0, 0.0, 0.0],
            [1.0, 0.6, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.4, 1.0],
            [0.5, 0.0, 1.0],
        ]
        .iter()
        .enumerate()
        .map(|(i, rgb)| ColourStop {
            at: i as f64 / 5.0,
            rgb: *rgb,
        })
        .collect(),
    };
    for key in [Key::T, Key::B] {
        let c = h.key_mut(key);
        c.curve = PolarSpline::rectangle(0.5, 0.2, points)?;
        c.layers.parametrization = Parametrization::Cartesian;
        c.layers.paint_gradient(LayerKind::Colour, &rainbow)?;
        c.layers.paint_gradient(
            LayerKind::Intensity,
            &Gradient::Polar(vec![
                ColourStop {
                    at: 0.0,
                    rgb: [1.0; 3],
                },
                ColourStop {
                    at: 0.7,
                    rgb: [0.8; 3],
                },
                ColourStop {
                    at: 1.0,
                    rgb: [0.0; 3],
                },
            ]),
        )?;
    }
    let n = h.key_mut(Key::N);
    n.layers.parametrization = Parametrization::Cartesian;
    n.layers
        .paint_gradient(LayerKind::Intensity, &polar_fade([1.0; 3]))?;
    Ok(h)
}

/// Fig. 2.9: a bitmap smiley in the intensity layer inside a circle; editing the curve
/// (an hourglass) deforms it.
fn smiley(points: usize) -> Result<Highlight> {
    let mut h = one_curve(PolarSpline::circle(0.25, points)?)?;
    let mut layers = Layers::uniform(
        DEFAULT_LAYER_SIZE,
        Parametrization::Cartesian,
        [1.0, 0.9, 0.3],
        0.0,
    )?;
    // Drawn upright as the object shows it (right, up), then put on the plane.
    let upright = |p: [f64; 2]| crate::highlight::image_to_plane(p);
    let face: Vec<[f64; 2]> = (0..64)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 64.0;
            upright([0.85 * t.cos(), 0.85 * t.sin()])
        })
        .collect();
    layers.paint_brush(LayerKind::Intensity, &face, 0.08, [1.0; 3], 0.6)?;
    // The eyes above the centre, the smile below.
    layers.paint_brush(
        LayerKind::Intensity,
        &[upright([-0.3, 0.3]), upright([0.3, 0.3])],
        0.12,
        [1.0; 3],
        0.6,
    )?;
    let smile: Vec<[f64; 2]> = (0..24)
        .map(|k| {
            let t = std::f64::consts::PI * (0.15 + 0.7 * k as f64 / 23.0);
            upright([0.45 * t.cos(), -0.45 * t.sin()])
        })
        .collect();
    layers.paint_brush(LayerKind::Intensity, &smile, 0.07, [1.0; 3], 0.6)?;
    for key in Key::ALL {
        h.key_mut(key).layers = layers.clone();
    }
    Ok(h)
}

fn keys_of(key: &Option<String>) -> Result<Vec<Key>> {
    match key {
        None => Ok(Key::ALL.to_vec()),
        Some(k) => Ok(vec![Key::parse(k)?]),
    }
}

fn layer_kind(l: LayerName) -> LayerKind {
    match l {
        LayerName::Colour => LayerKind::Colour,
        LayerName::Intensity => LayerKind::Intensity,
    }
}

fn stops(s: &[GradientStop]) -> Vec<ColourStop> {
    s.iter()
        .map(|s| ColourStop {
            at: s.at,
            rgb: s.rgb,
        })
        .collect()
}

/// Applies one edit. On error the model is unchanged.
pub fn apply(h: &mut Highlight, edit: &HighlightEdit) -> Result<()> {
    let mut next = h.clone();
    match edit {
        HighlightEdit::Scale { factor, key } => {
            for k in keys_of(key)? {
                let c = next.key_mut(k);
                c.curve = c.curve.scaled(*factor)?;
            }
        }
        HighlightEdit::SetShape {
            shape: s,
            points,
            key,
        } => {
            let curve = shape_with_points(s, *points)?;
            for k in keys_of(key)? {
                next.key_mut(k).curve = curve.clone();
            }
        }
        HighlightEdit::FitStroke {
            key,
            points,
            arc_rad,
        } => {
            let k = Key::parse(key)?;
            let c = next.key_mut(k);
            c.curve = c.curve.fit_stroke(points, arc_rad.map(|a| (a[0], a[1])))?;
        }
        HighlightEdit::Gradient {
            kind,
            stops: s,
            angle_deg,
            layer,
            key,
        } => {
            let g = gradient_of(*kind, s, *angle_deg);
            for k in keys_of(key)? {
                next.key_mut(k)
                    .layers
                    .paint_gradient(layer_kind(*layer), &g)?;
            }
        }
        HighlightEdit::Brush {
            points,
            radius,
            rgb,
            hardness,
            layer,
            key,
        } => {
            for k in keys_of(key)? {
                next.key_mut(k).layers.paint_brush(
                    layer_kind(*layer),
                    points,
                    *radius,
                    *rgb,
                    *hardness,
                )?;
            }
        }
        HighlightEdit::Filter { filter, size, key } => {
            let f = filter_of(*filter, *size)?;
            for k in keys_of(key)? {
                next.key_mut(k).layers.filter(f)?;
            }
        }
        HighlightEdit::ImportLayer { png, layer, key } => {
            let (w, hgt, px) = decode_png("png", png)?;
            for k in keys_of(key)? {
                next.key_mut(k)
                    .layers
                    .import(layer_kind(*layer), w, hgt, &px)?;
            }
        }
        HighlightEdit::SetParametrization {
            parametrization,
            key,
        } => {
            for k in keys_of(key)? {
                next.key_mut(k).layers.parametrization = match parametrization {
                    LayerParametrization::Polar => Parametrization::Polar,
                    LayerParametrization::Cartesian => Parametrization::Cartesian,
                };
            }
        }
        HighlightEdit::SetDiffuse { rgb } => next.kd = *rgb,
        HighlightEdit::SetSpecularScale { value } => next.specular_scale = *value,
    }
    next.validate()?;
    *h = next;
    Ok(())
}

/// A preset outline with `points` control points (3 to MAX_POINTS).
fn shape_with_points(s: &ShapePreset, points: u32) -> Result<PolarSpline> {
    if !(3..=crate::highlight::MAX_POINTS as u32).contains(&points) {
        return Err(bad(
            "points",
            format!("{points} must be in 3..={}", crate::highlight::MAX_POINTS),
        ));
    }
    shape(s, points as usize)
}

/// A gradient edit's gradient: polar, or linear at `angle_deg`.
fn gradient_of(kind: GradientKind, s: &[GradientStop], angle_deg: f64) -> Gradient {
    match kind {
        GradientKind::Polar => Gradient::Polar(stops(s)),
        GradientKind::Linear => Gradient::Linear {
            angle_rad: angle_deg.to_radians(),
            stops: stops(s),
        },
    }
}

/// A filter edit's filter; a box radius is a whole number of texels ≥ 1.
fn filter_of(filter: FilterKind, size: f64) -> Result<Filter> {
    Ok(match filter {
        FilterKind::Gaussian => Filter::Gaussian { sigma_px: size },
        FilterKind::Box => {
            if !(size.is_finite() && size >= 1.0 && size.fract() == 0.0) {
                return Err(bad(
                    "size",
                    format!("{size}: a box radius is a whole number of texels >= 1"),
                ));
            }
            Filter::Box {
                radius_px: size as usize,
            }
        }
    })
}
