//! `pgmotion search`: the clips most similar to a query, from the shell.
//!
//! ```text
//! pgmotion search --db URL query.bvh                       # by a file (poses computed here)
//! pgmotion search --db URL --key 42 --columns name,label   # by a clip already in the table
//! pgmotion search --db URL take.amc --skeleton subject.asf --format json --top 20
//! ```
//!
//! * The query is a `.bvh` file, an `.amc` file (its ASF from `--skeleton`,
//!   else found as `pgmotion features` finds it), or `--key`: the primary
//!   key of a clip in the index's table.
//! * `motion_similar` ranks the clips (`--index`, default: the database's
//!   only vocabtree index; a table stands for its index); the first `--top`
//!   (10; 0 = all) are printed, best first (ascending score, ties by clip
//!   id). `--features SET` searches the index over that feature set
//!   (`WITH (features = ...)`), as `features =>` picks it in SQL.
//! * `--columns a,b` adds those columns (as text) of the row each clip id
//!   names, in the index's table or `--table` (joined on its primary key, or
//!   `--join-on`). Rows the user cannot see are left out.
//! * `--format table` (default, aligned), `json` (an array of objects:
//!   `rank`, `clip_id`, `score` and the columns, NULL as null) or `csv`
//!   (a header row, RFC 4180 quoting).
//! * `--range A:B` takes frames A..B of the query file (1-based, inclusive,
//!   as `pose[]` subscripts).
//! * `--locate` asks `motion_locate` instead: the best `--top` intervals of
//!   the index's clips (takes) for a short query, each with its frames
//!   (`start_frame`, `end_frame`, 1-based, inclusive) printed beside the
//!   clip id; `--min-length`/`--max-length` bound an interval's length as a
//!   multiple of the query's frames (0.75 and 1.33, as SQL's defaults).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::formats::{load_path, LoadOptions};

use crate::pg;
use crate::pg::quote_ident;

/// Output formats.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Table,
    Json,
    Csv,
}

/// Arguments of `pgmotion search`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The query clip: a .bvh or .amc file.
    #[arg(required_unless_present = "key", conflicts_with = "key")]
    pub file: Option<PathBuf>,
    /// Query by the key of a clip in the index's table instead of a file.
    #[arg(long)]
    pub key: Option<i64>,
    /// Connection string (`postgres://…` or `host=… dbname=…`).
    #[arg(long)]
    pub db: String,
    /// The vocabtree index, or a table standing for its index (default: the
    /// database's only one).
    #[arg(long)]
    pub index: Option<String>,
    /// Search the index over this feature set (`upper_body`, `F15-F26,F31`;
    /// an index built `WITH (features = ...)`): picked from --index's table,
    /// or from the database.
    #[arg(long, value_name = "SET")]
    pub features: Option<String>,
    /// The table whose columns to show (default: the index's table).
    #[arg(long)]
    pub table: Option<String>,
    /// The column of --table that holds clip ids (default: its primary key).
    #[arg(long, value_name = "COLUMN")]
    pub join_on: Option<String>,
    /// Columns of the table to show beside each result, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub columns: Vec<String>,
    /// Number of results (0 = every clip).
    #[arg(long, default_value_t = 10)]
    pub top: usize,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// ASF skeleton of an AMC query.
    #[arg(long, value_name = "ASF")]
    pub skeleton: Option<PathBuf>,
    /// Only frames A..B of the query file (1-based, inclusive).
    #[arg(long, value_name = "A:B", conflicts_with = "key")]
    pub range: Option<String>,
    /// Locate the query inside the clips (motion_locate): intervals with frames.
    #[arg(long, conflicts_with = "key")]
    pub locate: bool,
    /// With --locate: shortest interval, as a multiple of the query's frames.
    #[arg(long, default_value_t = 0.75, requires = "locate")]
    pub min_length: f64,
    /// With --locate: longest interval, as a multiple of the query's frames.
    #[arg(long, default_value_t = 1.33, requires = "locate")]
    pub max_length: f64,
}

/// One result row: rank, clip id, score, then the requested columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    pub rank: usize,
    pub clip_id: i64,
    /// The located interval's frames (1-based, inclusive), with --locate.
    pub frames: Option<(i32, i32)>,
    pub score: f64,
    pub columns: Vec<Option<String>>,
}

/// Runs `pgmotion search`.
pub fn run(args: Args) -> Result<(), String> {
    let range = args.range.as_deref().map(parse_range).transpose()?;
    let query = match &args.file {
        Some(f) => Some(query_poses(f, args.skeleton.as_deref(), range)?),
        None => None,
    };
    let mut db = pg::connect(&args.db)?;
    let (index, index_table) = find_index(&mut db, args.index.as_deref(), args.features.as_deref())?;
    let table = args.table.clone().unwrap_or(index_table);
    let join_on = match (&args.join_on, args.columns.is_empty()) {
        (_, true) => None,
        (Some(c), false) => Some(quote_ident(c)),
        (None, false) => Some(primary_key(&mut db, &table)?),
    };
    let cols: Vec<String> = args
        .columns
        .iter()
        .map(|c| format!("t.{}::text", quote_ident(c.trim())))
        .collect();
    let mut sql = String::from(if args.locate {
        "SELECT m.clip_id, m.score, m.start_frame, m.end_frame"
    } else {
        "SELECT m.clip_id, m.score"
    });
    let first_col = if args.locate { 4 } else { 2 };
    for c in &cols {
        let _ = write!(sql, ", {c}");
    }
    let function = if args.locate { "motion_locate" } else { "motion_similar" };
    if args.locate {
        // No limit means every interval: as many as the clips' frames allow.
        let k = if args.top > 0 { args.top } else { i32::MAX as usize };
        let _ = write!(
            sql,
            " FROM motion_locate($1::text::pose[], $2::text::regclass, k => {k}, min_length => {}, max_length => {}, \
             features => $3::text) WITH ORDINALITY m",
            args.min_length, args.max_length
        );
    } else {
        let _ = write!(
            sql,
            " FROM motion_similar({}, $2::text::regclass, features => $3::text) m",
            if query.is_some() {
                "$1::text::pose[]"
            } else {
                "$1::bigint"
            }
        );
    }
    if let Some(k) = &join_on {
        let _ = write!(sql, " JOIN {} t ON t.{k} = m.clip_id", quote_table(&table)?);
    }
    if args.locate {
        sql.push_str(" ORDER BY m.ordinality");
    } else {
        sql.push_str(" ORDER BY m.score, m.clip_id");
        if args.top > 0 {
            let _ = write!(sql, " LIMIT {}", args.top);
        }
    }
    let rows = match &query {
        Some(text) => db.query(&sql, &[text, &index, &args.features]),
        None => db.query(&sql, &[&args.key.unwrap_or_default(), &index, &args.features]),
    }
    .map_err(|e| pg::error(function, &e))?;
    let hits: Vec<Hit> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| Hit {
            rank: i + 1,
            clip_id: r.get(0),
            score: r.get(1),
            frames: args.locate.then(|| (r.get(2), r.get(3))),
            columns: (0..cols.len())
                .map(|c| r.get::<_, Option<String>>(c + first_col))
                .collect(),
        })
        .collect();
    let names: Vec<&str> = args.columns.iter().map(|c| c.trim()).collect();
    let out = match args.format {
        Format::Table => table_text(&names, &hits),
        Format::Json => json_text(&names, &hits)?,
        Format::Csv => csv_text(&names, &hits),
    };
    crate::features::emit(&out)?;
    if args.format == Format::Table {
        eprintln!("{} from {index}", pg::count(hits.len(), "result", "results"));
    }
    Ok(())
}

/// `A:B` (1-based, inclusive, A ≤ B).
fn parse_range(text: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--range {text:?}: expected A:B, frames 1-based and inclusive with 1 <= A <= B");
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let a: usize = a.trim().parse().map_err(|_| bad())?;
    let b: usize = b.trim().parse().map_err(|_| bad())?;
    if a == 0 || a > b {
        return Err(bad());
    }
    Ok((a, b))
}

/// The text form of the query file's poses (`{0101…,…}`), frames A..B of
/// it with a range.
fn query_poses(file: &Path, skeleton: Option<&Path>, range: Option<(usize, usize)>) -> Result<String, String> {
    let is_amc = file
        .extension()
        .map(|e| e.to_string_lossy().eq_ignore_ascii_case("amc"))
        .unwrap_or(false);
    let skel = match (skeleton, is_amc) {
        (Some(s), _) => Some(s.to_path_buf()),
        (None, true) => Some(crate::features::find_asf(file)?),
        (None, false) => None,
    };
    let clip = load_path(file, skel.as_deref(), &LoadOptions::default())
        .map_err(|e| format!("{}: {}", file.display(), pg::printable(&e.to_string())))?;
    let poses = FeatureExtractor::new().poses(&clip.motion);
    if poses.is_empty() {
        return Err(format!("{}: the clip has no frames", file.display()));
    }
    let poses = match range {
        Some((a, b)) if b > poses.len() => {
            return Err(format!(
                "{}: --range {a}:{b} is outside its frames 1..{}",
                file.display(),
                poses.len()
            ))
        }
        Some((a, b)) => &poses[a - 1..b],
        None => &poses[..],
    };
    Ok(crate::load::pose_array_text(poses))
}

/// The index to search (`schema.name` as regclass text) and its table.
fn find_index(
    db: &mut postgres::Client,
    index: Option<&str>,
    features: Option<&str>,
) -> Result<(String, String), String> {
    // As the server picks (src/am/heap.rs): of the vocabtree indexes of the
    // table named (or the index named, or the database's), the only one;
    // else the one over the feature set asked for (the whole body if none).
    let rows = db
        .query(
            "SELECT i.indexrelid::regclass::text, i.indrelid::regclass::text, \
               (SELECT feature_numbers FROM motion_feature_set(coalesce( \
                  (SELECT substr(o, 10) FROM unnest(c.reloptions) o WHERE o LIKE 'features=%'), 'whole_body'))) \
               = (SELECT feature_numbers FROM motion_feature_set(coalesce($2::text, 'whole_body'))) \
             FROM pg_index i JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am a ON a.oid = c.relam \
             WHERE a.amname = 'vocabtree' AND ($1::text IS NULL OR i.indexrelid = to_regclass($1) \
               OR i.indrelid = to_regclass($1)) ORDER BY 1",
            &[&index, &features],
        )
        .map_err(|e| pg::error("looking for vocabtree indexes", &e))?;
    let all: Vec<(String, String, bool)> = rows.iter().map(|r| (r.get(0), r.get(1), r.get(2))).collect();
    let names = |v: &[&(String, String, bool)]| v.iter().map(|r| r.0.as_str()).collect::<Vec<_>>().join(", ");
    let picked: Vec<&(String, String, bool)> = if all.len() == 1 && features.is_none() {
        all.iter().collect()
    } else {
        all.iter().filter(|r| r.2).collect()
    };
    let what = features.map_or("the whole body".to_string(), |f| format!("features {f}"));
    match (picked.len(), all.len(), index) {
        (1, _, _) => Ok((picked[0].0.clone(), picked[0].1.clone())),
        (_, 0, Some(i)) => Err(format!("no vocabtree index {i} (nor a table with one)")),
        (_, 0, None) => Err("no vocabtree index in the database (CREATE INDEX … USING vocabtree (poses))".into()),
        (0, _, _) => Err(format!(
            "no vocabtree index over {what} among {}",
            names(&all.iter().collect::<Vec<_>>())
        )),
        _ => Err(format!(
            "several vocabtree indexes over {what} ({}): choose one with --index",
            names(&picked)
        )),
    }
}

/// The single-column primary key of `table`, quoted.
fn primary_key(db: &mut postgres::Client, table: &str) -> Result<String, String> {
    let rows = db
        .query(
            "SELECT quote_ident(a.attname) FROM pg_index i \
             JOIN pg_attribute a ON a.attrelid = i.indrelid AND a.attnum = ANY(i.indkey) \
             WHERE i.indrelid = $1::text::regclass AND i.indisprimary",
            &[&quote_table(table)?],
        )
        .map_err(|e| pg::error(&format!("reading the primary key of {table}"), &e))?;
    match rows.len() {
        1 => Ok(rows[0].get(0)),
        _ => Err(format!(
            "{table} has no single-column primary key: name the clip id column with --join-on"
        )),
    }
}

/// Quotes `name` or `schema.name` unless it is already quoted (as
/// `regclass::text` prints names that need it).
fn quote_table(name: &str) -> Result<String, String> {
    if name.contains('"') {
        return Ok(name.to_string());
    }
    let parts: Vec<&str> = name.split('.').collect();
    if parts.len() > 2 || parts.iter().any(|p| p.is_empty()) {
        return Err(format!("bad table name {name:?}"));
    }
    Ok(parts.iter().map(|p| quote_ident(p)).collect::<Vec<_>>().join("."))
}

fn score_text(s: f64) -> String {
    format!("{s:.6}")
}

/// Aligned columns with a header and a rule.
pub fn table_text(names: &[&str], hits: &[Hit]) -> String {
    let located = hits.iter().any(|h| h.frames.is_some());
    let mut header = vec!["rank".to_string(), "clip_id".into()];
    if located {
        header.extend(["start_frame".to_string(), "end_frame".into()]);
    }
    header.push("score".into());
    let numeric = header.len();
    header.extend(names.iter().map(|s| s.to_string()));
    let mut cells: Vec<Vec<String>> = vec![header];
    for h in hits {
        let mut row = vec![h.rank.to_string(), h.clip_id.to_string()];
        if let Some((a, b)) = h.frames {
            row.extend([a.to_string(), b.to_string()]);
        }
        row.push(score_text(h.score));
        row.extend(
            h.columns
                .iter()
                .map(|c| pg::printable(c.as_deref().unwrap_or("")).replace('\n', " ")),
        );
        cells.push(row);
    }
    let widths: Vec<usize> = (0..cells[0].len())
        .map(|c| cells.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for (i, row) in cells.iter().enumerate() {
        let line: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(c, v)| {
                if c < numeric {
                    format!("{v:>w$}", w = widths[c])
                } else {
                    format!("{v:<w$}", w = widths[c])
                }
            })
            .collect();
        out.push_str(line.join("  ").trim_end());
        out.push('\n');
        if i == 0 {
            let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
            out.push_str(&rule.join("  "));
            out.push('\n');
        }
    }
    out
}

/// A JSON array of objects, one per result.
pub fn json_text(names: &[&str], hits: &[Hit]) -> Result<String, String> {
    let v: Vec<serde_json::Value> = hits
        .iter()
        .map(|h| {
            let mut o = serde_json::Map::new();
            o.insert("rank".into(), h.rank.into());
            o.insert("clip_id".into(), h.clip_id.into());
            if let Some((a, b)) = h.frames {
                o.insert("start_frame".into(), a.into());
                o.insert("end_frame".into(), b.into());
            }
            o.insert("score".into(), h.score.into());
            for (n, c) in names.iter().zip(&h.columns) {
                o.insert(
                    n.to_string(),
                    c.clone().map(Into::into).unwrap_or(serde_json::Value::Null),
                );
            }
            serde_json::Value::Object(o)
        })
        .collect();
    Ok(serde_json::to_string_pretty(&v).map_err(|e| e.to_string())? + "\n")
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// CSV with a header row; NULL is an empty field.
pub fn csv_text(names: &[&str], hits: &[Hit]) -> String {
    let located = hits.iter().any(|h| h.frames.is_some());
    let mut out = String::from(if located {
        "rank,clip_id,start_frame,end_frame,score"
    } else {
        "rank,clip_id,score"
    });
    for n in names {
        out.push(',');
        out.push_str(&csv_field(n));
    }
    out.push('\n');
    for h in hits {
        match h.frames {
            Some((a, b)) => {
                let _ = write!(out, "{},{},{a},{b},{}", h.rank, h.clip_id, h.score);
            }
            None => {
                let _ = write!(out, "{},{},{}", h.rank, h.clip_id, h.score);
            }
        }
        for c in &h.columns {
            out.push(',');
            out.push_str(&csv_field(c.as_deref().unwrap_or("")));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hits() -> Vec<Hit> {
        vec![
            Hit {
                rank: 1,
                clip_id: 7,
                frames: None,
                score: 0.0,
                columns: vec![Some("walk, fast".into()), None],
            },
            Hit {
                rank: 2,
                clip_id: 12,
                frames: None,
                score: 0.25,
                columns: vec![Some("say \"hi\"".into()), Some("x".into())],
            },
        ]
    }

    #[test]
    fn formats() {
        let names = ["name", "label"];
        assert_eq!(
            csv_text(&names, &hits()),
            "rank,clip_id,score,name,label\n1,7,0,\"walk, fast\",\n2,12,0.25,\"say \"\"hi\"\"\",x\n"
        );
        let j: serde_json::Value = serde_json::from_str(&json_text(&names, &hits()).unwrap()).unwrap();
        assert_eq!(j[0]["clip_id"], 7);
        assert_eq!(j[0]["label"], serde_json::Value::Null);
        assert_eq!(j[1]["name"], "say \"hi\"");
        let t = table_text(&names, &hits());
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "rank  clip_id     score  name        label");
        assert_eq!(lines[2], "   1        7  0.000000  walk, fast");
        assert_eq!(lines.len(), 4);
        assert_eq!(table_text(&[], &[]).lines().count(), 2);
    }

    #[test]
    fn located_formats_and_ranges() {
        let mut h = hits();
        h[0].frames = Some((3, 40));
        h[1].frames = Some((100, 130));
        let names = ["name", "label"];
        assert_eq!(
            csv_text(&names, &h).lines().nth(1).unwrap(),
            "1,7,3,40,0,\"walk, fast\","
        );
        let t = table_text(&names, &h);
        assert_eq!(
            t.lines().next().unwrap(),
            "rank  clip_id  start_frame  end_frame     score  name        label"
        );
        let j: serde_json::Value = serde_json::from_str(&json_text(&names, &h).unwrap()).unwrap();
        assert_eq!(
            (j[1]["start_frame"].clone(), j[1]["end_frame"].clone()),
            (100.into(), 130.into())
        );
        assert_eq!(parse_range("20:60").unwrap(), (20, 60));
        assert_eq!(parse_range(" 5 : 5 ").unwrap(), (5, 5));
        for bad in ["0:5", "6:5", "5", "a:b", "1:"] {
            assert!(parse_range(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn quoting() {
        assert_eq!(quote_table("clips").unwrap(), "\"clips\"");
        assert_eq!(quote_table("s.clips").unwrap(), "\"s\".\"clips\"");
        assert_eq!(quote_table("\"My Clips\"").unwrap(), "\"My Clips\"");
        assert!(quote_table("a.b.c").is_err());
        assert_eq!(quote_ident("a\"b"), "\"a\"\"b\"");
    }
}
