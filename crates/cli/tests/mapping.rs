//! `--mapping FILE.json` of `pgmotion features` and `pgmotion render`, and
//! the mapping notes `pgmotion features` prints, on the rigs corpus
//! (tests/rigs): custom_names.bvh is a full body whose joint names no rule
//! knows, refused without its mapping file and drawn/featurised with it.

use std::path::PathBuf;
use std::process::{Command, Output};

fn rigs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/rigs")
}

fn pgmotion(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pgmotion"))
        .args(args)
        .output()
        .expect("run pgmotion")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A fresh scratch folder under the system temp dir.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pgmotion-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

#[test]
fn features_needs_the_mapping_and_uses_it() {
    let bvh = rigs().join("custom_names.bvh");
    let mapping = rigs().join("custom_names.mapping.json");
    let bvh = bvh.to_str().unwrap();
    let mapping = mapping.to_str().unwrap();

    let out = pgmotion(&["features", bvh]);
    assert!(
        !out.status.success(),
        "loaded without its mapping: {}",
        text(&out.stdout)
    );
    let err = text(&out.stderr);
    assert!(err.contains("could not find canonical joints"), "{err}");
    assert!(err.contains("jnt_pelvis"), "{err}");

    let out = pgmotion(&["features", "--mapping", mapping, bvh]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let header = stdout.lines().next().unwrap_or("");
    assert!(
        header.contains("24 frames") && header.ends_with("mapping user"),
        "{header}"
    );
    let frames: Vec<&str> = stdout.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(frames.len(), 24, "{stdout}");
    for (i, l) in frames.iter().enumerate() {
        let (n, bits) = l.split_once('\t').expect("frame<TAB>bits");
        assert_eq!(n, (i + 1).to_string());
        assert_eq!(bits.len(), 39, "{l}");
    }

    let out = pgmotion(&["features", "--format", "json", "--mapping", mapping, bvh]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let clip = if v.is_array() { &v[0] } else { &v };
    assert_eq!(clip["mapping"], "user");
    assert_eq!(clip["frames"], 24);

    // A mapping naming a joint the rig does not have is refused, by name.
    let dir = scratch("features");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"lelbow": "jnt_L_ulna"}"#).unwrap();
    let out = pgmotion(&["features", "--mapping", bad.to_str().unwrap(), bvh]);
    assert!(!out.status.success());
    assert!(text(&out.stderr).contains("jnt_L_ulna"), "{}", text(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn features_prints_the_mapping_notes() {
    // Axis Neuron feet have no toe joint: the toes are the feet's End Sites.
    let bvh = rigs().join("axis_neuron.bvh");
    let bvh = bvh.to_str().unwrap();
    let out = pgmotion(&["features", bvh]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let note = "# note: ltoes: the End Site of LeftFoot (the rig has no toe joint)";
    assert!(stdout.lines().any(|l| l == note), "{stdout}");
    assert!(
        stdout.lines().nth(1).is_some_and(|l| l.starts_with("# note: ")),
        "{stdout}"
    );

    let out = pgmotion(&["features", "--format", "json", bvh]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let clip = if v.is_array() { &v[0] } else { &v };
    let notes: Vec<&str> = clip["notes"]
        .as_array()
        .expect("notes array")
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    assert!(
        notes.iter().any(|n| n.starts_with("ltoes: the End Site of LeftFoot")),
        "{notes:?}"
    );
}

#[test]
fn render_needs_the_mapping_and_uses_it() {
    let bvh = rigs().join("custom_names.bvh");
    let mapping = rigs().join("custom_names.mapping.json");
    let dir = scratch("render");
    let png = dir.join("custom.png");
    let (bvh, mapping, png_s) = (bvh.to_str().unwrap(), mapping.to_str().unwrap(), png.to_str().unwrap());

    let out = pgmotion(&["render", bvh, "--out", png_s, "--frames", "3"]);
    assert!(!out.status.success(), "drew without its mapping");
    assert!(
        text(&out.stderr).contains("could not find canonical joints"),
        "{}",
        text(&out.stderr)
    );
    assert!(!png.exists());

    let out = pgmotion(&["render", bvh, "--mapping", mapping, "--out", png_s, "--frames", "3"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let bytes = std::fs::read(&png).expect("PNG written");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let _ = std::fs::remove_dir_all(&dir);
}
