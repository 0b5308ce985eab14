//! What the end-to-end tests share: a real server on a loopback port.

use std::path::Path;

/// Starts a server with its embedded store on a loopback port.
pub fn start_server(dir: &Path, demo: bool) -> (tokio::runtime::Runtime, String) {
    start_server_at(dir, demo, "127.0.0.1:0")
}

/// [`start_server`] on a given address (port 0: any free one).
#[allow(dead_code)]
pub fn start_server_at(dir: &Path, demo: bool, bind: &str) -> (tokio::runtime::Runtime, String) {
    let (runtime, url, _) = start_server_with_state(dir, demo, bind);
    (runtime, url)
}

/// [`start_server_at`], with the server's state: for a test that writes to its store
/// what no request can (a record from an older version).
pub fn start_server_with_state(
    dir: &Path,
    demo: bool,
    bind: &str,
) -> (tokio::runtime::Runtime, String, server::AppState) {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let mut config = server::Config::for_tests(dir.join("data"));
    config.demo = demo;
    let (addr, state) = runtime.block_on(async {
        let state = server::build(config).await.expect("server");
        let listener = tokio::net::TcpListener::bind(bind).await.expect("bind");
        let addr = listener.local_addr().expect("addr");
        let limits = server::serve::ConnectionLimits::of(&state.config);
        let app = server::app(state.clone());
        tokio::spawn(async move {
            server::serve::serve(listener, app, limits, std::future::pending()).await
        });
        (addr, state)
    });
    (runtime, format!("http://{addr}"), state)
}
