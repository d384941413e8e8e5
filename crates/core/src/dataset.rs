//! Labelled data sets: the `labels.csv` of a data folder, its
//! `poses-reference.csv`, and the three shared data folders.
//!
//! A data folder holds motion files and a `labels.csv` with a header and
//! rows `file,label[,skeleton]` (the columns are found by their header
//! names, in any order and case; a header without a `file` column is read
//! positionally as `file,label,skeleton`). Paths are relative to the
//! folder; an AMC's ASF is in the `skeleton` column. A `poses-reference.csv`
//! (rows `file,frame,pose[,…]`, `pose` the packed 39 bits of
//! [`Pose::bits`]) gives the expected poses of every frame.
//!
//! This module is the one reader of both files: the `pgmotion` commands,
//! the core's tests and the benchmarks use it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::formats::{load_path, Clip, LoadOptions, MotionError};
use crate::pose::Pose;

/// The three shared data folders (`../shared/data/NAME`), in the order the
/// reports list them.
pub const SHARED_DATASETS: [&str; 3] = ["bandai-namco-1", "hdm05-train", "cmu-iclone-subset"];

/// Splits one CSV line: commas separate fields, double quotes may enclose
/// a field (with commas in it), `""` inside quotes is one quote.
pub fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// The rows of a CSV text ([`split_csv`] per line; a trailing `\r` is
/// dropped and blank lines are skipped).
pub fn parse_csv(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|line| line.trim_end_matches('\r'))
        .filter(|line| !line.trim().is_empty())
        .map(split_csv)
        .collect()
}

/// One row of a `labels.csv`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LabelRow {
    /// 1-based line of the row in the file (blank lines counted).
    pub line: usize,
    /// The motion file as the CSV names it (relative to the folder).
    pub file: String,
    /// The label; `None` when the row has no label cell, `Some("")` when
    /// the cell is empty.
    pub label: Option<String>,
    /// The ASF of an AMC file, as the CSV names it; `None` when empty.
    pub skeleton: Option<String>,
}

impl LabelRow {
    /// The label, or `""` without one.
    pub fn label_or_empty(&self) -> &str {
        self.label.as_deref().unwrap_or("")
    }
}

/// The rows of a labels CSV's text (trimmed cells; rows without a file are
/// skipped). Errors on an empty text.
pub fn parse_labels(text: &str) -> Result<Vec<LabelRow>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(n, l)| (n + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err("empty labels CSV".into());
    };
    let header = split_csv(header);
    let col = |n: &str| header.iter().position(|h| h.trim().eq_ignore_ascii_case(n));
    let (fc, lc, sc) = match col("file") {
        Some(f) => (f, col("label"), col("skeleton")),
        None => (0, Some(1), Some(2)),
    };
    let cell = |r: &[String], c: Option<usize>| c.and_then(|i| r.get(i)).map(|s| s.trim().to_string());
    let mut out = Vec::new();
    for (line, l) in lines {
        let r = split_csv(l);
        let Some(file) = cell(&r, Some(fc)).filter(|s| !s.is_empty()) else {
            continue;
        };
        out.push(LabelRow {
            line,
            file,
            label: cell(&r, lc),
            skeleton: cell(&r, sc).filter(|s| !s.is_empty()),
        });
    }
    Ok(out)
}

/// [`parse_labels`] of a file (lossy UTF-8); errors name the file.
pub fn read_labels(path: &Path) -> Result<Vec<LabelRow>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_labels(&String::from_utf8_lossy(&bytes)).map_err(|e| format!("{}: {e}", path.display()))
}

/// A path of a labels CSV resolved against the CSV's folder (absolute
/// paths stay as they are).
pub fn resolve(base: &Path, p: &str) -> PathBuf {
    let q = Path::new(p);
    if q.is_absolute() {
        q.to_path_buf()
    } else {
        base.join(q)
    }
}

/// Parses a poses CSV (`file,frame,pose,…` with a header) into each file's
/// poses in frame order (rows may come in any order; blank lines are
/// skipped). Errors name the line.
pub fn parse_poses_csv(text: &str) -> Result<HashMap<String, Vec<Pose>>, String> {
    let mut by_file: HashMap<String, Vec<(u64, Pose)>> = HashMap::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let line = line.trim_end_matches('\r');
        if line.is_empty() {
            continue;
        }
        let f = split_csv(line);
        let bad = || format!("line {}: expected file,frame,pose", n + 1);
        if f.len() < 3 {
            return Err(bad());
        }
        let frame: u64 = f[1].trim().parse().map_err(|_| bad())?;
        let bits: u64 = f[2].trim().parse().map_err(|_| bad())?;
        let pose = Pose::from_bits(bits).map_err(|e| format!("line {}: {e}", n + 1))?;
        by_file.entry(f[0].clone()).or_default().push((frame, pose));
    }
    Ok(by_file
        .into_iter()
        .map(|(k, mut v)| {
            v.sort_by_key(|x| x.0);
            (k, v.into_iter().map(|x| x.1).collect())
        })
        .collect())
}

/// [`parse_poses_csv`] of a file; errors name the file.
pub fn read_poses_csv(path: &Path) -> Result<HashMap<String, Vec<Pose>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    parse_poses_csv(&text).map_err(|e| format!("{}:{e}", path.display()))
}

/// A data folder with a `labels.csv`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dataset {
    /// The folder's name (`bandai-namco-1`, …).
    pub name: String,
    /// The folder.
    pub dir: PathBuf,
}

impl Dataset {
    /// The data folder `dir`, when it has a `labels.csv`.
    pub fn open(dir: &Path) -> Option<Dataset> {
        dir.join("labels.csv").is_file().then(|| Dataset {
            name: dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            dir: dir.to_path_buf(),
        })
    }

    /// The rows of its `labels.csv`.
    pub fn labels(&self) -> Result<Vec<LabelRow>, String> {
        read_labels(&self.dir.join("labels.csv"))
    }

    /// Where a row's motion file is.
    pub fn clip_path(&self, row: &LabelRow) -> PathBuf {
        resolve(&self.dir, &row.file)
    }

    /// Where a row's ASF is, if it names one.
    pub fn skeleton_path(&self, row: &LabelRow) -> Option<PathBuf> {
        row.skeleton.as_deref().map(|s| resolve(&self.dir, s))
    }

    /// Loads a row's clip (an AMC with the row's ASF) with the default
    /// [`LoadOptions`].
    pub fn load_clip(&self, row: &LabelRow) -> Result<Clip, MotionError> {
        load_path(
            &self.clip_path(row),
            self.skeleton_path(row).as_deref(),
            &LoadOptions::default(),
        )
    }

    /// Its `poses-reference.csv`, by file as `labels.csv` names it; `None`
    /// when the folder has none.
    pub fn reference_poses(&self) -> Option<Result<HashMap<String, Vec<Pose>>, String>> {
        let path = self.dir.join("poses-reference.csv");
        path.is_file().then(|| read_poses_csv(&path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields() {
        assert_eq!(split_csv("a,b,c"), vec!["a", "b", "c"]);
        assert_eq!(split_csv("\"a,1\",b"), vec!["a,1", "b"]);
        assert_eq!(split_csv("\"say \"\"hi\"\"\",x"), vec!["say \"hi\"", "x"]);
        assert_eq!(split_csv("a,"), vec!["a", ""]);
        assert_eq!(parse_csv("h\r\n\r\n a,b\n"), vec![vec!["h"], vec![" a", "b"]]);
    }

    #[test]
    fn labels_by_header_name_or_position() {
        let rows = parse_labels("Skeleton,FILE,label\r\nasf/a.asf, amc/a.amc ,walk\n\n,c.bvh,run\nb.bvh,,\n").unwrap();
        assert_eq!(
            rows,
            vec![
                LabelRow {
                    line: 2,
                    file: "amc/a.amc".into(),
                    label: Some("walk".into()),
                    skeleton: Some("asf/a.asf".into()),
                },
                // Line 5 has no file (column 2 is empty): skipped.
                LabelRow {
                    line: 4,
                    file: "c.bvh".into(),
                    label: Some("run".into()),
                    skeleton: None,
                },
            ]
        );
        let rows = parse_labels("f,l\nx.bvh,hop\ny.bvh\n").unwrap();
        assert_eq!(rows[0].label.as_deref(), Some("hop"));
        assert_eq!(
            (rows[1].file.as_str(), rows[1].label.as_deref(), rows[1].line),
            ("y.bvh", None, 3)
        );
        assert!(parse_labels("\n\n").is_err());
    }

    #[test]
    fn poses_csv_in_frame_order() {
        let t = "file,frame,pose\na.bvh,2,3\na.bvh,1,1\nb.bvh,1,0\n";
        let m = parse_poses_csv(t).unwrap();
        assert_eq!(m["a.bvh"].iter().map(|p| p.bits()).collect::<Vec<_>>(), vec![1, 3]);
        assert_eq!(m["b.bvh"].len(), 1);
        assert_eq!(
            parse_poses_csv("h\na.bvh,x,1\n").unwrap_err(),
            "line 2: expected file,frame,pose"
        );
        assert!(parse_poses_csv(&format!("h\na.bvh,1,{}\n", 1u64 << 39)).is_err());
    }

    #[test]
    fn resolves_relative_paths_only() {
        assert_eq!(resolve(Path::new("/d"), "bvh/a.bvh"), PathBuf::from("/d/bvh/a.bvh"));
        assert_eq!(resolve(Path::new("/d"), "/x/a.bvh"), PathBuf::from("/x/a.bvh"));
    }

    #[test]
    fn dataset_folder() {
        let dir = std::env::temp_dir().join(format!("pgmotion-dataset-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(Dataset::open(&dir), None);
        std::fs::write(
            dir.join("labels.csv"),
            "file,label,skeleton\namc/x.amc,kick,asf/x.asf\n",
        )
        .unwrap();
        let d = Dataset::open(&dir).unwrap();
        assert_eq!(d.name, dir.file_name().unwrap().to_string_lossy());
        let rows = d.labels().unwrap();
        assert_eq!(d.clip_path(&rows[0]), dir.join("amc/x.amc"));
        assert_eq!(d.skeleton_path(&rows[0]), Some(dir.join("asf/x.asf")));
        assert!(d.reference_poses().is_none());
        let e = d.load_clip(&rows[0]).unwrap_err();
        assert_eq!(e.kind, crate::formats::ErrorKind::Io, "{e}");
        std::fs::write(dir.join("poses-reference.csv"), "file,frame,pose\namc/x.amc,1,5\n").unwrap();
        let r = d.reference_poses().unwrap().unwrap();
        assert_eq!(r["amc/x.amc"][0].bits(), 5);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
