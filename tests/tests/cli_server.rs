//! A new user's path through the README: start the server, then with the CLI upload a
//! generated MERL file, fit it with live progress, fetch the coefficients by id and
//! evaluate them; the demo library is there to fetch too.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

mod common;

/// The `specula` binary, built by `cargo test --workspace` beside this test.
fn specula_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let bin = dir.join(format!("specula{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: run the workspace tests (`cargo test --workspace`)",
        bin.display()
    );
    bin
}

fn run(args: &[&str], server: &str, dir: &Path) -> (bool, String, String) {
    run_env(args, server, dir, &[])
}

fn run_env(
    args: &[&str],
    server: &str,
    dir: &Path,
    env: &[(&str, &str)],
) -> (bool, String, String) {
    let out = Command::new(specula_bin())
        .args(args)
        .envs(env.iter().copied())
        .env("SPECULA_SERVER", server)
        .env("XDG_CONFIG_HOME", dir.join("config"))
        .current_dir(dir)
        .output()
        .expect("run specula");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn upload_fit_fetch_and_evaluate_through_a_real_socket() {
    let dir = std::env::temp_dir().join(format!("specula-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, true);

    let (ok, _, err) = run(
        &[
            "synth", "ggx", "--alpha", "0.05", "--kd", "0.1", "-o", "m.binary",
        ],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let (ok, out, err) = run(&["login"], &url, &dir);
    assert!(ok && out.contains("logged in"), "{out}{err}");
    let (ok, id, err) = run(&["upload", "m.binary"], &url, &dir);
    assert!(ok, "{err}");
    let id = id.trim().to_string();
    assert_eq!(id.len(), 64, "{id}");
    let (ok, again, _) = run(&["upload", "m.binary"], &url, &dir);
    assert!(ok && again.trim() == id, "re-upload must give the same id");

    let (ok, material, err) = run(
        &["fit", &id, "--remote", "--coeffs", "6", "--name", "e2e-ggx"],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    assert!(
        err.contains("succeeded after") && err.contains("DCA iterations"),
        "{err}"
    );
    let material = material.trim().to_string();
    let (ok, _, err) = run(
        &["get", &material, "--document", "-o", "m.isf.json"],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    std::fs::write(dir.join("dirs.txt"), "0.3 0 0.3 3.141592653589793\n").expect("dirs");
    let (ok, out, err) = run(
        &["eval", "m.isf.json", "--directions", "dirs.txt"],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let rho: Vec<f64> = out
        .split_whitespace()
        .map(|v| v.parse().expect("number"))
        .collect();
    assert!(
        rho.len() == 3 && rho.iter().all(|v| v.is_finite() && *v > 0.0),
        "{out}"
    );

    let (ok, _, err) = run(&["tag", &material, "e2e"], &url, &dir);
    assert!(ok, "{err}");
    let (ok, out, _) = run(&["ls", "--tag", "e2e"], &url, &dir);
    assert!(
        ok && out.contains(&material) && out.contains("e2e-ggx"),
        "{out}"
    );

    // The demo library fills in the background at first start.
    let mut demo = String::new();
    for _ in 0..120 {
        let (_, out, _) = run(&["ls", "--tag", "demo"], &url, &dir);
        if out.lines().count() >= 5 {
            demo = out;
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    assert!(
        demo.contains("demo-gold-ggx") && demo.contains("demo-red-plastic-ggx"),
        "demo library missing: {demo}"
    );
    // Listed by Elog, the rendering error, lowest first, each with its ratio to the
    // measurement's floor; E∞ only with --wide.
    let header = demo.lines().next().unwrap_or_default();
    assert!(
        header.contains("Elog") && header.contains("/floor") && !header.contains("Einf"),
        "{demo}"
    );
    let elogs: Vec<f64> = demo
        .lines()
        .skip(1)
        .filter(|l| l.starts_with(|c: char| c.is_ascii_hexdigit()))
        .map(|l| {
            let cols: Vec<&str> = l.split_whitespace().collect();
            assert!(
                cols[6].ends_with('x') || cols[6] == "-",
                "a ratio to the floor (or none, where the floor is at rounding noise): {l}"
            );
            cols[5]
                .parse()
                .unwrap_or_else(|e| panic!("Elog of {l}: {e}"))
        })
        .collect();
    assert!(
        elogs.len() >= 4 && elogs.windows(2).all(|w| w[0] <= w[1]),
        "{demo}"
    );
    let (ok, out, _) = run(&["ls", "--tag", "demo", "--wide"], &url, &dir);
    assert!(
        ok && out.lines().next().is_some_and(|h| h.contains("Einf")),
        "{out}"
    );
    let (ok, out, err) = run(&["highlight", "ls"], &url, &dir);
    assert!(
        ok && out.contains("demo-clover") && out.contains("demo-smiley"),
        "{out}{err}"
    );

    // Previews and code of the library, through the real socket: a PNG rendered by the
    // server, the measured | fit | difference comparison, and GLSL to paste.
    let (ok, _, err) = run(
        &["preview", &material, "-o", "p.png", "--size", "64"],
        &url,
        &dir,
    );
    assert!(ok && err.contains("rendered by the server"), "{err}");
    let png = std::fs::read(dir.join("p.png")).expect("preview written");
    assert_eq!(&png[1..4], b"PNG");
    let (ok, _, err) = run(
        &[
            "preview",
            &material,
            "-o",
            "c.png",
            "--size",
            "48",
            "--compare",
            "--light",
            "sun",
        ],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let (ok, out, err) = run(&["get", &material, "--format", "glsl"], &url, &dir);
    assert!(
        ok && out.contains("vec3 specula_brdf(vec3 l, vec3 v)"),
        "{err}"
    );
    // The same locally, from the material file.
    let (ok, _, err) = run(
        &[
            "preview",
            "m.isf.json",
            "-o",
            "local.png",
            "--size",
            "48",
            "--light",
            "point",
        ],
        &url,
        &dir,
    );
    assert!(ok && err.contains("rendered 48x48"), "{err}");
    // Real measured data in other formats, as a new user would try them.
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    for (file, format) in [
        ("paper_white_rgb.bsdf", "rgl_bsdf"),
        ("acryl_blue.brdf", "pbrt_irregular_isotropic"),
    ] {
        let path = data.join(file).display().to_string();
        let out_name = format!("{file}.isf.json");
        let (ok, out, err) = run(&["fit", &path, "--json", "-o", &out_name], &url, &dir);
        assert!(ok, "{file}: {err}");
        let report: serde_json::Value = serde_json::from_str(out.trim()).expect("report JSON");
        assert!(
            report["channels"].as_array().is_some_and(|c| c.len() == 3
                && c.iter()
                    .all(|c| c["e2"].as_f64().is_some_and(f64::is_finite))),
            "{out}"
        );
        let doc = std::fs::read_to_string(dir.join(&out_name)).expect("material");
        assert!(doc.contains(format), "{file}: provenance names the format");
        let (ok, out, err) = run(&["inspect", &path], &url, &dir);
        assert!(ok && out.contains(format), "{out}{err}");
    }
    let (ok, out, err) = run(
        &[
            "convert",
            &data.join("paper_white_rgb.bsdf").display().to_string(),
            "paper.binary",
        ],
        &url,
        &dir,
    );
    assert!(ok && out.contains("MERL"), "{out}{err}");
    assert_eq!(
        std::fs::metadata(dir.join("paper.binary"))
            .expect("binary")
            .len(),
        34_992_012
    );
    let (ok, out, err) = run(
        &[
            "convert",
            &data.join("acryl_blue.brdf").display().to_string(),
            "acryl.astm",
        ],
        &url,
        &dir,
    );
    assert!(ok && out.contains("ASTM"), "{out}{err}");
    let (ok, out, _) = run(&["inspect", "acryl.astm"], &url, &dir);
    assert!(ok && out.contains("astm_e1392"), "{out}");
    let (ok, _, err) = run(&["inspect", "../specula-e2e-nonexistent"], &url, &dir);
    assert!(!ok, "{err}");

    // Analytic fits beside the ISF: the generating GGX is recovered, and `compare` puts
    // both on one table with a chart and a render.
    let (ok, out, err) = run(
        &[
            "fit",
            "m.binary",
            "--model",
            "ggx",
            "--json",
            "-o",
            "m.analytic.json",
        ],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let fit: serde_json::Value = serde_json::from_str(out.trim()).expect("analytic document");
    assert_eq!(fit["format"], "specula-analytic", "{out}");
    let alpha = fit["lobes"][0]["alpha"].as_f64().expect("alpha");
    assert!((alpha - 0.05).abs() < 0.005, "{out}");
    assert!(
        fit["provenance"]["errors"][0]["e2_raw"]
            .as_f64()
            .is_some_and(|e| e < 1e-3),
        "{out}"
    );
    // The written document renders and exports like an ISF material file.
    let (ok, out, err) = run(&["get", "m.analytic.json", "--format", "glsl"], &url, &dir);
    assert!(ok && out.contains("specula_brdf"), "{out}{err}");
    // The same flags on the server: a library material, fetched and exported by id.
    let (ok, out, err) = run(
        &[
            "fit",
            "m.binary",
            "--model",
            "ggx",
            "--lobes",
            "2",
            "--remote",
            "--name",
            "e2e-ggx-x2",
        ],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let analytic_id = out.trim().to_string();
    let (ok, out, err) = run(&["get", &analytic_id, "--document"], &url, &dir);
    assert!(ok, "{err}");
    let doc: serde_json::Value = serde_json::from_str(&out).expect("document");
    assert_eq!(
        (
            doc["model"].as_str(),
            doc["provenance"]["settings"]["lobes"].as_u64()
        ),
        (Some("ggx"), Some(2)),
        "{out}"
    );
    let (ok, out, err) = run(&["get", &analytic_id, "--format", "wgsl"], &url, &dir);
    assert!(
        ok && out.contains("specula_term_0(l, v) + specula_term_1(l, v)"),
        "{out}{err}"
    );
    let (ok, _, err) = run(
        &[
            "preview",
            &analytic_id,
            "--size",
            "32",
            "-o",
            "analytic.png",
        ],
        &url,
        &dir,
    );
    assert!(ok && dir.join("analytic.png").is_file(), "{err}");
    let (ok, out, _) = run(&["ls", "--q", "e2e-ggx-x2"], &url, &dir);
    assert!(ok && out.contains("analytic"), "{out}");
    // The service's comparison, with the same table and files.
    let (ok, out, err) = run(
        &[
            "compare",
            "m.binary",
            "--remote",
            "--budgets",
            "5",
            "--models",
            "ggx",
            "--prefix",
            "rcmp",
            "--size",
            "32",
        ],
        &url,
        &dir,
    );
    assert!(
        ok && out.contains("isf curves 5") && out.contains("ggx"),
        "{out}{err}"
    );
    for f in ["rcmp.csv", "rcmp.json", "rcmp.png", "rcmp-render.png"] {
        assert!(dir.join(f).is_file(), "{f}: {out}{err}");
    }
    let (ok, out, err) = run(
        &[
            "compare",
            "m.binary",
            "--budgets",
            "5",
            "--models",
            "ggx,lambert",
            "--prefix",
            "cmp",
            "--size",
            "32",
        ],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    assert!(
        out.contains("isf curves 5") && out.contains("ggx") && out.contains("lambert"),
        "{out}"
    );
    let csv = std::fs::read_to_string(dir.join("cmp.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 4, "{csv}");
    for f in ["cmp.json", "cmp.png", "cmp-render.png"] {
        assert!(dir.join(f).is_file(), "{f}");
    }

    // Plots, from the server and locally.
    let (ok, _, err) = run(
        &["plot", &material, "--kind", "curves", "-o", "curves.png"],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let (ok, _, err) = run(
        &[
            "plot",
            "m.isf.json",
            "--kind",
            "isf",
            "--measurement",
            "m.binary",
            "-o",
            "isf.png",
        ],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    assert_eq!(
        &std::fs::read(dir.join("isf.png")).expect("plot")[1..4],
        b"PNG"
    );
    // Edited curves (rational quadratic Béziers) render, export, and refit to rationals.
    let (ok, _, err) = run(&["bezier", "m.isf.json", "-o", "edited.json"], &url, &dir);
    assert!(ok, "{err}");
    let edited = std::fs::read_to_string(dir.join("edited.json")).expect("edited");
    assert!(
        edited.contains("\"form\": \"bezier\"") && edited.contains("\"weight\""),
        "{edited}"
    );
    let (ok, _, err) = run(
        &[
            "preview",
            "edited.json",
            "-o",
            "edited.png",
            "--size",
            "32",
            "--light",
            "sun",
        ],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let (ok, out, err) = run(&["get", "edited.json", "--format", "wgsl"], &url, &dir);
    assert!(ok && out.contains("fn specula_brdf"), "{err}");
    let (ok, _, err) = run(
        &["fit", "edited.json", "-o", "refit.json", "--coeffs", "6"],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let refit = std::fs::read_to_string(dir.join("refit.json")).expect("refit");
    assert!(refit.contains("\"form\": \"curves\""), "{refit}");

    // Errors are clear and name the problem.
    let (ok, _, err) = run(&["get", "0123456789abcdef"], &url, &dir);
    assert!(!ok && err.contains("material.not_found"), "{err}");
    std::fs::write(
        dir.join("bad.binary"),
        [90u8, 0, 0, 0, 90, 0, 0, 0, 180, 0, 0, 0, 7],
    )
    .expect("bad");
    let (ok, _, err) = run(&["upload", "bad.binary"], &url, &dir);
    assert!(!ok && err.contains("measurement.truncated"), "{err}");
    let (ok, _, err) = run(&["jobs"], "http://127.0.0.1:9", &dir);
    assert!(!ok && err.contains("cannot reach the server"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Mean |a − b| over the RGB of two same-sized PNGs, in 8-bit steps, and the brightest
/// channel difference from the background of `a` (that the highlight is there at all).
fn png_difference(dir: &Path, a: &str, b: &str) -> (f64, u8) {
    let load = |f: &str| image::open(dir.join(f)).expect("png").to_rgb8();
    let (ia, ib) = (load(a), load(b));
    assert_eq!(ia.dimensions(), ib.dimensions());
    let mut sum = 0u64;
    for (p, q) in ia.pixels().zip(ib.pixels()) {
        for c in 0..3 {
            sum += u64::from(p.0[c].abs_diff(q.0[c]));
        }
    }
    let peak = ia.pixels().flat_map(|p| p.0).max().unwrap_or(0);
    (sum as f64 / (3 * ia.pixels().len()) as f64, peak)
}

/// The thesis's highlight scenarios (ch. 2), built with the CLI as a new user would, each
/// preview rendered on the GPU path and checked against the CPU reference.
#[test]
fn the_thesis_highlight_scenarios_from_the_cli() {
    let dir = std::env::temp_dir().join(format!("specula-e2e-hl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, false);
    let ok = |args: &[&str]| {
        let (ok, out, err) = run(args, &url, &dir);
        assert!(ok, "{args:?}: {out}{err}");
        out
    };
    // Both renderers, same scene: the GPU path within tolerance of the CPU reference.
    let check = |file: &str, light: &str, name: &str| {
        let gpu = format!("{name}.png");
        let cpu = format!("{name}-cpu.png");
        // A fixed sample count: a progressive render stops where its time runs out,
        // which differs between the two renderers.
        ok(&[
            "preview", file, "--light", light, "--size", "128", "--spp", "64", "-o", &gpu,
        ]);
        let (okc, out, err) = run_env(
            &[
                "preview", file, "--light", light, "--size", "128", "--spp", "64", "-o", &cpu,
            ],
            &url,
            &dir,
            &[("SPECULA_RENDERER", "cpu")],
        );
        assert!(okc, "{out}{err}");
        let (mean, peak) = png_difference(&dir, &gpu, &cpu);
        assert!(
            mean < 1.0,
            "{name}: GPU and CPU differ by {mean} steps on average"
        );
        assert!(peak > 100, "{name}: nothing bright in the render");
    };

    // Fig. 2.6: the four-leaf clover, green at n, blue at t, red at b, larger at t, b.
    ok(&[
        "highlight",
        "new",
        "--shape",
        "petals",
        "--points",
        "40",
        "-o",
        "clover.json",
    ]);
    for (key, colour) in [("n", "#00ff00"), ("t", "#0000ff"), ("b", "#ff0000")] {
        let g = format!("polar:{colour},{colour}");
        ok(&[
            "highlight",
            "paint",
            "clover.json",
            "--key",
            key,
            "--gradient",
            &g,
        ]);
    }
    ok(&["highlight", "scale", "clover.json", "1.4", "--key", "t"]);
    ok(&["highlight", "scale", "clover.json", "1.4", "--key", "b"]);
    check("clover.json", "sun", "clover");
    // The light's direction picks the colour: the sun preset lights mostly from n.
    let clover: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("clover.json")).expect("json"))
            .expect("asset");
    assert_eq!(clover["keys"].as_array().map(Vec::len), Some(3));
    assert!(
        std::fs::metadata(dir.join("clover.json"))
            .expect("file")
            .len()
            < 40 * 1024
    );

    // Fig. 2.8: dispersion, round and white at normal incidence, rectangular and
    // rainbow at grazing.
    ok(&[
        "highlight",
        "new",
        "--shape",
        "circle",
        "-o",
        "dispersion.json",
    ]);
    for key in ["t", "b"] {
        ok(&[
            "highlight",
            "shape",
            "dispersion.json",
            "--key",
            key,
            "--shape",
            "rectangle",
        ]);
        ok(&[
            "highlight",
            "paint",
            "dispersion.json",
            "--key",
            key,
            "--gradient",
            "linear:#ff0000,#ff9900,#ffff00,#00ff00,#0066ff,#8000ff",
        ]);
    }
    check("dispersion.json", "env", "dispersion");

    // Fig. 2.9: a bitmap layer (a smiley) deformed by editing the curve.
    let mut smiley = image::RgbImage::new(64, 64);
    for (x, y, p) in smiley.enumerate_pixels_mut() {
        let (u, v) = (x as f64 / 32.0 - 1.0, y as f64 / 32.0 - 1.0);
        let r = (u * u + v * v).sqrt();
        let eye = ((u + 0.35).powi(2) + (v + 0.3).powi(2)).sqrt() < 0.12
            || ((u - 0.35).powi(2) + (v + 0.3).powi(2)).sqrt() < 0.12;
        let mouth = (r - 0.5).abs() < 0.07 && v > 0.15;
        let ring = (r - 0.85).abs() < 0.07;
        *p = if eye || mouth || ring {
            image::Rgb([255; 3])
        } else {
            image::Rgb([0; 3])
        };
    }
    smiley.save(dir.join("smiley.png")).expect("smiley");
    ok(&["highlight", "new", "--shape", "circle", "-o", "smiley.json"]);
    ok(&[
        "highlight",
        "layer",
        "smiley.json",
        "--image",
        "smiley.png",
        "--layer",
        "intensity",
    ]);
    ok(&[
        "highlight",
        "paint",
        "smiley.json",
        "--gradient",
        "polar:#ffdd44,#ffdd44",
    ]);
    check("smiley.json", "sun", "smiley");
    // An hourglass stroke replaces the circle: the same bitmap, deformed.
    let stroke: String = (0..120)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 120.0;
            let r = 0.2 * (0.55 + 0.45 * (2.0 * t).cos().abs());
            format!("{} {}\n", r * t.cos(), r * t.sin())
        })
        .collect();
    std::fs::write(dir.join("hourglass.txt"), stroke).expect("stroke");
    std::fs::copy(dir.join("smiley.json"), dir.join("sad.json")).expect("copy");
    ok(&[
        "highlight",
        "fit-stroke",
        "sad.json",
        "--key",
        "n",
        "--stroke",
        "hourglass.txt",
    ]);
    check("sad.json", "sun", "sad");
    let (mean, _) = png_difference(&dir, "smiley.png", "sad.png");
    assert!(
        mean > 0.05,
        "the curve edit must change the render ({mean})"
    );

    // Into the library: pushed, previewed by id, fetched back, edited by the service.
    let id = ok(&["highlight", "push", "clover.json", "--tag", "fig-2.6"])
        .trim()
        .to_string();
    ok(&[
        "preview",
        &id,
        "--light",
        "sun",
        "--size",
        "64",
        "-o",
        "pushed.png",
    ]);
    ok(&["highlight", "get", &id, "-o", "back.json"]);
    let back: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("back.json")).expect("json"))
            .expect("asset");
    assert_eq!(back["keys"], clover["keys"]);
    // Bad input is refused with the reason.
    let (okb, _, err) = run(&["highlight", "scale", "clover.json", "0"], &url, &dir);
    assert!(!okb && err.contains("scale"), "{err}");
    let (okb, _, err) = run(
        &[
            "highlight",
            "paint",
            "clover.json",
            "--gradient",
            "polar:#zz0000",
        ],
        &url,
        &dir,
    );
    assert!(!okb && err.contains("#rrggbb"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A library that holds a material fitted from an RGL file before import v2 (which took
/// fr·cos θ_o for fr): `specula ls` flags it, `specula ls --stale` lists it, and
/// `specula refit --stale` makes its corrected next version with the settings it was
/// fitted with, through a real socket.
#[test]
fn a_stale_rgl_material_is_listed_and_refitted_in_one_command() {
    let dir = std::env::temp_dir().join(format!("specula-e2e-refit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (runtime, url, state) = common::start_server_with_state(&dir, false, "127.0.0.1:0");
    let rgl = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/paper_white_rgb.bsdf");
    let rgl = rgl.to_str().expect("utf-8 path");
    let (ok, id, err) = run(&["upload", rgl], &url, &dir);
    assert!(ok, "{err}");
    let id = id.trim().to_string();
    let (ok, fresh, err) = run(
        &["fit", &id, "--remote", "--model", "ggx", "--name", "paper"],
        &url,
        &dir,
    );
    assert!(ok, "{err}");
    let fresh = fresh.trim().to_string();
    let (ok, out, _) = run(&["ls"], &url, &dir);
    assert!(ok && out.contains(&fresh) && !out.contains(" ! "), "{out}");

    // The same fit as stored before the fix: the old import's conversion note.
    let old = runtime.block_on(async {
        let current = state
            .store
            .material(&fresh, None)
            .await
            .expect("read")
            .expect("the fresh material");
        let mut document = current.document;
        if let proto::MaterialDocument::Analytic(a) = &mut document {
            a.provenance.conversion = Some(
                "RGL tensor evaluated as EPFL's powitacq_rgb at every MERL bin; θ beyond 85° unmeasured"
                    .into(),
            );
        }
        state
            .store
            .create_material(server::store::NewMaterial {
                name: "paper, 2025".into(),
                description: String::new(),
                tags: Vec::new(),
                measurement: Some(id.clone()),
                document,
                report: None,
                team: None,
                finishes: None,
                refit_of: None,
                note: String::new(),
            })
            .await
            .expect("an old material")
    });
    let old_id = old.id.to_string();
    let (ok, out, _) = run(&["ls"], &url, &dir);
    assert!(
        ok && out.contains(&format!("`specula refit {old_id}`")),
        "{out}"
    );
    let (ok, out, _) = run(&["ls", "--stale"], &url, &dir);
    assert!(
        ok && out.contains(&old_id) && !out.contains(&fresh),
        "{out}"
    );

    let (ok, out, err) = run(&["refit", "--stale"], &url, &dir);
    assert!(ok, "{err}");
    assert_eq!(out.trim(), format!("{old_id} v2 (was v1)"), "{err}");
    assert!(err.contains("import before v2"), "{err}");
    let (ok, out, _) = run(&["ls", "--stale"], &url, &dir);
    assert!(ok && !out.contains(&old_id), "{out}");
    let (ok, out, err) = run(&["refit", "--stale"], &url, &dir);
    assert!(
        ok && out.is_empty() && err.contains("no material needs a refit"),
        "{out}{err}"
    );
    let refitted = runtime
        .block_on(state.store.material(&old_id, None))
        .expect("read")
        .expect("material");
    assert_eq!(
        (refitted.version, refitted.name.as_str()),
        (2, "paper, 2025")
    );
    assert!(
        refitted.note.starts_with("refit from its measurement"),
        "{}",
        refitted.note
    );
    match &refitted.document {
        proto::MaterialDocument::Analytic(a) => {
            assert_eq!((a.model.as_str(), a.provenance.settings.lobes), ("ggx", 1))
        }
        other => panic!("an analytic GGX expected: {other:?}"),
    }
    // The refitted material leaves Specula as an RGL file, as does its measurement.
    for (args, what) in [
        (
            vec!["get", old_id.as_str(), "--format", "rgl", "-o", "fit.bsdf"],
            "fit.bsdf",
        ),
        (
            vec![
                "get",
                old_id.as_str(),
                "--format",
                "rgl",
                "--measured",
                "-o",
                "measured.bsdf",
            ],
            "measured.bsdf",
        ),
    ] {
        let (ok, _, err) = run(&args, &url, &dir);
        assert!(ok && err.contains("RGL .bsdf"), "{err}");
        let bytes = std::fs::read(dir.join(what)).expect("the export");
        brdf::measured::rgl::RglBrdf::parse(&bytes).expect("an RGL file");
    }
    let (ok, _, err) = run(&["get", &old_id, "--format", "rgl"], &url, &dir);
    assert!(!ok && err.contains("-o FILE.bsdf"), "{err}");
    drop(runtime);
    let _ = std::fs::remove_dir_all(&dir);
}
