//! The report: `RESULTS.md`, `results.json` and the PNG plots.

use super::*;

/// Least-squares slope of log y against log x.
pub(super) fn slope(pts: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = pts
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let mx = p.iter().map(|a| a.0).sum::<f64>() / n;
    let my = p.iter().map(|a| a.1).sum::<f64>() / n;
    let sxy: f64 = p.iter().map(|a| (a.0 - mx) * (a.1 - my)).sum();
    let sxx: f64 = p.iter().map(|a| (a.0 - mx).powi(2)).sum();
    Some(sxy / sxx)
}

pub(super) fn fmt_s(v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(x) if x < 1.0 => format!("{:.1} ms", 1000.0 * x),
        Some(x) => format!("{x:.2} s"),
    }
}

pub(super) fn fmt_ratio(a: Option<f64>, b: Option<f64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 && a / b >= 10.0 => format!("{:.0}×", a / b),
        (Some(a), Some(b)) if b > 0.0 => format!("{:.2}×", a / b),
        _ => "—".into(),
    }
}

pub(super) fn peer_cell(p: &PeerRun) -> String {
    if p.times_s.is_empty() {
        return p.note.clone();
    }
    format!("{} ({}/{} finished)", fmt_s(p.median()), p.finished(), p.times_s.len())
}

pub(super) fn write_all(args: &Args, rep: &Report) -> Result<(), String> {
    let out = &args.out;
    let json = serde_json::to_string_pretty(rep).map_err(|e| e.to_string())?;
    std::fs::write(out.join("results.json"), json).map_err(|e| e.to_string())?;
    let plots = plots(out, rep).err();
    let mut m = String::new();
    let _ = writeln!(m, "# pgmotion benchmarks\n");
    let _ = writeln!(m, "Written by `{}` (`pgmotion bench-sql`, crates/cli/src/bench_sql.rs). Every number below was measured in this one run on this one machine, except the thesis's published figures, which are quoted.{}\n", args.command, if args.smoke { " **Smoke mode: tiny scale, numbers not meaningful.**" } else { "" });
    let _ = writeln!(m, "## Machine and PostgreSQL\n\n| | |\n|---|---|");
    for (k, v) in &rep.machine {
        let _ = writeln!(m, "| {k} | {v} |");
    }
    for (k, v) in &rep.settings {
        let _ = writeln!(m, "| `{k}` | {v} |");
    }
    if let Some(n) = &args.cluster_note {
        let _ = writeln!(m, "\n{n}");
    }
    let _ = writeln!(
        m,
        "\nSource clips: {}. The machine is shared with other work; timings are wall-clock.\n",
        rep.sources
    );

    let _ = writeln!(
        m,
        "## Retrieval quality (leave-one-out, labels with ≥ 5 clips, mean over queries)\n"
    );
    let _ = writeln!(m, "| method | dataset | path | queries | rank-weighted score | mAP | P@10 | ms / query |\n|---|---|---|---:|---:|---:|---:|---:|");
    for q in &rep.quality {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.2} |",
            q.method,
            q.dataset,
            q.path,
            q.queries,
            100.0 * q.rank_score,
            100.0 * q.map,
            100.0 * q.p_at_10,
            q.ms_per_query
        );
    }
    let _ = writeln!(m, "\nSQL rows: every labelled clip queries the index of its dataset through SQL (`motion_similar(id, index)`; the inverted file's query below), its own clip removed from the ranking and from R; clips sharing no pose with the query rank last, by id. Memory rows: `pgmotion_core::eval` with its defaults (the same as `pgmotion eval --format json`, `query_average`), ms / query there is in-process.");
    for n in &rep.notes {
        let _ = writeln!(m, "\n{n}");
    }

    if !rep.sizes.is_empty() {
        let _ = writeln!(m, "\n## Scale\n");
        let _ = writeln!(m, "Data: clip k is source clip k for the first {} clips, then source k mod {} augmented by `Augment::random(k)` (crates/core/src/augment.rs: rotation about the vertical, mirroring half the time, time warp 0.8–1.25× with a smooth wobble, smooth per-joint noise of 1–3 % of body size) before its poses are computed: {} clips generated in {:.1} s. Queries: {} labelled source clips, evenly spaced, sent as pose[] literals (text parameters typed `$1::pose[]`, so parsed once per statement, as a driver sending text has them parsed). \"P@10 (labels)\" at scale: the share of a query's top 10 (its own clip excluded) whose source has the query's label; at the largest size each source has about {} augmented takes in the table, and a query's own takes fill its top 10, so this measures that augmented takes are found, not discrimination between actions (the quality table above measures that). At each size the clips are COPYed (the last ones into the indexed table), then `VACUUM ANALYZE bench_clips` runs, as autovacuum would, before anything is timed.\n", rep.n_sources, rep.n_sources, rep.generated_clips, rep.generate_s, args.queries, rep.generated_clips / rep.n_sources.max(1));
        let _ = writeln!(m, "### pgmotion\n\n| frames | clips | CREATE INDEX | COPY, no index (frames/s) | COPY into indexed table (frames/s) | index size | bytes / 1,000 frames | heap bytes / 1,000 frames | first query, new session | motion_similar p50 | p95 | load average (1 min) before / after | P@10 (labels) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for r in &rep.sizes {
            let _ = writeln!(
                m,
                "| {} | {} | {:.2} s | {:.0} | {:.0} ({} frames) | {:.1} MB | {:.0} | {:.0} | {} | {:.2} ms | {:.2} ms | {:.2} / {:.2} | {:.1} % |",
                r.frames,
                r.clips,
                r.create_index_s,
                r.copy_plain_frames as f64 / r.copy_plain_s.max(1e-9),
                r.copy_indexed_frames as f64 / r.copy_indexed_s.max(1e-9),
                r.copy_indexed_frames,
                r.index_bytes as f64 / 1e6,
                r.index_bytes as f64 / (r.frames as f64 / 1000.0),
                r.heap_bytes as f64 / (r.frames as f64 / 1000.0),
                fmt_s(Some(r.first_query_s)),
                r.p50_ms,
                r.p95_ms,
                r.load_before,
                r.load_after,
                100.0 * r.pg_p_at_10
            );
        }
        let pts = |f: &dyn Fn(&SizeResult) -> f64| -> String {
            slope(&rep.sizes.iter().map(|r| (r.frames as f64, f(r))).collect::<Vec<_>>())
                .map(|s| format!("{s:.2}"))
                .unwrap_or("—".into())
        };
        let _ = writeln!(
            m,
            "\nGrowth (least-squares slope of log y on log frames; 1 = linear): CREATE INDEX {}, index bytes {}, motion_similar p50 {}, p95 {}, first query {}, COPY into indexed table (s per frame) {}.\n",
            pts(&|r| r.create_index_s),
            pts(&|r| r.index_bytes as f64),
            pts(&|r| r.p50_ms),
            pts(&|r| r.p95_ms),
            pts(&|r| r.first_query_s),
            pts(&|r| r.copy_indexed_s / r.copy_indexed_frames.max(1) as f64),
        );
        let _ = writeln!(m, "### pgmotion, the best 20 (`k => 20` and `ORDER BY poses <=> q LIMIT 20`)\n\nSame session and queries as above, and the same {} sources augmented with seeds no clip of the table has (*held out*: no copy of the query in the table). p50 / p95 in ms, warm ({} rounds after one untimed). First search: `motion_similar(q, k => 20)` as the first search of a new session (after `SELECT 1`), median of {} sessions, held-out queries. Memory: the backend's RssAnon in a new session, after 1 and after 101 searches. Throughput: searches a second over {} s with 1, 2 and 8 clients (each its own session). Filters: `WHERE id % 10 = 0` (10 % of the clips) and `id % 100 = 0` (1 %), in-table queries, one round; the plan's scan in brackets.\n", args.queries, args.rounds, 5, 4);
        let _ = writeln!(m, "| frames | k => 20 | held out | ORDER BY <=> LIMIT 20 | held out | first search | first ÷ warm | RssAnon MB: new → 1 → 101 | searches/s: 1 / 2 / 8 clients | WHERE keeps 10 % | WHERE keeps 1 % | index bytes / 1,000 frames |\n|---:|---|---|---|---:|---:|---:|---|---|---|---|---:|");
        for r in &rep.sizes {
            let t = &r.topk;
            let mb = |kb: f64| format!("{:.1}", kb / 1024.0);
            let tps: Vec<String> = t.tps.iter().map(|(_, x)| format!("{x:.0}")).collect();
            let filt = |i: usize| {
                t.filtered
                    .get(i)
                    .map(|(_, p50, p95, plan)| format!("{p50:.2} / {p95:.2} [{plan}]"))
                    .unwrap_or("—".into())
            };
            let _ = writeln!(
                m,
                "| {} | {:.2} / {:.2} | {:.2} / {:.2} | {:.2} / {:.2} [{}] | {:.2} | {:.2} ms | {:.1}× | {} → {} → {} | {} | {} | {} | {:.0} |",
                r.frames,
                t.k20_p50_ms,
                t.k20_p95_ms,
                t.held_p50_ms,
                t.held_p95_ms,
                t.order_p50_ms,
                t.order_p95_ms,
                t.order_plan,
                t.order_held_p50_ms,
                t.first_ms,
                t.first_ms / t.held_p50_ms.max(1e-9),
                mb(t.rss_kb[0]),
                mb(t.rss_kb[1]),
                mb(t.rss_kb[2]),
                tps.join(" / "),
                filt(0),
                filt(1),
                r.index_bytes as f64 / (r.frames as f64 / 1000.0),
            );
        }
        let _ = writeln!(
            m,
            "\nGrowth (slope of log p50 on log frames): k => 20 {}, held out {}, ORDER BY <=> {}. Load average (1 min) before / after the timed top-k rounds: {}.\n",
            pts(&|r| r.topk.k20_p50_ms),
            pts(&|r| r.topk.held_p50_ms),
            pts(&|r| r.topk.order_p50_ms),
            rep.sizes
                .iter()
                .map(|r| format!("{:.2} / {:.2}", r.topk.load_before, r.topk.load_after))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(m, "### Peers, same data, same queries\n\n| frames | pgmotion p50 | (a) exhaustive `ORDER BY motion_score` | (b) Hamming NN, plain SQL | (c) inverted file, plain SQL (p50) | (c) build | (c) bytes / 1,000 frames | (b) frames table bytes / 1,000 frames | P@10 labels: (a) / (b) / (c) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for r in &rep.sizes {
            let p = |x: &PeerRun| x.p_at_10.map(|v| format!("{:.0} %", 100.0 * v)).unwrap_or("—".into());
            let _ = writeln!(
                m,
                "| {} | {:.2} ms | {} | {} | {} | {:.1} s | {:.0} | {:.0} | {} / {} / {} |",
                r.frames,
                r.p50_ms,
                peer_cell(&r.exhaustive),
                peer_cell(&r.hamming),
                peer_cell(&r.inverted),
                r.inverted_build_s,
                r.inverted_bytes as f64 / (r.frames as f64 / 1000.0),
                r.hamming_bytes as f64 / (r.frames as f64 / 1000.0),
                p(&r.exhaustive),
                p(&r.hamming),
                p(&r.inverted)
            );
        }
        let _ = writeln!(m, "\nPeer timings are medians over the queries that finished (each under `statement_timeout = {} s`; a peer that finished none at a size is skipped at larger ones). (a) and (b) run the first {} queries, (c) all {} (after one warm-up).", args.timeout_s, args.peer_queries, args.queries);
        for r in &rep.sizes {
            for (name, p) in [("(a)", &r.exhaustive), ("(b)", &r.hamming), ("(c)", &r.inverted)] {
                if !p.note.is_empty() {
                    let _ = writeln!(m, "- {} frames, {name}: {}", r.frames, p.note);
                }
            }
        }
        let _ = writeln!(m, "\n### Ratios (peer ÷ pgmotion, same run)\n\n| frames | (a) exhaustive latency ÷ p50 | (b) Hamming NN ÷ p50 | (c) inverted file ÷ p50 | (c) inverted file ÷ k => 20 p50 (held out) | thesis 5 s ÷ p50 | COPY indexed ÷ thesis 60 frames/s | thesis 8 KB ÷ bytes per 1,000 frames |\n|---:|---:|---:|---:|---:|---:|---:|---:|");
        for r in &rep.sizes {
            let p50 = Some(r.p50_ms / 1000.0);
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} ({}) | {} | {:.0}× | {:.1}× |",
                r.frames,
                fmt_ratio(r.exhaustive.median(), p50),
                fmt_ratio(r.hamming.median(), p50),
                fmt_ratio(r.inverted.median(), p50),
                fmt_ratio(r.inverted.median(), Some(r.topk.k20_p50_ms / 1000.0)),
                fmt_ratio(r.inverted.median(), Some(r.topk.held_p50_ms / 1000.0)),
                fmt_ratio(Some(5.0), p50),
                r.copy_indexed_frames as f64 / r.copy_indexed_s.max(1e-9) / 60.0,
                8192.0 / (r.index_bytes as f64 / (r.frames as f64 / 1000.0))
            );
        }
        let _ = writeln!(m, "\n(d) The founding thesis (Rogers, MIT 2007) published 5–12 s per query on 10,000–50,000 frames, 60 frames/s insert and 8 KB of index per 1,000 frames, on its own hardware; those are quoted, not measured here, and the ratios against them are across machines and decades.");
    }
    let _ = writeln!(m, "\n## Plots\n");
    match plots {
        None => {
            for f in ["latency.png", "build.png", "size.png", "insert.png"] {
                let _ = writeln!(m, "![{f}]({f})");
            }
        }
        Some(e) => {
            let _ = writeln!(m, "(plots failed: {e})");
        }
    }
    let _ = writeln!(m, "\n## Reproduce\n\n```sh\n{}\n```\n\n`bench/run.sh` builds the CLI, starts the private cluster `bench` (port 54350, loopback, settings above) and runs `pgmotion bench-sql --db … --sizes …`; `results.json` holds every number of this page.", args.command);
    std::fs::write(out.join("RESULTS.md"), m).map_err(|e| e.to_string())?;
    Ok(())
}

type Series = (String, RGBColor, Vec<(f64, f64)>);

pub(super) fn plot(path: &Path, title: &str, ylabel: &str, series: &[Series], logy: bool) -> Result<(), String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.2.iter().copied())
        .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (x0, x1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let (y0, y1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut ch = ChartBuilder::on(&root);
    ch.caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80);
    let xr = ((x0 / 2.0)..(x1 * 2.0)).log_scale();
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc("frames indexed")
                .y_desc(ylabel)
                .draw()
                .map_err(|x| e(&x))?;
            for (name, col, s) in series {
                let s: Vec<(f64, f64)> = s
                    .iter()
                    .copied()
                    .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
                    .collect();
                if s.is_empty() {
                    continue;
                }
                let col = *col;
                chart
                    .draw_series(LineSeries::new(s.clone(), col.stroke_width(2)))
                    .map_err(|x| e(&x))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
                chart
                    .draw_series(s.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(|x| e(&x))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|x| e(&x))?;
        }};
    }
    if logy {
        draw!(ch
            .build_cartesian_2d(xr, ((y0 / 3.0)..(y1 * 3.0)).log_scale())
            .map_err(|x| e(&x))?);
    } else {
        draw!(ch.build_cartesian_2d(xr, 0.0..(y1 * 1.15)).map_err(|x| e(&x))?);
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

pub(super) fn plots(out: &Path, rep: &Report) -> Result<(), String> {
    if rep.sizes.is_empty() {
        return Ok(());
    }
    plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
        .map_err(|_| "cannot load the built-in font".to_string())?;
    let f = |g: &dyn Fn(&SizeResult) -> Option<f64>| -> Vec<(f64, f64)> {
        rep.sizes
            .iter()
            .filter_map(|r| g(r).map(|y| (r.frames as f64, y)))
            .collect()
    };
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let green = RGBColor(44, 160, 44);
    let red = RGBColor(214, 39, 40);
    let purple = RGBColor(148, 103, 189);
    let grey = RGBColor(127, 127, 127);
    plot(
        &out.join("latency.png"),
        "Query latency (log-log)",
        "ms per query",
        &[
            ("pgmotion motion_similar p50".into(), blue, f(&|r| Some(r.p50_ms))),
            ("pgmotion p95".into(), RGBColor(120, 170, 220), f(&|r| Some(r.p95_ms))),
            (
                "(a) exhaustive motion_score".into(),
                orange,
                f(&|r| r.exhaustive.median().map(|s| s * 1000.0)),
            ),
            (
                "(b) Hamming NN (SQL)".into(),
                green,
                f(&|r| r.hamming.median().map(|s| s * 1000.0)),
            ),
            (
                "(c) inverted file (SQL)".into(),
                red,
                f(&|r| r.inverted.median().map(|s| s * 1000.0)),
            ),
            (
                "(d) thesis, published".into(),
                grey,
                vec![(10_000.0, 5000.0), (50_000.0, 12_000.0)],
            ),
        ],
        true,
    )?;
    plot(
        &out.join("build.png"),
        "Index build time (log-log)",
        "seconds",
        &[
            ("pgmotion CREATE INDEX".into(), blue, f(&|r| Some(r.create_index_s))),
            (
                "(c) inverted file tables + btree".into(),
                red,
                f(&|r| Some(r.inverted_build_s)),
            ),
        ],
        true,
    )?;
    plot(
        &out.join("size.png"),
        "Index bytes per 1,000 frames",
        "bytes / 1,000 frames",
        &[
            (
                "pgmotion vocabtree index".into(),
                blue,
                f(&|r| Some(r.index_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            (
                "(c) inverted file (postings, btree, df, norms)".into(),
                red,
                f(&|r| Some(r.inverted_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            (
                "(b) frames table, bit(39)".into(),
                green,
                f(&|r| Some(r.hamming_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            (
                "heap (pose[] column)".into(),
                purple,
                f(&|r| Some(r.heap_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            ("(d) thesis, 8 KB".into(), grey, f(&|_| Some(8192.0))),
        ],
        true,
    )?;
    plot(
        &out.join("insert.png"),
        "COPY throughput (log-log)",
        "frames per second",
        &[
            (
                "COPY into the vocabtree-indexed table".into(),
                blue,
                f(&|r| Some(r.copy_indexed_frames as f64 / r.copy_indexed_s.max(1e-9))),
            ),
            (
                "COPY, no index".into(),
                purple,
                f(&|r| Some(r.copy_plain_frames as f64 / r.copy_plain_s.max(1e-9))),
            ),
            ("(d) thesis, 60 frames/s".into(), grey, f(&|_| Some(60.0))),
        ],
        true,
    )?;
    Ok(())
}
