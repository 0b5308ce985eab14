//! The typed client of the Specula API (`/v1`), on `proto`'s wire types. The CLI talks to
//! a server only through it; errors come back as the server's problem bodies. With the
//! `studio` feature (on by default) it also holds the desktop app, [`studio`].

#[cfg(feature = "studio")]
pub mod studio;

use std::io::BufRead;
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Duration;

use proto::{
    FitRequest, Job, JobCreated, JobEvent, Material, MaterialPatch, MaterialSummary,
    MeasurementInfo, Problem,
};

/// An Elog (SPEC §10) as the CLI and the Studio print it: four decimals, or three
/// significant digits below 0.001, where four decimals would read as 0.
pub fn elog_text(elog: f64) -> String {
    if elog != 0.0 && elog.abs() < 1e-3 {
        format!("{elog:.2e}")
    } else {
        format!("{elog:.4}")
    }
}

/// Elog over the measurement's (r, s) floor, as `1.07x`; `None` when the floor is at
/// rounding noise (data an analytic model fits exactly), where the ratio means nothing.
pub fn floor_ratio_text(elog: f64, floor: f64) -> Option<String> {
    (floor > 1e-9).then(|| format!("{:.2}x", elog / floor))
}

/// What a call can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(
        "cannot reach the server at {url}: {message} (is `specula-server` running? see `specula login`)"
    )]
    Unreachable { url: String, message: String },
    #[error("{} ({}): {}", .0.title, .0.code, .0.detail)]
    Api(Box<Problem>),
    #[error("HTTP {status} from {url}: {body}")]
    Http {
        status: u16,
        url: String,
        body: String,
    },
    #[error("unexpected response from {url}: {message}")]
    Decode { url: String, message: String },
    #[error("reading {path}: {source}")]
    File {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Image { path: String, message: String },
}

/// `Result` with [`ClientError`].
pub type Result<T, E = ClientError> = std::result::Result<T, E>;

/// Which materials [`Client::query_materials`] lists, and in which order.
#[derive(Debug, Clone, Copy, Default)]
pub struct MaterialFilter<'a> {
    /// Only materials with this tag.
    pub tag: Option<&'a str>,
    /// Text in the name or description.
    pub text: Option<&'a str>,
    /// The archived materials instead of the library.
    pub archived: bool,
    /// Only the materials that must be refitted.
    pub stale: bool,
    /// `created` (newest first, the server's default), `name`, or `error` (by Elog,
    /// lowest first; materials without one last).
    pub sort: Option<&'a str>,
}

/// A connection to one Specula server.
#[derive(Debug, Clone)]
pub struct Client {
    base: String,
    token: Option<String>,
    agent: ureq::Agent,
}

// Bodies up to a MERL file and a little more.
const MAX_BODY_BYTES: u64 = 128 * 1024 * 1024;

/// A non-JSON response: the body and what the server said about how it was made.
#[derive(Debug, Clone)]
pub struct Fetched {
    pub bytes: Vec<u8>,
    /// `X-Specula-Renderer`: `gpu: …` or `cpu: …`.
    pub renderer: Option<String>,
    /// `X-Specula-Cache`: `hit` or `miss`.
    pub cache: Option<String>,
    /// `X-Specula-Samples-Per-Pixel`: the environment samples the render reached.
    pub samples_per_pixel: Option<String>,
    /// `X-Specula-Noise-Srgb8`: its estimated RMS noise, for a progressive render.
    pub noise_srgb8: Option<String>,
    /// `X-Specula-Render-Worker`: the render worker process that drew it, when one did.
    pub render_worker: Option<String>,
}

impl Client {
    /// A client of the server at `base_url` (e.g. `http://127.0.0.1:8080`).
    pub fn new(base_url: &str, token: Option<String>) -> Client {
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_connect(Some(Duration::from_secs(5)))
            .build()
            .into();
        Client {
            base: base_url.trim_end_matches('/').to_string(),
            token,
            agent,
        }
    }

    pub fn base_url(&self) -> &str {
        &self.base
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    fn auth<B>(&self, req: ureq::RequestBuilder<B>) -> ureq::RequestBuilder<B> {
        match &self.token {
            Some(t) => req.header("Authorization", format!("Bearer {t}")),
            None => req,
        }
    }

    fn finish<T: serde::de::DeserializeOwned>(
        &self,
        url: &str,
        result: Result<ureq::http::Response<ureq::Body>, ureq::Error>,
    ) -> Result<T> {
        let fetched = self.finish_bytes(url, result)?;
        serde_json::from_slice(&fetched.bytes).map_err(|e| ClientError::Decode {
            url: url.into(),
            message: e.to_string(),
        })
    }

    /// A binary (or text) response body and the server's `X-Specula-Renderer`, with
    /// API errors decoded as for JSON.
    fn finish_bytes(
        &self,
        url: &str,
        result: Result<ureq::http::Response<ureq::Body>, ureq::Error>,
    ) -> Result<Fetched> {
        let mut response = result.map_err(|e| ClientError::Unreachable {
            url: url.into(),
            message: e.to_string(),
        })?;
        let status = response.status().as_u16();
        let header = |name: &str| {
            response
                .headers()
                .get(name)
                .and_then(|v| v.to_str().ok())
                .map(str::to_string)
        };
        let renderer = header("x-specula-renderer");
        let cache = header("x-specula-cache");
        let samples_per_pixel = header("x-specula-samples-per-pixel");
        let noise_srgb8 = header("x-specula-noise-srgb8");
        let render_worker = header("x-specula-render-worker");
        let bytes = response
            .body_mut()
            .with_config()
            .limit(MAX_BODY_BYTES)
            .read_to_vec()
            .map_err(|e| ClientError::Decode {
                url: url.into(),
                message: e.to_string(),
            })?;
        if status >= 400 {
            let text = String::from_utf8_lossy(&bytes).into_owned();
            return Err(match serde_json::from_str::<Problem>(&text) {
                Ok(p) => ClientError::Api(Box::new(p)),
                Err(_) => ClientError::Http {
                    status,
                    url: url.into(),
                    body: text,
                },
            });
        }
        Ok(Fetched {
            bytes,
            renderer,
            render_worker,
            cache,
            samples_per_pixel,
            noise_srgb8,
        })
    }

    /// A preset preview of a library material (`scene`: sphere, plane or shader_ball;
    /// `light`: env, sun or point).
    pub fn preview_png(
        &self,
        id: &str,
        scene: proto::ScenePreset,
        light: proto::LightPreset,
        size: u32,
        spp: Option<u32>,
        compare: bool,
    ) -> Result<Fetched> {
        let kind = if compare { "compare" } else { "preview" };
        let url = self.url(&format!(
            "/v1/materials/{}/{kind}.png?scene={}&light={}&size={size}{}",
            percent_encode(id),
            scene.as_str(),
            light.as_str(),
            spp_query(spp)
        ));
        let result = self.auth(self.agent.get(&url)).call();
        self.finish_bytes(&url, result)
    }

    /// A stored measurement's bytes (`GET /v1/measurements/{id}/data`), e.g. to render
    /// it as the reference beside a fit.
    pub fn measurement_data(&self, id: &str) -> Result<Vec<u8>> {
        let url = self.url(&format!("/v1/measurements/{}/data", percent_encode(id)));
        let result = self.auth(self.agent.get(&url)).call();
        Ok(self.finish_bytes(&url, result)?.bytes)
    }

    /// A plot of a library material: `kind` = isf, curves or convergence.
    pub fn plot_png(&self, id: &str, kind: &str) -> Result<Fetched> {
        let url = self.url(&format!(
            "/v1/materials/{}/plots/{}.png",
            percent_encode(id),
            percent_encode(kind)
        ));
        let result = self.auth(self.agent.get(&url)).call();
        self.finish_bytes(&url, result)
    }

    /// Renders a full scene on the server.
    pub fn render_scene(&self, scene: &proto::Scene) -> Result<Fetched> {
        let url = self.url("/v1/previews");
        let result = self.auth(self.agent.post(&url)).send_json(scene);
        self.finish_bytes(&url, result)
    }

    /// A material's shader code (`lang`: wgsl, glsl, hlsl or brdf-explorer).
    pub fn code(&self, id: &str, version: Option<u32>, lang: &str) -> Result<String> {
        let mut path = format!(
            "/v1/materials/{}/code?lang={}",
            percent_encode(id),
            percent_encode(lang)
        );
        if let Some(v) = version {
            path.push_str(&format!("&version={v}"));
        }
        let url = self.url(&path);
        let result = self.auth(self.agent.get(&url)).call();
        let fetched = self.finish_bytes(&url, result)?;
        String::from_utf8(fetched.bytes).map_err(|e| ClientError::Decode {
            url,
            message: e.to_string(),
        })
    }

    /// The material (or with `measured` its measurement) as an RGL `.bsdf` file
    /// (`GET /v1/materials/{id}/export.bsdf`).
    pub fn export_rgl(&self, id: &str, version: Option<u32>, measured: bool) -> Result<Vec<u8>> {
        let mut path = format!("/v1/materials/{}/export.bsdf", percent_encode(id));
        let mut query = Vec::new();
        if let Some(v) = version {
            query.push(format!("version={v}"));
        }
        if measured {
            query.push("measured=true".to_string());
        }
        if !query.is_empty() {
            path.push('?');
            path.push_str(&query.join("&"));
        }
        let url = self.url(&path);
        let result = self.auth(self.agent.get(&url)).call();
        Ok(self.finish_bytes(&url, result)?.bytes)
    }

    /// The material's OpenPBR Surface approximation, with its Elog beside the
    /// material's own (`GET /v1/materials/{id}/interchange`).
    pub fn interchange(&self, id: &str, version: Option<u32>) -> Result<proto::Interchange> {
        let mut path = format!("/v1/materials/{}/interchange", percent_encode(id));
        if let Some(v) = version {
            path.push_str(&format!("?version={v}"));
        }
        self.get_json(&path)
    }

    /// The material's approximation as a file studio tools load
    /// (`GET /v1/materials/{id}/export/{format}`): `mtlx` (with `shader`
    /// `standard_surface` for older MaterialX), `gltf` or `usd`.
    pub fn export_file(
        &self,
        id: &str,
        version: Option<u32>,
        format: &str,
        shader: Option<&str>,
    ) -> Result<Vec<u8>> {
        let mut path = format!(
            "/v1/materials/{}/export/{}",
            percent_encode(id),
            percent_encode(format)
        );
        let mut query = Vec::new();
        if let Some(v) = version {
            query.push(format!("version={v}"));
        }
        if let Some(s) = shader {
            query.push(format!("shader={}", percent_encode(s)));
        }
        if !query.is_empty() {
            path.push('?');
            path.push_str(&query.join("&"));
        }
        let url = self.url(&path);
        let result = self.auth(self.agent.get(&url)).call();
        Ok(self.finish_bytes(&url, result)?.bytes)
    }

    fn get_json<T: serde::de::DeserializeOwned>(&self, path: &str) -> Result<T> {
        let url = self.url(path);
        let result = self.auth(self.agent.get(&url)).call();
        self.finish(&url, result)
    }

    /// Uploads a measurement file, streamed from disk.
    pub fn upload_file(&self, path: &Path) -> Result<MeasurementInfo> {
        let file = std::fs::File::open(path).map_err(|source| ClientError::File {
            path: path.display().to_string(),
            source,
        })?;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let url = self.url(&format!("/v1/measurements?name={}", percent_encode(&name)));
        let result = self
            .auth(self.agent.post(&url))
            .header("Content-Type", "application/octet-stream")
            .send(file);
        self.finish(&url, result)
    }

    /// Queues a fit.
    pub fn fit(&self, request: &FitRequest) -> Result<JobCreated> {
        let url = self.url("/v1/fits");
        let result = self.auth(self.agent.post(&url)).send_json(request);
        self.finish(&url, result)
    }

    pub fn job(&self, id: &str) -> Result<Job> {
        self.get_json(&format!("/v1/jobs/{id}"))
    }

    pub fn jobs(&self) -> Result<Vec<Job>> {
        self.get_json("/v1/jobs")
    }

    pub fn cancel(&self, id: &str) -> Result<Job> {
        let url = self.url(&format!("/v1/jobs/{id}"));
        let result = self.auth(self.agent.delete(&url)).call();
        self.finish(&url, result)
    }

    /// Follows a job's server-sent events until its final state or until `on_event` breaks.
    pub fn follow(
        &self,
        id: &str,
        mut on_event: impl FnMut(&JobEvent) -> ControlFlow<()>,
    ) -> Result<()> {
        let url = self.url(&format!("/v1/jobs/{id}/events"));
        let mut response = self
            .auth(self.agent.get(&url))
            .header("Accept", "text/event-stream")
            .call()
            .map_err(|e| ClientError::Unreachable {
                url: url.clone(),
                message: e.to_string(),
            })?;
        if response.status().as_u16() >= 400 {
            return self
                .finish::<serde_json::Value>(&url, Ok(response))
                .map(|_| ());
        }
        let reader = std::io::BufReader::new(response.body_mut().as_reader());
        let mut data = String::new();
        for line in reader.lines() {
            let line = line.map_err(|e| ClientError::Decode {
                url: url.clone(),
                message: e.to_string(),
            })?;
            if let Some(rest) = line.strip_prefix("data:") {
                data.push_str(rest.trim_start());
            } else if line.is_empty() && !data.is_empty() {
                let event: JobEvent =
                    serde_json::from_str(&data).map_err(|e| ClientError::Decode {
                        url: url.clone(),
                        message: e.to_string(),
                    })?;
                data.clear();
                let last = matches!(&event, JobEvent::State { state, .. } if state.is_final());
                if on_event(&event).is_break() || last {
                    return Ok(());
                }
            }
        }
        Ok(())
    }

    /// `GET /healthz`: whether the server answers.
    pub fn health(&self) -> Result<()> {
        let url = self.url("/healthz");
        let result = self.auth(self.agent.get(&url)).call();
        self.finish_bytes(&url, result).map(|_| ())
    }

    /// A material at its latest version, or at `version`.
    pub fn material(&self, id: &str, version: Option<u32>) -> Result<Material> {
        match version {
            Some(v) => self.get_json(&format!("/v1/materials/{id}/versions/{v}")),
            None => self.get_json(&format!("/v1/materials/{id}")),
        }
    }

    /// The library, filtered by tag and text.
    pub fn materials(&self, tag: Option<&str>, text: Option<&str>) -> Result<Vec<MaterialSummary>> {
        self.list_materials(tag, text, false)
    }

    /// The library (`GET /v1/materials`), or with `archived` the archived materials.
    pub fn list_materials(
        &self,
        tag: Option<&str>,
        text: Option<&str>,
        archived: bool,
    ) -> Result<Vec<MaterialSummary>> {
        self.query_materials(&MaterialFilter {
            tag,
            text,
            archived,
            ..MaterialFilter::default()
        })
    }

    /// The materials that must be refitted (`GET /v1/materials?stale=true`).
    pub fn stale_materials(&self) -> Result<Vec<MaterialSummary>> {
        self.query_materials(&MaterialFilter {
            stale: true,
            ..MaterialFilter::default()
        })
    }

    /// The library as `filter` selects and orders it (`GET /v1/materials?…`).
    pub fn query_materials(&self, filter: &MaterialFilter<'_>) -> Result<Vec<MaterialSummary>> {
        let mut query = Vec::new();
        if filter.archived {
            query.push("archived=true".to_string());
        }
        if filter.stale {
            query.push("stale=true".to_string());
        }
        if let Some(t) = filter.tag {
            query.push(format!("tag={}", percent_encode(t)));
        }
        if let Some(q) = filter.text {
            query.push(format!("q={}", percent_encode(q)));
        }
        if let Some(s) = filter.sort {
            query.push(format!("sort={}", percent_encode(s)));
        }
        let suffix = if query.is_empty() {
            String::new()
        } else {
            format!("?{}", query.join("&"))
        };
        self.get_json(&format!("/v1/materials{suffix}"))
    }

    /// Creates a highlight from a preset or an asset (`POST /v1/highlights`).
    pub fn create_highlight(&self, new: &proto::NewHighlight) -> Result<proto::HighlightRecord> {
        let url = self.url("/v1/highlights");
        let result = self.auth(self.agent.post(&url)).send_json(new);
        self.finish(&url, result)
    }

    /// A highlight at its latest version, or at `version`.
    pub fn highlight(&self, id: &str, version: Option<u32>) -> Result<proto::HighlightRecord> {
        let mut path = format!("/v1/highlights/{}", percent_encode(id));
        if let Some(v) = version {
            path.push_str(&format!("?version={v}"));
        }
        self.get_json(&path)
    }

    /// Every highlight the caller may see.
    pub fn highlights(&self) -> Result<Vec<proto::HighlightSummary>> {
        self.get_json("/v1/highlights")
    }

    /// The archived highlights (`GET /v1/highlights?archived=true`).
    pub fn archived_highlights(&self) -> Result<Vec<proto::HighlightSummary>> {
        self.get_json("/v1/highlights?archived=true")
    }

    /// Applies edits (or a revert) as one new version.
    pub fn patch_highlight(
        &self,
        id: &str,
        patch: &proto::HighlightPatch,
    ) -> Result<proto::HighlightRecord> {
        let url = self.url(&format!("/v1/highlights/{}", percent_encode(id)));
        let result = self.auth(self.agent.patch(&url)).send_json(patch);
        self.finish(&url, result)
    }

    /// A preset preview of a library highlight.
    pub fn highlight_preview_png(
        &self,
        id: &str,
        scene: proto::ScenePreset,
        light: proto::LightPreset,
        size: u32,
        spp: Option<u32>,
    ) -> Result<Fetched> {
        let url = self.url(&format!(
            "/v1/highlights/{}/preview.png?scene={}&light={}&size={size}{}",
            percent_encode(id),
            scene.as_str(),
            light.as_str(),
            spp_query(spp)
        ));
        let result = self.auth(self.agent.get(&url)).call();
        self.finish_bytes(&url, result)
    }

    /// ISF budgets and analytic models fitted side by side on a stored measurement
    /// (`budgets`, `models`: comma-separated lists).
    pub fn comparison(
        &self,
        measurement: &str,
        budgets: &str,
        models: &str,
        lobes: u32,
    ) -> Result<proto::Comparison> {
        self.get_json(&comparison_path(measurement, "", budgets, models, lobes))
    }

    /// The render of a comparison: measured | best ISF | best analytic, `size` px each.
    pub fn comparison_render_png(
        &self,
        measurement: &str,
        budgets: &str,
        models: &str,
        lobes: u32,
        size: u32,
    ) -> Result<Fetched> {
        let url = self.url(&format!(
            "{}&size={size}",
            comparison_path(measurement, "-render.png", budgets, models, lobes)
        ));
        let result = self.auth(self.agent.get(&url)).call();
        self.finish_bytes(&url, result)
    }

    /// Changes name, description or tags (a new version).
    pub fn patch_material(&self, id: &str, patch: &MaterialPatch) -> Result<Material> {
        let url = self.url(&format!("/v1/materials/{id}"));
        let result = self.auth(self.agent.patch(&url)).send_json(patch);
        self.finish(&url, result)
    }
}

fn comparison_path(
    measurement: &str,
    suffix: &str,
    budgets: &str,
    models: &str,
    lobes: u32,
) -> String {
    format!(
        "/v1/measurements/{}/comparison{suffix}?budgets={}&models={}&lobes={lobes}",
        percent_encode(measurement),
        percent_encode(budgets),
        percent_encode(models)
    )
}

/// Percent-encodes a query value.
fn percent_encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// Any image the `image` crate reads, re-encoded as the base64 PNG a highlight's
/// `import_layer` edit carries.
pub fn png_base64_of_image(path: &Path) -> Result<String> {
    use base64::Engine as _;
    let image_error = |message: String| ClientError::Image {
        path: path.display().to_string(),
        message,
    };
    let img = image::open(path).map_err(|e| image_error(format!("not a readable image: {e}")))?;
    let mut png = Vec::new();
    img.to_rgb8()
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| image_error(format!("re-encoding as PNG: {e}")))?;
    Ok(base64::engine::general_purpose::STANDARD.encode(png))
}

/// `&spp=N` for a preview with a fixed sample count; nothing for a progressive one.
fn spp_query(spp: Option<u32>) -> String {
    spp.map(|n| format!("&spp={n}")).unwrap_or_default()
}
