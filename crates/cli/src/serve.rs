//! `pgmotion serve`: a local web page to search by example and watch the
//! results move.
//!
//! ```text
//! pgmotion serve --db URL [--table clips] [--port 8080] [--columns take,actor] [--bind 127.0.0.1]
//! ```
//!
//! * **Front end**: `crates/cli/web/` (plain ES module, no dependencies),
//!   embedded in the binary with `include_str!`; nothing is fetched at run
//!   time. The page lists and filters the table's clips (name, label and
//!   the metadata columns named by `--columns`), takes a clip or a dropped
//!   BVH / ASF+AMC file as the query (optionally trimmed to a frame range),
//!   and plays the query and its top results side by side as 3D stick
//!   figures (orbit, play, pause, scrub, speed), with each clip's 39
//!   features as a strip over time. The query's state lives in the URL's
//!   fragment, so a link reproduces it; results export as CSV or JSON.
//! * **Joint positions** come from the core (`pgmotion_core::formats`, the
//!   loaders `pgmotion load` uses), so every rig the loader maps plays: a
//!   library clip is read from its `source_path` (or from a `bvh` text
//!   column when the table has one), turned so that its first frame faces
//!   +Z, centred on its first root position and put on the ground (y = 0).
//!   The feature strip of a library clip is the table's `poses` (what the
//!   index searched); of an upload, the core's poses of the file.
//! * **Search** goes through `motion_similar(key, index)` for an untrimmed
//!   library clip, `motion_similar((SELECT poses[a:b] …), index)` for a
//!   trimmed one and `motion_similar($1::pose[], index)` for an upload;
//!   results keep the function's order (`WITH ORDINALITY`). With "inside
//!   takes" ticked, `motion_locate` instead: each result is an interval of
//!   a take, highlighted on that take's feature strip (its timeline) and
//!   played (the take's other frames dimmed and skipped).
//! * **Security**: binds to 127.0.0.1 unless `--bind` says otherwise; while
//!   bound to loopback only requests whose `Host` is a loopback name are
//!   answered (no DNS rebinding), and uploads must come from the page's own
//!   origin. Uploads are limited to `--max-upload-mb` and parsed with the
//!   same checked parsers as `pgmotion load`; a bad file is a 400 with the
//!   parser's message (line and column). Identifiers (table, index, columns)
//!   are resolved through the catalogue at start and quoted; every value
//!   goes to SQL as a parameter.
//!
//! HTTP API (JSON unless said): `GET /api/info`; `GET /api/clips?name=&label=&m.<column>=&limit=&offset=`;
//! `GET /api/motion?clip=ID|upload=ID`; `GET /api/search?clip=ID|upload=ID&from=&to=&top=[&locate=1][&format=csv|json]`
//! (`from`, `to`: first and last frame, 1-based and inclusive like `pose[]` subscripts; `locate=1`:
//! `motion_locate`'s best `top` intervals of the takes, each result with its `from` and `to`);
//! `GET /api/excerpt?clip=ID|upload=ID[&from=&to=]` (frames `from..=to` of a library clip's or a
//! dropped file's BVH as a BVH file, `motion_bvh_excerpt`'s cut); `POST /api/upload?name=FILE[&asf=N]` with the file's bytes as the body
//! (for ASF+AMC, the ASF's `N` bytes then the AMC's).

use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use pgmotion_core::canonical::{Joint, JOINT_COUNT};
use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::formats::{load_asf_amc_with_rig, load_bvh_with_rig, Clip, LoadOptions};
use pgmotion_core::pose::{Pose, FEATURE_NAMES};
use postgres::types::ToSql;
use serde_json::{json, Value};

/// Arguments of `pgmotion serve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Connection string (`postgres://…` or `host=… dbname=…`).
    #[arg(long)]
    pub db: String,
    /// The table of clips (as `pgmotion load` creates it).
    #[arg(long, default_value = "clips")]
    pub table: String,
    /// The vocabtree index to search (default: the table's only one).
    #[arg(long)]
    pub index: Option<String>,
    /// Port to listen on (0: any free port, printed at start).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to bind (loopback unless told otherwise).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Comma-separated metadata columns of the table to show and filter by.
    #[arg(long, value_delimiter = ',')]
    pub columns: Vec<String>,
    /// Largest accepted upload, in MiB.
    #[arg(long, default_value_t = 32)]
    pub max_upload_mb: usize,
}

const INDEX_HTML: &str = include_str!("../web/index.html");
const APP_JS: &str = include_str!("../web/app.js");
const VIEW_JS: &str = include_str!("../web/view.js");
const STYLE_CSS: &str = include_str!("../web/style.css");

/// Uploads kept in memory (the oldest is dropped first).
const MAX_UPLOADS: usize = 32;
/// Results a search may ask for.
const MAX_TOP: i64 = 50;
/// Rows a library page may ask for.
const MAX_PAGE: i64 = 500;
/// Connections served at once (more get a 503).
const MAX_CONNECTIONS: usize = 64;
/// Idle database connections kept.
const MAX_IDLE: usize = 8;

/// Runs `pgmotion serve`.
pub fn run(args: Args) -> Result<(), String> {
    let mut db = postgres::Client::connect(&args.db, postgres::NoTls).map_err(|e| db_err("connecting", e))?;
    let schema = Schema::resolve(&mut db, &args)?;
    let count: i64 = db
        .query_one(&format!("SELECT count(*) FROM {}", schema.table), &[])
        .map_err(|e| db_err("counting clips", e))?
        .get(0);
    drop(db);
    let listener = TcpListener::bind(SocketAddr::new(args.bind, args.port))
        .map_err(|e| format!("cannot listen on {}:{}: {e}", args.bind, args.port))?;
    let addr = listener.local_addr().map_err(|e| e.to_string())?;
    let app = Arc::new(App {
        url: args.db.clone(),
        schema,
        loopback: args.bind.is_loopback(),
        max_upload: args.max_upload_mb.saturating_mul(1 << 20),
        uploads: Mutex::new(Uploads::default()),
        idle: Mutex::new(Vec::new()),
        active: AtomicUsize::new(0),
    });
    let host = match addr.ip() {
        IpAddr::V6(ip) => format!("[{ip}]"),
        ip => ip.to_string(),
    };
    println!(
        "pgmotion serve: {count} clips in {} (index {})",
        app.schema.table, app.schema.index
    );
    println!("open http://{host}:{}/", addr.port());
    std::io::stdout().flush().ok();
    // A thread per connection, at most MAX_CONNECTIONS at once; database
    // connections are pooled (App::with_db).
    for stream in listener.incoming().flatten() {
        if app.active.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            app.active.fetch_sub(1, Ordering::SeqCst);
            let mut stream = stream;
            write_response(
                &mut stream,
                &Response::error(&HttpError::status(503, "too many connections")),
            )
            .ok();
            continue;
        }
        let app = Arc::clone(&app);
        std::thread::spawn(move || {
            // A panic ends this connection only.
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| app.serve_connection(stream))).ok();
            app.active.fetch_sub(1, Ordering::SeqCst);
        });
    }
    Ok(())
}

fn db_err(what: &str, e: postgres::Error) -> String {
    match e.as_db_error() {
        Some(d) => format!("{what}: {}", d.message()),
        None => format!("{what}: {e}"),
    }
}

fn quote_ident(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

// ---------------------------------------------------------------------------
// The table, as found in the catalogue

/// The resolved, quoted identifiers every query is built from.
#[derive(Debug, Clone)]
struct Schema {
    /// The table (`regclass` text form, quoted as needed).
    table: String,
    /// The vocabtree index.
    index: String,
    /// The primary key column.
    key: String,
    /// The indexed `pose[]` column.
    poses: String,
    name: Option<String>,
    label: Option<String>,
    source_path: Option<String>,
    bvh: Option<String>,
    frame_rate: Option<String>,
    /// (column name as the user gave it, quoted identifier).
    meta: Vec<(String, String)>,
}

impl Schema {
    fn resolve(db: &mut postgres::Client, args: &Args) -> Result<Schema, String> {
        let row = db
            .query_opt(
                "SELECT c.oid::regclass::text, c.oid::bigint FROM pg_class c WHERE c.oid = to_regclass($1)",
                &[&args.table],
            )
            .map_err(|e| db_err("looking up the table", e))?
            .ok_or_else(|| format!("no table {} (load clips with `pgmotion load --table …`)", args.table))?;
        let table: String = row.get(0);
        let oid: i64 = row.get(1);
        let cols: Vec<(String, String)> = db
            .query(
                "SELECT attname::text, format_type(atttypid, atttypmod) FROM pg_attribute \
                 WHERE attrelid = $1::bigint::oid AND attnum > 0 AND NOT attisdropped ORDER BY attnum",
                &[&oid],
            )
            .map_err(|e| db_err("reading the table's columns", e))?
            .iter()
            .map(|r| (r.get(0), r.get(1)))
            .collect();
        let has = |n: &str| cols.iter().any(|(c, _)| c == n).then(|| quote_ident(n));
        let key: String = db
            .query(
                "SELECT a.attname::text FROM pg_index i JOIN pg_attribute a \
                 ON a.attrelid = i.indrelid AND a.attnum = i.indkey[0] \
                 WHERE i.indrelid = $1::bigint::oid AND i.indisprimary AND i.indnatts = 1",
                &[&oid],
            )
            .map_err(|e| db_err("reading the primary key", e))?
            .first()
            .map(|r| r.get(0))
            .ok_or_else(|| format!("{table} has no single-column primary key"))?;
        let indexes = db
            .query(
                "SELECT i.indexrelid::regclass::text, a.attname::text FROM pg_index i \
                 JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am m ON m.oid = c.relam \
                 JOIN pg_attribute a ON a.attrelid = i.indrelid AND a.attnum = i.indkey[0] \
                 WHERE i.indrelid = $1::bigint::oid AND m.amname = 'vocabtree' \
                 AND ($2::text IS NULL OR i.indexrelid = to_regclass($2)) ORDER BY 1",
                &[&oid, &args.index],
            )
            .map_err(|e| db_err("looking for the vocabtree index", e))?;
        let (index, poses): (String, String) = match indexes.len() {
            0 => {
                return Err(match &args.index {
                    Some(i) => format!("{i} is not a vocabtree index on {table}"),
                    None => {
                        format!("no vocabtree index on {table} (CREATE INDEX … ON {table} USING vocabtree (poses))")
                    }
                })
            }
            1 => (indexes[0].get(0), indexes[0].get(1)),
            _ => {
                let names: Vec<String> = indexes.iter().map(|r| r.get(0)).collect();
                return Err(format!(
                    "several vocabtree indexes on {table} ({}): choose one with --index",
                    names.join(", ")
                ));
            }
        };
        let mut meta = Vec::new();
        for c in &args.columns {
            let c = c.trim();
            if c.is_empty() {
                continue;
            }
            match has(c) {
                Some(q) => meta.push((c.to_string(), q)),
                None => {
                    let names: Vec<&str> = cols.iter().map(|(c, _)| c.as_str()).collect();
                    return Err(format!("{table} has no column {c:?} (columns: {})", names.join(", ")));
                }
            }
        }
        let text_col = |n: &str| {
            cols.iter()
                .any(|(c, t)| c == n && (t == "text" || t.starts_with("character varying")))
                .then(|| quote_ident(n))
        };
        Ok(Schema {
            table,
            index,
            key: quote_ident(&key),
            poses: quote_ident(&poses),
            name: has("name"),
            label: has("label"),
            source_path: text_col("source_path"),
            bvh: text_col("bvh"),
            frame_rate: has("frame_rate"),
            meta,
        })
    }

    /// The select list of one clip row: id, name, label, frames, frame
    /// rate, then the metadata columns as text.
    fn clip_columns(&self, alias: &str) -> String {
        let col = |c: &Option<String>, cast: &str| match c {
            Some(c) => format!("{alias}.{c}::{cast}"),
            None => format!("NULL::{cast}"),
        };
        let mut s = format!(
            "{alias}.{}::bigint, {}, {}, cardinality({alias}.{})::bigint, {}",
            self.key,
            col(&self.name, "text"),
            col(&self.label, "text"),
            self.poses,
            col(&self.frame_rate, "float8"),
        );
        for (_, q) in &self.meta {
            s.push_str(&format!(", {alias}.{q}::text"));
        }
        s
    }

    /// A clip row (as [`Schema::clip_columns`] selects it, from `at`) as JSON.
    fn clip_json(&self, r: &postgres::Row, at: usize) -> Value {
        let id: Option<i64> = r.get(at);
        let name: Option<String> = r.get(at + 1);
        let label: Option<String> = r.get(at + 2);
        let frames: Option<i64> = r.get(at + 3);
        let rate: Option<f64> = r.get(at + 4);
        let mut meta = serde_json::Map::new();
        for (i, (n, _)) in self.meta.iter().enumerate() {
            let v: Option<String> = r.get(at + 5 + i);
            meta.insert(n.clone(), json!(v));
        }
        json!({"id": id, "name": name, "label": label, "frames": frames, "frame_rate": rate, "meta": meta})
    }
}

// ---------------------------------------------------------------------------
// Motion for the page

/// One clip's motion as the page draws it.
struct Motion {
    name: String,
    frame_rate: f64,
    /// frames × 22 × 3, turned, centred and grounded.
    positions: Vec<f32>,
    poses: Vec<u64>,
    info: Value,
    /// The file's bytes, for an uploaded BVH (what its excerpt is cut from).
    bvh: Option<Vec<u8>>,
}

impl Motion {
    fn from_clip(name: String, clip: &Clip, poses: Vec<u64>) -> Motion {
        let m = &clip.motion;
        // Facing of frame 0: forward = left × up, left = lhip − rhip; turn it to +Z.
        let (lh, rh) = (m.at(0, Joint::LHip), m.at(0, Joint::RHip));
        let theta = (-(lh[2] - rh[2])).atan2(lh[0] - rh[0]);
        let (s, c) = theta.sin_cos();
        let root = m.at(0, Joint::Root);
        let ground = m
            .frames
            .iter()
            .flat_map(|f| f.iter().map(|p| p[1]))
            .fold(f64::INFINITY, f64::min);
        let mut positions = Vec::with_capacity(m.len() * JOINT_COUNT * 3);
        for f in &m.frames {
            for p in f {
                let (x, z) = (p[0] - root[0], p[2] - root[2]);
                positions.push(round2(x * c - z * s));
                positions.push(round2(p[1] - ground));
                positions.push(round2(x * s + z * c));
            }
        }
        Motion {
            name,
            frame_rate: m.frame_rate,
            positions,
            poses,
            bvh: None,
            info: json!({
                "format": clip.info.format,
                "mapping": clip.info.mapping,
                "joints_found": clip.info.joints_found.len(),
                "up_axis": clip.info.up_axis.to_string(),
                "units": clip.info.units,
                "notes": clip.info.notes,
            }),
        }
    }

    fn frames(&self) -> usize {
        self.poses.len().max(self.positions.len() / (JOINT_COUNT * 3))
    }

    fn to_json(&self, extra: Value) -> Value {
        let mut v = json!({
            "name": self.name,
            "frame_rate": self.frame_rate,
            "frames": self.positions.len() / (JOINT_COUNT * 3),
            "positions": self.positions,
            "poses": self.poses,
            "info": self.info,
        });
        if let (Value::Object(o), Value::Object(e)) = (&mut v, extra) {
            o.extend(e);
        }
        v
    }
}

fn round2(x: f64) -> f32 {
    ((x * 100.0).round() / 100.0) as f32
}

/// Parses an uploaded file: a BVH, or an ASF's `asf_len` bytes followed by
/// an AMC.
fn parse_upload(name: &str, body: &[u8], asf_len: Option<usize>) -> Result<Clip, String> {
    let opts = LoadOptions {
        file_name: Some(name.to_string()),
        ..LoadOptions::default()
    };
    let lower = name.to_ascii_lowercase();
    let clip = match asf_len {
        Some(n) => {
            if n > body.len() {
                return Err(format!(
                    "the ASF length {n} is larger than the upload ({} bytes)",
                    body.len()
                ));
            }
            if !lower.ends_with(".amc") {
                return Err(format!("{name}: with an ASF skeleton the motion must be an .amc file"));
            }
            let (asf, amc) = body.split_at(n);
            load_asf_amc_with_rig(asf, amc, &opts).map(|(c, _)| c)
        }
        None if lower.ends_with(".amc") => {
            return Err(format!(
                "{name}: an AMC file needs its ASF skeleton: drop both files together"
            ))
        }
        None if lower.ends_with(".asf") => {
            return Err(format!(
                "{name}: an ASF is a skeleton only: drop it together with an .amc motion"
            ))
        }
        None => load_bvh_with_rig(body, &opts).map(|(c, _)| c),
    };
    clip.map_err(|e| {
        let msg = e.to_string();
        if msg.contains(name) {
            msg
        } else {
            format!("{name}: {msg}")
        }
    })
}

#[derive(Default)]
struct Uploads {
    next: u64,
    kept: BTreeMap<u64, Arc<Motion>>,
}

// ---------------------------------------------------------------------------
// HTTP

struct Request {
    method: String,
    path: String,
    query: HashMap<String, String>,
    headers: HashMap<String, String>,
    body: Vec<u8>,
}

impl Request {
    fn param(&self, k: &str) -> Option<&str> {
        self.query.get(k).map(|s| s.as_str()).filter(|s| !s.is_empty())
    }
    fn int(&self, k: &str) -> Result<Option<i64>, HttpError> {
        match self.param(k) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<i64>()
                .map(Some)
                .map_err(|_| HttpError::bad(format!("{k} must be an integer, not {v:?}"))),
        }
    }
}

struct HttpError {
    status: u16,
    message: String,
}

impl HttpError {
    fn bad(m: impl Into<String>) -> HttpError {
        HttpError {
            status: 400,
            message: m.into(),
        }
    }
    fn status(status: u16, m: impl Into<String>) -> HttpError {
        HttpError {
            status,
            message: m.into(),
        }
    }
}

struct Response {
    status: u16,
    content_type: &'static str,
    body: Vec<u8>,
    download: Option<String>,
}

impl Response {
    fn json(v: &Value) -> Response {
        Response {
            status: 200,
            content_type: "application/json",
            body: serde_json::to_vec(v).unwrap_or_default(),
            download: None,
        }
    }
    fn text(content_type: &'static str, s: &str) -> Response {
        Response {
            status: 200,
            content_type,
            body: s.as_bytes().to_vec(),
            download: None,
        }
    }
    fn error(e: &HttpError) -> Response {
        Response {
            status: e.status,
            content_type: "application/json",
            body: serde_json::to_vec(&json!({ "error": e.message })).unwrap_or_default(),
            download: None,
        }
    }
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        411 => "Length Required",
        413 => "Payload Too Large",
        431 => "Request Header Fields Too Large",
        500 => "Internal Server Error",
        503 => "Service Unavailable",
        _ => "Error",
    }
}

const MAX_HEAD: usize = 16 * 1024;

/// Reads one request; the body only when its declared length is at most `max_body`.
fn read_request(stream: &mut impl Read, max_body: usize) -> Result<Request, HttpError> {
    let mut r = BufReader::new(stream);
    let mut head = Vec::new();
    loop {
        let mut line = Vec::new();
        let n = (&mut r)
            .take((MAX_HEAD + 2 - head.len()) as u64)
            .read_until(b'\n', &mut line)
            .map_err(|e| HttpError::bad(format!("reading the request: {e}")))?;
        if n == 0 {
            return Err(HttpError::bad("connection closed in the request head"));
        }
        if !line.ends_with(b"\n") {
            return Err(HttpError::status(431, "request head too large"));
        }
        if line == b"\r\n" || line == b"\n" {
            break;
        }
        head.extend_from_slice(&line);
    }
    let head = String::from_utf8(head).map_err(|_| HttpError::bad("request head is not UTF-8"))?;
    let mut lines = head.lines();
    let first = lines.next().unwrap_or("");
    let mut parts = first.split(' ');
    let method = parts.next().unwrap_or("").to_string();
    let target = parts.next().unwrap_or("");
    if method.is_empty() || !target.starts_with('/') {
        return Err(HttpError::bad("bad request line"));
    }
    let mut headers = HashMap::new();
    for l in lines {
        if let Some((k, v)) = l.split_once(':') {
            headers.insert(k.trim().to_ascii_lowercase(), v.trim().to_string());
        }
    }
    let (path, qs) = target.split_once('?').unwrap_or((target, ""));
    let query = parse_query(qs);
    if headers.contains_key("transfer-encoding") {
        return Err(HttpError::status(
            411,
            "chunked uploads are not accepted: send a Content-Length",
        ));
    }
    let len = match headers.get("content-length") {
        None => 0,
        Some(v) => v
            .parse::<usize>()
            .map_err(|_| HttpError::bad(format!("bad Content-Length {v:?}")))?,
    };
    if len > max_body {
        return Err(HttpError::status(
            413,
            format!(
                "the upload is {} bytes, over the limit of {} MiB (pgmotion serve --max-upload-mb)",
                len,
                max_body >> 20
            ),
        ));
    }
    let mut body = vec![0; len];
    r.read_exact(&mut body)
        .map_err(|e| HttpError::bad(format!("reading the body: {e}")))?;
    Ok(Request {
        method,
        path: percent_decode(path),
        query,
        headers,
        body,
    })
}

fn parse_query(qs: &str) -> HashMap<String, String> {
    qs.split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            (percent_decode(k), percent_decode(v))
        })
        .collect()
}

/// Decodes `%XX` and `+` (as in a form); invalid escapes are kept as they are.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'+' => out.push(b' '),
            b'%' => {
                let hex = |c: u8| (c as char).to_digit(16);
                match (b.get(i + 1).and_then(|&c| hex(c)), b.get(i + 2).and_then(|&c| hex(c))) {
                    (Some(h), Some(l)) => {
                        out.push((h * 16 + l) as u8);
                        i += 3;
                        continue;
                    }
                    _ => out.push(b'%'),
                }
            }
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn write_response(stream: &mut impl Write, resp: &Response) -> std::io::Result<()> {
    let mut head = format!(
        "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nReferrer-Policy: no-referrer\r\n\
         X-Frame-Options: DENY\r\n\
         Content-Security-Policy: default-src 'self'; img-src 'self' data: blob:; frame-ancestors 'none'\r\n",
        resp.status,
        reason(resp.status),
        resp.content_type,
        resp.body.len()
    );
    if let Some(f) = &resp.download {
        head.push_str(&format!("Content-Disposition: attachment; filename=\"{f}\"\r\n"));
    }
    head.push_str("\r\n");
    stream.write_all(head.as_bytes())?;
    stream.write_all(&resp.body)?;
    stream.flush()
}

/// True when `host` (a Host header) names a loopback address.
fn loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map(|(h, _)| h).unwrap_or(host)
    };
    let name = name.to_ascii_lowercase();
    name == "localhost" || name.parse::<IpAddr>().map(|ip| ip.is_loopback()).unwrap_or(false)
}

// ---------------------------------------------------------------------------
// The application

struct App {
    url: String,
    schema: Schema,
    loopback: bool,
    max_upload: usize,
    uploads: Mutex<Uploads>,
    /// Database connections not in use.
    idle: Mutex<Vec<postgres::Client>>,
    /// Connections being served.
    active: AtomicUsize,
}

impl App {
    fn serve_connection(&self, mut stream: TcpStream) {
        stream.set_read_timeout(Some(Duration::from_secs(30))).ok();
        stream.set_write_timeout(Some(Duration::from_secs(60))).ok();
        let resp = match read_request(&mut stream, self.max_upload) {
            Ok(req) => match self.handle(&req) {
                Ok(r) => r,
                Err(e) => Response::error(&e),
            },
            Err(e) => Response::error(&e),
        };
        write_response(&mut stream, &resp).ok();
        stream.shutdown(std::net::Shutdown::Both).ok();
    }

    fn handle(&self, req: &Request) -> Result<Response, HttpError> {
        if self.loopback {
            let host = req.headers.get("host").map(|s| s.as_str()).unwrap_or("");
            if !loopback_host(host) {
                return Err(HttpError::status(403, format!("unexpected Host {host:?}")));
            }
        }
        match (req.method.as_str(), req.path.as_str()) {
            ("GET", "/") | ("GET", "/index.html") => Ok(Response::text("text/html; charset=utf-8", INDEX_HTML)),
            ("GET", "/app.js") => Ok(Response::text("text/javascript; charset=utf-8", APP_JS)),
            ("GET", "/view.js") => Ok(Response::text("text/javascript; charset=utf-8", VIEW_JS)),
            ("GET", "/style.css") => Ok(Response::text("text/css; charset=utf-8", STYLE_CSS)),
            ("GET", "/api/info") => self.with_db(|c| self.info(c)),
            ("GET", "/api/clips") => self.with_db(|c| self.clips(c, req)),
            ("GET", "/api/motion") => self.motion(req),
            ("GET", "/api/search") => self.with_db(|c| self.search(c, req)),
            ("GET", "/api/excerpt") => self.with_db(|c| self.excerpt(c, req)),
            ("POST", "/api/upload") => self.upload(req),
            (_, "/api/upload") => Err(HttpError::status(405, "upload with POST")),
            _ => Err(HttpError::status(404, format!("no such page {}", req.path))),
        }
    }

    /// Runs `f` with a pooled connection, connecting when none is idle.
    fn with_db<T>(&self, f: impl FnOnce(&mut postgres::Client) -> Result<T, HttpError>) -> Result<T, HttpError> {
        let idle = self
            .idle
            .lock()
            .ok()
            .and_then(|mut v| v.pop())
            .filter(|c| !c.is_closed());
        let mut c = match idle {
            Some(c) => c,
            None => postgres::Client::connect(&self.url, postgres::NoTls)
                .map_err(|e| HttpError::status(503, db_err("connecting to the database", e)))?,
        };
        let r = f(&mut c);
        if !c.is_closed() {
            if let Ok(mut v) = self.idle.lock() {
                if v.len() < MAX_IDLE {
                    v.push(c);
                }
            }
        }
        r
    }

    fn info(&self, c: &mut postgres::Client) -> Result<Response, HttpError> {
        let s = &self.schema;
        let count: i64 = c
            .query_one(&format!("SELECT count(*) FROM {}", s.table), &[])
            .map_err(|e| HttpError::status(500, db_err("counting clips", e)))?
            .get(0);
        let labels: Vec<Value> = match &s.label {
            Some(l) => c
                .query(
                    &format!(
                        "SELECT {l}::text, count(*) FROM {} WHERE {l} IS NOT NULL GROUP BY 1 ORDER BY 1 LIMIT 1000",
                        s.table
                    ),
                    &[],
                )
                .map_err(|e| HttpError::status(500, db_err("reading labels", e)))?
                .iter()
                .map(|r| json!({"label": r.get::<_, String>(0), "clips": r.get::<_, i64>(1)}))
                .collect(),
            None => Vec::new(),
        };
        let bones: Vec<Value> = crate::render::STICK
            .iter()
            .map(|&(a, b, side)| json!([a.index(), b.index(), side]))
            .collect();
        Ok(Response::json(&json!({
            "table": s.table,
            "index": s.index,
            "clips": count,
            "labels": labels,
            "columns": s.meta.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
            "features": FEATURE_NAMES.to_vec(),
            "joints": Joint::ALL.iter().map(|j| format!("{j:?}")).collect::<Vec<_>>(),
            "bones": bones,
            "head": [Joint::Head.index(), Joint::HeadTop.index()],
            "max_upload": self.max_upload,
            "max_top": MAX_TOP,
        })))
    }

    fn clips(&self, c: &mut postgres::Client, req: &Request) -> Result<Response, HttpError> {
        let s = &self.schema;
        let like = |v: &str| {
            let mut e = String::from("%");
            for ch in v.chars() {
                if matches!(ch, '\\' | '%' | '_') {
                    e.push('\\');
                }
                e.push(ch);
            }
            e.push('%');
            e
        };
        let mut params: Vec<Option<String>> = Vec::new();
        let mut conds: Vec<String> = Vec::new();
        if let Some(v) = req.param("name") {
            params.push(Some(like(v)));
            let col = s.name.clone().unwrap_or_else(|| format!("{}::text", s.key));
            conds.push(format!("t.{col} ILIKE ${}", params.len()));
        }
        if let (Some(v), Some(l)) = (req.param("label"), &s.label) {
            params.push(Some(v.to_string()));
            conds.push(format!("t.{l}::text = ${}", params.len()));
        }
        for (n, q) in &s.meta {
            if let Some(v) = req.param(&format!("m.{n}")) {
                params.push(Some(like(v)));
                conds.push(format!("t.{q}::text ILIKE ${}", params.len()));
            }
        }
        let limit = req.int("limit")?.unwrap_or(200).clamp(1, MAX_PAGE);
        let offset = req.int("offset")?.unwrap_or(0).max(0);
        params.push(Some(limit.to_string()));
        params.push(Some(offset.to_string()));
        let n = params.len();
        let order = match &s.name {
            Some(nm) => format!("t.{nm}, t.{}", s.key),
            None => format!("t.{}", s.key),
        };
        let sql = format!(
            "SELECT {}, count(*) OVER () FROM {} t {} ORDER BY {order} LIMIT ${}::text::bigint OFFSET ${}::text::bigint",
            s.clip_columns("t"),
            s.table,
            if conds.is_empty() {
                String::new()
            } else {
                format!("WHERE {}", conds.join(" AND "))
            },
            n - 1,
            n
        );
        let refs: Vec<&(dyn ToSql + Sync)> = params.iter().map(|p| p as &(dyn ToSql + Sync)).collect();
        let rows = c
            .query(&sql, &refs)
            .map_err(|e| HttpError::status(500, db_err("listing clips", e)))?;
        let total: i64 = rows.first().map(|r| r.get(5 + s.meta.len())).unwrap_or(0);
        let clips: Vec<Value> = rows.iter().map(|r| s.clip_json(r, 0)).collect();
        Ok(Response::json(
            &json!({"total": total, "offset": offset, "clips": clips}),
        ))
    }

    fn upload_motion(&self, id: &str) -> Result<Arc<Motion>, HttpError> {
        let n: u64 = id
            .trim_start_matches('u')
            .parse()
            .map_err(|_| HttpError::bad(format!("bad upload id {id:?}")))?;
        let ups = self
            .uploads
            .lock()
            .map_err(|_| HttpError::status(500, "upload store poisoned"))?;
        ups.kept.get(&n).cloned().ok_or_else(|| {
            HttpError::status(
                404,
                format!("upload {id} is gone (uploads last while the server runs, {MAX_UPLOADS} at most): drop the file again"),
            )
        })
    }

    /// A library clip's row: [`Schema::clip_columns`], then its
    /// `source_path` and `bvh` (NULL when the table has none), then `extra`
    /// (a select list starting with a comma, or empty); a 404 if there is
    /// no such clip.
    fn clip_row(&self, c: &mut postgres::Client, id: i64, extra: &str) -> Result<postgres::Row, HttpError> {
        let s = &self.schema;
        let src = |o: &Option<String>| {
            o.as_ref()
                .map(|q| format!("t.{q}"))
                .unwrap_or_else(|| "NULL::text".into())
        };
        let sql = format!(
            "SELECT {}, {}, {}{extra} FROM {} t WHERE t.{} = $1::text::bigint",
            s.clip_columns("t"),
            src(&s.source_path),
            src(&s.bvh),
            s.table,
            s.key
        );
        c.query_opt(&sql, &[&id.to_string()])
            .map_err(|e| HttpError::status(500, db_err("reading the clip", e)))?
            .ok_or_else(|| HttpError::status(404, format!("no clip {id} in {}", s.table)))
    }

    /// A library clip's motion: positions from its file (or `bvh` column), poses from the table.
    fn clip_motion(&self, c: &mut postgres::Client, id: i64) -> Result<(Motion, Value), HttpError> {
        let s = &self.schema;
        let row = self.clip_row(
            c,
            id,
            &format!(
                ", ARRAY(SELECT p::bigint FROM unnest(t.{}) WITH ORDINALITY u(p, o) ORDER BY o)",
                s.poses
            ),
        )?;
        let k = 5 + s.meta.len();
        let meta = s.clip_json(&row, 0);
        let path: Option<String> = row.get(k);
        let bvh: Option<String> = row.get(k + 1);
        let poses: Vec<Option<i64>> = row.get(k + 2);
        let poses: Vec<u64> = poses.into_iter().map(|p| p.unwrap_or(0) as u64).collect();
        let name = meta["name"]
            .as_str()
            .map(|s| s.to_string())
            .unwrap_or_else(|| format!("clip {id}"));
        let clip = match (&bvh, &path) {
            (Some(text), _) => load_bvh_with_rig(text.as_bytes(), &LoadOptions::default())
                .map(|(c, _)| c)
                .map_err(|e| e.to_string()),
            (None, Some(p)) => crate::render::load(Path::new(p), None, None).map(|(c, _)| c),
            (None, None) => Err(format!("{} has no source_path or bvh for clip {id}", s.table)),
        }
        .map_err(|e| HttpError::status(500, format!("cannot read the motion of clip {id}: {e}")))?;
        Ok((Motion::from_clip(name, &clip, poses), meta))
    }

    fn motion(&self, req: &Request) -> Result<Response, HttpError> {
        if let Some(u) = req.param("upload") {
            let m = self.upload_motion(u)?;
            return Ok(Response::json(&m.to_json(json!({"upload": u}))));
        }
        let id = req
            .int("clip")?
            .ok_or_else(|| HttpError::bad("clip or upload is needed"))?;
        let (m, meta) = self.with_db(|c| self.clip_motion(c, id))?;
        Ok(Response::json(&m.to_json(json!({ "clip": meta }))))
    }

    fn search(&self, c: &mut postgres::Client, req: &Request) -> Result<Response, HttpError> {
        let s = &self.schema;
        let top = req.int("top")?.unwrap_or(8).clamp(1, MAX_TOP);
        let from = req.int("from")?;
        let to = req.int("to")?;
        if let (Some(a), Some(b)) = (from, to) {
            if a > b {
                return Err(HttpError::bad(format!("the first frame ({a}) is after the last ({b})")));
            }
        }
        if from.map(|a| a < 1).unwrap_or(false) || to.map(|b| b < 1).unwrap_or(false) {
            return Err(HttpError::bad("frame numbers start at 1 (as pose[] subscripts)"));
        }
        let mut params: Vec<Option<String>> = vec![Some(s.index.clone()), Some(top.to_string())];
        let (source, query_desc) = if let Some(u) = req.param("upload") {
            let m = self.upload_motion(u)?;
            let n = m.poses.len() as i64;
            let a = from.unwrap_or(1);
            let b = to.unwrap_or(n).min(n);
            if a > n {
                return Err(HttpError::bad(format!(
                    "the first frame ({a}) is past the end ({n} frames)"
                )));
            }
            let poses: Vec<Pose> = m.poses[a as usize - 1..b as usize]
                .iter()
                .filter_map(|&p| Pose::from_bits(p).ok())
                .collect();
            params.push(Some(crate::load::pose_array_text(&poses)));
            (
                "$3::text::pose[]".to_string(),
                json!({"upload": u, "name": m.name, "from": a, "to": b}),
            )
        } else {
            let id = req
                .int("clip")?
                .ok_or_else(|| HttpError::bad("clip or upload is needed"))?;
            params.push(Some(id.to_string()));
            if from.is_none() && to.is_none() {
                ("$3::text::bigint".to_string(), json!({"clip": id}))
            } else {
                // Like pose[] subscripts: 1-based and inclusive.
                params.push(from.map(|a| a.to_string()));
                params.push(to.map(|b| b.to_string()));
                let n: Option<i64> = c
                    .query_opt(
                        &format!(
                            "SELECT cardinality({})::bigint FROM {} WHERE {} = $1::text::bigint",
                            s.poses, s.table, s.key
                        ),
                        &[&Some(id.to_string())],
                    )
                    .map_err(|e| HttpError::status(500, db_err("reading the clip", e)))?
                    .and_then(|r| r.get(0));
                let n = n.ok_or_else(|| HttpError::status(404, format!("no clip {id} in {}", s.table)))?;
                if from.unwrap_or(1) > n {
                    return Err(HttpError::bad(format!(
                        "the first frame ({}) is past the end ({n} frames)",
                        from.unwrap_or(1)
                    )));
                }
                (
                    format!(
                        "(SELECT q.{p}[coalesce($4::text::int, 1):coalesce($5::text::int, cardinality(q.{p}))] \
                         FROM {} q WHERE q.{} = $3::text::bigint)",
                        s.table,
                        s.key,
                        p = s.poses
                    ),
                    json!({"clip": id, "from": from, "to": to}),
                )
            }
        };
        // locate=1: motion_locate's best intervals of the takes (the
        // query's poses, also for an untrimmed library clip).
        let locate = match req.param("locate") {
            None | Some("0") => false,
            Some("1") => true,
            Some(v) => return Err(HttpError::bad(format!("locate must be 0 or 1, not {v:?}"))),
        };
        let sql = if locate {
            let source = if source == "$3::text::bigint" {
                format!(
                    "(SELECT q.{} FROM {} q WHERE q.{} = $3::text::bigint)",
                    s.poses, s.table, s.key
                )
            } else {
                source
            };
            format!(
                "SELECT r.rank, r.clip_id, r.score, {}, r.start_frame, r.end_frame FROM \
                 (SELECT * FROM motion_locate({source}, $1::text::regclass, k => $2::text::int) \
                 WITH ORDINALITY AS o(clip_id, start_frame, end_frame, score, rank)) r \
                 LEFT JOIN {} t ON t.{} = r.clip_id ORDER BY r.rank",
                s.clip_columns("t"),
                s.table,
                s.key
            )
        } else {
            format!(
                "SELECT r.rank, r.clip_id, r.score, {} FROM (SELECT * FROM motion_similar({source}, $1::text::regclass) \
                 WITH ORDINALITY AS o(clip_id, score, rank) LIMIT $2::text::bigint) r \
                 LEFT JOIN {} t ON t.{} = r.clip_id ORDER BY r.rank",
                s.clip_columns("t"),
                s.table,
                s.key
            )
        };
        let function = if locate { "motion_locate" } else { "motion_similar" };
        let mut query_desc = query_desc;
        if locate {
            query_desc["locate"] = json!(true);
        }
        let refs: Vec<&(dyn ToSql + Sync)> = params.iter().map(|p| p as &(dyn ToSql + Sync)).collect();
        let rows = c.query(&sql, &refs).map_err(|e| HttpError::bad(db_err(function, e)))?;
        let results: Vec<Value> = rows
            .iter()
            .map(|r| {
                let mut clip = s.clip_json(r, 3);
                let score: f64 = r.get(2);
                if let Value::Object(o) = &mut clip {
                    o.insert("rank".into(), json!(r.get::<_, i64>(0)));
                    o.insert("id".into(), json!(r.get::<_, i64>(1)));
                    o.insert("score".into(), json!(score));
                    if locate {
                        // The matched interval: 1-based, inclusive frames.
                        o.insert("from".into(), json!(r.get::<_, i32>(r.len() - 2)));
                        o.insert("to".into(), json!(r.get::<_, i32>(r.len() - 1)));
                    }
                }
                clip
            })
            .collect();
        match req.param("format") {
            None | Some("json") => {
                let mut resp = Response::json(&json!({"query": query_desc, "index": s.index, "results": results}));
                if req.param("format").is_some() {
                    resp.download = Some("pgmotion-results.json".into());
                }
                Ok(resp)
            }
            Some("csv") => {
                let mut out = String::from(if locate {
                    "rank,clip_id,name,label,score,from,to"
                } else {
                    "rank,clip_id,name,label,score"
                });
                for (n, _) in &s.meta {
                    out.push(',');
                    out.push_str(&csv_field(n));
                }
                out.push('\n');
                for r in &results {
                    let f = |k: &str| match &r[k] {
                        Value::Null => String::new(),
                        Value::String(s) => csv_field(s),
                        v => v.to_string(),
                    };
                    out.push_str(&[f("rank"), f("id"), f("name"), f("label"), f("score")].join(","));
                    if locate {
                        out.push_str(&format!(",{},{}", f("from"), f("to")));
                    }
                    for (n, _) in &s.meta {
                        out.push(',');
                        out.push_str(&match &r["meta"][n] {
                            Value::String(s) => csv_field(s),
                            _ => String::new(),
                        });
                    }
                    out.push('\n');
                }
                let mut resp = Response::text("text/csv; charset=utf-8", &out);
                resp.download = Some("pgmotion-results.csv".into());
                Ok(resp)
            }
            Some(f) => Err(HttpError::bad(format!("format must be json or csv, not {f:?}"))),
        }
    }

    /// Frames `from..=to` (1-based, inclusive; default the whole clip) of a
    /// library clip's BVH (its `bvh` column, else the file at `source_path`)
    /// as a BVH file to download.
    fn excerpt(&self, c: &mut postgres::Client, req: &Request) -> Result<Response, HttpError> {
        let s = &self.schema;
        if let Some(u) = req.param("upload") {
            // The dropped file's frames: cut from the bytes it came with.
            let m = self.upload_motion(u)?;
            let bytes = m.bvh.as_ref().ok_or_else(|| {
                HttpError::bad(format!(
                    "{} is an ASF+AMC motion: only BVH files can be exported as an excerpt",
                    m.name
                ))
            })?;
            let n = m.frames() as i64;
            let (a, b) = (req.int("from")?.unwrap_or(1), req.int("to")?.unwrap_or(n));
            let out = pgmotion_core::excerpt::bvh_excerpt(bytes, a, b).map_err(|e| HttpError::bad(e.to_string()))?;
            return Ok(excerpt_response(out, &m.name, a, b));
        }
        let id = req
            .int("clip")?
            .ok_or_else(|| HttpError::bad("clip or upload is needed"))?;
        let row = self.clip_row(c, id, "")?;
        let k = 5 + s.meta.len();
        let meta = s.clip_json(&row, 0);
        let (path, text): (Option<String>, Option<String>) = (row.get(k), row.get(k + 1));
        let name = meta["name"].as_str().map(|n| n.to_string());
        let frames = meta["frames"].as_i64();
        let bytes = match (text, &path) {
            (Some(t), _) => t.into_bytes(),
            (None, Some(p)) if p.to_ascii_lowercase().ends_with(".bvh") => {
                std::fs::read(p).map_err(|e| HttpError::status(500, format!("cannot read {p} (clip {id}): {e}")))?
            }
            (None, Some(p)) => {
                return Err(HttpError::bad(format!(
                    "clip {id} is not a BVH file ({p}): only BVH clips can be exported as an excerpt"
                )))
            }
            (None, None) => {
                return Err(HttpError::bad(format!(
                    "{} has no source_path or bvh for clip {id}",
                    s.table
                )))
            }
        };
        let n = frames.unwrap_or(0);
        let a = req.int("from")?.unwrap_or(1);
        let b = req.int("to")?.unwrap_or(n);
        let out = pgmotion_core::excerpt::bvh_excerpt(&bytes, a, b).map_err(|e| HttpError::bad(e.to_string()))?;
        Ok(excerpt_response(
            out,
            &name.unwrap_or_else(|| format!("clip_{id}")),
            a,
            b,
        ))
    }

    fn upload(&self, req: &Request) -> Result<Response, HttpError> {
        if let Some(origin) = req.headers.get("origin") {
            let host = req.headers.get("host").map(|s| s.as_str()).unwrap_or("");
            if origin != &format!("http://{host}") {
                return Err(HttpError::status(
                    403,
                    format!("uploads from {origin} are not accepted"),
                ));
            }
        }
        let name = req
            .param("name")
            .ok_or_else(|| HttpError::bad("name (the file's name) is needed"))?
            .to_string();
        let asf = match req.int("asf")? {
            Some(n) if n < 0 => return Err(HttpError::bad("asf must be a length in bytes")),
            Some(n) => Some(n as usize),
            None => None,
        };
        if req.body.is_empty() {
            return Err(HttpError::bad(format!("{name} is empty")));
        }
        let clip = parse_upload(&name, &req.body, asf).map_err(HttpError::bad)?;
        let poses: Vec<u64> = FeatureExtractor::new()
            .poses(&clip.motion)
            .iter()
            .map(|p| p.bits())
            .collect();
        let mut motion = Motion::from_clip(name.clone(), &clip, poses);
        if asf.is_none() {
            motion.bvh = Some(req.body.clone());
        }
        let motion = Arc::new(motion);
        let frames = motion.frames();
        let mut ups = self
            .uploads
            .lock()
            .map_err(|_| HttpError::status(500, "upload store poisoned"))?;
        ups.next += 1;
        let id = ups.next;
        ups.kept.insert(id, motion);
        while ups.kept.len() > MAX_UPLOADS {
            let oldest = *ups.kept.keys().next().unwrap_or(&id);
            ups.kept.remove(&oldest);
        }
        Ok(Response::json(
            &json!({"upload": format!("u{id}"), "name": name, "frames": frames}),
        ))
    }
}

/// A BVH excerpt as a download named `<name>_frames_<a>-<b>.bvh` (the name
/// without its extension, reduced to letters, digits, `-` and `_`).
fn excerpt_response(out: Vec<u8>, name: &str, a: i64, b: i64) -> Response {
    let base = name
        .strip_suffix(".bvh")
        .or_else(|| name.strip_suffix(".BVH"))
        .unwrap_or(name);
    let stem: String = base
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' {
                ch
            } else {
                '_'
            }
        })
        .collect();
    Response {
        status: 200,
        content_type: "text/plain; charset=utf-8",
        body: out,
        download: Some(format!("{stem}_frames_{a}-{b}.bvh")),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_request_with_query_and_body() {
        let raw = b"POST /api/upload?name=a%20b.bvh&asf=12 HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nContent-Length: 5\r\n\r\nhello";
        let r = read_request(&mut &raw[..], 100).ok().unwrap();
        assert_eq!(r.method, "POST");
        assert_eq!(r.path, "/api/upload");
        assert_eq!(r.param("name"), Some("a b.bvh"));
        assert_eq!(r.int("asf").ok().unwrap(), Some(12));
        assert_eq!(r.body, b"hello");
        assert_eq!(r.headers["host"], "127.0.0.1:8080");
    }

    #[test]
    fn refuses_an_upload_over_the_limit_before_reading_it() {
        let raw = b"POST /api/upload?name=x.bvh HTTP/1.1\r\nContent-Length: 101\r\n\r\n";
        let e = read_request(&mut &raw[..], 100).err().unwrap();
        assert_eq!(e.status, 413);
        assert!(e.message.contains("101 bytes"), "{}", e.message);
        let raw = b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n";
        assert_eq!(read_request(&mut &raw[..], 100).err().unwrap().status, 411);
    }

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a+b%2Cc%zz%4"), "a b,c%zz%4");
        assert_eq!(percent_decode("%E2%9C%93"), "\u{2713}");
    }

    #[test]
    fn loopback_hosts() {
        for h in ["127.0.0.1:8080", "localhost", "LOCALHOST:1", "[::1]:80", "127.0.0.2"] {
            assert!(loopback_host(h), "{h}");
        }
        for h in [
            "evil.example:8080",
            "10.0.0.1",
            "",
            "[fe80::1]:80",
            "localhost.evil.example",
        ] {
            assert!(!loopback_host(h), "{h}");
        }
    }

    #[test]
    fn csv_quoting() {
        assert_eq!(csv_field("walk"), "walk");
        assert_eq!(csv_field("a,\"b\""), "\"a,\"\"b\"\"\"");
    }

    #[test]
    fn upload_motion_faces_plus_z_on_the_ground() {
        let c = pgmotion_synth::generate(2, pgmotion_synth::Action::Walk, 0);
        let clip = parse_upload("walk.bvh", c.bvh.as_bytes(), None).unwrap();
        let m = Motion::from_clip("walk".into(), &clip, vec![0; clip.motion.len()]);
        assert_eq!(m.frames(), clip.motion.len());
        assert_eq!(m.positions.len(), clip.motion.len() * JOINT_COUNT * 3);
        let p = |t: usize, j: Joint, k: usize| m.positions[(t * JOINT_COUNT + j.index()) * 3 + k];
        // Root of frame 0 at x = z = 0; the lowest point at y = 0.
        assert!(p(0, Joint::Root, 0).abs() < 0.01 && p(0, Joint::Root, 2).abs() < 0.01);
        let low = m.positions.chunks(3).map(|q| q[1]).fold(f32::INFINITY, f32::min);
        assert!(low.abs() < 0.01, "{low}");
        // left − right hip along +X, so that forward (left × up) is +Z.
        let lx = p(0, Joint::LHip, 0) - p(0, Joint::RHip, 0);
        let lz = p(0, Joint::LHip, 2) - p(0, Joint::RHip, 2);
        assert!(lx > 0.0 && lz.abs() < 0.05 * lx, "{lx} {lz}");
    }

    #[test]
    fn bad_uploads_are_clear_errors() {
        let e = parse_upload("bad.bvh", b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n", None)
            .err()
            .unwrap();
        assert!(e.starts_with("bad.bvh"), "{e}");
        assert!(e.contains("line"), "{e}");
        let e = parse_upload("x.amc", b":FULLY-SPECIFIED\n", None).err().unwrap();
        assert!(e.contains("needs its ASF"), "{e}");
        let e = parse_upload("x.amc", b"abc", Some(10)).err().unwrap();
        assert!(e.contains("larger than the upload"), "{e}");
    }
}
