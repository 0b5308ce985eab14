//! `specula-server`: runs the Specula service on embedded defaults.

use anyhow::Context;
use clap::Parser;

#[derive(Parser, Debug)]
#[command(
    name = "specula-server",
    version,
    about = "The Specula material service"
)]
struct Cli {
    #[command(flatten)]
    config: server::Config,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,tower_http=info,sqlx=warn".into()),
        )
        .init();
    let cli = Cli::parse();
    let bind = cli.config.bind;
    if !bind.ip().is_loopback() {
        tracing::warn!(%bind, "listening beyond loopback without authentication: every client can read and write");
    } else {
        tracing::info!("no authentication configured: single-team mode on loopback");
    }
    let state = server::build(cli.config)
        .await
        .context("opening the store")?;
    let listener = tokio::net::TcpListener::bind(bind)
        .await
        .with_context(|| format!("binding {bind}"))?;
    tracing::info!(addr = %listener.local_addr()?, data_dir = %state.config.data_dir.display(), "listening");
    axum::serve(listener, server::app(state))
        .with_graceful_shutdown(async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await
        .context("serving")?;
    Ok(())
}
