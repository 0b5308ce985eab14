//! `specula preview`: a material rendered here (wgpu, or the CPU reference) or on the
//! server, on a preset or custom scene.

use crate::*;

#[derive(clap::Args, Debug)]
pub(crate) struct PreviewArgs {
    /// A library material id, or a material file to render here.
    pub(crate) material: Option<String>,
    /// The PNG to write (an OpenEXR file with --linear).
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// Write the linear radiance as OpenEXR (RGB float, no exposure, no display
    /// encoding) instead of a PNG: for comparing with another renderer pixel by pixel.
    /// Local renders only (a material file or a --scene-file), without --compare.
    #[arg(long)]
    pub(crate) linear: bool,
    /// Side of the image (of each panel with --compare), pixels.
    #[arg(long, default_value_t = 512)]
    pub(crate) size: u32,
    /// sphere, plane or shader_ball.
    #[arg(long, default_value = "sphere")]
    pub(crate) scene: proto::ScenePreset,
    /// env (the procedural sky), sun or point.
    #[arg(long, default_value = "env")]
    pub(crate) light: proto::LightPreset,
    /// Environment samples per pixel (1..=4096), half from the sky and half from the
    /// material. Default: progressive, until the noise is about 1/255 or a second has
    /// passed. Also applies to a --scene-file's environment lights.
    #[arg(long)]
    pub(crate) spp: Option<u32>,
    /// Measured | fit | difference side by side. A library id uses its stored
    /// measurement; a material file needs --measurement.
    #[arg(long)]
    pub(crate) compare: bool,
    /// The MERL file a local material was fitted to (with --compare).
    #[arg(long)]
    pub(crate) measurement: Option<PathBuf>,
    /// Render this scene JSON (proto::Scene) instead of a preset; local scenes may use
    /// inline and analytic materials and .hdr/.exr environment files.
    #[arg(long)]
    pub(crate) scene_file: Option<PathBuf>,
    /// Render the --scene-file on the server (`POST /v1/previews`), where its library
    /// references resolve.
    #[arg(long)]
    pub(crate) remote: bool,
}

/// Resolves a local scene's references: `library` ids name the material file given on
/// the command line, `measured` the --measurement file.
pub(crate) struct LocalMaterials {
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

pub(crate) fn preview(remote: &Remote, a: PreviewArgs) -> Result<()> {
    let local = match (&a.material, &a.scene_file) {
        (_, Some(_)) => !a.remote,
        (Some(m), None) => Path::new(m).is_file(),
        (None, None) => bail!("give a material (an id or a file), or --scene-file"),
    };
    if a.linear && (!local || a.compare) {
        bail!(
            "--linear writes one render made here: give a material file or a --scene-file, without --remote or --compare"
        );
    }
    let png = if local {
        preview_local(&a)?
    } else {
        preview_remote(remote, &a)?
    };
    std::fs::write(&a.output, &png).with_context(|| format!("writing {}", a.output.display()))?;
    println!("{}", a.output.display());
    Ok(())
}

/// Renders here: the material file (or the scene file's materials) on the preset or
/// the scene file, and with --compare the measurement beside it. The PNG's bytes (the
/// EXR's with --linear).
fn preview_local(a: &PreviewArgs) -> Result<Vec<u8>> {
    let fit = match &a.material {
        Some(path) => Some(std::sync::Arc::new(read_render_material(Path::new(path))?)),
        None => None,
    };
    let measured = match &a.measurement {
        Some(path) => Some(read_reference(path)?),
        None => None,
    };
    let resolver = LocalMaterials { fit, measured };
    let scene = local_scene(a, &resolver)?;
    let renderer = render::Renderer::new();
    let fit_scene = render::prepare(&scene, &resolver, render::FileAccess::Allowed)?;
    let frame = renderer.render(&fit_scene)?;
    eprintln!(
        "rendered {}x{} on {} in {:.0} ms ({} pipelines, {} bytes of WGSL){}",
        scene.width_px,
        scene.height_px,
        // The renderer's description, or why this render fell back to the CPU.
        format_args!("{}: {}", frame.stats.renderer, frame.stats.device),
        frame.stats.render_ms,
        frame.stats.pipelines,
        frame.stats.shader_bytes,
        samples_note(
            frame.stats.samples_per_pixel,
            frame
                .stats
                .noise_srgb8
                .map(|n| format!("{n:.2}"))
                .as_deref()
        )
    );
    if a.linear {
        return Ok(render::post::encode_exr(&frame.image)?);
    }
    if !a.compare {
        return Ok(frame.png()?);
    }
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
    Ok(render::post::encode_png(&img)?)
}

/// A MERL-layout measurement as the measured reference material.
fn read_reference(path: &Path) -> Result<std::sync::Arc<render::RenderMaterial>> {
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let m = Measurement::read(std::io::BufReader::new(file))
        .with_context(|| format!("reading {}", path.display()))?;
    let reference =
        render::RenderMaterial::measured(m).with_context(|| path.display().to_string())?;
    Ok(std::sync::Arc::new(reference))
}

/// The --scene-file, or the preset scene around the material file, with --spp applied.
fn local_scene(a: &PreviewArgs, resolver: &LocalMaterials) -> Result<proto::Scene> {
    let mut scene = match &a.scene_file {
        Some(path) => read_scene(path)?,
        None => {
            if resolver.fit.is_none() {
                bail!("give a material (an id or a file), or --scene-file");
            }
            render::scene::preset(
                a.scene,
                a.light,
                a.size,
                proto::MaterialRef::Library {
                    id: "file".into(),
                    version: None,
                },
            )?
        }
    };
    if a.spp.is_some() {
        render::scene::set_samples_per_pixel(&mut scene, a.spp);
    }
    Ok(scene)
}

fn read_scene(path: &Path) -> Result<proto::Scene> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str::<proto::Scene>(&text)
        .with_context(|| format!("{} is not a scene", path.display()))
}

/// Renders on the server: the scene file (`POST /v1/previews`), or the library
/// material's (or highlight's) preset preview. The PNG's bytes.
fn preview_remote(remote: &Remote, a: &PreviewArgs) -> Result<Vec<u8>> {
    let id = a.material.as_deref().unwrap_or_default();
    let client = remote.client();
    let fetched = if let Some(path) = &a.scene_file {
        let mut scene = read_scene(path)?;
        if a.spp.is_some() {
            render::scene::set_samples_per_pixel(&mut scene, a.spp);
        }
        client.render_scene(&scene)?
    } else {
        match client.preview_png(id, a.scene, a.light, a.size, a.spp, a.compare) {
            // Not a material: a highlight has the same previews.
            Err(client::ClientError::Api(p)) if p.code == "material.not_found" && !a.compare => {
                client.highlight_preview_png(id, a.scene, a.light, a.size, a.spp)?
            }
            other => other?,
        }
    };
    let spp = fetched
        .samples_per_pixel
        .as_deref()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let by = fetched
        .render_worker
        .as_deref()
        .map(|w| format!(" on its render worker {w}"))
        .unwrap_or_default();
    eprintln!(
        "rendered by the server{by} ({}, cache {}){}",
        fetched.renderer.as_deref().unwrap_or("unknown renderer"),
        fetched.cache.as_deref().unwrap_or("-"),
        samples_note(spp, fetched.noise_srgb8.as_deref())
    );
    Ok(fetched.bytes)
}

/// ", 96 samples per pixel (noise ~1.4/255)" for a render under an environment light.
fn samples_note(samples_per_pixel: u32, noise_srgb8: Option<&str>) -> String {
    match (samples_per_pixel, noise_srgb8) {
        (0, _) => String::new(),
        (spp, None) => format!(", {spp} samples per pixel"),
        (spp, Some(noise)) => format!(", {spp} samples per pixel (noise ~{noise}/255)"),
    }
}
