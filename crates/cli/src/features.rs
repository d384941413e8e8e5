//! `pgmotion features`: the 39 features of motion files, one pose per frame.
//!
//! ```text
//! pgmotion features clip.bvh                      # text: a header, "# note:" lines, frame and bits per line
//! pgmotion features --format json a.bvh b.bvh     # one JSON object per file
//! pgmotion features --format csv *.bvh            # file,frame,pose,bits (the reference CSV layout)
//! pgmotion features --values clip.bvh             # also every feature's continuous value
//! pgmotion features --skeleton s.asf take.amc     # AMC needs its ASF (else found, see below)
//! pgmotion features --report ../shared/data/hdm05-train   # markdown: agreement with
//!                                                  # poses-reference.csv and firing rates per class
//! ```
//!
//! For an `.amc` file without `--skeleton`, the ASF is the one a `labels.csv`
//! names for that file (in the file's folder or up to three folders above),
//! else the only `.asf` in the file's folder, else the only one in `../asf`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use pgmotion_core::dataset;
use pgmotion_core::features::{trace_features, FeatureExtractor};
use pgmotion_core::formats::{load_path, Clip, LoadOptions};
use pgmotion_core::pose::{Pose, FEATURE_COUNT, FEATURE_NAMES};
use pgmotion_core::skeleton::SkeletonMapping;

/// Output format of `pgmotion features`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `# file` header, `# note: …` lines (the clip's mapping notes), then
    /// `frame<TAB>bits` per frame (F1 leftmost).
    Text,
    /// One JSON object per file (with the mapping and its `notes`).
    Json,
    /// `file,frame,pose,bits`, the layout of `poses-reference.csv`.
    Csv,
}

/// Arguments of `pgmotion features`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Motion files (.bvh, .amc); with --report, data folders.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value = "text")]
    pub format: Format,
    /// ASF skeleton for .amc files. Without it, an AMC's ASF is the one a
    /// labels.csv (in the AMC's folder or up to three above) names for it,
    /// else the only .asf in the AMC's folder, else the only one in ../asf.
    #[arg(long, value_name = "ASF")]
    pub skeleton: Option<PathBuf>,
    /// Override the frame rate (frames per second).
    #[arg(long, value_name = "FPS")]
    pub frame_rate: Option<f64>,
    /// A skeleton mapping (JSON: canonical joint → rig joint); joints it
    /// leaves out follow the automatic rules.
    #[arg(long, value_name = "FILE.json")]
    pub mapping: Option<PathBuf>,
    /// Also print each feature's continuous value (text and JSON).
    #[arg(long)]
    pub values: bool,
    /// Append the names of the set features to each text line.
    #[arg(long)]
    pub names: bool,
    /// Treat the arguments as data folders (with labels.csv and
    /// poses-reference.csv) and print a markdown report: agreement with the
    /// reference, disagreements per feature, firing rate per class.
    #[arg(long)]
    pub report: bool,
}

/// Runs `pgmotion features`.
pub fn run(args: Args) -> Result<(), String> {
    if args.report {
        let mut out = String::new();
        for dir in &args.files {
            out.push_str(&report(dir, &args)?);
        }
        return emit(&out);
    }
    let mut stdout = String::new();
    if args.format == Format::Csv {
        stdout.push_str("file,frame,pose,bits\n");
    }
    let mut json = Vec::new();
    for f in &args.files {
        let clip = load(f, args.skeleton.as_deref(), args.frame_rate, args.mapping.as_deref())?;
        let tr = trace_features(&clip.motion);
        let shown = f.display().to_string();
        match args.format {
            Format::Text => {
                let _ = writeln!(
                    stdout,
                    "# {shown}: {} frames at {} Hz, mapping {}",
                    clip.motion.len(),
                    clip.motion.frame_rate,
                    clip.info.mapping
                );
                // How joints were derived (features.md section 4 and the
                // README's rigs section), one comment line each.
                for n in &clip.info.notes {
                    let _ = writeln!(stdout, "# note: {n}");
                }
                for (t, p) in tr.poses.iter().enumerate() {
                    let _ = write!(stdout, "{}\t{p}", t + 1);
                    if args.names {
                        let _ = write!(stdout, "\t{}", p.feature_names().join(","));
                    }
                    if args.values {
                        for x in &tr.values[t] {
                            let _ = write!(stdout, "\t{x:.4}");
                        }
                    }
                    stdout.push('\n');
                }
            }
            Format::Csv => {
                for (t, p) in tr.poses.iter().enumerate() {
                    let _ = writeln!(stdout, "{shown},{},{},{p}", t + 1, p.bits());
                }
            }
            Format::Json => {
                let poses: Vec<serde_json::Value> = tr
                    .poses
                    .iter()
                    .enumerate()
                    .map(|(t, p)| {
                        let mut o = serde_json::json!({
                            "frame": t + 1,
                            "pose": p.bits(),
                            "bits": p.to_string(),
                            "features": p.feature_names(),
                        });
                        if args.values {
                            o["values"] = serde_json::json!(tr.values[t]
                                .iter()
                                .map(|x| if x.is_finite() {
                                    serde_json::json!(x)
                                } else {
                                    serde_json::Value::Null
                                })
                                .collect::<Vec<_>>());
                        }
                        o
                    })
                    .collect();
                let m = &tr.measures;
                json.push(serde_json::json!({
                    "file": shown,
                    "frames": clip.motion.len(),
                    "frame_rate": clip.motion.frame_rate,
                    "mapping": clip.info.mapping,
                    "notes": clip.info.notes,
                    "measures": {"hl": m.hl_r, "hlL": m.hl_l, "sw": m.sw, "hw": m.hw, "cl": m.cl, "bl": m.bl},
                    "feature_names": FEATURE_NAMES.to_vec(),
                    "poses": poses,
                }));
            }
        }
    }
    if args.format == Format::Json {
        let v = if json.len() == 1 {
            json.pop().unwrap_or_default()
        } else {
            serde_json::Value::Array(json)
        };
        stdout = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())? + "\n";
    }
    emit(&stdout)
}

/// Writes `text` to stdout; a closed pipe (`pgmotion features … | head`)
/// ends the output quietly instead of panicking.
pub fn emit(text: &str) -> Result<(), String> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(format!("writing the output: {e}")),
        _ => Ok(()),
    }
}

/// Loads one file, finding the ASF of an AMC when not given.
fn load(path: &Path, skeleton: Option<&Path>, frame_rate: Option<f64>, mapping: Option<&Path>) -> Result<Clip, String> {
    let is_amc = path
        .extension()
        .map(|e| e.to_string_lossy().eq_ignore_ascii_case("amc"))
        .unwrap_or(false);
    let found;
    let skel = match (skeleton, is_amc) {
        (Some(s), _) => Some(s),
        (None, true) => {
            found = find_asf(path)?;
            Some(found.as_path())
        }
        (None, false) => None,
    };
    let mapping = match mapping {
        Some(p) => Some(SkeletonMapping::from_path(p).map_err(|e| e.to_string())?),
        None => None,
    };
    let opts = LoadOptions {
        frame_rate,
        mapping,
        ..LoadOptions::default()
    };
    load_path(path, skel, &opts).map_err(|e| e.to_string())
}

/// The ASF of an AMC file: named by a labels.csv (the file's folder or up
/// to three above), else the only .asf in the folder, else in `../asf`.
pub fn find_asf(amc: &Path) -> Result<PathBuf, String> {
    let abs = std::fs::canonicalize(amc).map_err(|e| format!("cannot read {}: {e}", amc.display()))?;
    let mut dir = abs.parent();
    for _ in 0..4 {
        let Some(d) = dir else { break };
        if let Ok(rows) = dataset::read_labels(&d.join("labels.csv")) {
            for r in rows {
                let Some(s) = r.skeleton else {
                    continue;
                };
                if std::fs::canonicalize(d.join(&r.file)).ok().as_deref() == Some(abs.as_path()) {
                    return Ok(d.join(s));
                }
            }
        }
        dir = d.parent();
    }
    let folder = abs.parent().unwrap_or(Path::new("."));
    for cand in [folder.to_path_buf(), folder.join("..").join("asf")] {
        let asfs: Vec<PathBuf> = std::fs::read_dir(&cand)
            .map(|rd| {
                rd.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| {
                        p.extension()
                            .map(|e| e.to_string_lossy().eq_ignore_ascii_case("asf"))
                            .unwrap_or(false)
                    })
                    .collect()
            })
            .unwrap_or_default();
        if asfs.len() == 1 {
            return Ok(asfs[0].clone());
        }
        if asfs.len() > 1 {
            return Err(format!(
                "{}: {} .asf files in {}; say which with --skeleton",
                amc.display(),
                asfs.len(),
                cand.display()
            ));
        }
    }
    Err(format!(
        "{}: no ASF skeleton found; give one with --skeleton",
        amc.display()
    ))
}

/// Per-feature counts over a set of frames.
#[derive(Clone)]
struct Counts {
    frames: usize,
    on: [usize; FEATURE_COUNT],
}

impl Default for Counts {
    fn default() -> Counts {
        Counts {
            frames: 0,
            on: [0; FEATURE_COUNT],
        }
    }
}

impl Counts {
    fn add(&mut self, poses: &[Pose]) {
        self.frames += poses.len();
        for p in poses {
            for i in 0..FEATURE_COUNT {
                self.on[i] += (p.bits() >> i & 1) as usize;
            }
        }
    }
}

/// The markdown report of one data folder.
fn report(dir: &Path, args: &Args) -> Result<String, String> {
    let rows = dataset::read_labels(&dir.join("labels.csv"))?;
    // Reference poses by file.
    let mut reference: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    let reference_csv = dir.join("poses-reference.csv");
    if reference_csv.is_file() {
        for (f, poses) in dataset::read_poses_csv(&reference_csv)? {
            reference.insert(f, poses.iter().map(|p| p.bits()).collect());
        }
    }
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut by_class: BTreeMap<String, (usize, Counts)> = BTreeMap::new();
    let mut all = Counts::default();
    let (mut ref_frames, mut ref_same, mut ref_files) = (0usize, 0usize, 0usize);
    let mut ref_feat = [0usize; FEATURE_COUNT];
    let mut worst: Vec<(usize, usize, String)> = Vec::new();
    let mut extractor = FeatureExtractor::new();
    let mut failures = Vec::new();
    let mut rates = BTreeMap::new();
    for r in &rows {
        let file = &r.file;
        let label = r.label_or_empty().to_string();
        let skel = r.skeleton.as_deref().map(|s| dir.join(s));
        let path = dir.join(file);
        let clip = match load(
            &path,
            skel.as_deref().or(args.skeleton.as_deref()),
            args.frame_rate,
            args.mapping.as_deref(),
        ) {
            Ok(c) => c,
            Err(e) => {
                failures.push(format!("{file}: {e}"));
                continue;
            }
        };
        *rates.entry(format!("{}", clip.motion.frame_rate)).or_insert(0usize) += 1;
        let poses = extractor.poses(&clip.motion);
        let e = by_class.entry(label).or_default();
        e.0 += 1;
        e.1.add(&poses);
        all.add(&poses);
        if let Some(rp) = reference.get(file.as_str()) {
            ref_files += 1;
            let mut bad = 0;
            for (t, p) in poses.iter().enumerate() {
                let q = rp.get(t).copied().unwrap_or(u64::MAX);
                let x = (p.bits() ^ q) & pgmotion_core::pose::POSE_MASK;
                ref_frames += 1;
                if x == 0 && q != u64::MAX {
                    ref_same += 1;
                } else {
                    bad += 1;
                }
                for (i, c) in ref_feat.iter_mut().enumerate() {
                    *c += (x >> i & 1) as usize;
                }
            }
            if rp.len() != poses.len() {
                failures.push(format!("{file}: {} frames, reference has {}", poses.len(), rp.len()));
            }
            worst.push((bad, poses.len(), file.clone()));
        }
    }
    let mut out = String::new();
    let _ = writeln!(out, "### {name}\n");
    let _ = writeln!(
        out,
        "{} clips, {} frames, {} classes; frame rates used: {}.\n",
        by_class.values().map(|c| c.0).sum::<usize>(),
        all.frames,
        by_class.len(),
        rates
            .iter()
            .map(|(r, n)| format!("{r} Hz ×{n}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !failures.is_empty() {
        let _ = writeln!(out, "Problems:\n");
        for f in &failures {
            let _ = writeln!(out, "* {f}");
        }
        out.push('\n');
    }
    if ref_files > 0 {
        let pct = |a: usize, b: usize| if b == 0 { 0.0 } else { 100.0 * a as f64 / b as f64 };
        let _ = writeln!(
            out,
            "**Agreement with `poses-reference.csv`**: {ref_same} of {ref_frames} frames identical ({:.3} %), over {ref_files} clips.\n",
            pct(ref_same, ref_frames)
        );
        let diff: Vec<String> = (0..FEATURE_COUNT)
            .filter(|&i| ref_feat[i] > 0)
            .map(|i| format!("F{} {} ({:.3} %)", i + 1, ref_feat[i], pct(ref_feat[i], ref_frames)))
            .collect();
        if diff.is_empty() {
            let _ = writeln!(out, "Every feature agrees on every frame.\n");
        } else {
            let _ = writeln!(out, "Frames where a feature disagrees: {}.\n", diff.join(", "));
            worst.sort_by(|a, b| b.cmp(a));
            let list: Vec<String> = worst
                .iter()
                .filter(|w| w.0 > 0)
                .take(10)
                .map(|w| format!("`{}` {}/{}", w.2, w.0, w.1))
                .collect();
            let _ = writeln!(out, "Clips with the most differing frames: {}.\n", list.join(", "));
        }
    }
    // Firing rates: features as columns would be 39 wide, so one row per
    // feature and one column per class.
    let classes: Vec<(&String, &(usize, Counts))> = by_class.iter().collect();
    let _ = write!(out, "Firing rate (% of frames) per class:\n\n| feature |");
    for (c, (n, k)) in &classes {
        let _ = write!(
            out,
            " {} ({n} clips, {} fr) |",
            if c.is_empty() { "-" } else { c.as_str() },
            k.frames
        );
    }
    let _ = write!(out, " all |\n|---|");
    for _ in &classes {
        out.push_str("---:|");
    }
    out.push_str("---:|\n");
    for (i, name) in FEATURE_NAMES.iter().enumerate() {
        let _ = write!(out, "| F{} {} |", i + 1, name);
        for (_, (_, k)) in &classes {
            let _ = write!(out, " {} |", rate(k.on[i], k.frames));
        }
        let _ = writeln!(out, " {} |", rate(all.on[i], all.frames));
    }
    let constant: Vec<String> = (0..FEATURE_COUNT)
        .filter(|&i| all.on[i] == 0 || all.on[i] == all.frames)
        .map(|i| format!("F{}", i + 1))
        .collect();
    let _ = writeln!(
        out,
        "\nConstant over the whole dataset: {}.\n",
        if constant.is_empty() {
            "none".to_string()
        } else {
            constant.join(", ")
        }
    );
    Ok(out)
}

fn rate(k: usize, n: usize) -> String {
    if n == 0 {
        return "-".into();
    }
    let r = 100.0 * k as f64 / n as f64;
    if k == 0 {
        "0".into()
    } else if r < 0.1 {
        "<0.1".into()
    } else {
        format!("{r:.1}")
    }
}
