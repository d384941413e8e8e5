//! `pgmotion load`: loads a folder of motion files, or a labels CSV, into a
//! PostgreSQL table.
//!
//! ```text
//! pgmotion load --db postgres://localhost/db --table clips ../shared/data/bandai-namco-1/labels.csv
//! pgmotion load --db "host=/tmp/sock dbname=db" --table clips path/to/folder
//! pgmotion load --dry-run path/to/folder            # parse only, no database
//! ```
//!
//! * **Input.** A labels CSV (`file,label[,skeleton]` with a header row,
//!   paths relative to the CSV), or a folder searched recursively for
//!   `*.bvh` and `*.amc` (any case). In a folder, a `labels.csv` at its top
//!   gives the labels (and ASF skeletons) of the files it names; other files
//!   get no label. An AMC's ASF is the one the labels CSV names, else
//!   `--skeleton`, else the `.asf` (anywhere in the folder, or beside or
//!   above the AMC) whose file stem is the longest prefix of the AMC's stem
//!   (HDM05's `HDM_bd_…_120.amc` → `HDM_bd.asf`, CMU's `01_02.amc` →
//!   `01.asf`), else the only `.asf` in the AMC's folder or in `../asf`.
//! * **Table**, created if missing:
//!   `id bigint generated always as identity primary key, name text, label
//!   text, source_path text unique, frame_rate double precision,
//!   frame_count integer, poses pose[]`. `name` is the file stem;
//!   `source_path` the file's canonical absolute path.
//! * **Re-runs** skip every file whose `source_path` is already in the
//!   table, so loading the same folder twice adds nothing (and a run that
//!   stopped half-way resumes). To reload changed files, delete their rows
//!   first.
//! * Files are parsed and their poses computed here, on `--threads` threads,
//!   and sent through `COPY … FROM STDIN` in batches of `--batch` clips, one
//!   transaction each. A progress bar goes to stderr.
//! * A bad file does not stop the load: every one is reported with its error
//!   at the end (binary garbage in a message is escaped, never printed raw).
//!   The exit status is non-zero when any file was bad; with `--keep-going`
//!   only when nothing could be loaded (while there was something to load).

use std::collections::{HashMap, HashSet};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressStyle};
use pgmotion_core::dataset;
use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::formats::{load_path, LoadOptions};
use pgmotion_core::pose::Pose;
use pgmotion_core::skeleton::SkeletonMapping;

use crate::pg::{count, printable};

/// Arguments of `pgmotion load`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A folder (searched recursively for .bvh and .amc) or a labels CSV.
    pub input: PathBuf,
    /// Connection string (`postgres://…` or `host=… dbname=…`).
    #[arg(long, required_unless_present = "dry_run")]
    pub db: Option<String>,
    /// Target table (optionally schema-qualified), created if missing.
    #[arg(long, default_value = "clips")]
    pub table: String,
    /// Clips per COPY batch (one transaction each).
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Parser threads (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// ASF skeleton for AMC files the labels do not pair with one.
    #[arg(long, value_name = "ASF")]
    pub skeleton: Option<PathBuf>,
    /// Override every file's frame rate (frames per second).
    #[arg(long, value_name = "FPS")]
    pub frame_rate: Option<f64>,
    /// A skeleton mapping for every file (JSON: canonical joint → rig joint,
    /// see the README's rigs section); joints it leaves out follow the
    /// automatic rules.
    #[arg(long, value_name = "FILE.json")]
    pub mapping: Option<PathBuf>,
    /// Exit 0 even when some files were bad (non-zero only when nothing
    /// could be loaded).
    #[arg(long)]
    pub keep_going: bool,
    /// The default since 0.2.0 (exit non-zero if any file was bad); kept so
    /// that old scripts still run.
    #[arg(long, hide = true, conflicts_with = "keep_going")]
    pub strict: bool,
    /// Store each frame's motion cue (travel and turning) in its pose, as
    /// `motion_cued_poses_from_bvh` does: what a vocabtree index `WITH
    /// (scoring = 'enhanced')` reads beside the features.
    #[arg(long)]
    pub cues: bool,
    /// Parse and compute poses only; no database.
    #[arg(long)]
    pub dry_run: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// One file to load.
#[derive(Debug, Clone)]
struct Item {
    path: PathBuf,
    label: Option<String>,
    skeleton: Option<PathBuf>,
    source_path: String,
}

/// A parsed clip, ready to COPY.
struct Row {
    name: String,
    label: Option<String>,
    source_path: String,
    frame_rate: f64,
    poses: Vec<Pose>,
    /// One cue code per pose, or none.
    cues: Vec<u8>,
}

/// Runs `pgmotion load`.
pub fn run(args: Args) -> Result<(), String> {
    let items = collect(&args)?;
    if items.is_empty() {
        return Err(format!("{}: no .bvh or .amc files found", args.input.display()));
    }
    let mut client = match (&args.db, args.dry_run) {
        (Some(url), false) => Some(connect(url, &args.table)?),
        _ => None,
    };
    let table = quote_table(&args.table)?;
    // Skip what is already there.
    let present: HashSet<String> = match client.as_mut() {
        Some(c) => c
            .query(
                &format!("SELECT source_path FROM {table} WHERE source_path IS NOT NULL"),
                &[],
            )
            .map_err(|e| db_err("reading existing source paths", e))?
            .iter()
            .map(|r| r.get::<_, String>(0))
            .collect(),
        None => HashSet::new(),
    };
    let todo: Vec<Item> = items
        .iter()
        .filter(|i| !present.contains(&i.source_path))
        .cloned()
        .collect();
    let skipped = items.len() - todo.len();

    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(todo.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} clips, {msg}")
            .map_err(|e| e.to_string())?,
    );
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
        .max(1);
    let batch = args.batch.max(1);
    let mapping = match &args.mapping {
        Some(p) => Some(SkeletonMapping::from_path(p).map_err(|e| e.to_string())?),
        None => None,
    };
    let opts = LoadOptions {
        frame_rate: args.frame_rate,
        mapping,
        ..LoadOptions::default()
    };
    let mut bad: Vec<(PathBuf, String)> = Vec::new();
    let (mut loaded, mut frames) = (0usize, 0usize);
    for chunk in todo.chunks(batch) {
        let results = parse_parallel(chunk, &opts, args.cues, threads);
        let mut rows = Vec::with_capacity(chunk.len());
        for (item, r) in chunk.iter().zip(results) {
            match r {
                Ok(row) => rows.push(row),
                Err(e) => bad.push((item.path.clone(), e)),
            }
        }
        let n_frames: usize = rows.iter().map(|r| r.poses.len()).sum();
        if let Some(c) = client.as_mut() {
            if !rows.is_empty() {
                copy_batch(c, &table, &rows).inspect_err(|_| bar.abandon())?;
            }
        }
        loaded += rows.len();
        frames += n_frames;
        bar.set_message(format!("{frames} frames, {} bad", bad.len()));
        bar.inc(chunk.len() as u64);
    }
    bar.finish();
    let verb = if args.dry_run { "parsed" } else { "loaded" };
    eprintln!(
        "{verb} {} ({}){}{}",
        count(loaded, "clip", "clips"),
        count(frames, "frame", "frames"),
        if skipped > 0 {
            format!(
                ", skipped {} already in {}",
                count(skipped, "clip", "clips"),
                args.table
            )
        } else {
            String::new()
        },
        if bad.is_empty() {
            String::new()
        } else {
            format!(", {}:", count(bad.len(), "bad file", "bad files"))
        }
    );
    for (p, e) in &bad {
        eprintln!("  {}: {}", p.display(), printable(e));
    }
    if loaded == 0 && !todo.is_empty() {
        return Err("nothing was loaded".into());
    }
    if !args.keep_going && !bad.is_empty() {
        return Err(format!(
            "{} could not be loaded (--keep-going exits 0 when some files load)",
            count(bad.len(), "file", "files")
        ));
    }
    Ok(())
}

fn db_err(what: &str, e: postgres::Error) -> String {
    crate::pg::error(what, &e)
}

/// Quotes a possibly schema-qualified table name.
fn quote_table(name: &str) -> Result<String, String> {
    let parts: Vec<&str> = name.split('.').collect();
    if parts.is_empty() || parts.len() > 2 || parts.iter().any(|p| p.is_empty()) {
        return Err(format!("bad table name {name:?}"));
    }
    Ok(parts
        .iter()
        .map(|p| format!("\"{}\"", p.replace('"', "\"\"")))
        .collect::<Vec<_>>()
        .join("."))
}

fn connect(url: &str, table: &str) -> Result<postgres::Client, String> {
    let mut c = crate::pg::connect(url)?;
    let has_pose: bool = c
        .query_one("SELECT to_regtype('pose') IS NOT NULL", &[])
        .map_err(|e| db_err("checking for the pose type", e))?
        .get(0);
    if !has_pose {
        c.batch_execute("CREATE EXTENSION IF NOT EXISTS pgmotion")
            .map_err(|e| db_err("the pose type is missing and CREATE EXTENSION pgmotion failed", e))?;
    }
    let t = quote_table(table)?;
    c.batch_execute(&format!(
        "CREATE TABLE IF NOT EXISTS {t} (
           id bigint GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
           name text,
           label text,
           source_path text UNIQUE,
           frame_rate double precision,
           frame_count integer,
           poses pose[])"
    ))
    .map_err(|e| db_err(&format!("creating table {table}"), e))?;
    Ok(c)
}

/// COPY text-format escaping of one field.
fn copy_text(out: &mut String, s: Option<&str>) {
    match s {
        None => out.push_str("\\N"),
        Some(s) => {
            for ch in s.chars() {
                match ch {
                    '\\' => out.push_str("\\\\"),
                    '\t' => out.push_str("\\t"),
                    '\n' => out.push_str("\\n"),
                    '\r' => out.push_str("\\r"),
                    c => out.push(c),
                }
            }
        }
    }
}

/// The text form of a pose[]: `{0101…,…}`.
pub fn pose_array_text(poses: &[Pose]) -> String {
    cued_pose_array_text(poses, &[])
}

/// The text form of a pose[] whose poses carry these cue codes (one per
/// pose, or none): `{0101…/17,…}`.
pub fn cued_pose_array_text(poses: &[Pose], cues: &[u8]) -> String {
    let mut s = String::with_capacity(poses.len() * 43 + 2);
    s.push('{');
    for (i, p) in poses.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        s.push_str(&p.to_string());
        if let Some(c) = cues.get(i) {
            s.push('/');
            s.push_str(&c.to_string());
        }
    }
    s.push('}');
    s
}

fn copy_batch(c: &mut postgres::Client, table: &str, rows: &[Row]) -> Result<(), String> {
    let mut buf = String::new();
    for r in rows {
        copy_text(&mut buf, Some(&r.name));
        buf.push('\t');
        copy_text(&mut buf, r.label.as_deref());
        buf.push('\t');
        copy_text(&mut buf, Some(&r.source_path));
        buf.push('\t');
        buf.push_str(&format!("{}", r.frame_rate));
        buf.push('\t');
        buf.push_str(&r.poses.len().to_string());
        buf.push('\t');
        buf.push_str(&cued_pose_array_text(&r.poses, &r.cues));
        buf.push('\n');
    }
    let mut tx = c.transaction().map_err(|e| db_err("BEGIN", e))?;
    {
        let mut w = tx
            .copy_in(&format!(
                "COPY {table} (name, label, source_path, frame_rate, frame_count, poses) FROM STDIN"
            ))
            .map_err(|e| db_err("COPY", e))?;
        w.write_all(buf.as_bytes()).map_err(|e| format!("COPY: {e}"))?;
        w.finish().map_err(|e| db_err("COPY", e))?;
    }
    tx.commit().map_err(|e| db_err("COMMIT", e))
}

/// Parses `items` on `threads` threads, results in input order.
fn parse_parallel(items: &[Item], opts: &LoadOptions, cues: bool, threads: usize) -> Vec<Result<Row, String>> {
    let next = AtomicUsize::new(0);
    let mut out: Vec<Option<Result<Row, String>>> = (0..items.len()).map(|_| None).collect();
    let results = std::sync::Mutex::new(&mut out);
    std::thread::scope(|s| {
        for _ in 0..threads.min(items.len()) {
            s.spawn(|| {
                let mut fx = FeatureExtractor::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = parse_one(item, opts, cues, &mut fx);
                    if let Ok(mut g) = results.lock() {
                        g[i] = Some(r);
                    }
                }
            });
        }
    });
    out.into_iter()
        .map(|r| r.unwrap_or_else(|| Err("not parsed".into())))
        .collect()
}

fn parse_one(item: &Item, opts: &LoadOptions, cues: bool, fx: &mut FeatureExtractor) -> Result<Row, String> {
    let is_amc = ext_is(&item.path, "amc");
    if is_amc && item.skeleton.is_none() {
        return Err("no ASF skeleton found for this AMC file (name it in a labels CSV or pass --skeleton)".into());
    }
    let clip = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        load_path(&item.path, item.skeleton.as_deref(), opts)
    }))
    .map_err(|_| "internal error (panic) while parsing".to_string())?
    .map_err(|e| e.to_string())?;
    let poses = fx.poses(&clip.motion);
    let cues = if cues {
        pgmotion_core::motion_cues::frame_cues(&clip.motion, &pgmotion_core::motion_cues::CueParams::default())
    } else {
        Vec::new()
    };
    Ok(Row {
        name: item
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        label: item.label.clone(),
        source_path: item.source_path.clone(),
        frame_rate: clip.info.frame_rate,
        poses,
        cues,
    })
}

fn ext_is(p: &Path, ext: &str) -> bool {
    p.extension()
        .map(|e| e.to_string_lossy().eq_ignore_ascii_case(ext))
        .unwrap_or(false)
}

fn canonical(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .to_string_lossy()
        .into_owned()
}

/// A (file, label, skeleton) entry of a labels CSV.
type LabelEntry = (PathBuf, Option<String>, Option<PathBuf>);

/// The entries of a labels CSV, paths resolved against its folder.
fn read_labels(csv: &Path) -> Result<Vec<LabelEntry>, String> {
    let base = csv.parent().unwrap_or(Path::new("."));
    Ok(dataset::read_labels(csv)?
        .into_iter()
        .map(|r| {
            let skel = r.skeleton.as_deref().map(|s| base.join(s));
            (base.join(&r.file), r.label.filter(|l| !l.is_empty()), skel)
        })
        .collect())
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            walk(&p, out);
        } else {
            out.push(p);
        }
    }
}

/// The ASF for an AMC: longest stem prefix among `asfs`, else the only ASF
/// beside it or in `../asf`.
fn find_asf(amc: &Path, asfs: &[PathBuf]) -> Option<PathBuf> {
    let stem = amc.file_stem()?.to_string_lossy().to_ascii_lowercase();
    let mut best: Option<(usize, &PathBuf)> = None;
    for a in asfs {
        let s = a
            .file_stem()
            .map(|s| s.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if !s.is_empty() && stem.starts_with(&s) && best.is_none_or(|(n, _)| s.len() > n) {
            best = Some((s.len(), a));
        }
    }
    if let Some((_, a)) = best {
        return Some(a.clone());
    }
    let dir = amc.parent()?;
    for d in [dir.to_path_buf(), dir.join("..").join("asf")] {
        let mut found: Vec<PathBuf> = std::fs::read_dir(&d)
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| ext_is(p, "asf"))
            .collect();
        if found.len() == 1 {
            return found.pop();
        }
    }
    None
}

/// The ASF of an AMC found near it: among the `.asf` files in its folder,
/// its parent folder and their `asf` subfolders, by [`find_asf`].
pub fn asf_near(amc: &Path) -> Option<PathBuf> {
    let dir = amc.parent()?;
    let mut asfs = Vec::new();
    for d in [
        dir.to_path_buf(),
        dir.join("asf"),
        dir.join(".."),
        dir.join("..").join("asf"),
    ] {
        if let Ok(rd) = std::fs::read_dir(&d) {
            asfs.extend(rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| ext_is(p, "asf")));
        }
    }
    asfs.sort();
    find_asf(amc, &asfs)
}

fn collect(args: &Args) -> Result<Vec<Item>, String> {
    let input = &args.input;
    let mut items = Vec::new();
    if input.is_file() {
        if !ext_is(input, "csv") {
            return Err(format!("{}: expected a folder or a labels CSV", input.display()));
        }
        let base = input.parent().unwrap_or(Path::new("."));
        let mut asfs = Vec::new();
        walk(base, &mut asfs);
        asfs.retain(|p| ext_is(p, "asf"));
        for (path, label, skel) in read_labels(input)? {
            let skeleton = if ext_is(&path, "amc") {
                skel.or_else(|| args.skeleton.clone())
                    .or_else(|| find_asf(&path, &asfs))
            } else {
                None
            };
            items.push(Item {
                source_path: canonical(&path),
                path,
                label,
                skeleton,
            });
        }
        return Ok(items);
    }
    if !input.is_dir() {
        return Err(format!("{}: no such file or folder", input.display()));
    }
    let mut files = Vec::new();
    walk(input, &mut files);
    let asfs: Vec<PathBuf> = files.iter().filter(|p| ext_is(p, "asf")).cloned().collect();
    let mut known: HashMap<String, (Option<String>, Option<PathBuf>)> = HashMap::new();
    let labels_csv = input.join("labels.csv");
    if labels_csv.is_file() {
        for (p, l, s) in read_labels(&labels_csv)? {
            known.insert(canonical(&p), (l, s));
        }
    }
    for path in files.into_iter().filter(|p| ext_is(p, "bvh") || ext_is(p, "amc")) {
        let source_path = canonical(&path);
        let (label, skel) = known.get(&source_path).cloned().unwrap_or((None, None));
        let skeleton = if ext_is(&path, "amc") {
            skel.or_else(|| args.skeleton.clone())
                .or_else(|| find_asf(&path, &asfs))
        } else {
            None
        };
        items.push(Item {
            path,
            label,
            skeleton,
            source_path,
        });
    }
    Ok(items)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copy_escaping_and_pose_arrays() {
        let mut s = String::new();
        copy_text(&mut s, Some("a\tb\\c\nd"));
        assert_eq!(s, "a\\tb\\\\c\\nd");
        let mut s = String::new();
        copy_text(&mut s, None);
        assert_eq!(s, "\\N");
        let p = Pose::from_bits(1).unwrap();
        let t = pose_array_text(&[p, Pose::EMPTY]);
        assert_eq!(t.len(), 2 + 39 * 2 + 1);
        assert!(t.starts_with("{1000"));
        assert_eq!(pose_array_text(&[]), "{}");
    }

    #[test]
    fn csv_and_table_names() {
        let r = dataset::parse_csv("file,label\n\"a,b.bvh\",x\r\nc.bvh,\"say \"\"hi\"\"\"\n\n");
        assert_eq!(
            r,
            vec![vec!["file", "label"], vec!["a,b.bvh", "x"], vec!["c.bvh", "say \"hi\""]]
        );
        assert_eq!(quote_table("clips").unwrap(), "\"clips\"");
        assert_eq!(quote_table("s.Clips").unwrap(), "\"s\".\"Clips\"");
        assert!(quote_table("a.b.c").is_err());
        assert!(quote_table("").is_err());
    }

    #[test]
    fn asf_by_stem_prefix() {
        let asfs = vec![
            PathBuf::from("/x/asf/HDM_bd.asf"),
            PathBuf::from("/x/asf/HDM_b.asf"),
            PathBuf::from("/c/01.asf"),
        ];
        assert_eq!(
            find_asf(Path::new("/x/amc/HDM_bd_kick_001_120.amc"), &asfs),
            Some(asfs[0].clone())
        );
        assert_eq!(find_asf(Path::new("/c/01_02.AMC"), &asfs), Some(asfs[2].clone()));
    }
}
