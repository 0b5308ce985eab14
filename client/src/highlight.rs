//! `specula highlight …`: make and edit sketched-highlight asset files (SPEC §9) from the
//! command line, and push them to the library. Every edit goes through the same
//! `proto::HighlightEdit` the service's `PATCH` takes, applied by `brdf`, so a file edited
//! here and a library highlight edited there behave the same.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use proto::{GradientKind, GradientStop, HighlightEdit, LayerName};

use crate::Remote;

#[derive(clap::Subcommand, Debug)]
pub enum HighlightCommand {
    /// A new asset from a preset shape (circle, ellipse, petals, star, rectangle) or a
    /// thesis scenario (clover: Fig. 2.6, dispersion: Fig. 2.8, smiley: Fig. 2.9).
    New {
        #[arg(long, default_value = "circle")]
        shape: String,
        /// Control points of the curve.
        #[arg(long, default_value_t = 40)]
        points: u32,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Fit a stroke (a text file of `x y` points on the sketching plane, one per line) to
    /// the key's curve by least squares: the whole curve, or with `--arc-deg FROM,TO`
    /// only that arc (replace arc).
    FitStroke {
        file: PathBuf,
        #[arg(long)]
        key: String,
        #[arg(long)]
        stroke: PathBuf,
        #[arg(long, value_name = "FROM,TO")]
        arc_deg: Option<String>,
    },
    /// Paint a layer: `--gradient polar:#ffcc00,#000000` (centre to curve) or
    /// `linear:#ff0000,#0000ff` (along `--angle-deg`), or `--brush POINTS.txt` dabs.
    Paint {
        file: PathBuf,
        /// n, t or b [default: every key].
        #[arg(long)]
        key: Option<String>,
        #[arg(long)]
        gradient: Option<String>,
        #[arg(long, default_value_t = 0.0)]
        angle_deg: f64,
        #[arg(long)]
        brush: Option<PathBuf>,
        /// Brush radius, in units of the curve (the curve is at distance 1).
        #[arg(long, default_value_t = 0.1)]
        radius: f64,
        #[arg(long, default_value = "#ffffff")]
        colour: String,
        #[arg(long, default_value_t = 0.5)]
        hardness: f64,
        /// colour or intensity.
        #[arg(long, default_value = "colour")]
        layer: String,
    },
    /// Import an image (PNG, or any format the `image` crate reads) as a layer.
    Layer {
        file: PathBuf,
        #[arg(long)]
        key: Option<String>,
        #[arg(long)]
        image: PathBuf,
        #[arg(long, default_value = "colour")]
        layer: String,
    },
    /// Scale the curve (glossiness: below 1 is sharper).
    Scale {
        file: PathBuf,
        factor: f64,
        #[arg(long)]
        key: Option<String>,
    },
    /// Replace the curve with a preset shape.
    Shape {
        file: PathBuf,
        #[arg(long)]
        shape: String,
        #[arg(long, default_value_t = 40)]
        points: u32,
        #[arg(long)]
        key: Option<String>,
    },
    /// Blur the intensity layer: `--gaussian SIGMA_PX` or `--box RADIUS_PX`.
    Filter {
        file: PathBuf,
        #[arg(long)]
        key: Option<String>,
        #[arg(long)]
        gaussian: Option<f64>,
        #[arg(long = "box")]
        box_radius: Option<u32>,
    },
    /// Apply a JSON list of edit operations (as `PATCH /v1/highlights/{id}` takes them).
    Edit {
        file: PathBuf,
        #[arg(long)]
        ops: PathBuf,
    },
    /// Upload the asset to the library; prints the new highlight's id.
    Push {
        file: PathBuf,
        #[arg(long)]
        name: Option<String>,
        #[arg(long)]
        tag: Vec<String>,
    },
    /// List the library's highlights.
    Ls {
        /// The archived ones instead (`specula archive ID`).
        #[arg(long)]
        archived: bool,
    },
    /// Fetch a library highlight's asset.
    Get {
        id: String,
        #[arg(long)]
        version: Option<u32>,
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// Reads a highlight asset file.
pub fn read_asset(path: &Path) -> Result<proto::HighlightAsset> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let asset: proto::HighlightAsset = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a highlight asset", path.display()))?;
    Ok(asset)
}

fn write_asset(path: &Path, asset: &proto::HighlightAsset) -> Result<()> {
    let text = serde_json::to_string_pretty(asset)? + "\n";
    std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
    eprintln!("wrote {} ({} bytes)", path.display(), text.len());
    Ok(())
}

/// Applies edits to a file in place.
fn edit_file(path: &Path, edits: &[HighlightEdit]) -> Result<()> {
    let asset = read_asset(path)?;
    let mut model = brdf::highlight_asset::from_asset(&asset)
        .with_context(|| format!("{} is not a valid highlight asset", path.display()))?;
    for (i, e) in edits.iter().enumerate() {
        brdf::highlight_asset::apply(&mut model, e).with_context(|| format!("edit {i}"))?;
    }
    write_asset(path, &brdf::highlight_asset::to_asset(&model, asset.name)?)
}

/// `#rrggbb` (sRGB, as artists pick colours) to linear RGB.
fn hex_colour(s: &str) -> Result<[f32; 3]> {
    let h = s.trim().trim_start_matches('#');
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        bail!("{s:?}: expected a colour as #rrggbb");
    }
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).unwrap_or(0);
    Ok([0, 2, 4].map(|i| {
        let c = f32::from(byte(i)) / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    }))
}

fn layer_name(s: &str) -> Result<LayerName> {
    match s {
        "colour" | "color" => Ok(LayerName::Colour),
        "intensity" => Ok(LayerName::Intensity),
        other => bail!("--layer {other:?}: expected colour or intensity"),
    }
}

/// `x y` per line, `#` comments.
fn read_points(path: &Path) -> Result<Vec<[f64; 2]>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let content = line.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let v: Vec<f64> = content
            .split(|c: char| c.is_ascii_whitespace() || c == ',')
            .filter(|f| !f.is_empty())
            .map(|f| f.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .with_context(|| format!("{} line {}: expected two numbers", path.display(), n + 1))?;
        let [x, y] = v[..] else {
            bail!(
                "{} line {}: expected `x y`, found {} fields",
                path.display(),
                n + 1,
                v.len()
            );
        };
        out.push([x, y]);
    }
    Ok(out)
}

fn preset_shape(name: &str) -> Result<proto::ShapePreset> {
    Ok(match name {
        "circle" => proto::ShapePreset::Circle { radius: 0.2 },
        "ellipse" => proto::ShapePreset::Ellipse { a: 0.3, b: 0.15 },
        "petals" | "clover" => proto::ShapePreset::Petals {
            petals: 4,
            r_min: 0.05,
            r_max: 0.25,
        },
        "star" => proto::ShapePreset::Star {
            spikes: 5,
            inner: 0.1,
            outer: 0.3,
        },
        "rectangle" => proto::ShapePreset::Rectangle {
            width: 0.4,
            height: 0.2,
        },
        other => bail!("--shape {other:?}: expected circle, ellipse, petals, star or rectangle"),
    })
}

pub fn run(remote: &Remote, command: HighlightCommand) -> Result<()> {
    match command {
        HighlightCommand::New {
            shape,
            points,
            output,
        } => {
            let model = brdf::highlight_asset::preset(&shape, points as usize)?;
            write_asset(
                &output,
                &brdf::highlight_asset::to_asset(&model, Some(shape))?,
            )
        }
        command @ (HighlightCommand::FitStroke { .. }
        | HighlightCommand::Paint { .. }
        | HighlightCommand::Layer { .. }
        | HighlightCommand::Scale { .. }
        | HighlightCommand::Shape { .. }
        | HighlightCommand::Filter { .. }
        | HighlightCommand::Edit { .. }) => edit(command),
        HighlightCommand::Push { file, name, tag } => {
            let asset = read_asset(&file)?;
            let record = remote.client().create_highlight(&proto::NewHighlight {
                name: name.or_else(|| asset.name.clone()),
                tags: Some(tag),
                preset: None,
                points: None,
                asset: Some(asset),
            })?;
            println!("{}", record.id);
            Ok(())
        }
        HighlightCommand::Ls { archived } => list_highlights(remote, archived),
        HighlightCommand::Get {
            id,
            version,
            output,
        } => {
            let record = remote.client().highlight(&id, version)?;
            write_asset(&output, &record.asset)
        }
    }
}

/// The commands that edit a local asset file: each appends its operations to the
/// file's history (`edit_file`).
fn edit(command: HighlightCommand) -> Result<()> {
    match command {
        HighlightCommand::FitStroke {
            file,
            key,
            stroke,
            arc_deg,
        } => {
            let arc_rad = arc_deg.as_deref().map(arc_rad_of).transpose()?;
            edit_file(
                &file,
                &[HighlightEdit::FitStroke {
                    key,
                    points: read_points(&stroke)?,
                    arc_rad,
                }],
            )
        }
        HighlightCommand::Paint {
            file,
            key,
            gradient,
            angle_deg,
            brush,
            radius,
            colour,
            hardness,
            layer,
        } => {
            let layer = layer_name(&layer)?;
            let edit = match (gradient, brush) {
                (Some(g), None) => gradient_edit(&g, angle_deg, layer, key)?,
                (None, Some(path)) => HighlightEdit::Brush {
                    points: read_points(&path)?,
                    radius,
                    rgb: hex_colour(&colour)?,
                    hardness,
                    layer,
                    key,
                },
                _ => bail!("paint with exactly one of --gradient or --brush"),
            };
            edit_file(&file, &[edit])
        }
        HighlightCommand::Layer {
            file,
            key,
            image,
            layer,
        } => {
            let png = client::png_base64_of_image(&image)?;
            edit_file(
                &file,
                &[HighlightEdit::ImportLayer {
                    png,
                    layer: layer_name(&layer)?,
                    key,
                }],
            )
        }
        HighlightCommand::Scale { file, factor, key } => {
            edit_file(&file, &[HighlightEdit::Scale { factor, key }])
        }
        HighlightCommand::Shape {
            file,
            shape,
            points,
            key,
        } => edit_file(
            &file,
            &[HighlightEdit::SetShape {
                shape: preset_shape(&shape)?,
                points,
                key,
            }],
        ),
        HighlightCommand::Filter {
            file,
            key,
            gaussian,
            box_radius,
        } => {
            let (filter, size) = match (gaussian, box_radius) {
                (Some(s), None) => (proto::FilterKind::Gaussian, s),
                (None, Some(r)) => (proto::FilterKind::Box, f64::from(r)),
                _ => bail!("filter with exactly one of --gaussian SIGMA or --box RADIUS"),
            };
            edit_file(&file, &[HighlightEdit::Filter { filter, size, key }])
        }
        HighlightCommand::Edit { file, ops } => {
            let text = std::fs::read_to_string(&ops)
                .with_context(|| format!("reading {}", ops.display()))?;
            let edits: Vec<HighlightEdit> = serde_json::from_str(&text)
                .with_context(|| format!("{} is not a list of edit operations", ops.display()))?;
            edit_file(&file, &edits)
        }
        other => bail!("{other:?} does not edit an asset file"),
    }
}

/// `--arc-deg FROM,TO` in radians.
fn arc_rad_of(s: &str) -> Result<[f64; 2]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--arc-deg {s:?}: expected FROM,TO in degrees"))?;
    let [a, b] = v[..] else {
        bail!("--arc-deg {s:?}: expected FROM,TO in degrees");
    };
    Ok([a.to_radians(), b.to_radians()])
}

/// `--gradient polar:#..,#..` (or `linear:`): stops spread evenly from 0 to 1.
fn gradient_edit(
    g: &str,
    angle_deg: f64,
    layer: LayerName,
    key: Option<String>,
) -> Result<HighlightEdit> {
    let (kind, colours) = g
        .split_once(':')
        .with_context(|| format!("--gradient {g:?}: expected polar:#..,#.. or linear:#..,#.."))?;
    let kind = match kind {
        "polar" => GradientKind::Polar,
        "linear" => GradientKind::Linear,
        other => bail!("--gradient kind {other:?}: expected polar or linear"),
    };
    let list: Vec<[f32; 3]> = colours.split(',').map(hex_colour).collect::<Result<_>>()?;
    let n = list.len().max(2) - 1;
    Ok(HighlightEdit::Gradient {
        kind,
        stops: list
            .iter()
            .enumerate()
            .map(|(i, rgb)| GradientStop {
                at: i as f64 / n as f64,
                rgb: *rgb,
            })
            .collect(),
        angle_deg,
        layer,
        key,
    })
}

/// `specula highlight ls [--archived]`: the library's highlights as a table.
fn list_highlights(remote: &Remote, archived: bool) -> Result<()> {
    let client = remote.client();
    let list = if archived {
        client.archived_highlights()?
    } else {
        client.highlights()?
    };
    println!(
        "{:<34} {:<4} {:<24} {:>8} tags",
        "highlight", "ver", "name", "bytes"
    );
    for h in list {
        println!(
            "{:<34} {:<4} {:<24} {:>8} {}",
            h.id,
            h.latest_version,
            h.name,
            h.bytes,
            h.tags.join(",")
        );
    }
    Ok(())
}
