//! Uploads: validation, idempotence, nothing left behind on error, and every measured
//! format the service reads.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_are_validated_idempotent_and_leave_nothing_on_error() {
    let st = state("upload", |c| c.max_upload_bytes = 40_000_000).await;
    let bytes = text_measurement(0.2);
    let (status, _, body) = send(&st, upload(bytes.clone())).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    assert_eq!(info.format, "text_samples");
    assert_eq!(
        info.id,
        brdf::fit::Source::of_bytes(&bytes, "", None).sha256
    );
    let (status, _, body) = send(&st, upload(bytes.clone())).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        serde_json::from_slice::<MeasurementInfo>(&body)
            .expect("info")
            .id,
        info.id
    );

    let (status, headers, _) = send(&st, get(&format!("/v1/measurements/{}", info.id))).await;
    assert_eq!(status, StatusCode::OK);
    let etag = headers.get(header::ETAG).expect("etag").clone();
    let cached = Request::get(format!("/v1/measurements/{}", info.id))
        .header(header::IF_NONE_MATCH, etag)
        .body(Body::empty())
        .expect("req");
    assert_eq!(send(&st, cached).await.0, StatusCode::NOT_MODIFIED);
    let (status, _, data) = send(&st, get(&format!("/v1/measurements/{}/data", info.id))).await;
    assert_eq!((status, data == bytes), (StatusCode::OK, true));

    // The same file as multipart/form-data: the same id, and the file name as its name.
    let boundary = "specula-test-boundary";
    let mut form = format!(
        "--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"ggx.txt\"\r\nContent-Type: text/plain\r\n\r\n"
    )
    .into_bytes();
    form.extend_from_slice(&bytes);
    form.extend_from_slice(format!("\r\n--{boundary}--\r\n").as_bytes());
    let multipart = Request::post("/v1/measurements")
        .header(
            header::CONTENT_TYPE,
            format!("multipart/form-data; boundary={boundary}"),
        )
        .body(Body::from(form))
        .expect("request");
    let (status, _, body) = send(&st, multipart).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    assert_eq!(
        serde_json::from_slice::<MeasurementInfo>(&body)
            .expect("info")
            .id,
        info.id
    );

    // Bad uploads: each a 4xx problem with a stable code, nothing stored or staged.
    let mut merl = Vec::new();
    brdf::merl::MerlBrdf::tabulate(|l, v| AnalyticModel::Lambert { kd: [0.5; 3] }.eval(l, v))
        .write(&mut merl)
        .expect("merl");
    let mut wrong_dims = merl.clone();
    wrong_dims[0] = 91;
    let cases: Vec<(Vec<u8>, StatusCode, &str)> = vec![
        (
            merl[..1000].to_vec(),
            StatusCode::BAD_REQUEST,
            "measurement.truncated",
        ),
        (wrong_dims, StatusCode::BAD_REQUEST, "measurement.bad_dims"),
        (
            [merl.clone(), vec![0u8; 8]].concat(),
            StatusCode::PAYLOAD_TOO_LARGE,
            "request.too_large",
        ),
        (
            b"0.1 0.2 nonsense\n".to_vec(),
            StatusCode::BAD_REQUEST,
            "measurement.syntax",
        ),
        (
            b"\x7fELF\x01\x02garbage".to_vec(),
            StatusCode::BAD_REQUEST,
            "measurement.unknown_format",
        ),
        (Vec::new(), StatusCode::BAD_REQUEST, "measurement.empty"),
    ];
    let st_small = state("upload-small", |c| {
        c.max_upload_bytes = brdf::merl::FILE_BYTES
    })
    .await;
    for (bytes, want_status, want_code) in cases {
        let (status, headers, body) = send(&st_small, upload(bytes)).await;
        assert_eq!(
            status,
            want_status,
            "{want_code}: {}",
            String::from_utf8_lossy(&body)
        );
        assert_eq!(
            headers
                .get(header::CONTENT_TYPE)
                .and_then(|v| v.to_str().ok()),
            Some("application/problem+json")
        );
        let p = problem(&body);
        assert_eq!(p.code, want_code, "{}", p.detail);
    }
    let staging: Vec<_> = std::fs::read_dir(st_small.store.staging_dir())
        .expect("staging")
        .collect();
    assert!(staging.is_empty(), "staging left behind: {staging:?}");
    let (_, _, body) = send(&st_small, get("/readyz")).await;
    assert!(String::from_utf8_lossy(&body).contains("\"materials\":0"));
}

fn shared_data(name: &str) -> Vec<u8> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_measured_format_uploads_and_corrupted_ones_are_refused() {
    let st = state("formats", |_| {}).await;
    let model = AnalyticModel::Ggx {
        kd: [0.2; 3],
        ks: [0.5; 3],
        alpha: 0.3,
        f0: 0.04,
    };
    let mut astm = Vec::new();
    let mut rng = brdf::rng::SplitMix64::new(2);
    let samples = (0..500)
        .map(|_| {
            let s = brdf::text::Sample {
                theta_in_rad: rng.uniform() * 1.4,
                phi_in_rad: 0.0,
                theta_out_rad: rng.uniform() * 1.4,
                phi_out_rad: rng.uniform() * 6.0,
                rgb: [0.0; 3],
            };
            brdf::text::Sample {
                rgb: model.eval(s.dir_in(), s.dir_out()),
                ..s
            }
        })
        .collect();
    brdf::measured::astm::write(&mut astm, &brdf::text::SampleSet { samples }).expect("astm");
    let mut utia = Vec::new();
    brdf::measured::utia::write(&mut utia, |ti, pi, to, po| {
        model.eval(
            brdf::geometry::Vec3::from_spherical(ti, pi),
            brdf::geometry::Vec3::from_spherical(to, po),
        )
    })
    .expect("utia");
    let rgl = shared_data("paper_white_rgb.bsdf");
    let cornell = shared_data("acryl_blue.brdf");
    let mut ids = Vec::new();
    for (bytes, format) in [
        (rgl.clone(), "rgl_bsdf"),
        (cornell.clone(), "pbrt_irregular_isotropic"),
        (astm.clone(), "astm_e1392"),
        (utia.clone(), "utia_binary"),
    ] {
        let (status, _, body) = send(&st, upload(bytes)).await;
        assert_eq!(
            status,
            StatusCode::CREATED,
            "{format}: {}",
            String::from_utf8_lossy(&body)
        );
        let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
        assert_eq!(info.format, format);
        ids.push(info.id);
    }
    let astm_text = String::from_utf8(astm).expect("utf-8");
    let cut_rgl = rgl[..rgl.len() / 2].to_vec();
    let bad_cornell = String::from_utf8(cornell)
        .expect("utf-8")
        .replacen("0.872665", "zero", 1)
        .into_bytes();
    let bad_astm = astm_text
        .replace("NUM_POINTS 500", "NUM_POINTS 501")
        .into_bytes();
    let mut bad_utia = utia.clone();
    bad_utia[800..808].copy_from_slice(&f64::INFINITY.to_le_bytes());
    for (bytes, code, needle) in [
        (cut_rgl, "measurement.malformed", "RGL"),
        (
            bad_cornell,
            "measurement.malformed",
            "pbrt irregular isotropic",
        ),
        (bad_astm, "measurement.malformed", "NUM_POINTS"),
        (bad_utia, "measurement.malformed", "UTIA"),
        (
            b"\xff\xfe\x00\x01garbage-bytes".to_vec(),
            "measurement.unknown_format",
            "RGL .bsdf",
        ),
    ] {
        let (status, headers, body) = send(&st, upload(bytes)).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{needle}");
        assert_eq!(headers[header::CONTENT_TYPE], "application/problem+json");
        let p = problem(&body);
        assert_eq!(p.code, code, "{}", p.detail);
        assert!(p.detail.contains(needle), "{}", p.detail);
    }
    // The refusals left the stored measurements as they were, and no staging files.
    for id in &ids {
        let (status, _, _) = send(&st, get(&format!("/v1/measurements/{id}"))).await;
        assert_eq!(status, StatusCode::OK);
    }
    let staging = st.store.staging_dir();
    let left = std::fs::read_dir(&staging).map(|d| d.count()).unwrap_or(0);
    assert_eq!(left, 0, "staging files left in {}", staging.display());
}
