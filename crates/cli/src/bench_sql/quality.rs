//! Quality on the labelled sets: the SQL path, the inverted file and the in-memory evaluations.

use super::*;

pub(super) fn metrics_of(
    rankings: &[(String, Vec<Option<String>>)],
    labels_count: &HashMap<String, usize>,
) -> (usize, f64, f64, f64) {
    let (mut n, mut rs, mut ap, mut p10) = (0usize, 0.0, 0.0, 0.0);
    for (label, ranked) in rankings {
        let r = labels_count[label] - 1;
        let rel: Vec<bool> = ranked.iter().map(|l| l.as_deref() == Some(label.as_str())).collect();
        if let Some(m) = query_metrics(&rel, r) {
            n += 1;
            rs += m.rank_score;
            ap += m.average_precision;
            p10 += m.p_at_10;
        }
    }
    let d = n.max(1) as f64;
    (n, rs / d, ap / d, p10 / d)
}

pub(super) fn quality(
    c: &mut postgres::Client,
    args: &Args,
    sources: &[Source],
    rep: &mut Report,
) -> Result<(), String> {
    // The SQL paths on the first dataset (bandai, or synthetic).
    let ds = sources[0].dataset.clone();
    let set: Vec<usize> = (0..sources.len()).filter(|&i| sources[i].dataset == ds).collect();
    log(&format!("quality: SQL paths on {ds} ({} clips)", set.len()));
    create_clip_table(c, "q_clips")?;
    let gen: Vec<GenClip> = set
        .iter()
        .map(|&i| GenClip {
            src: i,
            poses: sources[i].poses.clone(),
        })
        .collect();
    copy_clips(c, "q_clips", sources, &gen, 0..gen.len())?;
    exec(
        c,
        "CREATE INDEX q_idx ON q_clips USING vocabtree (poses); ANALYZE q_clips",
    )?;
    let mut count: HashMap<String, usize> = HashMap::new();
    for s in &gen {
        if let Some(l) = &sources[s.src].label {
            *count.entry(l.clone()).or_default() += 1;
        }
    }
    let label_of: HashMap<i64, Option<String>> = (0..gen.len())
        .map(|k| (k as i64 + 1, sources[gen[k].src].label.clone()))
        .collect();
    let queries: Vec<usize> = (0..gen.len())
        .filter(|&k| {
            sources[gen[k].src]
                .label
                .as_ref()
                .map(|l| count[l] >= 5)
                .unwrap_or(false)
        })
        .collect();
    // pgmotion: motion_similar by key, leave-one-out.
    let mut rank_pg = Vec::new();
    let t = Instant::now();
    for &k in &queries {
        let id = k as i64 + 1;
        let rows = c
            .query(
                "SELECT clip_id FROM motion_similar($1::bigint, 'q_idx'::regclass)",
                &[&id],
            )
            .map_err(|e| db_err("motion_similar", e))?;
        let ranked: Vec<Option<String>> = rows
            .iter()
            .map(|r| r.get::<_, i64>(0))
            .filter(|&x| x != id)
            .map(|x| label_of[&x].clone())
            .collect();
        rank_pg.push((sources[gen[k].src].label.clone().unwrap(), ranked));
    }
    let ms = 1000.0 * t.elapsed().as_secs_f64() / queries.len().max(1) as f64;
    let (n, rs, ap, p10) = metrics_of(&rank_pg, &count);
    rep.quality.push(Quality {
        method: "pgmotion (vocabtree index, motion_similar)".into(),
        dataset: ds.clone(),
        path: "SQL".into(),
        queries: n,
        rank_score: rs,
        map: ap,
        p_at_10: p10,
        ms_per_query: ms,
    });
    // Exhaustive motion_score: the same scores by construction; check the top 10 of a few.
    let mut same = 0;
    let checks = queries.len().min(5);
    for &k in queries.iter().take(checks) {
        let id = k as i64 + 1;
        let a: Vec<f64> = c
            .query(
                "SELECT score FROM motion_similar($1::bigint, 'q_idx'::regclass) LIMIT 10",
                &[&id],
            )
            .map_err(|e| db_err("motion_similar", e))?
            .iter()
            .map(|r| r.get(0))
            .collect();
        let b: Vec<f64> = c
            .query("SELECT motion_score('q_idx'::regclass, (SELECT poses FROM q_clips WHERE id = $1), poses) s FROM q_clips ORDER BY s, id LIMIT 10", &[&id])
            .map_err(|e| db_err("motion_score", e))?
            .iter()
            .map(|r| r.get(0))
            .collect();
        if a.len() == b.len() && a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9) {
            same += 1;
        }
    }
    rep.notes.push(format!("Exhaustive `ORDER BY motion_score(...)` gave the same top-10 scores as `motion_similar` (to 1e-9; clips with equal scores may swap) on {same} of {checks} {ds} queries checked: it is the oracle of the same score, so its quality is pgmotion's."));
    // Inverted file.
    let (bt, _) = build_inverted(c, "q_clips", "q")?;
    let mut rank_inv = Vec::new();
    let t = Instant::now();
    let all_ids: Vec<i64> = (1..=gen.len() as i64).collect();
    for &k in &queries {
        let id = k as i64 + 1;
        let text = pose_text(&gen[k].poses);
        let rows = c
            .query(&inverted_sql("q", None), &[&text])
            .map_err(|e| db_err("inverted file", e))?;
        let mut seen: HashSet<i64> = HashSet::new();
        let mut ranked: Vec<Option<String>> = Vec::new();
        for r in &rows {
            let x: i64 = r.get(0);
            seen.insert(x);
            if x != id {
                ranked.push(label_of[&x].clone());
            }
        }
        for &x in &all_ids {
            if !seen.contains(&x) && x != id {
                ranked.push(label_of[&x].clone());
            }
        }
        rank_inv.push((sources[gen[k].src].label.clone().unwrap(), ranked));
    }
    let ms = 1000.0 * t.elapsed().as_secs_f64() / queries.len().max(1) as f64;
    let (n, rs, ap, p10) = metrics_of(&rank_inv, &count);
    rep.quality.push(Quality {
        method: "exact-pose inverted file (postings + btree)".into(),
        dataset: ds.clone(),
        path: "SQL".into(),
        queries: n,
        rank_score: rs,
        map: ap,
        p_at_10: p10,
        ms_per_query: ms,
    });
    rep.notes
        .push(format!("The SQL inverted file over {ds} built in {bt:.2} s."));
    write_all(args, rep)?;
    // In memory, per labelled dataset.
    let mut dsets: Vec<String> = sources.iter().map(|s| s.dataset.clone()).collect();
    dsets.dedup();
    for d in dsets {
        let clips: Vec<EvalClip> = sources
            .iter()
            .filter(|s| s.dataset == d && s.label.is_some())
            .map(|s| EvalClip {
                key: s.key.clone(),
                label: s.label.clone().unwrap(),
                poses: s.poses.clone(),
            })
            .collect();
        for (m, name) in [
            (Method::Tree, "vocabulary tree (core, in memory)"),
            (Method::Flat, "flat vocabulary (core, in memory)"),
            (Method::NearestNeighbour, "Hamming NN voting (core, in memory)"),
        ] {
            let t = Instant::now();
            let cfg = EvalConfig {
                method: m,
                ..Default::default()
            };
            let r = evaluate(&clips, &cfg);
            let a = &r.query_average;
            log(&format!(
                "eval {d} {name}: {:.1} % rank score in {:.1} s",
                100.0 * a.rank_score,
                t.elapsed().as_secs_f64()
            ));
            rep.quality.push(Quality {
                method: name.into(),
                dataset: d.clone(),
                path: "memory".into(),
                queries: a.queries,
                rank_score: a.rank_score,
                map: a.map,
                p_at_10: a.p_at_10,
                ms_per_query: a.query_ms,
            });
        }
        write_all(args, rep)?;
    }
    Ok(())
}
