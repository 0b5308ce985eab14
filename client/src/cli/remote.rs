//! The commands that talk to a server through the typed `client` library: `login`,
//! `upload`, `fit --remote`, `jobs`, `get`, `ls`, `tag`, and launching `studio` and
//! `serve`.

use crate::*;

/// Where the server is, from flags, the environment or the saved login.
#[derive(Debug, Clone)]
pub(crate) struct Remote {
    pub(crate) server: Option<String>,
    pub(crate) token: Option<String>,
}

#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct SavedLogin {
    pub(crate) server: Option<String>,
    pub(crate) token: Option<String>,
}

pub(crate) fn login_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("specula").join("login.json"))
}

pub(crate) fn saved_login() -> SavedLogin {
    login_path()
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

impl Remote {
    pub(crate) fn client(&self) -> client::Client {
        let saved = saved_login();
        let server = self
            .server
            .clone()
            .or(saved.server)
            .unwrap_or_else(|| "http://127.0.0.1:8080".into());
        client::Client::new(&server, self.token.clone().or(saved.token))
    }
}

pub(crate) fn login(remote: &Remote) -> Result<()> {
    let client = remote.client();
    let path = login_path().context("no HOME or XDG_CONFIG_HOME to keep the login in")?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let saved = SavedLogin {
        server: Some(client.base_url().to_string()),
        token: remote.token.clone(),
    };
    std::fs::write(&path, serde_json::to_string_pretty(&saved)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let n = client.materials(None, None)?.len();
    println!(
        "logged in to {} ({n} materials visible); saved in {}",
        client.base_url(),
        path.display()
    );
    Ok(())
}

pub(crate) fn upload(remote: &Remote, file: &Path) -> Result<()> {
    let info = remote.client().upload_file(file)?;
    println!("{}", info.id);
    eprintln!(
        "{}: {} ({} bytes, {} samples)",
        info.name.as_deref().unwrap_or("-"),
        info.format,
        info.bytes,
        info.summary.samples
    );
    Ok(())
}

pub(crate) fn remote_fit(remote: &Remote, a: FitArgs) -> Result<()> {
    let client = remote.client();
    let measurement = if a.file.exists() {
        let info = client.upload_file(&a.file)?;
        eprintln!("uploaded {} as {}", a.file.display(), info.id);
        info.id
    } else {
        a.file.display().to_string().into()
    };
    let common = proto::FitCommon {
        measurement,
        name: a.name.clone(),
        tags: None,
        time_budget_s: Some(a.time_budget),
        refit: None,
    };
    let request = match &a.model {
        // The same flags as a local analytic fit.
        Some(model) => proto::FitRequest::Analytic(proto::AnalyticFitRequest {
            common,
            model: model.clone(),
            lobes: Some(a.lobes),
            objective: Some(a.objective.clone().unwrap_or_else(|| "ngan".into())),
            per_channel: Some(a.per_channel),
        }),
        None => proto::FitRequest::Isf(proto::IsfFitRequest {
            common,
            form: (!matches!(a.form, FormArg::Auto)).then(|| a.form.into()),
            objective: a.objective.clone(),
            coeffs: Some(a.coeffs),
            basis: Some(a.basis.into()),
        }),
    };
    let created = client.fit(&request)?;
    let material = follow_fit(&client, &created, a.model.is_some())?;
    if a.json {
        // The fit report of an ISF fit; an analytic document carries its own.
        let m = client.material(&material, None)?;
        match (&m.report, &m.document) {
            (Some(report), _) => println!("{}", serde_json::to_string(report)?),
            (None, doc) => println!("{}", serde_json::to_string(doc)?),
        }
    } else {
        println!("{material}");
    }
    Ok(())
}

/// Follows a fit job to its end with a live progress line; the material it made (or,
/// for a refit, replaced with a new version).
fn follow_fit(
    client: &client::Client,
    created: &proto::JobCreated,
    analytic: bool,
) -> Result<proto::MaterialId> {
    // A live progress line from the job's event stream (hidden when stderr is not a terminal).
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.set_message(format!("job {} queued", created.id));
    bar.enable_steady_tick(Duration::from_millis(120));
    let mut iterations = 0u64;
    let mut last = None;
    client.follow(&created.id, |event| {
        match event {
            proto::JobEvent::Iteration { channel, part, degrees, record } => {
                iterations += 1;
                bar.set_message(format!(
                    "fitting: {iterations} DCA iterations; channel {channel} {part} {}/{}: delta {:.3e}",
                    degrees[0], degrees[1], record.delta
                ));
            }
            proto::JobEvent::AnalyticStart { channels, start, cost, .. } => {
                iterations += 1;
                bar.set_message(format!(
                    "fitting: solver start {start} on channels {channels}: cost {cost:.3e}"
                ));
            }
            proto::JobEvent::State { state, material, error } => {
                bar.set_message(format!("job {}", state.as_str()));
                last = Some((*state, material.clone(), error.clone()));
            }
        }
        std::ops::ControlFlow::Continue(())
    })?;
    bar.finish_and_clear();
    eprintln!(
        "job {} {} after {iterations} {}",
        created.id,
        last.as_ref().map_or("ended", |l| l.0.as_str()),
        if analytic {
            "solver starts"
        } else {
            "DCA iterations"
        }
    );
    let job = client.job(&created.id)?;
    match (job.state, job.material) {
        (proto::JobState::Succeeded, Some(material)) => Ok(material),
        (state, _) => bail!(
            "job {} ended {}: {}",
            created.id,
            state.as_str(),
            job.error.or(last.and_then(|l| l.2)).unwrap_or_default()
        ),
    }
}

/// The fit request that made `m` again, from its provenance's settings, as a refit of
/// it: an analytic model with its lobes, objective and channel sharing; an ISF fit with
/// its objective, basis and budget, and its form unless the render objective chose it
/// (then the refit chooses again, on the corrected data).
fn refit_request(m: &proto::Material) -> Result<proto::FitRequest> {
    let Some(measurement) = m.measurement.clone() else {
        bail!(
            "{} has no measurement to fit again (an uploaded document)",
            m.id
        );
    };
    let common = |time_budget_s: f64| proto::FitCommon {
        measurement,
        name: None,
        tags: None,
        time_budget_s: Some(time_budget_s),
        refit: Some(m.id.clone()),
    };
    Ok(match &m.document {
        proto::MaterialDocument::Analytic(a) => {
            let s = &a.provenance.settings;
            proto::FitRequest::Analytic(proto::AnalyticFitRequest {
                common: common(s.time_budget_s),
                model: a.model.clone(),
                lobes: Some(s.lobes),
                objective: Some(s.objective.clone()),
                per_channel: Some(!s.shared_lobe),
            })
        }
        proto::MaterialDocument::Isf(d) => {
            let s = &d.provenance.settings;
            let chosen_by_elog = s.objective.as_deref().is_none_or(|o| o == "render");
            let form = match s.form {
                _ if chosen_by_elog => None,
                proto::Form::Bezier => Some(proto::Form::Curves),
                f => Some(f),
            };
            proto::FitRequest::Isf(proto::IsfFitRequest {
                common: common(s.time_budget_s),
                objective: s.objective.clone(),
                form,
                coeffs: Some(s.coefficients),
                basis: Some(s.basis),
            })
        }
    })
}

/// `specula refit`: each material fitted again from its measurement, as its next
/// version; with `stale`, every material the server lists as made by a stale import.
pub(crate) fn refit(remote: &Remote, ids: &[String], stale: bool) -> Result<()> {
    let client = remote.client();
    let mut ids: Vec<String> = ids.to_vec();
    if stale {
        let listed = client.stale_materials()?;
        if listed.is_empty() && ids.is_empty() {
            eprintln!("no material needs a refit");
            return Ok(());
        }
        ids.extend(listed.into_iter().map(|m| m.id.into()));
    }
    if ids.is_empty() {
        bail!("give material ids, or --stale for every material made by a stale import");
    }
    for id in &ids {
        let current = client.material(id, None)?;
        if let Some(why) = &current.stale_import {
            eprintln!("{id} ({}): {why}", current.name);
        }
        let request = refit_request(&current)?;
        let created = client.fit(&request)?;
        let analytic = matches!(request, proto::FitRequest::Analytic(_));
        let material = follow_fit(&client, &created, analytic)?;
        let now = client.material(&material, None)?;
        println!(
            "{} v{} (was v{}){}",
            now.id,
            now.version,
            current.version,
            if now.stale_import.is_some() {
                ": still stale"
            } else {
                ""
            }
        );
    }
    Ok(())
}

pub(crate) fn jobs(remote: &Remote) -> Result<()> {
    let jobs = remote.client().jobs()?;
    println!(
        "{:<34} {:<10} {:<10} {:<34} error",
        "job", "state", "iters", "material"
    );
    for j in jobs {
        println!(
            "{:<34} {:<10} {:<10} {:<34} {}",
            j.id,
            j.state.as_str(),
            j.progress.iterations,
            j.material.as_deref().unwrap_or("-"),
            j.error.as_deref().unwrap_or("")
        );
    }
    Ok(())
}

pub(crate) fn get(
    remote: &Remote,
    id: &str,
    version: Option<u32>,
    format: &str,
    document: bool,
    measured: bool,
    output: Option<PathBuf>,
) -> Result<()> {
    let local = Path::new(id).is_file();
    if format == "rgl" {
        return get_rgl(remote, id, version, measured, output.as_deref());
    }
    if measured {
        bail!("--measured applies to --format rgl");
    }
    if INTERCHANGE_FORMATS.contains(&format) {
        if document {
            bail!("--document applies to --format json");
        }
        return get_interchange(remote, id, version, format, output.as_deref());
    }
    if format != "json" {
        let Some(target) = render::codegen::ExportTarget::parse(format) else {
            bail!(
                "--format {format:?}: expected json, rgl, one of {:?} or one of {INTERCHANGE_FORMATS:?}",
                render::codegen::ExportTarget::NAMES
            );
        };
        let code = if local {
            let doc = read_material_file(Path::new(id))?;
            let title = format!("Specula material {}", doc.name().unwrap_or(id));
            render::RenderMaterial::from_document(&doc)?.export(target, &title)?
        } else {
            remote.client().code(id, version, format)?
        };
        return write_output(output.as_deref(), code);
    }
    if local {
        let doc = read_material_file(Path::new(id))?;
        return write_output(
            output.as_deref(),
            serde_json::to_string_pretty(&doc)? + "\n",
        );
    }
    let m = remote.client().material(id, version)?;
    let text = if document {
        serde_json::to_string_pretty(&m.document)?
    } else {
        serde_json::to_string_pretty(&m)?
    };
    match output {
        Some(path) => std::fs::write(&path, text + "\n")
            .with_context(|| format!("writing {}", path.display()))?,
        None => println!("{text}"),
    }
    Ok(())
}

/// `specula get X --format rgl -o X.bsdf`: a library material (its fit, or with
/// `measured` its measurement) exported by the server, or a file here: a material file
/// (ISF or analytic), or a measurement of any format Specula reads (MERL-grid data as
/// it is, scattered samples resampled onto the MERL grid).
fn get_rgl(
    remote: &Remote,
    id: &str,
    version: Option<u32>,
    measured: bool,
    output: Option<&Path>,
) -> Result<()> {
    let Some(output) = output else {
        bail!("--format rgl writes a binary file: give -o FILE.bsdf");
    };
    let path = Path::new(id);
    let bytes = if path.is_file() {
        if version.is_some() || measured {
            bail!("--version and --measured apply to library materials, not to a file");
        }
        let (material, what) = match read_material_file(path) {
            Ok(doc) => (
                render::RenderMaterial::from_document(&doc)?,
                doc.name().unwrap_or(id).to_string(),
            ),
            Err(not_a_material) => {
                let m = Measurement::open(path).map_err(|e| {
                    anyhow::anyhow!(
                        "{} is neither a material file ({not_a_material:#}) nor a measurement ({e})",
                        path.display()
                    )
                })?;
                let grid = brdf::measured::merl_grid(m, brdf::measured::EXPORT_RESAMPLE_RADIUS);
                (
                    render::RenderMaterial::measured(Measurement::Merl(grid))?,
                    format!("the measurement {}", path.display()),
                )
            }
        };
        let description = format!("Specula export of {what}");
        material.rgl_bsdf(&description)?
    } else {
        remote.client().export_rgl(id, version, measured)?
    };
    std::fs::write(output, &bytes).with_context(|| format!("writing {}", output.display()))?;
    eprintln!("{}: {} bytes (RGL .bsdf)", output.display(), bytes.len());
    Ok(())
}

/// What `specula ls` lists, and how.
pub(crate) struct LsArgs<'a> {
    pub tag: Option<&'a str>,
    pub q: Option<&'a str>,
    pub archived: bool,
    pub stale: bool,
    pub sort: &'a str,
    pub wide: bool,
}

/// The library as a table: Elog (SPEC §10) and its ratio to the measurement's (r, s)
/// floor where known, E∞ with `--wide`.
pub(crate) fn ls(remote: &Remote, args: &LsArgs<'_>) -> Result<()> {
    let client = remote.client();
    let list = client.query_materials(&client::MaterialFilter {
        tag: args.tag,
        text: args.q,
        archived: args.archived,
        stale: args.stale,
        sort: Some(args.sort),
    })?;
    print!("{}", ls_table(&list, args.wide));
    Ok(())
}

/// [`ls`]'s table of `list`.
pub(crate) fn ls_table(list: &[proto::MaterialSummary], wide: bool) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let einf_head = if wide {
        format!(" {:<10}", "Einf")
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "{:<34} {:<4} {:<24} {:<8} {:<7} {:<9} {:<7}{einf_head} tags",
        "material", "ver", "name", "form", "coeffs", "Elog", "/floor"
    );
    for m in list {
        let elog = m.elog.map_or("-".into(), client::elog_text);
        let ratio = match (m.elog, m.elog_floor) {
            (Some(e), Some(f)) => client::floor_ratio_text(e, f),
            _ => None,
        }
        .unwrap_or_else(|| "-".into());
        let einf = if wide {
            format!(" {:<10.4e}", m.einf)
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "{:<34} {:<4} {:<24} {:<8} {:<7} {elog:<9} {ratio:<7}{einf} {}",
            m.id,
            m.latest_version,
            m.name,
            format!("{:?}", m.form).to_lowercase(),
            m.coefficients,
            m.tags.join(","),
        );
        if let Some(why) = &m.stale_import {
            let _ = writeln!(out, "  ! {why} (`specula refit {}`)", m.id);
        }
    }
    out
}

pub(crate) fn tag(remote: &Remote, id: &str, tags: &[String], remove: bool) -> Result<()> {
    let client = remote.client();
    let current = client.material(id, None)?;
    let mut next = current.tags.clone();
    for t in tags {
        if remove {
            next.retain(|x| x != t);
        } else if !next.contains(t) {
            next.push(t.clone());
        }
    }
    let m = client.patch_material(
        id,
        &proto::MaterialPatch {
            tags: Some(next),
            ..Default::default()
        },
    )?;
    println!("{} v{}: {}", m.id, m.version, m.tags.join(","));
    Ok(())
}

/// Archives (or restores) a material, or a highlight of that id: a new version, whose
/// note says so.
pub(crate) fn archive(
    remote: &Remote,
    id: &str,
    archived: bool,
    note: Option<String>,
) -> Result<()> {
    let client = remote.client();
    let not_found =
        |e: &client::ClientError| matches!(e, client::ClientError::Api(p) if p.status == 404);
    let (version, now_archived, listed_by) = match client.patch_material(
        id,
        &proto::MaterialPatch {
            archived: Some(archived),
            note: note.clone(),
            ..Default::default()
        },
    ) {
        Ok(m) => (m.version, m.archived, "specula ls --archived"),
        Err(e) if not_found(&e) => {
            let h = client
                .patch_highlight(
                    id,
                    &proto::HighlightPatch {
                        archived: Some(archived),
                        note,
                        ..Default::default()
                    },
                )
                .map_err(|he| {
                    if not_found(&he) {
                        anyhow::anyhow!("no material or highlight {id}")
                    } else {
                        he.into()
                    }
                })?;
            (h.version, h.archived, "specula highlight ls --archived")
        }
        Err(e) => return Err(e.into()),
    };
    let what = if now_archived {
        format!("archived: not listed (`{listed_by}`), still readable by id")
    } else {
        "in the library".to_string()
    };
    println!("{id} v{version}: {what}");
    Ok(())
}

/// `specula serve …` runs `specula-server …` from the same directory as this binary.
/// Opens the Studio on the given server, or on a local one started for it.
pub(crate) fn studio(
    remote: &Remote,
    data_dir: Option<PathBuf>,
    open: Option<String>,
) -> Result<()> {
    studio_built_in()?;
    let client = remote.client();
    if client.health().is_err() {
        if remote.server.is_some() {
            // The window opens anyway: its top bar says the server is unreachable and
            // it keeps retrying, so a server started later is picked up.
            eprintln!(
                "the server at {} does not answer yet; the Studio retries every few seconds",
                client.base_url()
            );
            return run_studio(client, open);
        }
        // The embedded default: a local server on a free loopback port.
        let exe = std::env::current_exe().context("locating the specula binary")?;
        let server = exe.with_file_name(format!("specula-server{}", std::env::consts::EXE_SUFFIX));
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .context("finding a free port")?
            .port();
        let data = data_dir.unwrap_or_else(|| PathBuf::from("specula-data"));
        eprintln!(
            "starting {} on 127.0.0.1:{port} (data in {})",
            server.display(),
            data.display()
        );
        let child = std::process::Command::new(&server)
            .args(["--bind", &format!("127.0.0.1:{port}"), "--data-dir"])
            .arg(&data)
            .spawn()
            .with_context(|| {
                format!(
                    "running {} (build it with `cargo build --release -p specula-server`)",
                    server.display()
                )
            })?;
        // Killed on every way out, the failed start included.
        let mut child = KillOnDrop(child);
        let url = format!("http://127.0.0.1:{port}");
        let started = std::time::Instant::now();
        let local_client = client::Client::new(&url, None);
        while local_client.health().is_err() {
            if let Ok(Some(status)) = child.0.try_wait() {
                bail!("the local server exited before it answered ({status})");
            }
            if started.elapsed() > Duration::from_secs(30) {
                bail!("the local server did not start within 30 s");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        return run_studio(local_client, open);
    }
    run_studio(client, open)
}

/// Whether this build has the Studio (feature `studio`, on by default): said before a
/// local server is started for a window that cannot open.
fn studio_built_in() -> Result<()> {
    if cfg!(feature = "studio") {
        Ok(())
    } else {
        bail!(
            "this specula was built without the Studio (feature `studio`); rebuild it with `cargo build --release -p specula-client --features studio`"
        )
    }
}

/// Opens the Studio window on `client`'s server.
#[cfg(feature = "studio")]
fn run_studio(client: client::Client, open: Option<String>) -> Result<()> {
    client::studio::run(client, open).map_err(|e| anyhow::anyhow!("the Studio window: {e}"))
}

#[cfg(not(feature = "studio"))]
fn run_studio(_client: client::Client, _open: Option<String>) -> Result<()> {
    studio_built_in()
}

/// A child process killed (and reaped) when dropped.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub(crate) fn serve(args: &[String]) -> Result<()> {
    let exe = std::env::current_exe().context("locating the specula binary")?;
    let server = exe.with_file_name(format!("specula-server{}", std::env::consts::EXE_SUFFIX));
    if !server.exists() {
        bail!(
            "{} is missing: build it with `cargo build --release -p specula-server`",
            server.display()
        );
    }
    let status = std::process::Command::new(&server)
        .args(args)
        .status()
        .with_context(|| format!("running {}", server.display()))?;
    if !status.success() {
        bail!("specula-server exited with {status}");
    }
    Ok(())
}
