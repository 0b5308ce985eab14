//! Serialised material bodies and their ETags, per material and version, so that a read
//! of `GET /v1/materials/{id}` (and of a version) costs a map lookup instead of a store
//! join, a JSON parse, a re-serialisation and a SHA-256, and a 304 costs no store read.
//!
//! **Every write of a material goes through `forget`** (today: `PATCH`, and a refit job,
//! which writes the next version of a material from a worker: the worker calls
//! `forget` just before and just after the write, `Jobs::on_material_written`, so that
//! a client that sees the job succeed finds no stale body; other fits create new ids,
//! which nothing can have cached, as misses are not cached). A body holds the
//! material's `latest_version`, so a new version makes every cached version of that
//! material stale: `forget` drops them all. A read that started before a write may
//! finish after it with the old body; a generation counter, bumped by every `forget`,
//! keeps such a body out of the cache (it still answers that one request, as the read
//! it raced would have).
//!
//! The cache lives in this process: it is right while this process is the only writer
//! of its store (the embedded default). A server that shares its store with other
//! writers must invalidate across processes (ARCHITECTURE.md, "Inside `server`").

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use axum::body::Bytes;
use axum::http::HeaderMap;
use axum::response::Response;
use proto::Material;

/// Bodies kept at most; past it the cache starts again empty (a bounded memory, and
/// the hot materials come back on their next read).
const MAX_BODIES: usize = 4096;

/// One cached response body, with what a read needs to check before serving it.
#[derive(Debug)]
pub struct CachedBody {
    pub body: Bytes,
    /// `"…"`: the first 16 bytes of the body's SHA-256, in hex, quoted.
    pub etag: String,
    /// The owning team and whether the material is shared: who may see it.
    pub team: Option<String>,
    pub shared: bool,
}

impl CachedBody {
    fn of(material: &Material) -> Result<CachedBody, serde_json::Error> {
        let body = serde_json::to_vec(material)?;
        Ok(CachedBody {
            etag: super::etag_of(&body),
            body: Bytes::from(body),
            team: material.team.clone(),
            shared: material.shared,
        })
    }

    /// The JSON body with its ETag, or 304 when `If-None-Match` holds it.
    pub fn response(&self, headers: &HeaderMap) -> Response {
        super::json_bytes_with_etag(headers, &self.etag, self.body.clone())
    }
}

/// (material id, version or `None` for the latest) → body.
type Map = HashMap<String, HashMap<Option<u32>, Arc<CachedBody>>>;

/// The cache (cheap to share: one per server state).
#[derive(Debug, Default)]
pub struct MaterialBodies {
    map: Mutex<(Map, usize)>,
    generation: AtomicU64,
}

impl MaterialBodies {
    /// The generation to pass to [`MaterialBodies::put`]: read it before the store.
    pub fn generation(&self) -> u64 {
        self.generation.load(Ordering::Acquire)
    }

    pub fn get(&self, id: &str, version: Option<u32>) -> Option<Arc<CachedBody>> {
        let guard = self.map.lock().ok()?;
        guard.0.get(id)?.get(&version).cloned()
    }

    /// The body of `material` as read at `version`; cached unless a write came between
    /// `generation` and now.
    pub fn put(
        &self,
        generation: u64,
        version: Option<u32>,
        material: &Material,
    ) -> Result<Arc<CachedBody>, serde_json::Error> {
        let cached = Arc::new(CachedBody::of(material)?);
        if let Ok(mut guard) = self.map.lock()
            && self.generation.load(Ordering::Acquire) == generation
        {
            let (map, count) = &mut *guard;
            if *count >= MAX_BODIES {
                map.clear();
                *count = 0;
            }
            let versions = map.entry(material.id.clone().into()).or_default();
            if versions.insert(version, cached.clone()).is_none() {
                *count += 1;
            }
        }
        Ok(cached)
    }

    /// Drops every cached version of `id`: call after any write of that material.
    pub fn forget(&self, id: &str) {
        if let Ok(mut guard) = self.map.lock() {
            self.generation.fetch_add(1, Ordering::AcqRel);
            let (map, count) = &mut *guard;
            if let Some(versions) = map.remove(id) {
                *count -= versions.len();
            }
        }
    }

    /// Drops every cached body (when the writes to forget are not known).
    pub fn forget_all(&self) {
        if let Ok(mut guard) = self.map.lock() {
            self.generation.fetch_add(1, Ordering::AcqRel);
            *guard = (Map::new(), 0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::header;
    use sha2::{Digest, Sha256};

    fn material(id: &str, version: u32, latest: u32) -> Material {
        use proto::{Basis, Form};
        let constant = brdf::model::ChannelSigma::Surface(brdf::model::Rational2 {
            basis: Basis::Monomial,
            num_degree: 0,
            den_degree: 0,
            numerator: vec![0.3],
            denominator: vec![1.0],
        });
        let model = brdf::model::IsfModel::new(
            Form::Surface,
            Basis::Monomial,
            0.01,
            [constant.clone(), constant.clone(), constant],
        );
        let provenance = proto::Provenance {
            source_sha256: String::new(),
            source_format: "test".into(),
            source_name: None,
            conversion: None,
            settings: brdf::fit::FitOptions::default().settings(),
            errors: Vec::new(),
            generator: "test".into(),
        };
        Material {
            id: id.into(),
            version,
            latest_version: latest,
            name: "m".into(),
            description: String::new(),
            tags: Vec::new(),
            form: Form::Surface,
            measurement: None,
            team: None,
            shared: false,
            archived: false,
            created_ms: 0,
            note: String::new(),
            stale_import: None,
            document: proto::MaterialDocument::Isf(Box::new(model.to_material(
                None,
                provenance,
                [[0.0; 2]; 3],
            ))),
            report: None,
        }
    }

    #[test]
    fn a_write_drops_every_version_and_a_raced_read_is_not_cached() {
        let cache = MaterialBodies::default();
        let g = cache.generation();
        let latest = cache.put(g, None, &material("a", 1, 1)).expect("put");
        cache.put(g, Some(1), &material("a", 1, 1)).expect("put");
        assert_eq!(cache.get("a", None).expect("hit").etag, latest.etag);
        // A read that began before this write finishes after it: not cached.
        let before = cache.generation();
        cache.forget("a");
        assert!(cache.get("a", None).is_none() && cache.get("a", Some(1)).is_none());
        cache.put(before, None, &material("a", 1, 1)).expect("put");
        assert!(cache.get("a", None).is_none(), "a stale body was cached");
        let now = cache
            .put(cache.generation(), None, &material("a", 2, 2))
            .expect("put");
        assert_ne!(now.etag, latest.etag);
        assert_eq!(cache.get("a", None).expect("hit").etag, now.etag);
    }

    #[test]
    fn the_etag_is_the_bodys_digest_and_answers_304() {
        let cache = MaterialBodies::default();
        let body = cache.put(0, None, &material("b", 1, 1)).expect("put");
        let digest = Sha256::digest(&body.body);
        assert_eq!(
            body.etag,
            format!("\"{}\"", crate::digest::hex(&digest[..16]))
        );
        let mut headers = HeaderMap::new();
        headers.insert(header::IF_NONE_MATCH, body.etag.parse().expect("header"));
        assert_eq!(body.response(&headers).status(), 304);
        assert_eq!(body.response(&HeaderMap::new()).status(), 200);
    }
}
