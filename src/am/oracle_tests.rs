//! In-database tests of the access method against the core: on real clips
//! (../shared/data, when present) `motion_similar` must give exactly the
//! ranking of the core's exhaustive reference scorer with the index's own
//! tree, and the scores of `motion_score`; on synthetic clips (always),
//! `motion_similar(..., k => k)` must give exactly the first k of the
//! exhaustive `motion_score` ranking of the visible rows, with pending
//! clips and deletes.

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use pgmotion_core::dataset::Dataset;
    use pgmotion_core::scoring::reference_scores;
    use pgmotion_core::segment::units;
    use pgmotion_core::Pose;
    use pgrx::prelude::*;
    use std::path::Path;

    fn data_dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data")
    }

    /// The poses of a dataset's clips, in the order of its labels.csv.
    fn dataset(name: &str) -> Option<Vec<Vec<Pose>>> {
        let set = Dataset::open(&data_dir().join(name))?;
        let rows = set.labels().unwrap_or_else(|e| panic!("{name}: {e}"));
        let clips = rows
            .iter()
            .map(|row| {
                let clip = set
                    .load_clip(row)
                    .unwrap_or_else(|e| panic!("{name}/{}: {e}", row.file));
                pgmotion_core::features::extract_poses(&clip.motion)
            })
            .collect();
        Some(clips)
    }

    use crate::pose::pose_array_sql as pose_array;

    /// An index's own tree, read back from its pages.
    fn index_tree(index: &str) -> std::rc::Rc<pgmotion_core::vocabtree::VocabTree> {
        let oid = Spi::get_one::<pg_sys::Oid>(&format!("SELECT '{index}'::regclass::oid"))
            .unwrap()
            .unwrap();
        unsafe {
            let rel = pg_sys::index_open(oid, pg_sys::AccessShareLock as i32);
            let c = crate::am::reader::read_contents(rel);
            pg_sys::index_close(rel, pg_sys::AccessShareLock as i32);
            c.tree.clone()
        }
    }

    fn check_dataset(name: &str, table: &str) {
        let Some(clips) = dataset(name) else {
            eprintln!("note: {} absent, oracle test on {name} skipped", data_dir().display());
            return;
        };
        Spi::run(&format!("CREATE TABLE {table} (id bigint PRIMARY KEY, poses pose[])")).unwrap();
        for (i, c) in clips.iter().enumerate() {
            Spi::run(&format!("INSERT INTO {table} VALUES ({}, {})", i + 1, pose_array(c))).unwrap();
        }
        Spi::run(&format!("CREATE INDEX {table}_idx ON {table} USING vocabtree (poses)")).unwrap();
        let tree = index_tree(&format!("{table}_idx"));
        let db: Vec<Option<Vec<(Pose, u32)>>> = clips.iter().map(|c| Some(units(c, false))).collect();
        let step = (clips.len() / 40).max(1);
        for q in (0..clips.len()).step_by(step) {
            let want = reference_scores(&*tree, &db, &units(&clips[q], false));
            let mut want: Vec<(i64, f64)> = want.iter().enumerate().map(|(i, &s)| (i as i64 + 1, s)).collect();
            want.sort_by(|a, b| {
                pgmotion_core::scoring::rank_key(a.1)
                    .cmp(&pgmotion_core::scoring::rank_key(b.1))
                    .then(a.0.cmp(&b.0))
            });
            let got: Vec<(i64, f64)> = Spi::connect(|c| {
                c.select(&format!("SELECT clip_id, score FROM motion_similar((SELECT poses FROM {table} WHERE id = {}), '{table}_idx')", q + 1), None, &[])
                    .unwrap()
                    .map(|r| (r.get::<i64>(1).unwrap().unwrap(), r.get::<f64>(2).unwrap().unwrap()))
                    .collect()
            });
            assert_eq!(got.len(), want.len(), "{name}: query {q}: every clip is ranked");
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g.1 - w.1).abs() < 1e-9,
                    "{name}: query {}: rank {k}: score {} vs reference {}",
                    q + 1,
                    g.1,
                    w.1
                );
            }
            // Same order, up to clips whose scores tie within 1e-9.
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                if g.0 != w.0 {
                    assert!(
                        (g.1 - w.1).abs() < 1e-9,
                        "{name}: query {}: rank {k}: clip {} vs reference {}",
                        q + 1,
                        g.0,
                        w.0
                    );
                }
            }
            let oracle = Spi::get_one::<i64>(&format!(
                "SELECT count(*) FROM (SELECT row_number() OVER () AS n, * FROM motion_similar((SELECT poses FROM {table} WHERE id = {q1}), '{table}_idx')) a
                 JOIN (SELECT row_number() OVER (ORDER BY round(s::numeric, 9), id) AS n, id, s FROM
                         (SELECT id, motion_score('{table}_idx', (SELECT poses FROM {table} WHERE id = {q1}), poses) s FROM {table}) x) b
                 ON a.n = b.n WHERE a.clip_id <> b.id OR abs(a.score - b.s) > 1e-9",
                q1 = q + 1
            ))
            .unwrap()
            .unwrap();
            assert_eq!(
                oracle,
                0,
                "{name}: query {}: motion_similar disagrees with motion_score",
                q + 1
            );
        }
    }

    #[pg_test]
    fn oracle_bandai_namco() {
        check_dataset("bandai-namco-1", "oracle_bandai");
    }

    #[pg_test]
    fn oracle_hdm05() {
        check_dataset("hdm05-train", "oracle_hdm05");
    }

    /// `(id, motion_score)` of every row of the table visible to the
    /// statement, in the ranking order: score on the core's 1e-12 grid,
    /// then id.
    fn exhaustive(table: &str, index: &str, query: &str) -> Vec<(i64, f64)> {
        let mut all: Vec<(i64, f64)> = Spi::connect(|c| {
            c.select(
                &format!("SELECT id, motion_score('{index}', ({query}), poses) FROM {table}"),
                None,
                &[],
            )
            .unwrap()
            .map(|r| (r.get::<i64>(1).unwrap().unwrap(), r.get::<f64>(2).unwrap().unwrap()))
            .collect()
        });
        all.sort_by(|a, b| {
            pgmotion_core::scoring::rank_key(a.1)
                .cmp(&pgmotion_core::scoring::rank_key(b.1))
                .then(a.0.cmp(&b.0))
        });
        all
    }

    fn similar(sql: &str) -> Vec<(i64, f64)> {
        Spi::connect(|c| {
            c.select(sql, None, &[])
                .unwrap()
                .map(|r| (r.get::<i64>(1).unwrap().unwrap(), r.get::<f64>(2).unwrap().unwrap()))
                .collect()
        })
    }

    /// motion_similar with k (both forms) against the exhaustive ranking.
    fn check_top_k(table: &str, index: &str, stage: &str) {
        let n = Spi::get_one::<i64>(&format!("SELECT count(*) FROM {table}"))
            .unwrap()
            .unwrap() as usize;
        for qid in [3i64, 17, 41, 77] {
            let query = format!("SELECT poses FROM {table} WHERE id = {qid}");
            let want = exhaustive(table, index, &query);
            assert_eq!(want.len(), n);
            for k in [0usize, 1, 10, 100, n + 5] {
                let by_poses = similar(&format!(
                    "SELECT clip_id, score FROM motion_similar(({query}), '{index}', k => {k})"
                ));
                let by_key = similar(&format!(
                    "SELECT clip_id, score FROM motion_similar({qid}, '{index}', {k})"
                ));
                let top = &want[..k.min(n)];
                for (form, got) in [("poses", &by_poses), ("key", &by_key)] {
                    assert_eq!(
                        got.iter().map(|g| g.0).collect::<Vec<_>>(),
                        top.iter().map(|w| w.0).collect::<Vec<_>>(),
                        "{stage}: query {qid}, k = {k}, by {form}: clip ids differ from the motion_score ranking"
                    );
                    for (g, w) in got.iter().zip(top) {
                        assert!(
                            (g.1 - w.1).abs() < 1e-9,
                            "{stage}: query {qid}, k = {k}: clip {}: score {} vs motion_score {}",
                            g.0,
                            g.1,
                            w.1
                        );
                    }
                }
            }
            // Without k: every visible clip, the same order.
            let all = similar(&format!("SELECT clip_id, score FROM motion_similar({qid}, '{index}')"));
            assert_eq!(
                all.iter().map(|g| g.0).collect::<Vec<_>>(),
                want.iter().map(|w| w.0).collect::<Vec<_>>(),
                "{stage}: query {qid}, no k"
            );
        }
    }

    /// Synthetic clips: poses from a few hundred values (so clips share
    /// nodes and scores spread over (0, 2]), and exact duplicates (ties).
    fn synthetic_clips(table: &str, from: i64, to: i64) {
        Spi::run(&format!(
            "INSERT INTO {table} SELECT g, ARRAY(SELECT (abs(hashint8(g % 97 * 1000 + f)) % 400)::bigint::bit(39)::pose
                                                 FROM generate_series(1, 6 + (g % 11)::int) f)
               FROM generate_series({from}, {to}) g"
        ))
        .unwrap();
    }

    /// Runs `check(table, index, stage)` on 300 synthetic clips with a
    /// fresh index, then with 120 pending clips, after deletes that make the
    /// first k of the index invisible (query 17's duplicates, same id mod 97),
    /// and after REINDEX with pending clips. `extra` runs after the index is
    /// created.
    fn stages(table: &str, extra: &str, check: fn(&str, &str, &str)) {
        stages_of(table, extra, synthetic_clips, check)
    }

    /// [`stages`] with clips inserted by `insert(table, from, to)`.
    fn stages_of(table: &str, extra: &str, synthetic_clips: fn(&str, i64, i64), check: fn(&str, &str, &str)) {
        let index = format!("{table}_idx");
        Spi::run(&format!("CREATE TABLE {table} (id bigint PRIMARY KEY, poses pose[])")).unwrap();
        synthetic_clips(table, 1, 300);
        Spi::run(&format!("CREATE INDEX {index} ON {table} USING vocabtree (poses)")).unwrap();
        if !extra.is_empty() {
            Spi::run(extra).unwrap();
        }
        check(table, &index, "fresh index");
        synthetic_clips(table, 301, 420);
        check(table, &index, "with 120 pending clips");
        Spi::run(&format!(
            "DELETE FROM {table} WHERE id % 97 = 17 AND id <> 17 OR id % 5 = 0"
        ))
        .unwrap();
        check(table, &index, "after deletes");
        Spi::run(&format!("REINDEX INDEX {index}")).unwrap();
        synthetic_clips(table, 2000, 2040);
        check(table, &index, "after REINDEX, with pending clips");
    }

    /// k = 0, 1, 10, 100 and more than the clips, by poses and by key,
    /// against exhaustive motion_score: on a fresh index, with pending
    /// clips, with deleted clips still in the index (the search must skip
    /// them and go on until k visible ones), and after REINDEX (rolled-back
    /// inserts and VACUUM, which need transactions of their own, are in
    /// tests/regress/sql/topk.sql).
    #[pg_test]
    fn oracle_top_k() {
        stages("topk", "", check_top_k);
    }

    /// k = 100 through the pruned search too (a ranking prunes while k is
    /// at most 1/8 of the clips): 1,000 clips, then 200 pending, then
    /// deletes of a tenth.
    #[pg_test]
    fn oracle_top_k_pruned() {
        Spi::run("CREATE TABLE topkp (id bigint PRIMARY KEY, poses pose[])").unwrap();
        synthetic_clips("topkp", 1, 1000);
        Spi::run("CREATE INDEX topkp_idx ON topkp USING vocabtree (poses)").unwrap();
        check_top_k("topkp", "topkp_idx", "1,000 clips");
        synthetic_clips("topkp", 1001, 1200);
        check_top_k("topkp", "topkp_idx", "with 200 pending clips");
        Spi::run("DELETE FROM topkp WHERE id % 10 = 3 AND id <> 3").unwrap();
        check_top_k("topkp", "topkp_idx", "after deletes");
    }

    /// Every clip has pose P and one has nothing else: P's leaf is reached
    /// by every clip (w = 0), so that clip's norm is 0 and it scores 1,
    /// ranking 11th behind the query's family, in no list of the query's
    /// nodes. The pruned search must decline (the backend keeps that answer
    /// beside the weights: asked twice, in place and by the operator).
    #[pg_test]
    fn oracle_top_k_leaf_of_every_clip() {
        Spi::run(
            "CREATE TABLE fullleaf (id bigint PRIMARY KEY, poses pose[]);
             INSERT INTO fullleaf SELECT g, ARRAY[
                 ((g % 40) * 2 * 2654435761 % 274877906944 + 1)::bigint::bit(39)::pose,
                 (((g % 40) * 2 + 1) * 2654435761 % 274877906944 + 1)::bigint::bit(39)::pose,
                 274877906944::bigint::bit(39)::pose, 274877906944::bigint::bit(39)::pose]
               FROM generate_series(1, 400) g;
             INSERT INTO fullleaf VALUES (401, ARRAY(SELECT 274877906944::bigint::bit(39)::pose
                                                     FROM generate_series(1, 3)));
             CREATE INDEX fullleaf_idx ON fullleaf USING vocabtree (poses);",
        )
        .unwrap();
        let query = "SELECT poses FROM fullleaf WHERE id = 1";
        let want = exhaustive("fullleaf", "fullleaf_idx", query);
        let at = want.iter().position(|w| w.0 == 401).unwrap();
        assert!(at < 20 && want[at].1 == 1.0, "clip 401: {:?} at {at}", want[at]);
        let want: Vec<i64> = want[..20].iter().map(|w| w.0).collect();
        for round in 0..2 {
            let got = similar(&format!(
                "SELECT clip_id, score FROM motion_similar(({query}), 'fullleaf_idx', k => 20)"
            ));
            assert_eq!(
                got.iter().map(|g| g.0).collect::<Vec<_>>(),
                want,
                "k => 20, round {round}"
            );
            let got = similar(&format!(
                "SELECT id, poses <=> ({query}) FROM fullleaf ORDER BY poses <=> ({query}) LIMIT 20"
            ));
            assert_eq!(got.iter().map(|g| g.0).collect::<Vec<_>>(), want, "<=>, round {round}");
        }
    }

    /// More than 65,536 clips: clip ordinals past 16 bits in the posting
    /// lists (a number a heap TID of offset 0 would have), with pending
    /// clips (searched in place: 1/4 of 70,000 clips is the budget),
    /// checked by motion_index_check.
    #[pg_test]
    fn oracle_many_clips() {
        Spi::run(
            "CREATE TABLE many (id bigint PRIMARY KEY, poses pose[]);
             INSERT INTO many SELECT g, ARRAY[(abs(hashint8(g)) % 3000)::bigint::bit(39)::pose,
                                             (abs(hashint8(g + 1)) % 3000)::bigint::bit(39)::pose]
               FROM generate_series(1, 70000) g;
             CREATE INDEX many_idx ON many USING vocabtree (poses);",
        )
        .unwrap();
        let check = |stage: &str| {
            for qid in [5i64, 69_999, 70_050] {
                let query = format!("SELECT poses FROM many WHERE id = {qid}");
                if Spi::get_one::<i64>(&format!("SELECT count(*) FROM many WHERE id = {qid}")).unwrap() == Some(0) {
                    continue;
                }
                let want = exhaustive("many", "many_idx", &query);
                let got = similar(&format!(
                    "SELECT clip_id, score FROM motion_similar(({query}), 'many_idx', k => 10)"
                ));
                assert_eq!(
                    got.iter().map(|g| g.0).collect::<Vec<_>>(),
                    want[..10].iter().map(|w| w.0).collect::<Vec<_>>(),
                    "{stage}: query {qid}"
                );
            }
        };
        check("70,000 clips");
        // Then 100 pending copies of clip 5 (query 70,050 is one).
        Spi::run(
            "INSERT INTO many SELECT g, (SELECT poses FROM many WHERE id = 5) FROM generate_series(70001, 70100) g",
        )
        .unwrap();
        check("with 100 pending clips");
        Spi::run("SELECT motion_index_check('many_idx')").unwrap();
    }

    #[pg_test(error = "motion_similar: k must be at least 0 (or NULL for every clip), not -1")]
    fn top_k_negative() {
        Spi::run("CREATE TABLE topk_neg (id bigint PRIMARY KEY, poses pose[])").unwrap();
        synthetic_clips("topk_neg", 1, 20);
        Spi::run("CREATE INDEX ON topk_neg USING vocabtree (poses)").unwrap();
        Spi::run("SELECT * FROM motion_similar(1, k => -1)").unwrap();
    }

    /// The plan of a query, one line per row.
    fn plan(sql: &str) -> String {
        Spi::connect(|c| {
            c.select(&format!("EXPLAIN (COSTS OFF) {sql}"), None, &[])
                .unwrap()
                .map(|r| r.get::<String>(1).unwrap().unwrap())
                .collect::<Vec<_>>()
                .join("\n")
        })
    }

    /// `ORDER BY poses <=> q LIMIT k` (with a filter on another column, and
    /// through a join) against the exhaustive ranking of the rows the same
    /// WHERE keeps, whatever plan the planner picks (with its estimate of
    /// 0.5 % for `id % 3 = 1` it may sort the few rows it expects), and with
    /// index scans off (a sort over `<=>` computed row by row): the same
    /// rows, ties in key order through the index. Without a filter, or with
    /// one it estimates keeps most rows, the plan is an index scan.
    fn check_operator(table: &str, index: &str, stage: &str) {
        let n = Spi::get_one::<i64>(&format!("SELECT count(*) FROM {table}"))
            .unwrap()
            .unwrap() as usize;
        for qid in [3i64, 17, 41] {
            let query = format!("SELECT poses FROM {table} WHERE id = {qid}");
            let want = exhaustive(table, index, &query);
            let kept: Vec<(i64, f64)> = want.iter().copied().filter(|w| w.0 % 3 == 1).collect();
            for k in [1usize, 10, 100, n + 5] {
                let cases = [
                    (
                        format!("SELECT id, poses <=> ({query}) FROM {table} ORDER BY poses <=> ({query}) LIMIT {k}"),
                        &want,
                        "no filter",
                    ),
                    (
                        format!("SELECT id, poses <=> ({query}) FROM {table} WHERE id % 3 = 1 ORDER BY poses <=> ({query}) LIMIT {k}"),
                        &kept,
                        "filter",
                    ),
                    (
                        format!(
                            "SELECT c.id, c.poses <=> ({query}) FROM {table} c JOIN {table}_assets a ON a.clip_id = c.id
                              WHERE a.studio = 'north' ORDER BY c.poses <=> ({query}) LIMIT {k}"
                        ),
                        &kept,
                        "join",
                    ),
                ];
                for (sql, expected, what) in cases {
                    let top = &expected[..k.min(expected.len())];
                    for indexscan in ["on", "off"] {
                        Spi::run(&format!("SET LOCAL enable_indexscan = {indexscan}")).unwrap();
                        let got = similar(&sql);
                        let ids = |v: &[(i64, f64)]| v.iter().map(|g| g.0).collect::<Vec<_>>();
                        if plan(&sql).contains(&format!("Index Scan using {index}")) {
                            // Ties broken by key, as the exhaustive ranking.
                            assert_eq!(
                                ids(&got),
                                ids(top),
                                "{stage}: query {qid}, k = {k}, {what}: ids differ from the motion_score ranking"
                            );
                        } else {
                            // A sort on the score alone: ties in any order,
                            // but each clip with its own exhaustive score.
                            assert_eq!(got.len(), top.len(), "{stage}: query {qid}, k = {k}, {what}, sorted");
                            let mut seen = std::collections::HashSet::new();
                            for g in &got {
                                let own = want.iter().find(|w| w.0 == g.0).expect("a row of the table");
                                assert!(
                                    seen.insert(g.0) && (own.1 - g.1).abs() < 1e-9,
                                    "{stage}: {what}, sorted: clip {}",
                                    g.0
                                );
                            }
                        }
                        for (g, w) in got.iter().zip(top) {
                            assert!(
                                (g.1 - w.1).abs() < 1e-9,
                                "{stage}: query {qid}, k = {k}, {what}: clip {}: <=> {} vs motion_score {}",
                                g.0,
                                g.1,
                                w.1
                            );
                        }
                    }
                    Spi::run("RESET enable_indexscan").unwrap();
                }
            }
            for sql in [
                format!("SELECT id FROM {table} ORDER BY poses <=> ({query}) LIMIT 10"),
                // A filter the planner estimates keeps most rows.
                format!("SELECT id FROM {table} WHERE id > 20 ORDER BY poses <=> ({query}) LIMIT 10"),
            ] {
                let p = plan(&sql);
                assert!(
                    p.contains(&format!("Index Scan using {index} on {table}")),
                    "{stage}: not an index scan on {index}:\n{p}"
                );
            }
        }
    }

    /// The ordering operator, at the stages of [`oracle_top_k`].
    #[pg_test]
    fn oracle_operator() {
        stages(
            "opk",
            "CREATE TABLE opk_assets (clip_id bigint PRIMARY KEY, studio text);
             INSERT INTO opk_assets SELECT g, CASE WHEN g % 3 = 1 THEN 'north' ELSE 'south' END
               FROM generate_series(1, 3000) g;
             ANALYZE opk; ANALYZE opk_assets;",
            check_operator,
        );
    }

    /// Synthetic clips whose poses carry motion cues (as
    /// `motion_cued_poses_from_bvh` gives them): the poses of
    /// [`synthetic_clips`], each frame with a cue code of its own.
    fn cued_clips(table: &str, from: i64, to: i64) {
        Spi::run(&format!(
            "INSERT INTO {table} SELECT g, ARRAY(SELECT ((abs(hashint8(g % 97 * 1000 + f)) % 400)::bigint
                                                  | ((abs(hashint8(g % 97 * 7 + f / 3)) % 99 + 1)::bigint << 39))::pose
                                                 FROM generate_series(1, 6 + (g % 11)::int) f ORDER BY f)
               FROM generate_series({from}, {to}) g"
        ))
        .unwrap();
    }

    /// The enhanced options of [`oracle_enhanced`].
    fn enhanced_params() -> pgmotion_core::enhanced::EnhancedParams {
        pgmotion_core::enhanced::EnhancedParams {
            weights: [1.0, 0.5, 1.0, 1.0],
            dtw_weight: 2.0,
            ..Default::default()
        }
    }

    /// An index with `enhanced` scoring: motion_similar (k and no k, by
    /// poses and by key) and the operator against the exhaustive
    /// motion_score, and — while no row is deleted — the scores against the
    /// core's `EnhancedIndex` built here from the rows with the index's own
    /// tree, so that a search quietly scoring as the thesis (or dropping
    /// the cues, the order of the frames, or the alignment) fails.
    fn check_enhanced(table: &str, index: &str, stage: &str) {
        check_top_k(table, index, stage);
        check_operator(table, index, stage);
        if stage.contains("delete") || stage.contains("REINDEX") {
            return;
        }
        let tree = index_tree(index);
        let rows: Vec<(i64, Vec<i64>)> = Spi::connect(|c| {
            c.select(
                &format!(
                    "SELECT id, ARRAY(SELECT p::bigint FROM unnest(poses) WITH ORDINALITY u(p, o) ORDER BY o)
                       FROM {table} ORDER BY id"
                ),
                None,
                &[],
            )
            .unwrap()
            .map(|r| {
                (
                    r.get::<i64>(1).unwrap().unwrap(),
                    r.get::<Vec<i64>>(2).unwrap().unwrap(),
                )
            })
            .collect()
        });
        let p = enhanced_params();
        let frames = |bits: &[i64]| -> (Vec<Pose>, Vec<u8>) {
            let poses = bits.iter().map(|&b| Pose::from_bits_truncate(b as u64)).collect();
            let cues = bits.iter().map(|&b| ((b as u64 >> 39) - 1) as u8).collect();
            (poses, cues)
        };
        let mut core = pgmotion_core::enhanced::EnhancedIndex::new(&p);
        for (_, bits) in &rows {
            let (poses, cues) = frames(bits);
            core.insert(pgmotion_core::enhanced::clip_words(&tree, &poses, &cues, &p));
        }
        core.refresh();
        for qid in [3i64, 41] {
            let (_, qbits) = rows.iter().find(|r| r.0 == qid).unwrap();
            let (poses, cues) = frames(qbits);
            let want = core.scores(&pgmotion_core::enhanced::clip_words(&tree, &poses, &cues, &p));
            let got = similar(&format!("SELECT clip_id, score FROM motion_similar({qid}, '{index}')"));
            assert_eq!(got.len(), rows.len(), "{stage}: query {qid}: every clip ranked");
            for (id, score) in got {
                let d = rows.iter().position(|r| r.0 == id).unwrap();
                let w = crate::am::ranking::returned_enhanced_score(want[d]);
                assert!(
                    (score - w).abs() < 1e-9,
                    "{stage}: query {qid}: clip {id}: SQL {score} vs the core's enhanced score {w}"
                );
            }
        }
    }

    /// `WITH (scoring = 'enhanced')`, set by ALTER INDEX after the build
    /// (the enhanced options take effect at the next search), at the stages
    /// of [`oracle_top_k`]: motion_similar, the operator and motion_score
    /// agree, and match the core's enhanced score.
    #[pg_test]
    fn oracle_enhanced() {
        stages_of(
            "enh",
            "ALTER INDEX enh_idx SET (scoring = 'enhanced', weights = '1,0.5,1,1', dtw_weight = 2);
             CREATE TABLE enh_assets (clip_id bigint PRIMARY KEY, studio text);
             INSERT INTO enh_assets SELECT g, CASE WHEN g % 3 = 1 THEN 'north' ELSE 'south' END
               FROM generate_series(1, 3000) g;
             ANALYZE enh; ANALYZE enh_assets;",
            cued_clips,
            check_enhanced,
        );
    }

    /// A thesis index set to enhanced scores otherwise, and set back to
    /// thesis scores as before (bad options: tests/regress/sql/enhanced.sql).
    #[pg_test]
    fn enhanced_options() {
        Spi::run("CREATE TABLE eo (id bigint PRIMARY KEY, poses pose[])").unwrap();
        cued_clips("eo", 1, 60);
        Spi::run("CREATE INDEX eo_idx ON eo USING vocabtree (poses)").unwrap();
        let score = || {
            Spi::get_one::<f64>("SELECT motion_score('eo_idx', (SELECT poses FROM eo WHERE id = 3), (SELECT poses FROM eo WHERE id = 5))")
                .unwrap()
                .unwrap()
        };
        let thesis = score();
        Spi::run("ALTER INDEX eo_idx SET (scoring = 'enhanced')").unwrap();
        let enhanced = score();
        assert!(
            (thesis - enhanced).abs() > 1e-6,
            "enhanced scoring changes the score ({thesis})"
        );
        Spi::run("ALTER INDEX eo_idx SET (scoring = 'thesis')").unwrap();
        assert_eq!(score(), thesis);
    }
}
