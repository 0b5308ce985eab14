//! `specula`: the command-line tool. Local subcommands: `synth` tabulates an analytic
//! BRDF as a MERL file, `fit` fits an ISF material to a measurement, `eval` evaluates a
//! material at given directions and `inspect` summarises a measurement. Against a server
//! (through the typed `client` library): `upload`, `fit --remote`, `jobs`, `get`, `ls`,
//! `tag` and `login`. This file holds the arguments and the dispatch; the commands live
//! in `cli/` (`local`, `remote`, `preview`, `files`) and `highlight`.

mod highlight;
mod cli {
    pub(crate) mod files;
    pub(crate) mod interchange;
    pub(crate) mod local;
    pub(crate) mod preview;
    pub(crate) mod remote;
}

use cli::files::*;
use cli::interchange::*;
use cli::local::*;
use cli::preview::*;
use cli::remote::*;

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
        /// json, rgl (an RGL .bsdf tensor file, as Mitsuba 3's `measured` plugin loads:
        /// a material file or a measurement file here, a library material on the server),
        /// shader code: wgsl, glsl, hlsl, brdf-explorer (Disney BRDF Explorer's .brdf); or,
        /// through the material's OpenPBR Surface approximation (its Elog is printed
        /// beside the material's own): mtlx (MaterialX 1.39, open_pbr_surface),
        /// mtlx-standard (standard_surface), gltf (a .glb sphere), usd (.usda), or
        /// openpbr (the approximation as JSON).
        #[arg(long, default_value = "json")]
        format: String,
        /// Write only the ISF material document (what `specula eval` reads).
        #[arg(long)]
        document: bool,
        /// With --format rgl: the library material's measurement instead of its fit.
        #[arg(long)]
        measured: bool,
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
        /// List the archived materials instead (`specula archive`).
        #[arg(long)]
        archived: bool,
        /// List only the materials that must be refitted: made by an import since found
        /// wrong (`specula refit --stale` refits them).
        #[arg(long, conflicts_with_all = ["tag", "q", "archived"])]
        stale: bool,
        /// The order: `error` (by Elog, the rendering error of SPEC §10, lowest first;
        /// materials with no measurement to compare with last), `created` (newest
        /// first) or `name`.
        #[arg(long, default_value = "error", value_parser = ["error", "created", "name"])]
        sort: String,
        /// Also show E∞, the largest error in ISF space (cluster medians for an ISF
        /// fit, raw samples for an analytic one).
        #[arg(long)]
        wide: bool,
    },
    /// Fit materials again from their measurements, with the settings they were fitted
    /// with; each becomes its next version, with a note. `--stale` refits every material
    /// the library lists as made by a stale import (e.g. RGL files read before import v2).
    Refit {
        /// Material ids.
        materials: Vec<String>,
        /// Every material made by a stale import.
        #[arg(long)]
        stale: bool,
    },
    /// Archive a material or a highlight (or with --restore, bring it back): it leaves the
    /// library list but stays readable, renderable and exportable by id. Makes a new
    /// version.
    Archive {
        material: String,
        #[arg(long)]
        restore: bool,
        /// The version's note [default: "archived" or "restored"].
        #[arg(long)]
        note: Option<String>,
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
    /// Coefficient budget ("at most") of the form: per curve for curves, in total for
    /// surface. The default correction over it adds up to 45 per channel (`--no-correction`).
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
    /// Fit the curves as lobes alone, without trying a Lambertian base under them.
    #[arg(long)]
    no_diffuse_base: bool,
    /// Leave out the final log-polynomial correction over the fitted form (kept, by
    /// default, per channel where it renders better on held-out samples).
    #[arg(long)]
    no_correction: bool,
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
            measured,
            output,
        } => get(
            &remote, &material, version, &format, document, measured, output,
        ),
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
        Command::Ls {
            tag,
            q,
            archived,
            stale,
            sort,
            wide,
        } => ls(
            &remote,
            &LsArgs {
                tag: tag.as_deref(),
                q: q.as_deref(),
                archived,
                stale,
                sort: &sort,
                wide,
            },
        ),
        Command::Refit { materials, stale } => refit(&remote, &materials, stale),
        Command::Archive {
            material,
            restore,
            note,
        } => archive(&remote, &material, !restore, note),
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
