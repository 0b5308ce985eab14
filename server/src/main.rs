//! `specula-server`: runs the Specula service on embedded defaults, and administers its
//! teams and tokens (`specula-server admin …`).

use anyhow::Context;
use clap::Parser;
use server::store::TokenAccess;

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
    /// Manage teams and tokens in the store of --data-dir (or --database-url).
    #[command(subcommand)]
    Admin(Admin),
    /// Run fits (or previews, --role render) from a shared queue (PostgreSQL,
    /// --database-url) without serving HTTP: start as many as the work needs, on any
    /// machine that sees the database and the blob store (--blob-url s3://…, or a
    /// --data-dir shared with the API server). `kill -9` loses nothing: the job's lease
    /// runs out (--lease-s) and another worker takes it.
    Worker {
        /// `fit`: fit jobs. `render`: the previews of API servers on the same store,
        /// drawn on this machine's GPU (or its CPU reference, --renderer cpu); while a
        /// render worker is alive, API servers queue their previews for it.
        #[arg(long, value_enum, default_value_t = Role::Fit)]
        role: Role,
        /// Fits (or renders) this process runs at once.
        #[arg(long, default_value_t = 1)]
        concurrency: usize,
    },
}

/// What a worker process runs.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Fit,
    Render,
}

#[derive(clap::Subcommand, Debug)]
enum Admin {
    /// Create a team; once a team exists, every /v1 request needs a token.
    CreateTeam { name: String },
    /// Create an API token for a team and print it (once: only its hash is stored).
    CreateToken {
        team: String,
        /// A token that can only read.
        #[arg(long, conflicts_with = "admin")]
        read_only: bool,
        /// A read-write token that may also change the items from before teams existed
        /// (the demo library, single-team uploads), read-only to every other token.
        #[arg(long)]
        admin: bool,
    },
    /// List the live tokens: id, team, read-write or read-only, creation time (never
    /// the token itself; only its hash is stored).
    ListTokens,
    /// Revoke a token, by the id `list-tokens` shows or by the token itself; it is
    /// refused from the next request on.
    RevokeToken { id_or_token: String },
    /// Delete a team: its tokens (refused from the next request on: 401), its fit jobs,
    /// its materials and highlights with all their versions, and its records of the
    /// measurements it uploaded. Nothing of another team changes. Cannot be undone.
    DeleteTeam { name: String },
}

async fn admin(config: &server::Config, command: Admin) -> anyhow::Result<()> {
    let store = server::open_store(config)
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
        Admin::CreateToken {
            team,
            read_only,
            admin,
        } => {
            let t = store
                .team_by_name(&team)
                .await?
                .with_context(|| format!("no team named {team:?}"))?;
            let access = match (read_only, admin) {
                (true, _) => TokenAccess::ReadOnly,
                (false, true) => TokenAccess::Admin,
                (false, false) => TokenAccess::ReadWrite,
            };
            let token = store.create_token(&t.id, access).await?;
            let kind = access.name();
            eprintln!(
                "{kind} token for team {} (shown once; only its hash is stored):",
                t.name
            );
            println!("{token}");
        }
        Admin::ListTokens => {
            let tokens = store.tokens().await?;
            if tokens.is_empty() {
                eprintln!("no tokens");
            }
            println!(
                "{:<16}  {:<10}  {:<24}  created (UTC)",
                "id", "access", "team"
            );
            for t in tokens {
                let access = t.access.name();
                println!(
                    "{:<16}  {:<10}  {:<24}  {}",
                    t.id,
                    access,
                    t.team.name,
                    utc_from_ms(t.created_ms)
                );
            }
        }
        Admin::DeleteTeam { name } => {
            let t = store
                .team_by_name(&name)
                .await?
                .with_context(|| format!("no team named {name:?}"))?;
            let d = store
                .delete_team(&t.id)
                .await?
                .with_context(|| format!("team {name:?} was deleted meanwhile"))?;
            println!(
                "deleted team {} ({}): {} tokens, {} fit jobs, {} materials, {} highlights, {} measurement records",
                t.name, t.id, d.tokens, d.jobs, d.materials, d.highlights, d.measurements
            );
        }
        Admin::RevokeToken { id_or_token } => match store.revoke_token(&id_or_token).await? {
            0 => anyhow::bail!(
                "no live token has id {id_or_token:?} (give the {}-digit id that list-tokens shows, or the token itself)",
                server::store::TOKEN_ID_HEX
            ),
            _ => println!("revoked {id_or_token}"),
        },
    }
    Ok(())
}

/// `specula-server worker`: fit or render workers on the shared queue until interrupted.
async fn worker(config: &server::Config, role: Role, concurrency: usize) -> anyhow::Result<()> {
    if concurrency == 0 {
        anyhow::bail!("--concurrency must be at least 1");
    }
    let store = server::open_store(config)
        .await
        .context("opening the store")?;
    if !store.is_shared() {
        anyhow::bail!(
            "worker processes share their queue through PostgreSQL: pass --database-url postgres://… \
             (the embedded SQLite store runs its fits in the server process, --workers N)"
        );
    }
    let blobs = store.blob_url().to_string();
    match role {
        Role::Fit => {
            let jobs = server::job_system(store, config);
            jobs.spawn_workers(concurrency);
            tracing::info!(concurrency, %blobs, "fit worker running");
        }
        Role::Render => {
            let renderer = server::jobs::remote_render::RenderWorkers::spawn(
                store,
                config.renderer.forces_cpu(),
                concurrency,
                config.lease_ms(),
                config.max_preview_spp,
            )
            .await
            .context("starting the render workers")?;
            tracing::info!(concurrency, %blobs, %renderer, "render worker running");
        }
    }
    let _ = tokio::signal::ctrl_c().await;
    Ok(())
}

/// `YYYY-MM-DD HH:MM:SS` (UTC) of milliseconds since the Unix epoch (civil-from-days,
/// H. Hinnant's algorithm).
fn utc_from_ms(ms: i64) -> String {
    let secs = ms.div_euclid(1000);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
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
    match cli.command {
        Some(Command::Admin(command)) => return admin(&cli.config, command).await,
        Some(Command::Worker { role, concurrency }) => {
            return worker(&cli.config, role, concurrency).await;
        }
        None => {}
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
    tracing::info!(addr = %listener.local_addr()?, data_dir = %state.config.data_dir.display(), blobs = %state.store.blob_url(), "listening");
    let limits = server::serve::ConnectionLimits::of(&state.config);
    server::serve::serve(listener, server::app(state), limits, async {
        let _ = tokio::signal::ctrl_c().await;
    })
    .await
    .context("serving")?;
    Ok(())
}
