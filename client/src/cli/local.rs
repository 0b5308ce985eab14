//! The commands that run here, without a server: `synth`, `fit` (ISF and analytic),
//! `eval`, `inspect`, `bezier`, `plot`, `convert` and `compare`.

use crate::*;

pub(crate) fn synth(a: SynthArgs) -> Result<()> {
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
pub(crate) fn read_measurement(path: &Path) -> Result<(Measurement, Vec<u8>, &'static str)> {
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

pub(crate) fn stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "material".into(), |s| s.to_string_lossy().into_owned())
}

pub(crate) fn fit(a: FitArgs) -> Result<()> {
    let opts = fit_options(&a)?;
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
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, &out.report)?;
        writeln!(stdout)?;
    } else {
        write_report(&mut stdout, &out.report)?;
        writeln!(stdout, "wrote {}", output.display())?;
    }
    Ok(())
}

/// The fitter's options from the command line, validated.
fn fit_options(a: &FitArgs) -> Result<FitOptions> {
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
        diffuse_base: !a.no_diffuse_base,
        correction: !a.no_correction,
    };
    opts.validate()?;
    Ok(opts)
}

/// The fit report as a table: the form, the rendering error against the floor, and
/// one row per channel.
fn write_report(out: &mut impl Write, report: &proto::FitReport) -> Result<()> {
    writeln!(
        out,
        "{} form, {:?} basis, {} coefficients, {:.1} ms, stopped because {:?}",
        format!("{:?}", report.form).to_lowercase(),
        report.basis,
        report.coefficients,
        report.wall_ms,
        report.stopped_because
    )?;
    if let Some(note) = &report.form_note {
        writeln!(out, "form: {note}")?;
    }
    if let (Some(elog), Some(floor)) = (report.elog, report.elog_floor) {
        writeln!(
            out,
            "Elog {elog:.4} (the rendering error, SPEC §10; {} objective); (r, s) floor of the measurement {floor:.4}, {:.2}x",
            report.objective.as_deref().unwrap_or("render"),
            elog / floor.max(f64::MIN_POSITIVE)
        )?;
    }
    writeln!(
        out,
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
            out,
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
    Ok(())
}

pub(crate) fn eval(a: EvalArgs) -> Result<()> {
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

pub(crate) fn inspect(a: InspectArgs) -> Result<()> {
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

pub(crate) fn bezier(input: &Path, output: &Path) -> Result<()> {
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

pub(crate) fn plot(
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
            render::plot::convergence(&report, 560, 320)?
        } else {
            let Some(mpath) = measurement else {
                bail!("--kind {kind} on a material file needs --measurement FILE");
            };
            let model = IsfModel::from_material(&read_isf_file(path)?)?;
            let (m, _, _) = read_measurement(mpath)?;
            let data = IsfData::from_measurement(&m, ClusterSettings::default())?;
            if kind == "isf" {
                render::plot::isf_heatmap(&data, &model, 320)?
            } else {
                render::plot::boundary_curves(&data, &model, 280)?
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

pub(crate) fn convert(input: &Path, output: &Path, radius: f64) -> Result<()> {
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

pub(crate) fn fit_analytic(a: FitArgs) -> Result<()> {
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
pub(crate) struct CompareArgs<'a> {
    pub(crate) file: &'a Path,
    pub(crate) budgets: &'a str,
    pub(crate) models: &'a str,
    pub(crate) lobes: u32,
    pub(crate) prefix: &'a str,
    pub(crate) size: u32,
    pub(crate) remote: Option<&'a Remote>,
}

/// Comparison rows, the reference render (PNG bytes and the renderer) where there is
/// one, and what was compared.
type Compared = (Vec<proto::ComparisonRow>, Option<(Vec<u8>, String)>, String);

pub(crate) fn compare(a: CompareArgs<'_>) -> Result<()> {
    let prefix = a.prefix;
    let (rows, render_png, label) = match a.remote {
        Some(remote) => compare_remote(remote, &a)?,
        None => compare_local(&a)?,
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
        render::post::encode_png(&render::plot::comparison_chart(&rows)?)?,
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

/// The comparison on the server: FILE uploaded (or taken as a measurement id).
fn compare_remote(remote: &Remote, a: &CompareArgs<'_>) -> Result<Compared> {
    let client = remote.client();
    let measurement = if a.file.exists() {
        let info = client.upload_file(a.file)?;
        eprintln!("uploaded {} as {}", a.file.display(), info.id);
        info.id
    } else {
        a.file.display().to_string().into()
    };
    let table = client.comparison(&measurement, a.budgets, a.models, a.lobes)?;
    let render = (table.best_isf.is_some() && table.best_analytic.is_some())
        .then(|| client.comparison_render_png(&measurement, a.budgets, a.models, a.lobes, a.size))
        .transpose();
    // Sample lists have no reference render: the table still stands.
    let render = match render {
        Ok(r) => r.map(|f| (f.bytes, f.renderer.unwrap_or_else(|| "the server".into()))),
        Err(e) => {
            eprintln!("no render: {e}");
            None
        }
    };
    Ok((
        table.rows,
        render,
        format!("measurement {measurement}, on the server"),
    ))
}

/// The comparison here, and for a MERL-grid measurement the measured | best ISF |
/// best analytic strip under the sun.
fn compare_local(a: &CompareArgs<'_>) -> Result<Compared> {
    let (measurement, bytes, format) = read_measurement(a.file)?;
    let source = Source::of_bytes(
        &bytes,
        format,
        a.file.file_name().map(|n| n.to_string_lossy().into_owned()),
    );
    let opts = brdf::compare::CompareOptions::parse(a.budgets, a.models, a.lobes)?;
    let outcome = brdf::compare::compare(
        &measurement,
        &source,
        &opts,
        &brdf::fit::no_observer,
        &|row| {
            eprintln!("  {} done in {:.0} ms", row.method, row.wall_ms);
            std::ops::ControlFlow::Continue(())
        },
    )?;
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
            let (img, _) = renderer.strip(
                &materials,
                proto::ScenePreset::Sphere,
                proto::LightPreset::Sun,
                a.size,
            )?;
            Some((render::post::encode_png(&img)?, renderer.description()))
        }
        _ => None,
    };
    Ok((
        outcome.rows,
        render,
        format!("{} ({format})", a.file.display()),
    ))
}
