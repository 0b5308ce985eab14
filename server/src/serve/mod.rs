//! Serving connections with limits that keep the service answering under abuse: at
//! most `max_connections` open at once (kept below the process's open-file limit), a
//! header-read timeout, an idle timeout on keep-alive connections, and, at the cap,
//! eviction of the longest-idle connection so that a new request (`/healthz` among
//! them) is still served while idle sockets pile up. **A connection with a request in
//! flight (an upload, an event stream) is never evicted**; uploads are bounded by their
//! own body-rate floor instead. Every socket is wrapped in a [`heads::HeadGuard`], so
//! that a request head hyper would refuse with a bare status line gets a problem+json
//! answer too.

pub mod heads;

use std::collections::BTreeMap;
use std::future::Future;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use http_body_util::BodyExt as _;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::net::TcpListener;
use tokio::sync::Notify;
use tower::ServiceExt as _;

/// Connection limits.
#[derive(Debug, Clone, Copy)]
pub struct ConnectionLimits {
    pub max_connections: usize,
    /// For a request's headers to arrive, and for an idle keep-alive connection.
    pub idle_timeout: Duration,
}

impl ConnectionLimits {
    /// The configured limits, with the connection cap kept 64 below the soft limit on
    /// open files (read from `/proc/self/limits` where there is one), so that the
    /// database, blobs and the listener always have descriptors left.
    pub fn of(config: &crate::Config) -> ConnectionLimits {
        let fd_room = open_file_limit().map_or(usize::MAX, |n| n.saturating_sub(64).max(8));
        ConnectionLimits {
            max_connections: config.max_connections.clamp(1, fd_room),
            idle_timeout: Duration::from_secs(config.idle_timeout_s.max(1)),
        }
    }
}

/// The soft limit on open files, from `/proc/self/limits` (Linux).
fn open_file_limit() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max open files"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// One open connection, as the cap sees it (shared by the registry and the connection's
/// task).
#[derive(Debug, Clone)]
struct Tracked {
    /// Requests in flight (until their response body is finished or dropped).
    busy: Arc<AtomicUsize>,
    /// Milliseconds since the server started when it was last busy.
    last_active_ms: Arc<AtomicU64>,
    evict: Arc<Notify>,
}

#[derive(Debug, Default)]
struct Registry {
    next_id: u64,
    open: BTreeMap<u64, Tracked>,
}

/// Decrements a connection's in-flight count when a response body ends or is dropped.
struct InFlight {
    busy: Arc<AtomicUsize>,
    last_active_ms: Arc<AtomicU64>,
    clock: tokio::time::Instant,
}

impl Drop for InFlight {
    fn drop(&mut self) {
        self.last_active_ms
            .store(elapsed_ms(self.clock), Ordering::Relaxed);
        self.busy.fetch_sub(1, Ordering::SeqCst);
    }
}

fn elapsed_ms(clock: tokio::time::Instant) -> u64 {
    clock.elapsed().as_millis() as u64
}

/// Serves `app` on `listener` until `shutdown` completes.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnectionLimits,
    shutdown: impl Future<Output = ()>,
) -> std::io::Result<()> {
    let registry = Arc::new(Mutex::new(Registry::default()));
    let clock = tokio::time::Instant::now();
    tracing::info!(
        max_connections = limits.max_connections,
        idle_timeout_s = limits.idle_timeout.as_secs(),
        "connection limits"
    );
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            () = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    // Out of descriptors (or a transient error): back off, keep serving.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(20)).await;
                    continue;
                }
            },
        };
        let Some((id, tracked)) = admit(&registry, limits.max_connections, clock) else {
            tracing::warn!(%peer, "every connection is busy: refusing a new one");
            drop(stream);
            continue;
        };
        let registry = Arc::clone(&registry);
        let app = app.clone();
        tokio::spawn(async move {
            serve_connection(stream, app, &tracked, limits, clock).await;
            if let Ok(mut r) = registry.lock() {
                r.open.remove(&id);
            }
        });
    }
    Ok(())
}

/// Registers a new connection; at the cap, first evicts the longest-idle one. `None`
/// when every open connection is busy.
fn admit(
    registry: &Mutex<Registry>,
    max: usize,
    clock: tokio::time::Instant,
) -> Option<(u64, Tracked)> {
    let mut r = registry.lock().ok()?;
    if r.open.len() >= max {
        let idlest = r
            .open
            .iter()
            .filter(|(_, t)| t.busy.load(Ordering::SeqCst) == 0)
            .min_by_key(|(_, t)| t.last_active_ms.load(Ordering::Relaxed))
            .map(|(id, _)| *id)?;
        if let Some(t) = r.open.remove(&idlest) {
            t.evict.notify_one();
        }
    }
    let id = r.next_id;
    r.next_id += 1;
    let tracked = Tracked {
        busy: Arc::new(AtomicUsize::new(0)),
        last_active_ms: Arc::new(AtomicU64::new(elapsed_ms(clock))),
        evict: Arc::new(Notify::new()),
    };
    r.open.insert(id, tracked.clone());
    Some((id, tracked))
}

/// HTTP/1.1 on one socket until the client closes, the connection idles past the
/// timeout, or it is evicted.
async fn serve_connection(
    stream: tokio::net::TcpStream,
    app: Router,
    tracked: &Tracked,
    limits: ConnectionLimits,
    clock: tokio::time::Instant,
) {
    let (busy, last_active_ms) = (
        Arc::clone(&tracked.busy),
        Arc::clone(&tracked.last_active_ms),
    );
    let service =
        hyper::service::service_fn(move |request: hyper::Request<hyper::body::Incoming>| {
            busy.fetch_add(1, Ordering::SeqCst);
            last_active_ms.store(elapsed_ms(clock), Ordering::Relaxed);
            let in_flight = InFlight {
                busy: Arc::clone(&busy),
                last_active_ms: Arc::clone(&last_active_ms),
                clock,
            };
            let response = app.clone().oneshot(request.map(Body::new));
            async move {
                let response = response.await?;
                // The request stays in flight until its body is finished or dropped.
                Ok::<_, std::convert::Infallible>(response.map(move |body| {
                    Body::new(body.map_frame(move |frame| {
                        let _ = &in_flight;
                        frame
                    }))
                }))
            }
        });
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.idle_timeout)
        .keep_alive(true);
    let guarded = heads::HeadGuard::new(stream, Arc::clone(&tracked.busy));
    let connection = builder.serve_connection(TokioIo::new(guarded), service);
    let mut connection = std::pin::pin!(connection);
    let idle_ms = limits.idle_timeout.as_millis() as u64;
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    loop {
        tokio::select! {
            result = connection.as_mut() => {
                if let Err(e) = result {
                    tracing::debug!(error = %e, "connection ended with an error");
                }
                return;
            }
            () = tracked.evict.notified() => {
                tracing::debug!("evicting an idle connection at the connection cap");
                return;
            }
            _ = tick.tick() => {
                let idle = tracked.busy.load(Ordering::SeqCst) == 0
                    && elapsed_ms(clock).saturating_sub(tracked.last_active_ms.load(Ordering::Relaxed)) > idle_ms;
                if idle {
                    return;
                }
            }
        }
    }
}
