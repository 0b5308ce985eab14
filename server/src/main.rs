//! `specula-server`: runs the Specula service on embedded defaults, and administers its
//! teams and tokens (`specula-server admin …`).

use anyhow::Context;
use clap::Parser;
use server::store::Store as _;

#[derive(Parser, Debug)]
#[command(
    name = "specula-server",
    version,
    about = "The Specula material service"
)]
struct Cli {
    #[command(flatten)]
    config: server::Config,
    /// Serve beyond loopback even with no team configured (anyone can read and write).
    #[arg(long, env = "SPECULA_ALLOW_UNAUTHENTICATED")]
    allow_unauthenticated: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Manage teams and tokens in the store of --data-dir.
    #[command(subcommand)]
    Admin(Admin),
}

#[derive(clap::Subcommand, Debug)]
enum Admin {
    /// Create a team; once a team exists, every /v1 request needs a token.
    CreateTeam { name: String },
    /// Create an API token for a team and print it (once: only its hash is stored).
    CreateToken {
        team: String,
        /// A token that can only read.
        #[arg(long)]
        read_only: bool,
    },
}

async fn admin(config: &server::Config, command: Admin) -> anyhow::Result<()> {
    let store = server::store::SqliteStore::open(&config.data_dir)
        .await
        .context("opening the store")?;
    match command {
        Admin::CreateTeam { name } => {
            if store.team_by_name(&name).await?.is_some() {
                anyhow::bail!("team {name:?} already exists");
            }
            let team = store.create_team(&name).await?;
            println!("created team {} ({})", team.name, team.id);
        }
        Admin::CreateToken { team, read_only } => {
            let t = store
                .team_by_name(&team)
                .await?
                .with_context(|| format!("no team named {team:?}"))?;
            let token = store.create_token(&t.id, !read_only).await?;
            let kind = if read_only { "read-only" } else { "read-write" };
            eprintln!(
                "{kind} token for team {} (shown once; only its hash is stored):",
                t.name
            );
            println!("{token}");
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    let runtime = match tokio::runtime::Runtime::new() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: starting the async runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The whole chain, one line: what failed and why.
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

async fn run() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,tower_http=info,sqlx=warn".into()),
        )
        .init();
    let cli = Cli::parse();
    if let Some(Command::Admin(command)) = cli.command {
        return admin(&cli.config, command).await;
    }
    let bind = cli.config.bind;
    let state = server::build(cli.config)
        .await
        .context("opening the store")?;
    let teams = state.store.team_count().await.context("reading teams")?;
    if teams == 0 {
        if !bind.ip().is_loopback() && !cli.allow_unauthenticated {
            anyhow::bail!(
                "no team is configured, so nothing is authenticated: refusing to listen on {bind}. Create a team and \
                 a token (`specula-server admin create-team NAME`, then `admin create-token NAME`), bind to \
                 loopback, or pass --allow-unauthenticated"
            );
        }
        tracing::warn!(%bind, "no team configured: single-team mode without authentication");
    } else {
        tracing::info!(
            teams,
            "authentication on: every /v1 request needs a bearer token"
        );
    }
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
