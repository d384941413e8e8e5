//! Scale: for each size, COPY, CREATE INDEX, inserts, and the queries of pgmotion and its peers.

use super::*;

pub(super) fn scale(
    c: &mut postgres::Client,
    args: &Args,
    sources: &[Source],
    clips: &[GenClip],
    rep: &mut Report,
) -> Result<(), String> {
    create_clip_table(c, "bench_clips")?;
    exec(
        c,
        "DROP TABLE IF EXISTS bench_frames; CREATE TABLE bench_frames (clip_id bigint, pose bit(39))",
    )?;
    // Queries: labelled originals, evenly spaced.
    let labelled: Vec<usize> = (0..sources.len()).filter(|&i| sources[i].label.is_some()).collect();
    let nq = args.queries.min(labelled.len()).max(1);
    let qs: Vec<usize> = (0..nq).map(|j| labelled[j * labelled.len() / nq]).collect();
    let mut cum = Vec::with_capacity(clips.len() + 1);
    cum.push(0u64);
    for g in clips {
        cum.push(cum.last().unwrap() + g.poses.len() as u64);
    }
    let held = held_out(sources, &qs);
    let upto = |frames: u64| cum.partition_point(|&x| x < frames).min(clips.len());
    let mut loaded = 0usize;
    let mut framed = 0usize;
    let mut exh_timed_out = false;
    let mut ham_timed_out = false;
    let timeout = args.timeout_s * 1000;
    for &size in &args.sizes {
        let n = upto(size);
        let probe_frames = (size / 100).clamp(20_000, 100_000).min(size / 2);
        let p = upto(size.saturating_sub(probe_frames)).max(loaded);
        let mut r = SizeResult {
            target_frames: size,
            ..Default::default()
        };
        log(&format!("size {size}: COPY clips {loaded}..{p} (no index)"));
        exec(c, "DROP INDEX IF EXISTS bench_idx")?;
        let (s, f) = copy_clips(c, "bench_clips", sources, clips, loaded..p)?;
        r.copy_plain_s = s;
        r.copy_plain_frames = f;
        exec(c, "ANALYZE bench_clips; CHECKPOINT")?;
        log(&format!("size {size}: CREATE INDEX"));
        r.create_index_s = exec(c, "CREATE INDEX bench_idx ON bench_clips USING vocabtree (poses)")?;
        log(&format!(
            "size {size}: CREATE INDEX took {:.1} s; COPY {p}..{n} into the indexed table",
            r.create_index_s
        ));
        let (s, f) = copy_clips(c, "bench_clips", sources, clips, p..n)?;
        r.copy_indexed_s = s;
        r.copy_indexed_frames = f;
        loaded = n;
        r.clips = n;
        r.frames = cum[n];
        // As autovacuum would in production: sets the visibility map, which
        // motion_similar uses to skip heap visits (as index-only scans do).
        exec(c, "VACUUM ANALYZE bench_clips")?;
        r.index_bytes = c
            .query_one("SELECT pg_relation_size('bench_idx')", &[])
            .map_err(|e| db_err("size", e))?
            .get(0);
        r.heap_bytes = c
            .query_one("SELECT pg_table_size('bench_clips')", &[])
            .map_err(|e| db_err("size", e))?
            .get(0);

        // pgmotion: motion_similar, a fresh session.
        log(&format!("size {size}: motion_similar"));
        let mut s2 = connect(&args.db)?;
        let texts: Vec<String> = qs.iter().map(|&i| pose_text(&sources[i].poses)).collect();
        let sim = "SELECT clip_id FROM motion_similar($1::text::pose[], 'bench_idx'::regclass) LIMIT 11";
        let t = Instant::now();
        s2.query(sim, &[&texts[0]]).map_err(|e| db_err("motion_similar", e))?;
        r.first_query_s = t.elapsed().as_secs_f64();
        for tx in &texts {
            s2.query(sim, &[tx]).map_err(|e| db_err("motion_similar", e))?;
        }
        r.load_before = loadavg();
        let mut lat = Vec::new();
        let mut hits = 0usize;
        let mut tot = 0usize;
        for round in 0..args.rounds.max(1) {
            for (j, tx) in texts.iter().enumerate() {
                let t = Instant::now();
                let rows = s2.query(sim, &[tx]).map_err(|e| db_err("motion_similar", e))?;
                lat.push(t.elapsed().as_secs_f64() * 1000.0);
                if round == 0 {
                    let (h, n) = label_hits(&rows, qs[j], clips, sources);
                    hits += h;
                    tot += n;
                }
            }
        }
        r.load_after = loadavg();
        lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
        r.p50_ms = pct(&lat, 0.50);
        r.p95_ms = pct(&lat, 0.95);
        r.pg_p_at_10 = hits as f64 / tot.max(1) as f64;
        log(&format!(
            "size {size}: p50 {:.2} ms, p95 {:.2} ms, first {:.2} s",
            r.p50_ms, r.p95_ms, r.first_query_s
        ));
        drop(s2);
        log(&format!(
            "size {size}: top-k (k => 20, ORDER BY <=>, first search, memory, throughput)"
        ));
        r.topk = top_k(args, &texts, &held)?;
        log(&format!(
            "size {size}: k => 20 p50 {:.2} ms (held out {:.2}), ORDER BY {:.2} ms, first {:.2} ms",
            r.topk.k20_p50_ms, r.topk.held_p50_ms, r.topk.order_p50_ms, r.topk.first_ms
        ));

        // (c) inverted file.
        log(&format!("size {size}: inverted file"));
        let (bt, bb) = build_inverted(c, "bench_clips", "bench")?;
        r.inverted_build_s = bt;
        r.inverted_bytes = bb;
        r.inverted = run_peer(
            &args.db,
            &inverted_sql("bench", Some(11)),
            &qs,
            sources,
            clips,
            timeout,
            1,
        )?;

        // (a) exhaustive motion_score.
        if exh_timed_out {
            r.exhaustive.note = "skipped: timed out at a smaller size".into();
        } else {
            log(&format!("size {size}: exhaustive motion_score"));
            let sql = "SELECT id FROM bench_clips ORDER BY motion_score('bench_idx'::regclass, $1::text::pose[], poses), id LIMIT 11";
            r.exhaustive = run_peer(
                &args.db,
                sql,
                &qs[..args.peer_queries.min(qs.len())],
                sources,
                clips,
                timeout,
                0,
            )?;
            exh_timed_out = r.exhaustive.finished() == 0;
        }
        // (b) Hamming NN.
        log(&format!("size {size}: frames table"));
        r.hamming_fill_s = exec(
            c,
            &format!("INSERT INTO bench_frames SELECT id, unnest(poses)::bit(39) FROM bench_clips WHERE id > {framed}"),
        )? + exec(c, "VACUUM ANALYZE bench_frames")?;
        framed = n;
        r.hamming_bytes = c
            .query_one("SELECT pg_total_relation_size('bench_frames')", &[])
            .map_err(|e| db_err("size", e))?
            .get(0);
        if ham_timed_out {
            r.hamming.note = "skipped: timed out at a smaller size".into();
        } else {
            log(&format!("size {size}: Hamming NN"));
            r.hamming = run_peer(
                &args.db,
                &hamming_sql("bench_frames", 11),
                &qs[..args.peer_queries.min(qs.len())],
                sources,
                clips,
                timeout,
                0,
            )?;
            ham_timed_out = r.hamming.finished() == 0;
        }
        rep.sizes.push(r);
        write_all(args, rep)?;
    }
    Ok(())
}

pub(super) fn loadavg() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(f64::NAN)
}

pub(super) fn pct(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Label agreement in the top 10 of a ranking (query clip id excluded).
pub(super) fn label_hits(rows: &[postgres::Row], q: usize, clips: &[GenClip], sources: &[Source]) -> (usize, usize) {
    let qid = q as i64 + 1;
    let ql = sources[q].label.as_deref();
    let ids: Vec<i64> = rows
        .iter()
        .map(|r| r.get::<_, i64>(0))
        .filter(|&x| x != qid)
        .take(10)
        .collect();
    let h = ids
        .iter()
        .filter(|&&x| sources[clips[(x - 1) as usize].src].label.as_deref() == ql)
        .count();
    (h, ids.len())
}

/// Runs a peer's query for each of `qs` in a fresh session with a
/// statement_timeout, after `warm` untimed warm-up queries.
pub(super) fn run_peer(
    url: &str,
    sql: &str,
    qs: &[usize],
    sources: &[Source],
    clips: &[GenClip],
    timeout_ms: u64,
    warm: usize,
) -> Result<PeerRun, String> {
    let mut s = connect(url)?;
    exec(&mut s, &format!("SET statement_timeout = {timeout_ms}"))?;
    let mut out = PeerRun::default();
    for &q in qs.iter().take(warm) {
        let _ = s.query(sql, &[&pose_text(&sources[q].poses)]);
    }
    let (mut hits, mut tot) = (0, 0);
    for &q in qs {
        let text = pose_text(&sources[q].poses);
        let t = Instant::now();
        match s.query(sql, &[&text]) {
            Ok(rows) => {
                out.times_s.push(Some(t.elapsed().as_secs_f64()));
                let (h, n) = label_hits(&rows, q, clips, sources);
                hits += h;
                tot += n;
            }
            Err(e) => {
                out.times_s.push(None);
                out.note = format!(
                    "{} of {} queries stopped: {}",
                    out.times_s.iter().filter(|x| x.is_none()).count(),
                    qs.len(),
                    db_err("", e).trim_start_matches(": ")
                );
            }
        }
    }
    if tot > 0 {
        out.p_at_10 = Some(hits as f64 / tot as f64);
    }
    Ok(out)
}
