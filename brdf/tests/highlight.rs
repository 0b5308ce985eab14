//! The highlight model: the sketching plane's frame (degenerate frames included), the
//! polar spline and its presets, the distance field, the layers and their edits, the
//! blending of key configurations (continuous over the whole hemisphere) and stroke
//! fitting, each checked against what it must give.

use std::f64::consts::{PI, TAU};

use brdf::analytic::Brdf as _;
use brdf::geometry::Vec3;
use brdf::highlight::{
    ColourStop, ControlPoint, Filter, Gradient, Highlight, Key, LayerKind, Layers, LightingConfig,
    Parametrization, PolarSpline, SketchFrame,
};

fn dir(theta_deg: f64, phi_deg: f64) -> Vec3 {
    Vec3::from_spherical(theta_deg.to_radians(), phi_deg.to_radians())
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn the_sketching_frame_is_orthonormal_and_the_mirror_direction_projects_to_the_centre() {
    let mut lights = vec![
        dir(0.0, 0.0),
        dir(89.9, 0.0),
        dir(89.9, 180.0),
        dir(89.9, 90.0),
    ];
    for t in [10.0, 35.0, 60.0, 85.0] {
        for p in [0.0, 45.0, 130.0, 270.0] {
            lights.push(dir(t, p));
        }
    }
    // Grazing along ±t: the mirror direction is (nearly) parallel to t.
    lights.push(Vec3::new(-1.0, 0.0, 1e-12).normalized());
    lights.push(Vec3::new(1.0, 0.0, 1e-12).normalized());
    for l in lights {
        let f = SketchFrame::new(l);
        for (a, b, want) in [
            (f.x, f.x, 1.0),
            (f.y, f.y, 1.0),
            (f.mirror, f.mirror, 1.0),
            (f.x, f.y, 0.0),
            (f.x, f.mirror, 0.0),
            (f.y, f.mirror, 0.0),
        ] {
            assert!(close(a.dot(b), want, 1e-9), "{l:?}: {f:?}");
        }
        // r_l = 2(n·l)n − l.
        assert!(close(f.mirror.z, l.z, 1e-12) && close(f.mirror.x, -l.x, 1e-12));
        let centre = f.project(f.mirror).expect("in front");
        assert!(centre.rho < 1e-9);
        // Behind the plane there is no highlight.
        assert!(f.project(-f.mirror).is_none());
        // ρ = |v − (v·r)r| = sin of the angle to the mirror direction.
        let v = (f.mirror * 0.8 + f.x * 0.6).normalized();
        let p = f.project(v).expect("in front");
        assert!(
            close(p.rho, 0.6, 1e-9) && close(p.theta_rad, 0.0, 1e-9),
            "{p:?}"
        );
        let v = (f.mirror * 0.8 + f.y * 0.6).normalized();
        assert!(close(
            f.project(v).expect("front").theta_rad,
            PI / 2.0,
            1e-9
        ));
    }
    // At normal incidence the frame is x = t × n = −b, y = n × x = t.
    let f = SketchFrame::new(dir(0.0, 0.0));
    assert!(
        close(f.x.y, -1.0, 1e-12) && close(f.y.x, 1.0, 1e-12),
        "{f:?}"
    );
}

#[test]
fn the_polar_spline_interpolates_its_points_and_reproduces_its_presets() {
    let circle = PolarSpline::circle(0.3, 24).expect("circle");
    for k in 0..100 {
        let t = TAU * k as f64 / 100.0;
        assert!(close(circle.radius(t), 0.3, 1e-12));
    }
    let ellipse = PolarSpline::ellipse(0.4, 0.2, 40).expect("ellipse");
    let star = PolarSpline::star(5, 0.1, 0.4, 40).expect("star");
    let rect = PolarSpline::rectangle(0.6, 0.2, 40).expect("rectangle");
    let clover = PolarSpline::petals(4, 0.05, 0.3, 40).expect("petals");
    for (name, spline, truth, tol) in [
        (
            "ellipse",
            &ellipse,
            Box::new(|t: f64| 0.08 / ((0.2 * t.cos()).powi(2) + (0.4 * t.sin()).powi(2)).sqrt())
                as Box<dyn Fn(f64) -> f64>,
            2e-3,
        ),
        (
            "petals",
            &clover,
            Box::new(|t: f64| 0.05 + 0.25 * 0.5 * (1.0 + (4.0 * t).cos())),
            2e-3,
        ),
        (
            "rectangle",
            &rect,
            Box::new(|t: f64| (0.3 / t.cos().abs().max(1e-12)).min(0.1 / t.sin().abs().max(1e-12))),
            4e-3,
        ),
    ] {
        for p in spline.points() {
            assert!(
                close(spline.radius(p.theta_rad), truth(p.theta_rad), 1e-9),
                "{name} at a point"
            );
        }
        for k in 0..720 {
            let t = TAU * (k as f64 + 0.5) / 720.0;
            assert!(
                close(spline.radius(t), truth(t), tol),
                "{name} at {t}: {} vs {}",
                spline.radius(t),
                truth(t)
            );
        }
    }
    // A star's tips and notches are control points with different one-sided tangents.
    assert!(close(star.radius(0.0), 0.4, 1e-9));
    assert!(close(star.radius(TAU / 10.0), 0.1, 1e-9));
    let corner = star
        .points()
        .iter()
        .find(|p| p.theta_rad.abs() < 1e-9)
        .expect("tip");
    assert!(
        corner.tangent_left > 0.0 && corner.tangent_right < 0.0,
        "{corner:?}"
    );
    // The spline is periodic and continuous across 2π.
    assert!(close(clover.radius(TAU - 1e-9), clover.radius(0.0), 1e-6));
    // Homothety scales every radius.
    let small = clover.scaled(0.5).expect("scaled");
    for k in 0..50 {
        let t = k as f64 * 0.13;
        assert!(close(small.radius(t), 0.5 * clover.radius(t), 1e-12));
    }
    // Bad curves are refused by name.
    assert!(PolarSpline::new(vec![]).is_err());
    let p = |t: f64, r: f64| ControlPoint {
        theta_rad: t,
        radius: r,
        tangent_left: 0.0,
        tangent_right: 0.0,
    };
    assert!(PolarSpline::new(vec![p(0.0, 0.1), p(1.0, -0.1), p(2.0, 0.1)]).is_err());
    assert!(PolarSpline::new(vec![p(0.0, 0.1), p(TAU, 0.1), p(2.0, 0.1)]).is_err());
    assert!(PolarSpline::new(vec![p(0.0, 0.1), p(1.0, f64::NAN), p(2.0, 0.1)]).is_err());
    assert!(clover.scaled(0.0).is_err());
}

fn gradient_config(curve: PolarSpline, rgb: [f32; 3]) -> LightingConfig {
    let mut layers = Layers::uniform(32, Parametrization::Polar, [1.0; 3], 1.0).expect("layers");
    layers
        .paint_gradient(
            LayerKind::Colour,
            &Gradient::Polar(vec![
                ColourStop { at: 0.0, rgb },
                ColourStop {
                    at: 1.0,
                    rgb: [0.0; 3],
                },
            ]),
        )
        .expect("gradient");
    LightingConfig { curve, layers }
}

#[test]
fn the_highlight_lives_inside_its_shape_around_the_mirror_direction() {
    let h = Highlight::replicated(
        gradient_config(
            PolarSpline::circle(0.3, 20).expect("circle"),
            [1.0, 0.5, 0.25],
        ),
        [0.2, 0.2, 0.2],
        10.0,
    );
    for l in [dir(0.0, 0.0), dir(30.0, 40.0), dir(60.0, 200.0)] {
        let f = SketchFrame::new(l);
        let at = |rho: f64, theta: f64| {
            let v =
                f.mirror * (1.0 - rho * rho).sqrt() + (f.x * theta.cos() + f.y * theta.sin()) * rho;
            h.highlight(l, v)
        };
        let centre = at(0.0, 0.0);
        assert!(
            centre[0] > 0.95 && close(centre[1] / centre[0], 0.5, 0.02),
            "{centre:?}"
        );
        // The polar gradient falls to black on the curve; nothing outside it.
        assert!(at(0.15, 1.0)[0] < centre[0] && at(0.15, 1.0)[0] > 0.3);
        assert!(at(0.31, 2.0) == [0.0; 3] && at(0.5, 0.5) == [0.0; 3]);
        // ρ adds the diffuse term; below the horizon it is 0.
        let rho = h.eval(l, f.mirror);
        assert!(close(rho[0], 0.2 / PI + 10.0 * centre[0], 1e-9));
    }
    assert_eq!(h.eval(dir(120.0, 0.0), dir(0.0, 0.0)), [0.0; 3]);
    assert_eq!(h.eval(dir(30.0, 0.0), dir(100.0, 0.0)), [0.0; 3]);
}

#[test]
fn key_configurations_blend_continuously_over_the_whole_hemisphere() {
    // The four-leaf clover of Fig. 2.6: green at n, blue at t, red at b, larger at t, b.
    let clover = PolarSpline::petals(4, 0.05, 0.25, 40).expect("clover");
    let mut h = Highlight::replicated(
        gradient_config(clover.clone(), [0.0, 1.0, 0.0]),
        [0.0; 3],
        1.0,
    );
    *h.key_mut(Key::T) = gradient_config(clover.scaled(1.5).expect("scaled"), [0.0, 0.0, 1.0]);
    *h.key_mut(Key::B) = gradient_config(clover.scaled(1.5).expect("scaled"), [1.0, 0.0, 0.0]);
    // Weights: 1 at their own key, sum 1, continuous.
    for key in Key::ALL {
        let w = Key::weights(key.dir_local());
        assert_eq!(w[key.index()], 1.0);
        assert!(close(w.iter().sum::<f64>(), 1.0, 1e-12));
    }
    // At each key the highlight is that key's colour.
    let centre_colour = |l: Vec3| h.highlight(l, SketchFrame::new(l).mirror);
    let near_t = centre_colour(Vec3::new(1.0, 0.0, 1e-3).normalized());
    // (The gradient's first texel row sits half a texel from the centre: 0.98.)
    assert!(
        near_t[2] > 0.97 && near_t[1] < 1e-5 && near_t[0] == 0.0,
        "{near_t:?}"
    );
    let at_n = centre_colour(dir(0.0, 0.0));
    assert!(
        at_n[1] > 0.97 && at_n[0] == 0.0 && at_n[2] == 0.0,
        "{at_n:?}"
    );
    // Between n and b it mixes (Fig. 2.6(c): yellow).
    let mid = centre_colour(dir(45.0, 90.0));
    assert!(
        close(mid[0], mid[1], 1e-9) && mid[0] > 0.45 && mid[2] < 1e-12,
        "{mid:?}"
    );
    // Continuity: along random paths over the hemisphere, a step of δ in l moves the
    // blended radius and the centre colour by O(δ), across the axes and key directions too.
    let mut rng = brdf::rng::SplitMix64::new(9);
    let mut worst = 0.0f64;
    for _ in 0..2000 {
        let l = dir(rng.uniform() * 89.0, rng.uniform() * 360.0);
        let step = Vec3::new(
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
        ) * 2e-5;
        let l2 = (l + step).normalized();
        if l2.z <= 0.0 {
            continue;
        }
        let delta = (l2 - l).length();
        let theta = rng.uniform() * TAU;
        let dr = (h.radius(l2, theta) - h.radius(l, theta)).abs();
        let c1 = centre_colour(l);
        let c2 = centre_colour(l2);
        let dc = (0..3).map(|k| (c1[k] - c2[k]).abs()).fold(0.0, f64::max);
        worst = worst.max(dr / delta).max(dc / delta);
    }
    // |∂w/∂l| ≤ 2 and the radii and colours are bounded: the ratio stays small.
    assert!(worst < 4.0, "largest change per unit of l: {worst}");
}

#[test]
fn a_stroke_is_fitted_by_least_squares_to_the_whole_curve_or_one_arc() {
    let circle = PolarSpline::circle(0.2, 24).expect("circle");
    // A stroke along an ellipse replaces the whole curve.
    let truth = PolarSpline::ellipse(0.3, 0.15, 64).expect("ellipse");
    let stroke: Vec<[f64; 2]> = (0..200)
        .map(|k| {
            let t = TAU * k as f64 / 200.0;
            let r = truth.radius(t);
            [r * t.cos(), r * t.sin()]
        })
        .collect();
    let fitted = circle.fit_stroke(&stroke, None).expect("fit");
    for k in 0..360 {
        let t = TAU * k as f64 / 360.0;
        assert!(close(fitted.radius(t), truth.radius(t), 2e-3), "at {t}");
    }
    // On one arc only: the rest of the circle stays, and so does continuity.
    let arc = (0.0, PI / 2.0);
    let bump: Vec<[f64; 2]> = (0..50)
        .map(|k| {
            let t = arc.1 * k as f64 / 49.0;
            let r = 0.2 + 0.1 * (2.0 * t).sin();
            [r * t.cos(), r * t.sin()]
        })
        .collect();
    let edited = circle.fit_stroke(&bump, Some(arc)).expect("arc fit");
    assert!(
        close(edited.radius(PI / 4.0), 0.3, 0.01),
        "{}",
        edited.radius(PI / 4.0)
    );
    for k in 0..100 {
        let t = PI * 0.6 + 1.3 * PI * k as f64 / 100.0;
        assert!(
            close(edited.radius(t), 0.2, 1e-12),
            "outside the arc at {t}"
        );
    }
    assert!(close(edited.radius(1e-9), edited.radius(TAU - 1e-9), 1e-6));
    // Not enough stroke in the arc, or no control point in it: errors that say so.
    let e = circle.fit_stroke(&[[0.0, -0.2]], Some(arc)).unwrap_err();
    assert!(e.to_string().contains("stroke"), "{e}");
    let e = circle.fit_stroke(&bump, Some((0.01, 0.02))).unwrap_err();
    assert!(e.to_string().contains("arc"), "{e}");
}

#[test]
fn layer_edits_paint_blur_and_import() {
    let mut layers =
        Layers::uniform(16, Parametrization::Cartesian, [1.0; 3], 0.0).expect("layers");
    // A hard brush dab at the centre lights the centre only.
    layers
        .paint_brush(LayerKind::Intensity, &[[0.0, 0.0]], 0.3, [1.0; 3], 1.0)
        .expect("brush");
    assert!(close(layers.sample(0.0, 0.0)[0], 1.0, 1e-6));
    assert_eq!(layers.sample(0.9, 1.0), [0.0; 3]);
    // Blurring keeps the total and spreads it.
    let before: f32 = layers.intensity.iter().sum();
    layers
        .filter(Filter::Gaussian { sigma_px: 1.5 })
        .expect("blur");
    let after: f32 = layers.intensity.iter().sum();
    assert!(
        (before - after).abs() < 0.02 * before,
        "{before} vs {after}"
    );
    assert!(layers.sample(0.0, 0.0)[0] < 1.0 && layers.sample(0.45, 0.0)[0] > 0.0);
    layers.filter(Filter::Box { radius_px: 1 }).expect("box");
    assert!(layers.filter(Filter::Gaussian { sigma_px: -1.0 }).is_err());
    // An image replaces the colour layer, resampled.
    let img: Vec<[f32; 3]> = (0..4 * 4)
        .map(|k| {
            if k % 4 < 2 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect();
    layers
        .import(LayerKind::Colour, 4, 4, &img)
        .expect("import");
    // Upright as the object shows it: the image's left (red) lies towards +y of the
    // plane, its right (blue) towards −y; on this 16² Cartesian layer texel (i, j)
    // covers plane (2u − 1, 2v − 1).
    let texel = |p: [f64; 2]| {
        let [x, y] = brdf::highlight::image_to_plane(p);
        let (i, j) = (
            ((x + 1.0) / 2.0 * 16.0) as usize,
            ((y + 1.0) / 2.0 * 16.0) as usize,
        );
        layers.colour[j.min(15) * 16 + i.min(15)]
    };
    assert!(texel([-0.9, 0.0])[0] > 0.99, "{:?}", texel([-0.9, 0.0]));
    assert!(texel([0.9, 0.0])[2] > 0.99, "{:?}", texel([0.9, 0.0]));
    assert_eq!(
        brdf::highlight::plane_to_image(brdf::highlight::image_to_plane([0.3, -0.7])),
        [0.3, -0.7]
    );
    assert!(layers.import(LayerKind::Colour, 4, 4, &img[..3]).is_err());
    // A linear gradient runs along its direction.
    layers
        .paint_gradient(
            LayerKind::Colour,
            &Gradient::Linear {
                angle_rad: 0.0,
                stops: vec![
                    ColourStop {
                        at: 0.0,
                        rgb: [0.0; 3],
                    },
                    ColourStop {
                        at: 1.0,
                        rgb: [1.0; 3],
                    },
                ],
            },
        )
        .expect("gradient");
    let (left, right) = (layers.colour[8 * 16], layers.colour[8 * 16 + 15]);
    assert!(left[0] < 0.1 && right[0] > 0.9, "{left:?} {right:?}");
    assert!(
        layers
            .paint_gradient(LayerKind::Colour, &Gradient::Polar(vec![]))
            .is_err()
    );
}

#[test]
fn the_asset_round_trips_fits_the_thesis_budget_and_refuses_damage_by_name() {
    use brdf::highlight_asset::{PRESETS, apply, from_asset, preset, to_asset};
    for name in PRESETS {
        let h = preset(name, 40).expect("preset");
        let asset = to_asset(&h, Some(name.into())).expect("asset");
        let json = serde_json::to_vec_pretty(&asset).expect("json");
        // Thesis: 3 keys, ≤ 60 points and the textures in under 40 KB.
        assert!(json.len() < 40 * 1024, "{name}: {} bytes", json.len());
        let back = from_asset(&serde_json::from_slice(&json).expect("parse")).expect("valid");
        // Layers are 8-bit in the file: after one trip the model is stable.
        let again = to_asset(&back, Some(name.into())).expect("asset");
        assert_eq!(again, asset, "{name}");
        for k in Key::ALL {
            assert_eq!(back.key(k).curve, h.key(k).curve, "{name} curve");
            for (a, b) in back
                .key(k)
                .layers
                .intensity
                .iter()
                .zip(&h.key(k).layers.intensity)
            {
                assert!((a - b).abs() <= 0.5 / 255.0 + 1e-6);
            }
        }
    }
    let clover = to_asset(&preset("clover", 40).expect("clover"), None).expect("asset");
    assert_ne!(
        clover.keys[0].layers.colour_png,
        clover.keys[1].layers.colour_png
    );
    // Damage is refused, naming the place.
    let mut bad = clover.clone();
    bad.keys[1].layers.colour_png = "not base64!".into();
    let e = from_asset(&bad).unwrap_err().to_string();
    assert!(e.contains("keys[t].layers.colour_png"), "{e}");
    let mut bad = clover.clone();
    bad.keys[2].curve.truncate(2);
    assert!(
        from_asset(&bad)
            .unwrap_err()
            .to_string()
            .contains("keys[b].curve")
    );
    let mut bad = clover.clone();
    bad.keys.swap(0, 1);
    assert!(
        from_asset(&bad)
            .unwrap_err()
            .to_string()
            .contains("n, t, b")
    );
    let mut bad = clover.clone();
    bad.keys[0].layers.size = 64;
    assert!(
        from_asset(&bad)
            .unwrap_err()
            .to_string()
            .contains("size 64")
    );
    // Edits: a failed edit leaves the model as it was.
    let mut h = preset("circle", 40).expect("circle");
    let before = h.clone();
    let e = apply(
        &mut h,
        &proto::HighlightEdit::Scale {
            factor: -1.0,
            key: None,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("scale"), "{e}");
    assert_eq!(h, before);
    apply(
        &mut h,
        &proto::HighlightEdit::Scale {
            factor: 0.5,
            key: Some("t".into()),
        },
    )
    .expect("scale");
    assert!((h.key(Key::T).curve.radius(1.0) - 0.1).abs() < 1e-12);
    assert!((h.key(Key::N).curve.radius(1.0) - 0.2).abs() < 1e-12);
    let e = apply(
        &mut h,
        &proto::HighlightEdit::Scale {
            factor: 0.5,
            key: Some("q".into()),
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("\"q\""), "{e}");
}
