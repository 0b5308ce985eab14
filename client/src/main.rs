//! `specula`: the command-line tool. Local subcommands: `synth` tabulates an analytic
//! BRDF as a MERL file, `fit` fits an ISF material to a measurement, `eval` evaluates a
//! material at given directions and `inspect` summarises a measurement. Against a server
//! (through the typed `client` library): `upload`, `fit --remote`, `jobs`, `get`, `ls`,
//! `tag` and `login`.

mod highlight;

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf};
use brdf::cluster::{ClusterSettings, IsfData};
use brdf::fit::{FitOptions, Reparam, Source};
use brdf::geometry::Vec3;
use brdf::lp::LpBackend;
use brdf::merl::MerlBrdf;
use brdf::model::IsfModel;
use clap::{Parser, Subcommand, ValueEnum};

#[derive(Parser, Debug)]
#[command(
    name = "specula",
    version,
    about = "Fit, evaluate and inspect measured BRDFs as ISF materials"
)]
struct Cli {
    /// Server URL [default: from `specula login`, else http://127.0.0.1:8080].
    #[arg(long, global = true, env = "SPECULA_SERVER")]
    server: Option<String>,
    /// RGL .bsdf files: configurations with θ_i or θ_o beyond this angle (degrees) are
    /// unmeasured (the tensor extrapolates there).
    #[arg(
        long,
        global = true,
        default_value_t = 85.0,
        env = "SPECULA_RGL_CUTOFF_DEG"
    )]
    rgl_cutoff_deg: f64,
    /// API token [default: from `specula login`].
    #[arg(long, global = true, env = "SPECULA_TOKEN", hide_env_values = true)]
    token: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Tabulate an analytic BRDF as a MERL .binary file.
    Synth(SynthArgs),
    /// Fit an ISF material to a measurement (MERL .binary or text samples).
    Fit(FitArgs),
    /// Evaluate a material at directions: reads lines `theta_in phi_in theta_out phi_out`, prints `r g b`.
    Eval(EvalArgs),
    /// Summarise a measurement: valid fraction, ranges, cluster counts.
    Inspect(InspectArgs),
    /// Upload a measurement to the server; prints its id.
    Upload { file: PathBuf },
    /// List the server's fit jobs.
    Jobs,
    /// Fetch a material by id (or read a material file): the library record, the ISF JSON
    /// alone with --document, or shader code with --format glsl|wgsl|hlsl|brdf-explorer.
    Get {
        material: String,
        /// A version other than the latest.
        #[arg(long)]
        version: Option<u32>,
        /// json, or shader code: wgsl, glsl, hlsl, brdf-explorer (Disney BRDF Explorer's .brdf).
        #[arg(long, default_value = "json")]
        format: String,
        /// Write only the ISF material document (what `specula eval` reads).
        #[arg(long)]
        document: bool,
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Plot a material: `isf` (heat map over (r, s), measured beside fit), `curves`
    /// (boundary curves with the measured medians) or `convergence` (δ per DCA
    /// iteration). A library id is plotted by the server; a file here, with
    /// --measurement for isf and curves, and a library record (`specula get ID -o`) for
    /// convergence.
    Plot {
        material: String,
        #[arg(long, default_value = "isf", value_parser = ["isf", "curves", "convergence"])]
        kind: String,
        #[arg(long)]
        measurement: Option<PathBuf>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Convert a measurement of any supported format: to MERL layout (`OUT.binary`; scattered
    /// data are resampled onto the MERL grid), to Specula's text samples (`OUT.txt`) or to
    /// ASTM E1392 (`OUT.astm`).
    Convert {
        input: PathBuf,
        output: PathBuf,
        /// Resampling radius in pbrt's remapped space (scattered → MERL).
        #[arg(long, default_value_t = 0.1)]
        radius: f64,
    },
    /// Fit ISF budgets and analytic models to one measurement and compare them on equal
    /// terms (ISF-space E₂ and E∞ over every raw valid sample): a table on stdout, and
    /// PREFIX.csv, PREFIX.json, PREFIX.png (E₂ against coefficient count) and, for MERL
    /// grids, PREFIX-render.png (measured | best ISF | best analytic).
    Compare {
        file: PathBuf,
        /// ISF curves budgets (coefficients per curve).
        #[arg(long, default_value = "5,10")]
        budgets: String,
        /// Analytic models.
        #[arg(long, default_value = "ggx,cook-torrance,blinn-phong,ward")]
        models: String,
        /// Specular lobes of the analytic fits.
        #[arg(long, default_value_t = 1)]
        lobes: u32,
        #[arg(long, default_value = "compare")]
        prefix: String,
        /// Side of each panel of the render.
        #[arg(long, default_value_t = 256)]
        size: u32,
        /// Compare on the server: FILE is uploaded first (or is a measurement id).
        #[arg(long)]
        remote: bool,
    },
    /// Make a curves material editable: each boundary curve becomes a rational quadratic
    /// Bézier (SPEC §8) with the same σ(0, 0). `specula fit EDITED.json` refits it.
    Bezier {
        material: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Render a material to PNG: a library id is rendered by the server, a material file
    /// (ISF document or library record) here, on the GPU path or the CPU reference.
    Preview(PreviewArgs),
    /// List the library.
    Ls {
        #[arg(long)]
        tag: Option<String>,
        /// Text to search in names and descriptions.
        #[arg(long)]
        q: Option<String>,
    },
    /// Add (or with --remove, remove) tags of a material; makes a new version.
    Tag {
        material: String,
        tags: Vec<String>,
        #[arg(long)]
        remove: bool,
    },
    /// Remember the server URL (and token) for later commands.
    Login,
    /// Specula Studio, the desktop app. With no `--server` (and no saved login) it starts
    /// a local server with its embedded store (`--data-dir`) and opens on it.
    Studio {
        /// Data directory of the local server [default: ./specula-data].
        #[arg(long)]
        data_dir: Option<PathBuf>,
        /// Open this material or highlight (name or id) in the 3-D viewer at start.
        #[arg(long)]
        open: Option<String>,
    },
    /// Sketched highlight assets (SPEC §9): new, fit-stroke, paint, layer, scale,
    /// shape, filter, edit, push, get. `specula preview` renders them too.
    Highlight {
        #[command(subcommand)]
        command: highlight::HighlightCommand,
    },
    /// Run the server (`specula-server`, installed beside this binary) with these arguments.
    Serve {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

#[derive(clap::Args, Debug)]
struct SynthArgs {
    /// lambert, blinn-phong, cook-torrance, ggx, ashikhmin-shirley, ward or lafortune.
    model: String,
    /// Parameters as `key=value` pairs separated by spaces or `;` (colours: `kd=0.1,0.2,0.3`).
    #[arg(long)]
    params: Option<String>,
    #[arg(long)]
    kd: Option<String>,
    #[arg(long)]
    ks: Option<String>,
    #[arg(long)]
    f0: Option<String>,
    /// GGX or Ward roughness α.
    #[arg(long)]
    alpha: Option<String>,
    /// Beckmann roughness m (Cook–Torrance).
    #[arg(long)]
    roughness: Option<String>,
    /// Blinn–Phong or Ashikhmin–Shirley exponent.
    #[arg(long)]
    exponent: Option<String>,
    #[arg(long)]
    rd: Option<String>,
    #[arg(long)]
    rs: Option<String>,
    /// A Lafortune lobe `c_xy,c_z,n,w` (or `c_xy,c_z,n,wr,wg,wb`); repeatable.
    #[arg(long)]
    lobe: Vec<String>,
    /// Multiplicative Gaussian noise, relative standard deviation.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Fraction of samples replaced by outliers (×10 the true value).
    #[arg(long, default_value_t = 0.0)]
    outliers: f64,
    /// Fraction of measured samples marked unmeasured.
    #[arg(long, default_value_t = 0.0)]
    missing: f64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output MERL file.
    #[arg(short, long)]
    output: PathBuf,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum FormArg {
    /// Curves, or the surface form where it renders better (scattered data) or where the
    /// curves form cannot represent a channel; the report says which and why.
    Auto,
    Curves,
    Surface,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BasisArg {
    Chebyshev,
    Bernstein,
    Monomial,
}

impl From<FormArg> for proto::Form {
    fn from(f: FormArg) -> Self {
        match f {
            FormArg::Auto | FormArg::Curves => proto::Form::Curves,
            FormArg::Surface => proto::Form::Surface,
        }
    }
}

impl From<BasisArg> for proto::Basis {
    fn from(b: BasisArg) -> Self {
        match b {
            BasisArg::Chebyshev => proto::Basis::Chebyshev,
            BasisArg::Bernstein => proto::Basis::Bernstein,
            BasisArg::Monomial => proto::Basis::Monomial,
        }
    }
}

#[derive(clap::Args, Debug)]
struct FitArgs {
    /// The measurement file.
    file: PathBuf,
    #[arg(long, value_enum, default_value = "auto")]
    form: FormArg,
    /// Coefficient budget ("at most"): per curve for curves, in total for surface.
    #[arg(long, default_value_t = 10)]
    coeffs: u32,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Resample scattered data onto the MERL grid before fitting (for dense data that
    /// is not gridded; see `specula convert`), with this radius in pbrt's remapped space.
    #[arg(long, value_name = "RADIUS")]
    resample_merl: Option<f64>,
    /// Where to write the material JSON [default: <file stem>.isf.json].
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "chebyshev")]
    basis: BasisArg,
    /// Homographic reparametrization of the curves: auto, off, or kappa.
    #[arg(long, default_value = "auto")]
    reparam: String,
    /// Start the DCA from Q = 1 instead of the Papamarkos LP.
    #[arg(long)]
    no_papamarkos: bool,
    /// Fit every degree split from scratch instead of from its best neighbour.
    #[arg(long)]
    no_warm_start: bool,
    #[arg(long, default_value_t = 60)]
    max_iterations: u32,
    /// Wall-clock budget of the fit, in seconds.
    #[arg(long, default_value_t = 120.0)]
    time_budget: f64,
    /// Relative LP stopping tolerance.
    #[arg(long, default_value_t = 1e-6)]
    tolerance: f64,
    /// ε of the robust division ψ_ε stored in the material.
    #[arg(long, default_value_t = 0.01)]
    epsilon: f64,
    /// LP backend (clarabel, microlp; highs when built with it).
    #[arg(long)]
    lp_backend: Option<String>,
    /// (r, s) quantization step for scattered samples.
    #[arg(long, default_value_t = 1.0 / 256.0)]
    quantization: f64,
    /// Material name [default: the file stem].
    #[arg(long)]
    name: Option<String>,
    /// Fit on the server: FILE is uploaded first (or is a measurement id), progress is
    /// shown live, and the new material's id is printed.
    #[arg(long)]
    remote: bool,
    /// Fit an analytic model instead of the ISF: lambert, blinn-phong, cook-torrance,
    /// ggx, ward, ashikhmin-shirley or lafortune (Levenberg–Marquardt, several starts,
    /// bounded parameters). Writes a `specula-analytic` document.
    #[arg(long)]
    model: Option<String>,
    /// Specular lobes of the analytic model (1 or 2).
    #[arg(long, default_value_t = 1)]
    lobes: u32,
    /// ISF: render (the weighted DCA of SPEC §10, degrees and form chosen by Elog; the
    /// default) or absolute (the thesis's L∞ of σ). Analytic: ngan (cosine-weighted ρ,
    /// θ beyond 80° dropped; the default) or isf (σ).
    #[arg(long)]
    objective: Option<String>,
    /// Fit every channel's lobe shape on its own instead of one shape with RGB albedos.
    #[arg(long)]
    per_channel: bool,
}

#[derive(clap::Args, Debug)]
struct EvalArgs {
    /// The material JSON.
    material: PathBuf,
    /// File of `theta_in phi_in theta_out phi_out` lines (radians); `-` for stdin.
    #[arg(long)]
    directions: PathBuf,
    /// Print ρ·cosθ_i ≈ σ·ψ_ε(cosθ_o) (eq. 3.2) instead of ρ (eq. 3.1).
    #[arg(long)]
    cosine_weighted: bool,
}

#[derive(clap::Args, Debug)]
struct InspectArgs {
    file: PathBuf,
    #[arg(long)]
    json: bool,
    #[arg(long, default_value_t = 1.0 / 256.0)]
    quantization: f64,
}

const CHANNELS: [&str; 3] = ["r", "g", "b"];

/// How measurement files are read (set once from the command line).
static READ_OPTIONS: std::sync::OnceLock<brdf::measured::ReadOptions> = std::sync::OnceLock::new();

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let _ = READ_OPTIONS.set(brdf::measured::ReadOptions {
        cutoff_deg: cli.rgl_cutoff_deg,
    });
    let remote = Remote {
        server: cli.server.clone(),
        token: cli.token.clone(),
    };
    let result = match cli.command {
        Command::Synth(a) => synth(a),
        Command::Fit(a) if a.remote => remote_fit(&remote, a),
        Command::Fit(a) if a.model.is_some() => fit_analytic(a),
        Command::Fit(a) => fit(a),
        Command::Eval(a) => eval(a),
        Command::Inspect(a) => inspect(a),
        Command::Upload { file } => upload(&remote, &file),
        Command::Jobs => jobs(&remote),
        Command::Get {
            material,
            version,
            format,
            document,
            output,
        } => get(&remote, &material, version, &format, document, output),
        Command::Preview(a) => preview(&remote, a),
        Command::Bezier { material, output } => bezier(&material, &output),
        Command::Compare {
            file,
            budgets,
            models,
            lobes,
            prefix,
            size,
            remote: on_server,
        } => compare(CompareArgs {
            file: &file,
            budgets: &budgets,
            models: &models,
            lobes,
            prefix: &prefix,
            size,
            remote: on_server.then_some(&remote),
        }),
        Command::Convert {
            input,
            output,
            radius,
        } => convert(&input, &output, radius),
        Command::Plot {
            material,
            kind,
            measurement,
            output,
        } => plot(&remote, &material, &kind, measurement.as_deref(), &output),
        Command::Ls { tag, q } => ls(&remote, tag.as_deref(), q.as_deref()),
        Command::Tag {
            material,
            tags,
            remove,
        } => tag(&remote, &material, &tags, remove),
        Command::Login => login(&remote),
        Command::Highlight { command } => highlight::run(&remote, command),
        Command::Studio { data_dir, open } => studio(&remote, data_dir, open),
        Command::Serve { args } => serve(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The whole chain, one line: what failed and why.
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn synth(a: SynthArgs) -> Result<()> {
    let mut params: Vec<(String, String)> = Vec::new();
    if let Some(text) = &a.params {
        for pair in text
            .split(|c: char| c == ';' || c.is_whitespace())
            .filter(|p| !p.is_empty())
        {
            let (k, v) = pair
                .split_once('=')
                .with_context(|| format!("--params: {pair:?} is not key=value"))?;
            params.push((k.trim().into(), v.trim().into()));
        }
    }
    let flags = [
        ("kd", &a.kd),
        ("ks", &a.ks),
        ("f0", &a.f0),
        ("alpha", &a.alpha),
        ("roughness", &a.roughness),
        ("exponent", &a.exponent),
        ("rd", &a.rd),
        ("rs", &a.rs),
    ];
    for (k, v) in flags {
        if let Some(v) = v {
            params.push((k.into(), v.clone()));
        }
    }
    params.extend(a.lobe.iter().map(|l| ("lobe".to_string(), l.clone())));
    for (name, v) in [
        ("noise", a.noise),
        ("outliers", a.outliers),
        ("missing", a.missing),
    ] {
        if !(0.0..=1.0).contains(&v) {
            bail!("--{name} {v} must be in [0, 1]");
        }
    }
    let model = AnalyticModel::from_params(&a.model, &params)?;
    let mut merl = MerlBrdf::tabulate(|l, v| model.eval(l, v));
    merl.perturb(brdf::merl::Perturbation {
        missing: a.missing,
        noise: a.noise,
        outliers: a.outliers,
        seed: a.seed,
    });
    let file = std::fs::File::create(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    merl.write(std::io::BufWriter::new(file))?;
    eprintln!("wrote {} ({} model)", a.output.display(), model.name());
    Ok(())
}

/// A measurement file of any supported format (sniffed from its content), or a
/// material file (e.g. edited Bézier curves) tabulated on the MERL grid so that it can
/// be refitted to the rational form. Returns the data, the file's bytes and its format
/// name.
fn read_measurement(path: &Path) -> Result<(Measurement, Vec<u8>, &'static str)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{') {
        let rho = brdf_of(&read_material_file(path)?)?;
        let merl = MerlBrdf::tabulate(rho);
        return Ok((Measurement::Merl(merl), bytes, "edited"));
    }
    let options = READ_OPTIONS.get().copied().unwrap_or_default();
    let m = brdf::measured::read(&bytes, options)
        .with_context(|| format!("{} is not a valid measurement", path.display()))?;
    Ok((m.data, bytes, m.format.name()))
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "material".into(), |s| s.to_string_lossy().into_owned())
}

fn fit(a: FitArgs) -> Result<()> {
    let opts = FitOptions {
        form: a.form.into(),
        auto_form: matches!(a.form, FormArg::Auto),
        objective: brdf::fit::Objective::parse(a.objective.as_deref().unwrap_or("render"))?,
        basis: a.basis.into(),
        coefficients: a.coeffs,
        reparametrization: Reparam::parse(&a.reparam)?,
        papamarkos: !a.no_papamarkos,
        max_iterations: a.max_iterations,
        time_budget: Duration::try_from_secs_f64(a.time_budget)
            .ok()
            .filter(|d| !d.is_zero())
            .with_context(|| {
                format!(
                    "--time-budget {} must be a positive number of seconds",
                    a.time_budget
                )
            })?,
        tolerance: a.tolerance,
        eps_q: FitOptions::default().eps_q,
        epsilon: a.epsilon,
        backend: match &a.lp_backend {
            Some(name) => LpBackend::parse(name)?,
            None => LpBackend::default(),
        },
        cluster: ClusterSettings {
            quantization: a.quantization,
        },
        warm_start: !a.no_warm_start,
    };
    opts.validate()?;
    let (measurement, bytes, format) = read_measurement(&a.file)?;
    let measurement = match (a.resample_merl, measurement) {
        (Some(radius), Measurement::Samples(set)) => {
            if !(radius.is_finite() && radius > 0.0 && radius <= 1.0) {
                bail!("--resample-merl {radius} must be in (0, 1]");
            }
            Measurement::Merl(brdf::measured::resample_to_merl(&set, radius))
        }
        (_, m) => m,
    };
    let source = Source::of_bytes(
        &bytes,
        format,
        a.file.file_name().map(|n| n.to_string_lossy().into_owned()),
    );
    drop(bytes);
    let (data, out) = brdf::fit::fit_measurement(&measurement, &opts, &brdf::fit::no_observer)?;
    let sparse_axes = data
        .channels
        .iter()
        .any(|ch| ch.r_axis.len().min(ch.s_axis.len()) < brdf::cluster::MIN_AXIS_CLUSTERS);
    if opts.form == proto::Form::Curves && !opts.auto_form && sparse_axes {
        eprintln!(
            "warning: {} has few samples on the boundary axes (s = 0 or r = 0); the curves form \
             reconstructs the surface from them. For sparse data --form surface fits better.",
            a.file.display()
        );
    }
    let name = a.name.clone().unwrap_or_else(|| stem(&a.file));
    let material = out.material(Some(name.clone()), source, &opts);
    let output = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{name}.isf.json")));
    let json = serde_json::to_string_pretty(&material)?;
    std::fs::write(&output, json + "\n")
        .with_context(|| format!("writing {}", output.display()))?;
    let report = &out.report;
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, report)?;
        writeln!(stdout)?;
    } else {
        writeln!(
            stdout,
            "{} form, {:?} basis, {} coefficients, {:.1} ms, stopped because {:?}",
            format!("{:?}", report.form).to_lowercase(),
            report.basis,
            report.coefficients,
            report.wall_ms,
            report.stopped_because
        )?;
        if let Some(note) = &report.form_note {
            writeln!(stdout, "form: {note}")?;
        }
        if let (Some(elog), Some(floor)) = (report.elog, report.elog_floor) {
            writeln!(
                stdout,
                "Elog {elog:.4} (the rendering error, SPEC §10; {} objective); (r, s) floor of the measurement {floor:.4}, {:.2}x",
                report.objective.as_deref().unwrap_or("render"),
                elog / floor.max(f64::MIN_POSITIVE)
            )?;
        }
        writeln!(
            stdout,
            "channel  degrees            Elog     E2         Einf       E2(raw)    Einf(raw)  iters  stop"
        )?;
        for c in &report.channels {
            let deg = match (c.degrees.surface, c.degrees.r_curve, c.degrees.s_curve) {
                (Some(s), _, _) => format!("{}/{}", s.numerator, s.denominator),
                (None, Some(r), Some(s)) => format!(
                    "r {}/{} s {}/{}",
                    r.numerator, r.denominator, s.numerator, s.denominator
                ),
                _ => "-".into(),
            };
            writeln!(
                stdout,
                "{:<8} {:<18} {:<8.4} {:<10.4e} {:<10.4e} {:<10.4e} {:<10.4e} {:<6} {:?}",
                format!("{:?}", c.channel),
                deg,
                c.elog.unwrap_or(f64::NAN),
                c.e2,
                c.einf,
                c.e2_raw,
                c.einf_raw,
                c.iterations,
                c.stopped_because
            )?;
        }
        writeln!(stdout, "wrote {}", output.display())?;
    }
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    let rho = brdf_of(&read_material_file(&a.material)?)?;
    let reader: Box<dyn BufRead> = if a.directions == Path::new("-") {
        Box::new(std::io::stdin().lock())
    } else {
        let file = std::fs::File::open(&a.directions)
            .with_context(|| format!("opening {}", a.directions.display()))?;
        Box::new(std::io::BufReader::new(file))
    };
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for (n, line) in reader.lines().enumerate() {
        let line = line.with_context(|| format!("reading {}", a.directions.display()))?;
        let content = line.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let values: Vec<f64> = content
            .split_ascii_whitespace()
            .map(|f| f.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<_>>>()
            .with_context(|| {
                format!(
                    "{} line {}: expected four finite numbers",
                    a.directions.display(),
                    n + 1
                )
            })?;
        let [ti, pi, to, po] = values[..] else {
            bail!(
                "{} line {}: expected 4 fields (theta_in phi_in theta_out phi_out), found {}",
                a.directions.display(),
                n + 1,
                values.len()
            );
        };
        let (l, v) = (Vec3::from_spherical(ti, pi), Vec3::from_spherical(to, po));
        // ρ, or ρ·cos θ_i (below the horizon both are 0).
        let rgb = if l.z <= 0.0 || v.z <= 0.0 {
            [0.0; 3]
        } else if a.cosine_weighted {
            rho(l, v).map(|x| x * l.z)
        } else {
            rho(l, v)
        };
        writeln!(out, "{:e} {:e} {:e}", rgb[0], rgb[1], rgb[2])?;
    }
    out.flush()?;
    Ok(())
}

fn inspect(a: InspectArgs) -> Result<()> {
    let (m, bytes, format) = read_measurement(&a.file)?;
    let data = IsfData::from_measurement(
        &m,
        ClusterSettings {
            quantization: a.quantization,
        },
    )?;
    let total = match &m {
        Measurement::Merl(_) => brdf::merl::SAMPLES,
        Measurement::Samples(s) => s.samples.len(),
    };
    let mut min_rho = [f64::INFINITY; 3];
    let mut max_rho = [0.0f64; 3];
    let mut valid = [0usize; 3];
    let (mut max_theta_in, mut max_theta_out) = (0.0f64, 0.0f64);
    m.for_each_sample(|l, v, rgb| {
        for c in 0..3 {
            if rgb[c] >= 0.0 && l.z > 0.0 && v.z > 0.0 {
                valid[c] += 1;
                min_rho[c] = min_rho[c].min(rgb[c]);
                max_rho[c] = max_rho[c].max(rgb[c]);
                max_theta_in = max_theta_in.max(l.z.acos());
                max_theta_out = max_theta_out.max(v.z.acos());
            }
        }
    });
    let source = Source::of_bytes(&bytes, format, None);
    let summary = serde_json::json!({
        "file": a.file.display().to_string(),
        "format": format,
        "conversion": source.conversion,
        "sha256": source.sha256,
        "samples": total,
        "channels": (0..3).map(|c| serde_json::json!({
            "channel": CHANNELS[c],
            "valid": valid[c],
            "valid_fraction": valid[c] as f64 / total.max(1) as f64,
            "brdf_min": if valid[c] > 0 { min_rho[c] } else { 0.0 },
            "brdf_max": max_rho[c],
            "clusters": data.channels[c].clusters.len(),
            "r_axis_clusters": data.channels[c].r_axis.len(),
            "s_axis_clusters": data.channels[c].s_axis.len(),
            "origin_measured": data.channels[c].origin.is_some(),
            "sigma_max": data.channels[c].clusters.iter().fold(0.0f64, |a, k| a.max(k.sigma)),
        })).collect::<Vec<_>>(),
        "theta_in_max_rad": max_theta_in,
        "theta_out_max_rad": max_theta_out,
        "exact_grid_clusters": data.exact_grid,
    });
    let mut stdout = std::io::stdout().lock();
    if a.json {
        writeln!(stdout, "{summary}")?;
    } else {
        writeln!(
            stdout,
            "{}: {} ({} samples), sha256 {}",
            a.file.display(),
            format,
            total,
            source.sha256
        )?;
        writeln!(
            stdout,
            "theta_in <= {:.4} rad, theta_out <= {:.4} rad",
            max_theta_in, max_theta_out
        )?;
        for c in 0..3 {
            let ch = &data.channels[c];
            writeln!(
                stdout,
                "{}: valid {:.1}% , brdf in [{:.4e}, {:.4e}] sr^-1, {} clusters ({} on r axis, {} on s axis){}",
                CHANNELS[c],
                100.0 * valid[c] as f64 / total.max(1) as f64,
                if valid[c] > 0 { min_rho[c] } else { 0.0 },
                max_rho[c],
                ch.clusters.len(),
                ch.r_axis.len(),
                ch.s_axis.len(),
                if ch.origin.is_some() {
                    ""
                } else {
                    ", (0,0) unmeasured"
                }
            )?;
        }
    }
    Ok(())
}

/// Where the server is, from flags, the environment or the saved login.
#[derive(Debug, Clone)]
struct Remote {
    server: Option<String>,
    token: Option<String>,
}

#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
struct SavedLogin {
    server: Option<String>,
    token: Option<String>,
}

fn login_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("specula").join("login.json"))
}

fn saved_login() -> SavedLogin {
    login_path()
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

impl Remote {
    fn client(&self) -> client::Client {
        let saved = saved_login();
        let server = self
            .server
            .clone()
            .or(saved.server)
            .unwrap_or_else(|| "http://127.0.0.1:8080".into());
        client::Client::new(&server, self.token.clone().or(saved.token))
    }
}

fn login(remote: &Remote) -> Result<()> {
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

fn upload(remote: &Remote, file: &Path) -> Result<()> {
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

fn remote_fit(remote: &Remote, a: FitArgs) -> Result<()> {
    let client = remote.client();
    let measurement = if a.file.exists() {
        let info = client.upload_file(&a.file)?;
        eprintln!("uploaded {} as {}", a.file.display(), info.id);
        info.id
    } else {
        a.file.display().to_string()
    };
    let request = match &a.model {
        // The same flags as a local analytic fit.
        Some(model) => proto::FitRequest {
            measurement,
            kind: Some(proto::FitKind::Analytic),
            model: Some(model.clone()),
            lobes: Some(a.lobes),
            objective: Some(a.objective.clone().unwrap_or_else(|| "ngan".into())),
            per_channel: Some(a.per_channel),
            name: a.name.clone(),
            time_budget_s: Some(a.time_budget),
            ..Default::default()
        },
        None => proto::FitRequest {
            measurement,
            form: (!matches!(a.form, FormArg::Auto)).then(|| a.form.into()),
            objective: a.objective.clone(),
            coeffs: Some(a.coeffs),
            basis: Some(a.basis.into()),
            name: a.name.clone(),
            time_budget_s: Some(a.time_budget),
            ..Default::default()
        },
    };
    let created = client.fit(&request)?;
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
        if a.model.is_some() {
            "solver starts"
        } else {
            "DCA iterations"
        }
    );
    let job = client.job(&created.id)?;
    match (job.state, job.material) {
        (proto::JobState::Succeeded, Some(material)) => {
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
        (state, _) => bail!(
            "job {} ended {}: {}",
            created.id,
            state.as_str(),
            job.error.or(last.and_then(|l| l.2)).unwrap_or_default()
        ),
    }
}

fn jobs(remote: &Remote) -> Result<()> {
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

/// Reads a material file: an ISF or analytic document, or a library record holding
/// one. The document's `format` field says which, so errors name the right schema.
fn read_material_file(path: &Path) -> Result<proto::MaterialDocument> {
    material_document(path, read_json(path)?)
}

/// A file's JSON.
fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))
}

/// The material document in the JSON read from `path` (for the messages).
fn material_document(path: &Path, value: serde_json::Value) -> Result<proto::MaterialDocument> {
    let (doc, what) = match value.get("document") {
        Some(doc) => (doc.clone(), "the library record's document"),
        None => (value, "the document"),
    };
    match doc.get("format").and_then(|f| f.as_str()) {
        Some(proto::ISF_FORMAT) => Ok(proto::MaterialDocument::Isf(Box::new(
            serde_json::from_value(doc).with_context(|| {
                format!("{}: {what} is not a valid ISF material", path.display())
            })?,
        ))),
        Some(proto::ANALYTIC_FORMAT) => Ok(proto::MaterialDocument::Analytic(Box::new(
            serde_json::from_value(doc).with_context(|| {
                format!(
                    "{}: {what} is not a valid analytic material",
                    path.display()
                )
            })?,
        ))),
        Some(other) => bail!(
            "{}: {what} has format {other:?}; expected {:?} or {:?}",
            path.display(),
            proto::ISF_FORMAT,
            proto::ANALYTIC_FORMAT
        ),
        None => bail!(
            "{}: {what} has no \"format\" field: not a Specula material document or library record",
            path.display()
        ),
    }
}

/// A file to render: a material document or record, or a highlight asset.
fn read_render_material(path: &Path) -> Result<render::RenderMaterial> {
    // The file is read and parsed once; its `format` says which kind it is.
    let value = read_json(path)?;
    if value.get("format").and_then(|f| f.as_str()) == Some(proto::HIGHLIGHT_FORMAT) {
        let asset: proto::HighlightAsset = serde_json::from_value(value)
            .with_context(|| format!("{} is not a highlight asset", path.display()))?;
        return render::RenderMaterial::from_highlight(&asset)
            .with_context(|| format!("{} is not a valid highlight asset", path.display()));
    }
    Ok(render::RenderMaterial::from_document(&material_document(
        path, value,
    )?)?)
}

/// Reads an ISF material file; an analytic one is refused by name.
fn read_isf_file(path: &Path) -> Result<proto::IsfMaterial> {
    match read_material_file(path)? {
        proto::MaterialDocument::Isf(m) => Ok(*m),
        proto::MaterialDocument::Analytic(m) => bail!(
            "{} is an analytic {} material; this command needs an ISF material (curves, surface or bezier)",
            path.display(),
            m.model
        ),
    }
}

/// ρ(l, v), as a document of either kind evaluates it.
type BrdfFn = Box<dyn Fn(Vec3, Vec3) -> [f64; 3] + Send + Sync>;

/// ρ(l, v) of a material document of either kind.
fn brdf_of(doc: &proto::MaterialDocument) -> Result<BrdfFn> {
    Ok(match doc {
        proto::MaterialDocument::Isf(m) => {
            let model = IsfModel::from_material(m)?;
            Box::new(move |l, v| model.eval_brdf(l, v))
        }
        proto::MaterialDocument::Analytic(m) => {
            let terms = brdf::analytic_fit::models_of(m)?;
            Box::new(move |l, v| {
                terms.iter().fold([0.0; 3], |acc, t| {
                    let rho = t.eval(l, v);
                    [acc[0] + rho[0], acc[1] + rho[1], acc[2] + rho[2]]
                })
            })
        }
    })
}

fn write_output(output: Option<&Path>, text: String) -> Result<()> {
    match output {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
        }
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

fn get(
    remote: &Remote,
    id: &str,
    version: Option<u32>,
    format: &str,
    document: bool,
    output: Option<PathBuf>,
) -> Result<()> {
    let local = Path::new(id).is_file();
    if format != "json" {
        let Some(target) = render::codegen::ExportTarget::parse(format) else {
            bail!(
                "--format {format:?}: expected json or one of {:?}",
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

fn ls(remote: &Remote, tag: Option<&str>, q: Option<&str>) -> Result<()> {
    let list = remote.client().materials(tag, q)?;
    println!(
        "{:<34} {:<4} {:<24} {:<8} {:<7} {:<10} tags",
        "material", "ver", "name", "form", "coeffs", "Einf"
    );
    for m in list {
        println!(
            "{:<34} {:<4} {:<24} {:<8} {:<7} {:<10.4e} {}",
            m.id,
            m.latest_version,
            m.name,
            format!("{:?}", m.form).to_lowercase(),
            m.coefficients,
            m.einf,
            m.tags.join(",")
        );
    }
    Ok(())
}

fn tag(remote: &Remote, id: &str, tags: &[String], remove: bool) -> Result<()> {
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

/// `specula serve …` runs `specula-server …` from the same directory as this binary.
/// Opens the Studio on the given server, or on a local one started for it.
fn studio(remote: &Remote, data_dir: Option<PathBuf>, open: Option<String>) -> Result<()> {
    let client = remote.client();
    let mut local = None;
    if client.health().is_err() {
        if remote.server.is_some() {
            bail!("the server at {} does not answer", client.base_url());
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
        local = Some(child);
        let url = format!("http://127.0.0.1:{port}");
        let started = std::time::Instant::now();
        let local_client = client::Client::new(&url, None);
        while local_client.health().is_err() {
            if started.elapsed() > Duration::from_secs(30) {
                bail!("the local server did not start within 30 s");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let result = client::studio::run(local_client, open)
            .map_err(|e| anyhow::anyhow!("the Studio window: {e}"));
        if let Some(mut c) = local {
            let _ = c.kill();
        }
        return result;
    }
    let result =
        client::studio::run(client, open).map_err(|e| anyhow::anyhow!("the Studio window: {e}"));
    drop(local);
    result
}

fn serve(args: &[String]) -> Result<()> {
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

#[derive(clap::Args, Debug)]
struct PreviewArgs {
    /// A library material id, or a material file to render here.
    material: Option<String>,
    /// The PNG to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Side of the image (of each panel with --compare), pixels.
    #[arg(long, default_value_t = 512)]
    size: u32,
    /// sphere, plane or shader_ball.
    #[arg(long, default_value = "sphere")]
    scene: String,
    /// env (the procedural sky), sun or point.
    #[arg(long, default_value = "env")]
    light: String,
    /// Measured | fit | difference side by side. A library id uses its stored
    /// measurement; a material file needs --measurement.
    #[arg(long)]
    compare: bool,
    /// The MERL file a local material was fitted to (with --compare).
    #[arg(long)]
    measurement: Option<PathBuf>,
    /// Render this scene JSON (proto::Scene) instead of a preset; local scenes may use
    /// inline and analytic materials and .hdr/.exr environment files.
    #[arg(long)]
    scene_file: Option<PathBuf>,
    /// Render the --scene-file on the server (`POST /v1/previews`), where its library
    /// references resolve.
    #[arg(long)]
    remote: bool,
}

/// Resolves a local scene's references: `library` ids name the material file given on
/// the command line, `measured` the --measurement file.
struct LocalMaterials {
    fit: Option<std::sync::Arc<render::RenderMaterial>>,
    measured: Option<std::sync::Arc<render::RenderMaterial>>,
}

impl render::MaterialResolver for LocalMaterials {
    fn resolve(
        &self,
        r: &proto::MaterialRef,
    ) -> render::Result<std::sync::Arc<render::RenderMaterial>> {
        let missing =
            |what: &str| render::RenderError::Scene(format!("a local render has no {what}"));
        match r {
            proto::MaterialRef::Library { .. } => {
                self.fit.clone().ok_or_else(|| missing("material file"))
            }
            proto::MaterialRef::Measured { .. } => self
                .measured
                .clone()
                .ok_or_else(|| missing("--measurement file")),
            inline => render::scene::resolve_inline(inline)
                .unwrap_or_else(|| Err(missing("such material"))),
        }
    }
}

fn preview(remote: &Remote, a: PreviewArgs) -> Result<()> {
    let local = match (&a.material, &a.scene_file) {
        (_, Some(_)) => !a.remote,
        (Some(m), None) => Path::new(m).is_file(),
        (None, None) => bail!("give a material (an id or a file), or --scene-file"),
    };
    let png = if local {
        let fit = match &a.material {
            Some(path) => Some(std::sync::Arc::new(read_render_material(Path::new(path))?)),
            None => None,
        };
        let measured = match &a.measurement {
            Some(path) => match Measurement::read(std::io::BufReader::new(
                std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?,
            ))
            .with_context(|| format!("reading {}", path.display()))?
            {
                Measurement::Merl(m) => Some(std::sync::Arc::new(
                    render::RenderMaterial::Measured(std::sync::Arc::new(m)),
                )),
                _ => bail!(
                    "{}: only MERL measurements render as references",
                    path.display()
                ),
            },
            None => None,
        };
        let resolver = LocalMaterials { fit, measured };
        let scene = match &a.scene_file {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?;
                serde_json::from_str::<proto::Scene>(&text)
                    .with_context(|| format!("{} is not a scene", path.display()))?
            }
            None => {
                if resolver.fit.is_none() {
                    bail!("give a material (an id or a file), or --scene-file");
                }
                render::scene::preset(
                    &a.scene,
                    &a.light,
                    a.size,
                    proto::MaterialRef::Library {
                        id: "file".into(),
                        version: None,
                    },
                )?
            }
        };
        let renderer = render::Renderer::new();
        let fit_scene = render::prepare(&scene, &resolver, render::FileAccess::Allowed)?;
        let frame = renderer.render(&fit_scene)?;
        eprintln!(
            "rendered {}x{} on {} in {:.0} ms ({} pipelines, {} bytes of WGSL)",
            scene.width_px,
            scene.height_px,
            renderer.description(),
            frame.stats.render_ms,
            frame.stats.pipelines,
            frame.stats.shader_bytes
        );
        if a.compare {
            if resolver.measured.is_none() {
                bail!("--compare on a material file needs --measurement FILE.binary");
            }
            let mut reference = scene.clone();
            for o in &mut reference.objects {
                o.material = proto::MaterialRef::Measured {
                    material_id: "file".into(),
                };
            }
            let reference = renderer.render(&render::prepare(
                &reference,
                &resolver,
                render::FileAccess::Allowed,
            )?)?;
            let (img, diff) =
                render::post::side_by_side(&reference.image, &frame.image, frame.exposure_ev)?;
            eprintln!(
                "measured | fit | difference: mean |d| {:.4}, max {:.4} (heat scale {:.4})",
                diff.mean_abs, diff.max_abs, diff.heat_scale
            );
            render::post::encode_png(&img)?
        } else {
            frame.png()?
        }
    } else {
        let id = a.material.as_deref().unwrap_or_default();
        let client = remote.client();
        let fetched = if let Some(path) = &a.scene_file {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let scene: proto::Scene = serde_json::from_str(&text)
                .with_context(|| format!("{} is not a scene", path.display()))?;
            client.render_scene(&scene)?
        } else {
            match client.preview_png(id, &a.scene, &a.light, a.size, a.compare) {
                // Not a material: a highlight has the same previews.
                Err(client::ClientError::Api(p))
                    if p.code == "material.not_found" && !a.compare =>
                {
                    client.highlight_preview_png(id, &a.scene, &a.light, a.size)?
                }
                other => other?,
            }
        };
        eprintln!(
            "rendered by the server ({}, cache {})",
            fetched.renderer.as_deref().unwrap_or("unknown renderer"),
            fetched.cache.as_deref().unwrap_or("-")
        );
        fetched.bytes
    };
    std::fs::write(&a.output, &png).with_context(|| format!("writing {}", a.output.display()))?;
    println!("{}", a.output.display());
    Ok(())
}

fn bezier(input: &Path, output: &Path) -> Result<()> {
    let doc = read_isf_file(input)?;
    let model = IsfModel::from_material(&doc)?;
    let Some(edited) = model.to_bezier() else {
        bail!(
            "{}: only curves materials have boundary curves to edit",
            input.display()
        );
    };
    let mut out = edited.to_material(doc.name.clone(), doc.provenance.clone(), [[0.0; 2]; 3]);
    out.provenance.settings.form = proto::Form::Bezier;
    std::fs::write(output, serde_json::to_string_pretty(&out)? + "\n")
        .with_context(|| format!("writing {}", output.display()))?;
    println!("{}", output.display());
    Ok(())
}

fn plot(
    remote: &Remote,
    material: &str,
    kind: &str,
    measurement: Option<&Path>,
    output: &Path,
) -> Result<()> {
    let png = if Path::new(material).is_file() {
        let path = Path::new(material);
        let img = if kind == "convergence" {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let record: proto::Material = serde_json::from_str(&text).with_context(|| {
                format!(
                    "{}: convergence needs a library record (specula get ID -o FILE)",
                    path.display()
                )
            })?;
            let Some(report) = record.report else {
                bail!("{}: the record has no fit report", path.display());
            };
            render::plot::convergence(&report, 560, 320)
        } else {
            let Some(mpath) = measurement else {
                bail!("--kind {kind} on a material file needs --measurement FILE");
            };
            let model = IsfModel::from_material(&read_isf_file(path)?)?;
            let (m, _, _) = read_measurement(mpath)?;
            let data = IsfData::from_measurement(&m, ClusterSettings::default())?;
            if kind == "isf" {
                render::plot::isf_heatmap(&data, &model, 320)
            } else {
                render::plot::boundary_curves(&data, &model, 280)
            }
        };
        render::post::encode_png(&img)?
    } else {
        remote.client().plot_png(material, kind)?.bytes
    };
    std::fs::write(output, &png).with_context(|| format!("writing {}", output.display()))?;
    println!("{}", output.display());
    Ok(())
}

fn convert(input: &Path, output: &Path, radius: f64) -> Result<()> {
    if !(radius.is_finite() && radius > 0.0 && radius <= 1.0) {
        bail!("--radius {radius} must be in (0, 1]");
    }
    let (m, _, format) = read_measurement(input)?;
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("");
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(output).with_context(|| format!("creating {}", output.display()))?,
    );
    let what = match (ext, m) {
        ("binary", Measurement::Merl(merl)) => {
            merl.write(&mut out)?;
            "MERL .binary"
        }
        ("binary", Measurement::Samples(set)) => {
            let merl = brdf::measured::resample_to_merl(&set, radius);
            let measured = (0..brdf::merl::SAMPLES)
                .filter(|&i| merl.value(1, i).is_some())
                .count();
            eprintln!(
                "resampled {} scattered samples onto the MERL grid: {measured} of {} bins measured",
                set.samples.len(),
                brdf::merl::SAMPLES
            );
            merl.write(&mut out)?;
            "MERL .binary"
        }
        ("txt", m) => {
            let set = match m {
                Measurement::Merl(merl) => brdf::measured::merl_to_samples(&merl),
                Measurement::Samples(set) => set,
            };
            set.write(&mut out)?;
            "text samples"
        }
        ("astm", m) => {
            let set = match m {
                Measurement::Merl(merl) => brdf::measured::merl_to_samples(&merl),
                Measurement::Samples(set) => set,
            };
            brdf::measured::astm::write(&mut out, &set)?;
            "ASTM E1392"
        }
        (other, _) => bail!(
            "{}: unknown output extension {other:?}; use .binary, .txt or .astm",
            output.display()
        ),
    };
    out.flush()?;
    println!("wrote {} ({what}, from {format})", output.display());
    Ok(())
}

fn fit_analytic(a: FitArgs) -> Result<()> {
    let model = brdf::analytic_fit::ModelKind::parse(a.model.as_deref().unwrap_or_default())?;
    let options = brdf::analytic_fit::AnalyticFitOptions {
        model,
        lobes: a.lobes,
        shared_lobe: !a.per_channel,
        objective: brdf::analytic_fit::Objective::parse(a.objective.as_deref().unwrap_or("ngan"))?,
        time_budget: Duration::try_from_secs_f64(a.time_budget).unwrap_or(Duration::from_secs(120)),
        ..Default::default()
    };
    let (measurement, bytes, format) = read_measurement(&a.file)?;
    let source = Source::of_bytes(
        &bytes,
        format,
        a.file.file_name().map(|n| n.to_string_lossy().into_owned()),
    );
    let fit = brdf::analytic_fit::fit_analytic(&measurement, &options)?;
    let name = a.name.clone().unwrap_or_else(|| stem(&a.file));
    let document = fit.material(Some(name.clone()), &source, &options)?;
    let output = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{name}.analytic.json")));
    std::fs::write(&output, serde_json::to_string_pretty(&document)? + "\n")
        .with_context(|| format!("writing {}", output.display()))?;
    let mut stdout = std::io::stdout().lock();
    if a.json {
        writeln!(stdout, "{}", serde_json::to_string(&document)?)?;
    } else {
        writeln!(
            stdout,
            "{} ({} lobe{}, {} objective): {} parameters, {} starts, {} evaluations, {:.1} ms, stopped because {}",
            model.name(),
            options.lobes,
            if options.lobes == 1 { "" } else { "s" },
            options.objective.name(),
            fit.parameter_count,
            fit.starts,
            fit.evaluations,
            fit.wall_ms,
            fit.stopped_because
        )?;
        for p in &fit.params {
            let v: Vec<String> = p.value.iter().map(|x| format!("{x:.5}")).collect();
            writeln!(stdout, "  {:<10} {}", p.name, v.join(", "))?;
        }
        writeln!(
            stdout,
            "channel  E2         Einf       (ISF space, every raw valid sample)"
        )?;
        for (c, e) in fit.errors.iter().enumerate() {
            writeln!(
                stdout,
                "{:<8} {:<10.4e} {:<10.4e}",
                ["R", "G", "B"][c],
                e.e2,
                e.einf
            )?;
        }
        writeln!(stdout, "wrote {}", output.display())?;
    }
    Ok(())
}

/// `specula compare`: here, or with `--remote` on the server (FILE is uploaded, or is
/// a measurement id). Both print the same table and write the same files.
struct CompareArgs<'a> {
    file: &'a Path,
    budgets: &'a str,
    models: &'a str,
    lobes: u32,
    prefix: &'a str,
    size: u32,
    remote: Option<&'a Remote>,
}

fn compare(a: CompareArgs<'_>) -> Result<()> {
    let prefix = a.prefix;
    let (rows, render_png, label) = match a.remote {
        Some(remote) => {
            let client = remote.client();
            let measurement = if a.file.exists() {
                let info = client.upload_file(a.file)?;
                eprintln!("uploaded {} as {}", a.file.display(), info.id);
                info.id
            } else {
                a.file.display().to_string()
            };
            let table = client.comparison(&measurement, a.budgets, a.models, a.lobes)?;
            let render = (table.best_isf.is_some() && table.best_analytic.is_some())
                .then(|| {
                    client.comparison_render_png(&measurement, a.budgets, a.models, a.lobes, a.size)
                })
                .transpose();
            // Sample lists have no reference render: the table still stands.
            let render = match render {
                Ok(r) => r.map(|f| (f.bytes, f.renderer.unwrap_or_else(|| "the server".into()))),
                Err(e) => {
                    eprintln!("no render: {e}");
                    None
                }
            };
            (
                table.rows,
                render,
                format!("measurement {measurement}, on the server"),
            )
        }
        None => {
            let (measurement, bytes, format) = read_measurement(a.file)?;
            let source = Source::of_bytes(
                &bytes,
                format,
                a.file.file_name().map(|n| n.to_string_lossy().into_owned()),
            );
            let opts = brdf::compare::CompareOptions::parse(a.budgets, a.models, a.lobes)?;
            let outcome = brdf::compare::compare(&measurement, &source, &opts, &|row| {
                eprintln!("  {} done in {:.0} ms", row.method, row.wall_ms);
                std::ops::ControlFlow::Continue(())
            })?;
            let render = match (&measurement, &outcome.best_isf, &outcome.best_analytic) {
                (Measurement::Merl(merl), Some((isf, _)), Some((analytic, _))) => {
                    let renderer = render::Renderer::new();
                    let materials = [
                        std::sync::Arc::new(render::RenderMaterial::Measured(std::sync::Arc::new(
                            merl.clone(),
                        ))),
                        std::sync::Arc::new(render::RenderMaterial::Isf(Box::new(isf.clone()))),
                        std::sync::Arc::new(render::RenderMaterial::Analytic(analytic.clone())),
                    ];
                    let (img, _) = renderer.strip(&materials, "sphere", "sun", a.size)?;
                    Some((render::post::encode_png(&img)?, renderer.description()))
                }
                _ => None,
            };
            (
                outcome.rows,
                render,
                format!("{} ({format})", a.file.display()),
            )
        }
    };
    println!(
        "{label}: Elog, the rendering error below 80° (SPEC §10), and ISF-space errors over every raw valid sample, mean of r, g, b"
    );
    if let Some(floor) = rows.iter().find_map(|r| r.elog_floor) {
        println!("(r, s) floor of the measurement: Elog {floor:.4}");
    }
    println!(
        "{:<22} {:<9} {:>6} {:>9} {:>11} {:>11} {:>10}",
        "method", "kind", "coeffs", "Elog", "E2", "Einf", "wall ms"
    );
    for r in &rows {
        println!(
            "{:<22} {:<9} {:>6} {:>9.4} {:>11.4e} {:>11.4e} {:>10.1}",
            r.method,
            r.kind,
            r.coefficients,
            r.elog.unwrap_or(f64::NAN),
            r.e2,
            r.einf,
            r.wall_ms
        );
    }
    std::fs::write(format!("{prefix}.csv"), brdf::compare::to_csv(&rows))
        .with_context(|| format!("writing {prefix}.csv"))?;
    std::fs::write(
        format!("{prefix}.json"),
        serde_json::to_string_pretty(&rows)? + "\n",
    )
    .with_context(|| format!("writing {prefix}.json"))?;
    std::fs::write(
        format!("{prefix}.png"),
        render::post::encode_png(&render::plot::comparison_chart(&rows))?,
    )
    .with_context(|| format!("writing {prefix}.png"))?;
    println!("wrote {prefix}.csv, {prefix}.json, {prefix}.png");
    if let Some((png, renderer)) = render_png {
        std::fs::write(format!("{prefix}-render.png"), png)
            .with_context(|| format!("writing {prefix}-render.png"))?;
        println!("wrote {prefix}-render.png (measured | best ISF | best analytic, on {renderer})");
    }
    Ok(())
}
