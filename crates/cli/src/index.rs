//! `pgmotion index`: `CREATE INDEX … USING vocabtree` with a progress
//! counter.
//!
//! ```text
//! pgmotion index --db URL --table clips                     # index clips_motion on clips (poses)
//! pgmotion index --db URL --table clips --with max_children=10,leaf_size=40
//! ```
//!
//! The build runs on one connection; a second one polls
//! `pg_stat_progress_create_index` for that backend five times a second and
//! shows what it reports today: the phase (`building index: sampling`,
//! `clustering`, `populating`), the heap blocks scanned while sampling, the
//! build frames that have reached their leaf while clustering and the
//! entries written while populating (`tuples_done` of `tuples_total`), and
//! the time spent in the phase. On a terminal it is one updating line;
//! otherwise one line per phase, so logs stay short.

use std::io::IsTerminal as _;
use std::time::{Duration, Instant};

use crate::pg;
use crate::pg::quote_ident;

/// Arguments of `pgmotion index`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Connection string (`postgres://…` or `host=… dbname=…`).
    #[arg(long)]
    pub db: String,
    /// The table to index (optionally schema-qualified).
    #[arg(long, default_value = "clips")]
    pub table: String,
    /// Its pose[] column.
    #[arg(long, default_value = "poses")]
    pub column: String,
    /// Name of the index (default: TABLE_motion).
    #[arg(long)]
    pub name: Option<String>,
    /// Index options, as `key=value` pairs, comma-separated (see the README).
    #[arg(long, value_delimiter = ',')]
    pub with: Vec<String>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// The CREATE INDEX statement of these arguments.
pub fn statement(args: &Args) -> Result<String, String> {
    let parts: Vec<&str> = args.table.split('.').collect();
    if parts.len() > 2 || parts.iter().any(|p| p.is_empty()) {
        return Err(format!("bad table name {:?}", args.table));
    }
    let table = parts.iter().map(|p| quote_ident(p)).collect::<Vec<_>>().join(".");
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| format!("{}_motion", parts.last().copied().unwrap_or("clips")));
    let mut sql = format!(
        "CREATE INDEX {} ON {table} USING vocabtree ({})",
        quote_ident(&name),
        quote_ident(&args.column)
    );
    if !args.with.is_empty() {
        let mut opts = Vec::new();
        for kv in &args.with {
            let Some((k, v)) = kv.split_once('=') else {
                return Err(format!("--with {kv:?}: expected key=value"));
            };
            let (k, v) = (k.trim(), v.trim());
            if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(format!("--with {kv:?}: bad option name"));
            }
            opts.push(format!("{k} = '{}'", v.replace('\'', "''")));
        }
        sql.push_str(&format!(" WITH ({})", opts.join(", ")));
    }
    Ok(sql)
}

/// One reading of pg_stat_progress_create_index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reading {
    pub phase: String,
    pub blocks: (i64, i64),
    pub tuples: (i64, i64),
}

/// `building index: clustering, 1,704 of 21,000 frames, 12 s` / `…
/// sampling, 40 of 88 blocks` / `… populating, 1,200 of 1,500 entries`.
pub fn describe(r: &Reading, in_phase: Duration) -> String {
    let mut s = r.phase.clone();
    if r.tuples.1 > 0 {
        // While clustering the server counts build frames placed in the tree.
        let what = if r.phase.contains("clustering") {
            "frames"
        } else {
            "entries"
        };
        s.push_str(&format!(", {} of {} {what}", group(r.tuples.0), group(r.tuples.1)));
    } else if r.blocks.1 > 0 && r.phase.contains("sampling") {
        s.push_str(&format!(", {} of {} blocks", group(r.blocks.0), group(r.blocks.1)));
    }
    s.push_str(&format!(", {} s", in_phase.as_secs()));
    s
}

/// 1234567 → "1,234,567".
fn group(n: i64) -> String {
    let digits = n.unsigned_abs().to_string();
    let mut out = String::new();
    for (i, ch) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    if n < 0 {
        format!("-{out}")
    } else {
        out
    }
}

/// Runs `pgmotion index`.
pub fn run(args: Args) -> Result<(), String> {
    let sql = statement(&args)?;
    let mut build = pg::connect(&args.db)?;
    let mut watch = pg::connect(&args.db)?;
    let pid: i32 = build
        .query_one("SELECT pg_backend_pid()", &[])
        .map_err(|e| pg::error("pg_backend_pid", &e))?
        .get(0);
    let start = Instant::now();
    let stmt = sql.clone();
    let worker = std::thread::spawn(move || build.batch_execute(&stmt).map_err(|e| pg::error(&stmt, &e)));
    let tty = std::io::stderr().is_terminal();
    let (mut last_phase, mut phase_start) = (String::new(), Instant::now());
    while !worker.is_finished() {
        std::thread::sleep(Duration::from_millis(200));
        if args.quiet {
            continue;
        }
        let row = watch
            .query_opt(
                "SELECT phase, blocks_done, blocks_total, tuples_done, tuples_total \
                 FROM pg_stat_progress_create_index WHERE pid = $1",
                &[&pid],
            )
            .ok()
            .flatten();
        let Some(row) = row else { continue };
        let r = Reading {
            phase: row.get(0),
            blocks: (row.get(1), row.get(2)),
            tuples: (row.get(3), row.get(4)),
        };
        if r.phase != last_phase {
            if tty && !last_phase.is_empty() {
                eprintln!();
            }
            last_phase = r.phase.clone();
            phase_start = Instant::now();
            if !tty {
                eprintln!("  {}", describe(&r, Duration::ZERO));
            }
        }
        if tty {
            eprint!("\r\x1b[2K  {}", describe(&r, phase_start.elapsed()));
        }
    }
    if tty && !last_phase.is_empty() {
        eprintln!();
    }
    worker
        .join()
        .map_err(|_| "the CREATE INDEX thread panicked".to_string())??;
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| format!("{}_motion", args.table.rsplit('.').next().unwrap_or("clips")));
    let size: String = watch
        .query_one(
            "SELECT pg_size_pretty(pg_relation_size($1::text::regclass))",
            &[&quote_ident(&name)],
        )
        .map(|r| r.get(0))
        .unwrap_or_else(|_| "?".into());
    eprintln!("built index {name} in {:.1} s ({size})", start.elapsed().as_secs_f64());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(with: &[&str]) -> Args {
        Args {
            db: String::new(),
            table: "s.clips".into(),
            column: "poses".into(),
            name: None,
            with: with.iter().map(|s| s.to_string()).collect(),
            quiet: true,
        }
    }

    #[test]
    fn statements() {
        assert_eq!(
            statement(&args(&[])).unwrap(),
            "CREATE INDEX \"clips_motion\" ON \"s\".\"clips\" USING vocabtree (\"poses\")"
        );
        assert_eq!(
            statement(&args(&["leaf_size=40", " max_children = 10"])).unwrap(),
            "CREATE INDEX \"clips_motion\" ON \"s\".\"clips\" USING vocabtree (\"poses\") \
             WITH (leaf_size = '40', max_children = '10')"
        );
        assert!(statement(&args(&["leaf_size"])).is_err());
        assert!(statement(&args(&["a;b=1"])).is_err());
    }

    #[test]
    fn readings() {
        let r = Reading {
            phase: "building index: populating".into(),
            blocks: (0, 0),
            tuples: (1200, 1500),
        };
        assert_eq!(
            describe(&r, Duration::from_secs(3)),
            "building index: populating, 1,200 of 1,500 entries, 3 s"
        );
        let r = Reading {
            phase: "building index: clustering".into(),
            blocks: (88, 88),
            tuples: (0, 0),
        };
        assert_eq!(
            describe(&r, Duration::from_secs(12)),
            "building index: clustering, 12 s"
        );
        let r = Reading {
            phase: "building index: clustering".into(),
            blocks: (88, 88),
            tuples: (1704, 21000),
        };
        assert_eq!(
            describe(&r, Duration::from_secs(2)),
            "building index: clustering, 1,704 of 21,000 frames, 2 s"
        );
        assert_eq!(group(1234567), "1,234,567");
        assert_eq!(group(999), "999");
    }
}
