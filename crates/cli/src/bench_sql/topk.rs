//! Scale, top-k: what a search for the best 20 costs at each size (issue 10's
//! figures, in the same run as the peers): `motion_similar(q, k => 20)` and
//! `ORDER BY poses <=> q LIMIT 20` warm (p50 / p95), the first search in a
//! new session, a backend's memory (RssAnon) before, after one and after
//! 101 searches, throughput with 1, 2 and 8 clients, and the ordering
//! operator with a filter that keeps 10 % and 1 % of the clips.
//!
//! Two query sets: the labelled source clips (in the table: each finds
//! itself at score 0 and its augmented takes after it) and the same clips
//! augmented with seeds no clip of the table has (held out: no copy in the
//! table).

use super::*;

use postgres::types::{Format, IsNull, ToSql, Type};

/// A query clip as a `pose[]` literal, sent as a text parameter of the
/// type the statement gives it (`$1::pose[]`), as a driver that sends text
/// does (psycopg's strings, for one): parsed once, when the statement is
/// bound. (A `$1::text::pose[]` parameter is parsed wherever the plan
/// evaluates the cast: once per row under a filter planned as a scan and
/// a sort.)
#[derive(Debug)]
pub(super) struct PoseArrayText<'a>(pub(super) &'a str);

impl ToSql for PoseArrayText<'_> {
    fn to_sql(
        &self,
        _ty: &Type,
        out: &mut bytes::BytesMut,
    ) -> Result<IsNull, Box<dyn std::error::Error + Sync + Send>> {
        out.extend_from_slice(self.0.as_bytes());
        Ok(IsNull::No)
    }
    fn accepts(ty: &Type) -> bool {
        ty.name() == "_pose"
    }
    fn encode_format(&self, _ty: &Type) -> Format {
        Format::Text
    }
    postgres::types::to_sql_checked!();
}

/// A held-out take's seed: far above any clip ordinal of the table.
const HELD_OUT_SEED: u64 = 1 << 40;

#[derive(Serialize, Clone, Default, Debug)]
pub(super) struct TopK {
    /// motion_similar(q, 'bench_idx', k => 20), warm: in-table queries.
    pub(super) k20_p50_ms: f64,
    pub(super) k20_p95_ms: f64,
    /// The same, held-out queries.
    pub(super) held_p50_ms: f64,
    pub(super) held_p95_ms: f64,
    /// ORDER BY poses <=> q LIMIT 20, in-table and held-out queries.
    pub(super) order_p50_ms: f64,
    pub(super) order_p95_ms: f64,
    pub(super) order_held_p50_ms: f64,
    /// The plan's scan for the operator query.
    pub(super) order_plan: String,
    /// The first k => 20 search in a new session (after `SELECT 1`), ms:
    /// median over `FIRST_SESSIONS` sessions.
    pub(super) first_ms: f64,
    /// Backend RssAnon, kB: new session, after 1 and after 101 searches.
    pub(super) rss_kb: [f64; 3],
    /// Searches a second with 1, 2 and 8 clients (k => 20, in-table and
    /// held-out queries in turn).
    pub(super) tps: Vec<(usize, f64)>,
    /// ORDER BY <=> LIMIT 20 with WHERE id % 10 = 0 and id % 100 = 0:
    /// (share, p50 ms, p95 ms, plan's scan).
    pub(super) filtered: Vec<(String, f64, f64, String)>,
    pub(super) load_before: f64,
    pub(super) load_after: f64,
}

const FIRST_SESSIONS: usize = 5;
const THROUGHPUT_S: f64 = 4.0;

/// The held-out queries: source `i` of `qs` augmented with a seed of its own.
pub(super) fn held_out(sources: &[Source], qs: &[usize]) -> Vec<String> {
    let mut fx = FeatureExtractor::new();
    qs.iter()
        .map(|&i| pose_text(&fx.poses(&apply(&sources[i].motion, &Augment::random(HELD_OUT_SEED + i as u64)))))
        .collect()
}

fn rss_kb(c: &mut postgres::Client) -> f64 {
    let Ok(row) = c.query_one("SELECT pg_backend_pid()", &[]) else {
        return f64::NAN;
    };
    let pid: i32 = row.get(0);
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("RssAnon:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(f64::NAN)
}

/// Times `sql` over `texts`, `rounds` times after one untimed round; sorted ms.
fn timed(c: &mut postgres::Client, sql: &str, texts: &[String], rounds: usize) -> Result<Vec<f64>, String> {
    let st = c.prepare(sql).map_err(|e| db_err("prepare", e))?;
    for tx in texts {
        c.query(&st, &[&PoseArrayText(tx)]).map_err(|e| db_err("top-k", e))?;
    }
    let mut lat = Vec::new();
    for _ in 0..rounds.max(1) {
        for tx in texts {
            let t = Instant::now();
            c.query(&st, &[&PoseArrayText(tx)]).map_err(|e| db_err("top-k", e))?;
            lat.push(t.elapsed().as_secs_f64() * 1000.0);
        }
    }
    lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
    Ok(lat)
}

fn plan_scan(c: &mut postgres::Client, sql: &str, text: &str) -> String {
    let explain = format!(
        "EXPLAIN (COSTS OFF) {}",
        sql.replace("$1::pose[]", &format!("'{text}'::pose[]"))
    );
    c.query(explain.as_str(), &[])
        .ok()
        .and_then(|rows| {
            rows.iter()
                .map(|r| r.get::<_, String>(0))
                .find(|l| l.contains("Scan"))
                .map(|l| l.trim().trim_start_matches("-> ").trim().to_string())
        })
        .unwrap_or_default()
}

const K20: &str = "SELECT clip_id FROM motion_similar($1::pose[], 'bench_idx'::regclass, k => 20)";
const ORDER: &str = "SELECT id FROM bench_clips ORDER BY poses <=> $1::pose[] LIMIT 20";

pub(super) fn top_k(args: &Args, texts: &[String], held: &[String]) -> Result<TopK, String> {
    let mut r = TopK::default();
    // First search in new sessions.
    let mut firsts = Vec::new();
    for j in 0..FIRST_SESSIONS {
        let mut s = connect(&args.db)?;
        exec(&mut s, "SELECT 1")?;
        let tx = &held[j % held.len()];
        let t = Instant::now();
        s.query(K20, &[&PoseArrayText(tx)])
            .map_err(|e| db_err("first search", e))?;
        firsts.push(t.elapsed().as_secs_f64() * 1000.0);
    }
    firsts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    r.first_ms = firsts[firsts.len() / 2];

    // Memory of one backend.
    let mut s = connect(&args.db)?;
    r.rss_kb[0] = rss_kb(&mut s);
    s.query(K20, &[&PoseArrayText(&held[0])])
        .map_err(|e| db_err("top-k", e))?;
    r.rss_kb[1] = rss_kb(&mut s);
    for j in 0..100 {
        let tx = if j % 2 == 0 {
            &texts[j / 2 % texts.len()]
        } else {
            &held[j / 2 % held.len()]
        };
        s.query(K20, &[&PoseArrayText(tx)]).map_err(|e| db_err("top-k", e))?;
    }
    r.rss_kb[2] = rss_kb(&mut s);

    r.load_before = scale::loadavg();
    let lat = timed(&mut s, K20, texts, args.rounds)?;
    (r.k20_p50_ms, r.k20_p95_ms) = (scale::pct(&lat, 0.5), scale::pct(&lat, 0.95));
    let lat = timed(&mut s, K20, held, args.rounds)?;
    (r.held_p50_ms, r.held_p95_ms) = (scale::pct(&lat, 0.5), scale::pct(&lat, 0.95));
    r.order_plan = plan_scan(&mut s, ORDER, &texts[0]);
    let lat = timed(&mut s, ORDER, texts, args.rounds)?;
    (r.order_p50_ms, r.order_p95_ms) = (scale::pct(&lat, 0.5), scale::pct(&lat, 0.95));
    let lat = timed(&mut s, ORDER, held, args.rounds)?;
    r.order_held_p50_ms = scale::pct(&lat, 0.5);
    for (share, modulus) in [("10 %", 10), ("1 %", 100)] {
        let sql = format!("SELECT id FROM bench_clips WHERE id % {modulus} = 0 ORDER BY poses <=> $1::pose[] LIMIT 20");
        let plan = plan_scan(&mut s, &sql, &texts[0]);
        let lat = timed(&mut s, &sql, texts, 1)?;
        r.filtered
            .push((share.into(), scale::pct(&lat, 0.5), scale::pct(&lat, 0.95), plan));
    }
    r.load_after = scale::loadavg();
    drop(s);

    // Throughput: each client its own session, warmed, then THROUGHPUT_S.
    let all: Vec<&String> = texts.iter().chain(held).collect();
    for clients in [1usize, 2, 8] {
        let mut sessions = Vec::new();
        for _ in 0..clients {
            let mut c = connect(&args.db)?;
            c.query(K20, &[&PoseArrayText(all[0])])
                .map_err(|e| db_err("top-k", e))?;
            sessions.push(c);
        }
        let total = AtomicUsize::new(0);
        let start = Instant::now();
        let failed = std::sync::Mutex::new(None);
        std::thread::scope(|sc| {
            for (n, mut c) in sessions.into_iter().enumerate() {
                let (total, failed, all) = (&total, &failed, &all);
                sc.spawn(move || {
                    let mut j = n * 7;
                    while start.elapsed().as_secs_f64() < THROUGHPUT_S {
                        if let Err(e) = c.query(K20, &[&PoseArrayText(all[j % all.len()])]) {
                            *failed.lock().unwrap() = Some(db_err("throughput", e));
                            return;
                        }
                        total.fetch_add(1, Ordering::Relaxed);
                        j += 1;
                    }
                });
            }
        });
        if let Some(e) = failed.into_inner().unwrap() {
            return Err(e);
        }
        r.tps.push((
            clients,
            total.load(Ordering::Relaxed) as f64 / start.elapsed().as_secs_f64(),
        ));
    }
    Ok(r)
}
