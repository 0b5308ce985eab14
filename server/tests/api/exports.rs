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
