//! The sketching plane oriented like the object it is shown on.

/// The sketching plane shows what the object shows: a white image with a red mark in
/// its upper-left quadrant, imported into a circle highlight, lands up and left on the
/// canvas, and up and left of the highlight's centre on the rendered sphere.
#[test]
fn the_sketching_plane_is_oriented_like_the_object() {
    use brdf::highlight::Key;
    let side = 32usize;
    let mut img = image::RgbImage::from_pixel(side as u32, side as u32, image::Rgb([255; 3]));
    for y in 4..12 {
        for x in 4..12 {
            img.put_pixel(x, y, image::Rgb([255, 0, 0]));
        }
    }
    let path = std::env::temp_dir().join(format!("specula-mark-{}.png", std::process::id()));
    img.save(&path).expect("png");
    let png = client::png_base64_of_image(&path).expect("base64");
    let _ = std::fs::remove_file(&path);
    let mut model = brdf::highlight_asset::preset("circle", 40).expect("circle");
    brdf::highlight_asset::apply(
        &mut model,
        &proto::HighlightEdit::ImportLayer {
            png,
            layer: proto::LayerName::Colour,
            key: None,
        },
    )
    .expect("import");

    // Where red sits against the centre of what is lit, in (right, up) pixels.
    let red_offset = |w: usize, h: usize, lit_above: f64, px: &dyn Fn(usize, usize) -> [u8; 3]| {
        let (mut lit, mut red) = (([0.0f64; 2], 0.0f64), ([0.0f64; 2], 0.0f64));
        for y in 0..h {
            for x in 0..w {
                let [r, g, b] = px(x, y);
                let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
                if r + g + b > lit_above {
                    lit.0[0] += x as f64;
                    lit.0[1] += y as f64;
                    lit.1 += 1.0;
                }
                if r > 40.0 && r > g + 60.0 && r > b + 60.0 {
                    red.0[0] += x as f64;
                    red.0[1] += y as f64;
                    red.1 += 1.0;
                }
            }
        }
        assert!(red.1 > 3.0 && lit.1 > 10.0, "red {red:?}, lit {lit:?}");
        [
            red.0[0] / red.1 - lit.0[0] / lit.1,
            -(red.0[1] / red.1 - lit.0[1] / lit.1),
        ]
    };
    let n = 128;
    let canvas = client::studio::plane_picture(&model, Key::N, n);
    // Outside the curve the canvas is grey 24 (a sum of 72).
    let on_canvas = red_offset(n, n, 150.0, &|x, y| {
        let k = (y * n + x) * 4;
        [canvas[k], canvas[k + 1], canvas[k + 2]]
    });
    assert!(
        on_canvas[0] < -2.0 && on_canvas[1] > 2.0,
        "the mark is up and left on the canvas: {on_canvas:?}"
    );
    let renderer = render::Renderer::new();
    let sphere = |m: brdf::highlight::Highlight| {
        renderer
            .strip(
                &[std::sync::Arc::new(render::RenderMaterial::Highlight(
                    std::sync::Arc::new(m),
                ))],
                proto::ScenePreset::Sphere,
                proto::LightPreset::Sun,
                192,
            )
            .expect("render")
            .0
    };
    let shot = sphere(model);
    // The diffuse sphere is below a sum of ~400; the highlight above.
    let on_sphere = red_offset(192, 192, 600.0, &|x, y| {
        let p = shot.get_pixel(x as u32, y as u32);
        [p[0], p[1], p[2]]
    });
    assert!(
        on_sphere[0] < -1.0 && on_sphere[1] > 1.0,
        "the mark is up and left on the sphere: {on_sphere:?}"
    );
    eprintln!("red mark offset: canvas {on_canvas:?} px, sphere {on_sphere:?} px");
}
