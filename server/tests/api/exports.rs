//! Exports: a material (its fit, or its measurement) as an RGL `.bsdf` file that Specula's
//! reader (and Mitsuba 3's `measured` plugin) loads, cached by version, with an ETag.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_material_and_its_measurement_export_as_rgl_files() {
    let st = state("export", |_| {}).await;
    let (_, _, body) = send(&st, upload(text_measurement(0.3))).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let id = fit_job(
        &st,
        serde_json::json!({"measurement": info.id, "kind": "analytic", "model": "ggx"}),
    )
    .await
    .material
    .expect("material");
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{id}"))).await;
    let material: Material = serde_json::from_slice(&body).expect("material");

    let (status, headers, bytes) = send(&st, get(&format!("/v1/materials/{id}/export.bsdf"))).await;
    assert_eq!(
        status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&bytes)
    );
    assert_eq!(headers[header::CONTENT_TYPE], "application/octet-stream");
    assert!(
        headers[header::CONTENT_DISPOSITION]
            .to_str()
            .is_ok_and(|d| d.contains(&format!("{id}-v1.bsdf"))),
        "{headers:?}"
    );
    let back = brdf::measured::rgl::RglBrdf::parse(&bytes).expect("an RGL file");
    assert!(
        back.description
            .as_deref()
            .is_some_and(|d| d.contains(id.as_str()))
    );
    let fit = render::RenderMaterial::from_document(&material.document).expect("renderable");
    for (ti, to, dphi) in [
        (0.3, 0.4, 3.0),
        (0.6, 0.6, std::f64::consts::PI),
        (0.2, 0.9, 1.5),
    ] {
        let l = brdf::geometry::Vec3::from_spherical(ti, 0.0);
        let v = brdf::geometry::Vec3::from_spherical(to, dphi);
        let (want, got) = (fit.brdf(l, v), back.eval(l, v));
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() <= 0.02 * want[c] + 1e-4,
                "({ti}, {to}, {dphi}) channel {c}: {} exported, {} fitted",
                got[c],
                want[c]
            );
        }
    }
    // Again: the same bytes from the cache, and 304 on the ETag.
    let etag = headers[header::ETAG].clone();
    let (_, again_headers, again) =
        send(&st, get(&format!("/v1/materials/{id}/export.bsdf"))).await;
    assert_eq!(
        (again == bytes, &again_headers[header::ETAG]),
        (true, &etag)
    );
    let mut conditional = get(&format!("/v1/materials/{id}/export.bsdf"));
    conditional
        .headers_mut()
        .insert(header::IF_NONE_MATCH, etag.clone());
    let (status, _, _) = send(&st, conditional).await;
    assert_eq!(status, StatusCode::NOT_MODIFIED);

    // The measurement, the same way.
    let (status, headers, measured) = send(
        &st,
        get(&format!("/v1/materials/{id}/export.bsdf?measured=true")),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&measured)
    );
    assert!(
        headers[header::CONTENT_DISPOSITION]
            .to_str()
            .is_ok_and(|d| d.contains("-measured.bsdf"))
    );
    brdf::measured::rgl::RglBrdf::parse(&measured).expect("an RGL file");

    // Refused: an unknown material, a bad version, an unknown parameter.
    for (uri, want) in [
        (
            "/v1/materials/nope/export.bsdf".to_string(),
            StatusCode::NOT_FOUND,
        ),
        (
            format!("/v1/materials/{id}/export.bsdf?version=0"),
            StatusCode::BAD_REQUEST,
        ),
        (
            format!("/v1/materials/{id}/export.bsdf?version=9"),
            StatusCode::NOT_FOUND,
        ),
        (
            format!("/v1/materials/{id}/export.bsdf?lang=glsl"),
            StatusCode::BAD_REQUEST,
        ),
    ] {
        let (status, headers, _) = send(&st, get(&uri)).await;
        assert_eq!(status, want, "{uri}");
        assert_eq!(
            headers[header::CONTENT_TYPE],
            proto::problem::PROBLEM_CONTENT_TYPE,
            "{uri}"
        );
    }
}

/// The OpenPBR approximation: its Elog beside the material's own, cached by version
/// with an ETag, and written as MaterialX, glTF and USD from the same parameters.
/// (That studio tools accept the files is checked by the tools themselves:
/// tests/reference/exports_check.py in the test command.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_material_exports_through_its_openpbr_approximation() {
    let st = state("interchange", |_| {}).await;
    let material = fitted_material(&st).await;
    let id = material.id.to_string();
    let (status, headers, body) = send(&st, get(&format!("/v1/materials/{id}/interchange"))).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let approx: proto::Interchange = serde_json::from_slice(&body).expect("interchange");
    assert_eq!(approx.model, "open_pbr_surface");
    assert_eq!(approx.mapping, proto::InterchangeMapping::Fitted);
    // The material's own Elog is the one its document reports, and the approximation's
    // is measured against the same measurement: recomputed here from the parameters.
    assert_eq!(approx.material_elog, material.document.elog().0);
    let bytes = st
        .store
        .measurement_bytes(material.measurement.as_deref().expect("measured"))
        .await
        .expect("bytes");
    let m = brdf::Measurement::read(std::io::Cursor::new(bytes)).expect("measurement");
    let samples = brdf::fidelity::ElogSamples::from_measurement(&m);
    let again = samples
        .elog_of_brdf(&|l, v| brdf::interchange::eval(&approx.surface, l, v))
        .expect("directions")
        .overall;
    let elog = approx.elog.expect("an Elog against the measurement");
    assert!(
        (again - elog).abs() <= 1e-9 * elog.max(1e-12),
        "{again} vs {elog}"
    );
    // A GGX-like measurement: the approximation renders it about as well as the fit.
    assert!(elog < 0.05, "{approx:?}");
    let etag = headers[header::ETAG].clone();
    let mut conditional = get(&format!("/v1/materials/{id}/interchange"));
    conditional
        .headers_mut()
        .insert(header::IF_NONE_MATCH, etag.clone());
    let (status, _, _) = send(&st, conditional).await;
    assert_eq!(status, StatusCode::NOT_MODIFIED);

    for (format, query, head, content_type) in [
        ("mtlx", "", "<?xml", "application/xml"),
        (
            "mtlx",
            "?shader=standard_surface",
            "<?xml",
            "application/xml",
        ),
        ("gltf", "", "glTF", "model/gltf-binary"),
        ("usd", "", "#usda 1.0", "text/plain; charset=utf-8"),
    ] {
        let uri = format!("/v1/materials/{id}/export/{format}{query}");
        let (status, headers, file) = send(&st, get(&uri)).await;
        assert_eq!(
            status,
            StatusCode::OK,
            "{uri}: {}",
            String::from_utf8_lossy(&file)
        );
        assert_eq!(headers[header::CONTENT_TYPE], content_type, "{uri}");
        assert!(file.starts_with(head.as_bytes()), "{uri}");
        assert!(headers.contains_key(header::ETAG), "{uri}");
        let text = String::from_utf8_lossy(&file);
        let base = approx.surface.base_color[0];
        match format {
            "mtlx" if query.is_empty() => assert!(text.contains("<open_pbr_surface"), "{text}"),
            "mtlx" => assert!(text.contains("<standard_surface"), "{text}"),
            "usd" => assert!(
                text.contains("UsdPreviewSurface")
                    && text.contains("ND_open_pbr_surface_surfaceshader"),
                "{text}"
            ),
            _ => {
                // The glb's JSON chunk carries the same base colour and the errors.
                let len = u32::from_le_bytes(file[12..16].try_into().expect("4 bytes")) as usize;
                let doc: serde_json::Value =
                    serde_json::from_slice(&file[20..20 + len]).expect("json");
                let got = doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"][0]
                    .as_f64()
                    .expect("base colour");
                assert!((got - base).abs() < 1e-6, "{got} vs {base}");
                assert_eq!(
                    doc["materials"][0]["extras"]["specula"]["elog"].as_f64(),
                    Some(elog)
                );
            }
        }
    }
    // Unknown formats and misplaced shaders are refused by name.
    let p = expect_problem(
        &st,
        get(&format!("/v1/materials/{id}/export/fbx")),
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert!(p.detail.contains("fbx"), "{p:?}");
    let p = expect_problem(
        &st,
        get(&format!(
            "/v1/materials/{id}/export/gltf?shader=standard_surface"
        )),
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert!(p.detail.contains("shader"), "{p:?}");
    expect_problem(
        &st,
        get("/v1/materials/nope/export/gltf"),
        StatusCode::NOT_FOUND,
    )
    .await;
}

/// A highlight exports too: its approximation is judged against the highlight itself
/// (it has no measurement), and each file has an ETag of its own.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_highlight_exports_through_its_openpbr_approximation() {
    let st = state("interchange-highlight", |_| {}).await;
    let h: proto::HighlightRecord =
        create_highlight(&st, serde_json::json!({"preset": "clover"})).await;
    let (status, headers, body) =
        send(&st, get(&format!("/v1/highlights/{}/interchange", h.id))).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let approx: proto::Interchange = serde_json::from_slice(&body).expect("interchange");
    assert_eq!((approx.elog, approx.material_elog), (None, None));
    // Checked here against the highlight as Specula renders it, on pairs of its own.
    let highlight = render::RenderMaterial::from_highlight(&h.asset).expect("renders");
    let mut worst = 0.0f64;
    for (ti, to, dphi) in [
        (0.2, 0.25, 3.1),
        (0.5, 0.5, std::f64::consts::PI),
        (0.9, 0.3, 1.0),
    ] {
        let l = brdf::geometry::Vec3::from_spherical(ti, 0.0);
        let v = brdf::geometry::Vec3::from_spherical(to, dphi);
        let (want, got) = (
            highlight.brdf(l, v),
            brdf::interchange::eval(&approx.surface, l, v),
        );
        for c in 0..3 {
            worst = worst.max(((1.0 + got[c] * l.z).ln() - (1.0 + want[c] * l.z).ln()).abs());
        }
    }
    assert!(
        approx.elog_to_material.is_finite() && worst < 2.0,
        "{approx:?}: {worst}"
    );
    let (status, file_headers, file) =
        send(&st, get(&format!("/v1/highlights/{}/export/gltf", h.id))).await;
    assert_eq!(status, StatusCode::OK);
    assert!(file.starts_with(b"glTF"));
    assert_ne!(file_headers[header::ETAG], headers[header::ETAG]);
    let (status, _, text) = send(&st, get(&format!("/v1/highlights/{}/export/mtlx", h.id))).await;
    assert_eq!(status, StatusCode::OK);
    assert!(String::from_utf8_lossy(&text).contains("Specula highlight"));
    expect_problem(
        &st,
        get("/v1/highlights/nope/interchange"),
        StatusCode::NOT_FOUND,
    )
    .await;
}
