//! What the server's integration tests share: a state on a temporary data directory,
//! `oneshot` requests, generated measurements and problem bodies.
#![allow(dead_code)]

use std::path::PathBuf;
use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use brdf::analytic::{AnalyticModel, Brdf};
use http_body_util::BodyExt;
use proto::{Job, Problem};
use server::{AppState, Config};
use tower::ServiceExt;

pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "specula-api-{name}-{}-{}",
        std::process::id(),
        server::store::new_id()
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Creates an empty database on the PostgreSQL server of `admin_url`; its URL.
pub async fn fresh_database(admin_url: &str, name: &str) -> String {
    use sqlx::Connection as _;
    let db = format!("specula_{name}_{}", &server::store::new_id()[..12]);
    let mut admin = sqlx::postgres::PgConnection::connect(admin_url)
        .await
        .expect("the PostgreSQL server of SPECULA_TEST_POSTGRES_URL");
    sqlx::query(&format!("CREATE DATABASE {db}"))
        .execute(&mut admin)
        .await
        .expect("create database");
    let base = admin_url
        .rsplit_once('/')
        .map_or(admin_url, |(base, _)| base);
    format!("{base}/{db}")
}

/// The PostgreSQL admin URL the test command exports; `None` (the test skips its
/// PostgreSQL part) only when `SPECULA_REQUIRE_POSTGRES` is unset.
pub fn postgres_url() -> Option<String> {
    match std::env::var("SPECULA_TEST_POSTGRES_URL") {
        Ok(url) => Some(url),
        Err(_) => {
            assert!(
                std::env::var("SPECULA_REQUIRE_POSTGRES").is_err(),
                "SPECULA_REQUIRE_POSTGRES is set but SPECULA_TEST_POSTGRES_URL is not"
            );
            eprintln!("SPECULA_TEST_POSTGRES_URL is not set: skipping PostgreSQL");
            None
        }
    }
}

/// A fresh prefix of the S3 bucket the test command exports (`SPECULA_TEST_S3_URL`);
/// `None` (PostgreSQL keeps its blobs in files) only when `SPECULA_REQUIRE_S3` is unset.
pub fn fresh_blob_url(name: &str) -> Option<String> {
    match std::env::var("SPECULA_TEST_S3_URL") {
        Ok(url) => Some(format!(
            "{}/{name}-{}",
            url.trim_end_matches('/'),
            &server::store::new_id()[..12]
        )),
        Err(_) => {
            assert!(
                std::env::var("SPECULA_REQUIRE_S3").is_err(),
                "SPECULA_REQUIRE_S3 is set but SPECULA_TEST_S3_URL is not"
            );
            eprintln!("SPECULA_TEST_S3_URL is not set: PostgreSQL keeps its blobs in files");
            None
        }
    }
}

pub async fn state(name: &str, tweak: impl FnOnce(&mut Config)) -> AppState {
    let mut config = Config::for_tests(temp_dir(name));
    tweak(&mut config);
    server::build(config).await.expect("server state")
}

/// The operation of the API document that `method path` (a concrete path) answers to:
/// its template's segments match the path's one to one, `{…}` any segment; `None` for
/// a route the document does not describe.
fn operation_of<'d>(
    doc: &'d serde_json::Value,
    method: &str,
    path: &str,
) -> Option<(&'d str, &'d serde_json::Value)> {
    let segments: Vec<&str> = path.split('/').collect();
    doc["paths"]
        .as_object()?
        .iter()
        .find_map(|(template, ops)| {
            let parts: Vec<&str> = template.split('/').collect();
            let matches = parts.len() == segments.len()
                && parts
                    .iter()
                    .zip(&segments)
                    .all(|(t, s)| (t.starts_with('{') && !s.is_empty()) || t == s);
            matches
                .then(|| ops.get(method.to_ascii_lowercase()))
                .flatten()
                .map(|op| (template.as_str(), op))
        })
}

/// Every answer a test observes is one the API document declares for its operation
/// (#36 L7): a status a client could meet but not read about fails the test that met it.
pub fn assert_declared(method: &str, path: &str, status: StatusCode) {
    static DOC: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    let doc = DOC.get_or_init(server::http::openapi::document);
    if let Some((template, op)) = operation_of(doc, method, path) {
        assert!(
            op["responses"].get(status.as_str()).is_some(),
            "{method} {path} answered {status}, which the OpenAPI document does not declare for {method} {template} (add it to the handler's annotation or to openapi::layer_statuses)"
        );
    }
}

pub async fn send(
    state: &AppState,
    request: Request<Body>,
) -> (StatusCode, axum::http::HeaderMap, Vec<u8>) {
    let (method, path) = (
        request.method().to_string(),
        request.uri().path().to_string(),
    );
    let response = server::app(state.clone())
        .oneshot(request)
        .await
        .expect("response");
    let status = response.status();
    assert_declared(&method, &path, status);
    let headers = response.headers().clone();
    let body = response
        .into_body()
        .collect()
        .await
        .expect("body")
        .to_bytes()
        .to_vec();
    (status, headers, body)
}

pub fn get(uri: &str) -> Request<Body> {
    Request::get(uri).body(Body::empty()).expect("request")
}

pub fn json_req(method: &str, uri: &str, body: serde_json::Value) -> Request<Body> {
    Request::builder()
        .method(method)
        .uri(uri)
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body.to_string()))
        .expect("request")
}

pub fn upload(bytes: Vec<u8>) -> Request<Body> {
    Request::post("/v1/measurements?name=test")
        .header(header::CONTENT_TYPE, "application/octet-stream")
        .body(Body::from(bytes))
        .expect("request")
}

/// A scattered GGX measurement in the text format, with samples on both axes.
pub fn text_measurement(alpha: f64) -> Vec<u8> {
    let model = AnalyticModel::Ggx {
        kd: [0.1, 0.2, 0.3],
        ks: [1.0; 3],
        alpha,
        f0: 0.04,
    };
    let mut rng = brdf::rng::SplitMix64::new(3);
    let mut samples = Vec::new();
    for k in 0..20000 {
        let ti = rng.uniform() * 1.5;
        let (to, po) = match k % 10 {
            0 => (ti, std::f64::consts::PI),
            1 => (ti, 0.0),
            _ => (rng.uniform() * 1.5, rng.uniform() * std::f64::consts::TAU),
        };
        let s = brdf::text::Sample {
            theta_in_rad: ti,
            phi_in_rad: 0.0,
            theta_out_rad: to,
            phi_out_rad: po,
            rgb: [0.0; 3],
        };
        samples.push(brdf::text::Sample {
            rgb: model.eval(s.dir_in(), s.dir_out()),
            ..s
        });
    }
    let mut out = Vec::new();
    brdf::text::SampleSet { samples }
        .write(&mut out)
        .expect("write");
    out
}

pub fn problem(body: &[u8]) -> Problem {
    serde_json::from_slice(body).unwrap_or_else(|e| {
        panic!(
            "not a problem body ({e}): {}",
            String::from_utf8_lossy(body)
        )
    })
}

/// Posts a fit (`POST /v1/fits` with `request`), expects 202 and waits for its job to
/// end.
pub async fn fit_job(state: &AppState, request: serde_json::Value) -> Job {
    let (status, _, body) = send(state, json_req("POST", "/v1/fits", request)).await;
    assert_eq!(
        status,
        StatusCode::ACCEPTED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let created: proto::JobCreated = serde_json::from_slice(&body).expect("created");
    wait_final(state, &created.id).await
}

pub async fn wait_final(state: &AppState, id: &str) -> Job {
    wait_final_as(state, id, None).await
}

/// [`wait_final`] for a caller with a bearer token (a server with teams).
pub async fn wait_final_as(state: &AppState, id: &str, token: Option<&str>) -> Job {
    for _ in 0..600 {
        let req = get(&format!("/v1/jobs/{id}"));
        let req = match token {
            Some(t) => with_token(req, t),
            None => req,
        };
        let (status, _, body) = send(state, req).await;
        assert_eq!(status, StatusCode::OK);
        let job: Job = serde_json::from_slice(&body).expect("job");
        if job.state.is_final() {
            return job;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("job {id} did not finish in 60 s");
}

pub fn with_token(mut req: Request<Body>, token: &str) -> Request<Body> {
    req.headers_mut().insert(
        header::AUTHORIZATION,
        format!("Bearer {token}").parse().expect("header"),
    );
    req
}

/// Two teams with a read-write token each and a read-only token for the second: the
/// cast of every cross-team test. Creating the first team turns authentication on.
pub struct TwoTeams {
    pub a: proto::Team,
    pub b: proto::Team,
    pub a_write: String,
    pub b_write: String,
    pub b_read: String,
}

pub async fn two_teams(st: &AppState, a: &str, b: &str) -> TwoTeams {
    use server::store::TokenAccess;
    let a = st.store.create_team(a).await.expect("team");
    let b = st.store.create_team(b).await.expect("team");
    let token = |team: String, access| async move {
        st.store.create_token(&team, access).await.expect("token")
    };
    TwoTeams {
        a_write: token(a.id.clone(), TokenAccess::ReadWrite).await,
        b_write: token(b.id.clone(), TokenAccess::ReadWrite).await,
        b_read: token(b.id.clone(), TokenAccess::ReadOnly).await,
        a,
        b,
    }
}

/// Sets the first `key` found (depth first) in `value`.
pub fn set_first(value: &mut serde_json::Value, key: &str, to: serde_json::Value) -> bool {
    match value {
        serde_json::Value::Object(fields) => {
            if let Some(slot) = fields.get_mut(key) {
                *slot = to;
                return true;
            }
            fields.values_mut().any(|v| set_first(v, key, to.clone()))
        }
        serde_json::Value::Array(items) => items.iter_mut().any(|v| set_first(v, key, to.clone())),
        _ => false,
    }
}

/// A material fitted (curves form, 5 coefficients) from a text measurement uploaded
/// for it.
pub async fn fitted_material(st: &AppState) -> proto::Material {
    let (status, _, body) = send(st, upload(text_measurement(0.2))).await;
    assert!(status.is_success(), "{}", String::from_utf8_lossy(&body));
    let info: proto::MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let job = fit_job(
        st,
        serde_json::json!({"measurement": info.id, "form": "curves", "coeffs": 5}),
    )
    .await;
    let id = job.material.expect("material");
    let (_, _, body) = send(st, get(&format!("/v1/materials/{id}"))).await;
    serde_json::from_slice(&body).expect("material")
}

/// Sends `request` and asserts it is refused with `status`; its problem body.
pub async fn expect_problem(st: &AppState, request: Request<Body>, status: StatusCode) -> Problem {
    let what = format!("{} {}", request.method(), request.uri());
    let (got, _, body) = send(st, request).await;
    assert_eq!(got, status, "{what}: {}", String::from_utf8_lossy(&body));
    problem(&body)
}

/// A highlight created by `POST /v1/highlights` with `body` (a preset, an asset, …),
/// asserted to be 201.
pub async fn create_highlight(st: &AppState, body: serde_json::Value) -> proto::HighlightRecord {
    let (status, _, bytes) = send(st, json_req("POST", "/v1/highlights", body)).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&bytes)
    );
    serde_json::from_slice(&bytes).expect("a highlight record")
}
