//! The `specula` binary as users script it: synth → fit --json → eval, inspect, and
//! clear errors on bad input.

use std::path::Path;
use std::process::Command;

fn specula(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_specula"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run specula")
}

fn tempdir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("specula-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn synth_fit_eval_agree() {
    let dir = tempdir("e2e");
    let out = specula(
        &[
            "synth", "ggx", "--alpha", "0.01", "--kd", "0.05", "-o", "m.binary",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::metadata(dir.join("m.binary")).expect("file").len(),
        34_992_012
    );

    let out = specula(&["fit", "m.binary", "--json", "-o", "m.json"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("one JSON object on stdout");
    for key in ["coefficients", "wall_ms", "stopped_because"] {
        assert!(report.get(key).is_some(), "missing {key}");
    }
    let channels = report["channels"].as_array().expect("channels");
    assert_eq!(channels.len(), 3);
    for c in channels {
        assert!(c["e2"].is_f64() && c["einf"].is_f64() && c["degrees"]["r_curve"].is_object());
    }

    // Evaluate at a mirror direction and compare with the material's own curves.
    let material: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("m.json")).expect("m.json"))
            .expect("json");
    assert_eq!(material["format"], "specula-isf");
    std::fs::write(
        dir.join("dirs.txt"),
        "# theta_in phi_in theta_out phi_out\n0.3 0 0.3 3.141592653589793\n0.5 0.2 0.4 2.0\n",
    )
    .expect("write");
    let out = specula(&["eval", "m.json", "--directions", "dirs.txt"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<Vec<f64>> = text
        .lines()
        .map(|l| {
            l.split_whitespace()
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().flatten().all(|v| v.is_finite() && *v >= 0.0));
    // The mirror configuration sits on the specular peak: far brighter than off-peak.
    assert!(rows[0][0] > 10.0 * rows[1][0], "{rows:?}");

    let out = specula(&["inspect", "m.binary", "--json"], &dir);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(summary["format"], "merl_binary");
    assert_eq!(summary["channels"][0]["r_axis_clusters"], 90);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_gets_a_clear_error() {
    let dir = tempdir("bad");
    std::fs::write(
        dir.join("short.binary"),
        [90u8, 0, 0, 0, 90, 0, 0, 0, 180, 0, 0, 0, 1, 2, 3],
    )
    .expect("write");
    let out = specula(&["fit", "short.binary"], &dir);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("truncated") && err.contains("34992012"),
        "{err}"
    );

    std::fs::write(dir.join("bad.txt"), "0.1 0.2 0.3 0.4 0.5 0.5\n").expect("write");
    let out = specula(&["inspect", "bad.txt"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("line 1") && err.contains("missing b"),
        "{err}"
    );

    let out = specula(&["synth", "ggx", "--alpha=-3", "-o", "x.binary"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("alpha"), "{err}");

    let out = specula(&["fit", "bad.txt", "--coeffs", "1"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("coeffs"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    // Exports and linear renders say what they need.
    let out = specula(&["get", "bad.txt", "--format", "rgl", "-o", "x.bsdf"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("neither a material file") && err.contains("line 1"),
        "{err}"
    );
    let out = specula(&["get", "bad.txt", "--format", "rgl"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("-o FILE.bsdf"),
        "{err}"
    );
    let out = specula(
        &["preview", "some-id", "--linear", "-o", "x.exr", "--compare"],
        &dir,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--linear writes one render made here"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
