//! The `s3://bucket/prefix` backend: blobs as objects of an S3-compatible store (AWS S3,
//! MinIO, …) through `object_store`, by the same keys as the file backend under the
//! URL's prefix. The endpoint, region and credentials come from the standard AWS
//! environment variables (`AWS_ENDPOINT_URL`, `AWS_REGION`, `AWS_ACCESS_KEY_ID`,
//! `AWS_SECRET_ACCESS_KEY`, …); an `http://` endpoint is allowed as it is named.
//! A PUT is atomic, so a reader never sees part of an object.

use std::path::Path;
use std::sync::Arc;

use object_store::aws::AmazonS3Builder;
use object_store::path::Path as ObjectPath;
use object_store::{ObjectStore, ObjectStoreExt, PutPayload};

use crate::store::{StoreError, StoreResult};

#[derive(Debug, Clone)]
pub struct ObjectBlobs {
    store: Arc<dyn ObjectStore>,
    /// The URL's path, without slashes at either end ("" for the bucket's root).
    prefix: String,
    /// `s3://bucket/prefix`, for messages.
    url: String,
}

impl ObjectBlobs {
    /// The bucket and prefix of `url` (`s3://bucket` or `s3://bucket/prefix`).
    pub fn open(url: &str) -> StoreResult<ObjectBlobs> {
        let invalid = |message: String| StoreError::Invalid {
            what: "blob URL".into(),
            message,
        };
        let rest = url
            .strip_prefix("s3://")
            .ok_or_else(|| invalid(format!("{url:?} is not an s3:// URL")))?;
        let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
        if bucket.is_empty() {
            return Err(invalid(format!(
                "{url:?} names no bucket (s3://BUCKET/PREFIX)"
            )));
        }
        let endpoint = std::env::var("AWS_ENDPOINT_URL_S3")
            .or_else(|_| std::env::var("AWS_ENDPOINT_URL"))
            .or_else(|_| std::env::var("AWS_ENDPOINT"))
            .unwrap_or_default();
        let builder = AmazonS3Builder::from_env()
            .with_bucket_name(bucket)
            .with_allow_http(endpoint.starts_with("http://"));
        ObjectBlobs::with_builder(url, prefix, builder)
    }

    /// The store `builder` configures (its bucket set), under `prefix`.
    fn with_builder(url: &str, prefix: &str, builder: AmazonS3Builder) -> StoreResult<ObjectBlobs> {
        install_crypto_provider();
        let store = builder.build().map_err(|e| StoreError::Object {
            key: url.to_string(),
            source: e,
        })?;
        Ok(ObjectBlobs {
            store: Arc::new(store),
            prefix: prefix.trim_matches('/').to_string(),
            url: url.to_string(),
        })
    }

    fn location(&self, key: &str) -> ObjectPath {
        if self.prefix.is_empty() {
            ObjectPath::from(key)
        } else {
            ObjectPath::from(format!("{}/{key}", self.prefix))
        }
    }

    fn error(&self, key: &str, e: object_store::Error) -> StoreError {
        StoreError::Object {
            key: format!("{}/{key}", self.url.trim_end_matches('/')),
            source: e,
        }
    }

    pub async fn read(&self, key: &str) -> StoreResult<Vec<u8>> {
        let got = self
            .store
            .get(&self.location(key))
            .await
            .map_err(|e| self.error(key, e))?;
        let bytes = got.bytes().await.map_err(|e| self.error(key, e))?;
        Ok(bytes.to_vec())
    }

    /// The bytes under `key`, `None` when there are none or they cannot be read (for
    /// caches, which recompute what they cannot read; other errors are logged).
    pub async fn read_if_present(&self, key: &str) -> Option<Vec<u8>> {
        match self.read(key).await {
            Ok(bytes) => Some(bytes),
            Err(StoreError::Object {
                source: object_store::Error::NotFound { .. },
                ..
            }) => None,
            Err(e) => {
                tracing::warn!(error = %e, "blob store read failed; recomputing");
                None
            }
        }
    }

    pub async fn exists(&self, key: &str) -> bool {
        self.store.head(&self.location(key)).await.is_ok()
    }

    pub async fn write(&self, key: &str, bytes: Vec<u8>) -> StoreResult<()> {
        self.store
            .put(&self.location(key), PutPayload::from(bytes))
            .await
            .map(|_| ())
            .map_err(|e| self.error(key, e))
    }

    /// Puts a staged file under `key` (one PUT: an upload is at most
    /// `--max-upload-bytes`, far below S3's 5 GB limit for one), then removes the file.
    /// An object already present wins: blobs are content addressed.
    pub async fn commit(&self, key: &str, staged: &Path) -> StoreResult<()> {
        let at = |source| StoreError::Blob {
            path: staged.to_path_buf(),
            source,
        };
        if !self.exists(key).await {
            let bytes = tokio::fs::read(staged).await.map_err(at)?;
            self.write(key, bytes).await?;
        }
        tokio::fs::remove_file(staged).await.map_err(at)
    }
}

/// TLS for `https://` endpoints is rustls on ring, which must be the process's default
/// provider before the first client is built (a no-op when one is installed already).
/// rustls deprecates ring's provider because it has no post-quantum key exchange; it is
/// kept because aws-lc-rs, the alternative, is a C build that would double the
/// server's compile time, and S3's TLS does not yet offer post-quantum groups anyway.
#[allow(deprecated)]
fn install_crypto_provider() {
    let _ = rustls::crypto::ring::default_provider().install_default();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn an_unreachable_https_endpoint_is_an_error_naming_the_key_not_a_panic() {
        // TLS is set up (the ring provider is installed before the client is built), and
        // a store that cannot be reached fails the read with the key it wanted.
        let builder = AmazonS3Builder::new()
            .with_bucket_name("bucket")
            .with_region("us-east-1")
            .with_access_key_id("k")
            .with_secret_access_key("s")
            .with_endpoint("https://127.0.0.1:9")
            .with_retry(object_store::RetryConfig {
                max_retries: 0,
                ..Default::default()
            });
        let blobs = ObjectBlobs::with_builder("s3://bucket/p", "p", builder).expect("store");
        let err = blobs.read("blobs/ab/abc").await.expect_err("unreachable");
        assert!(
            err.to_string()
                .starts_with("object store at s3://bucket/p/blobs/ab/abc: "),
            "{err}"
        );
        assert_eq!(blobs.read_if_present("previews/x.png").await, None);
        assert!(!blobs.exists("previews/x.png").await);
    }

    #[test]
    fn urls_name_a_bucket() {
        for bad in ["s3://", "s3:///prefix", "file:///tmp"] {
            let err = ObjectBlobs::open(bad).expect_err(bad).to_string();
            assert!(err.contains("blob URL"), "{bad}: {err}");
        }
    }
}
