//! In-database tests of indexes over a feature subset (`WITH (features =
//! ...)`, issue 14): such an index must give exactly what a whole-body
//! index over the poses projected onto the subset gives (ranking, scores,
//! `motion_score`, `motion_locate`), after the build, with pending clips
//! and with a tree built on the fly; `features =>` must pick the index over
//! that set. The error cases (invalid sets, no matching index, a set
//! changed by ALTER INDEX) are in tests/regress/sql/bodyparts.sql, where
//! their messages are part of the expected output.

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use pgmotion_core::features::sets::FeatureSet;
    use pgmotion_core::formats::{load_bvh, LoadOptions};
    use pgmotion_core::Pose;
    use pgmotion_synth::composed_corpus;
    use pgrx::prelude::*;

    use crate::pose::pose_array_sql as pose_array;

    /// The composed synthetic clips (an upper-body action over a lower-body
    /// one), as poses.
    fn clips() -> Vec<Vec<Pose>> {
        composed_corpus(14, 3)
            .iter()
            .map(|c| {
                let clip = load_bvh(c.bvh.as_bytes(), &LoadOptions::default()).unwrap();
                pgmotion_core::features::extract_poses(&clip.motion)
            })
            .collect()
    }

    /// Rows `from..` of `clips` into `table` (ids from `from + 1`), the
    /// poses projected onto `project` when given.
    fn fill(table: &str, clips: &[Vec<Pose>], from: usize, project: Option<FeatureSet>) {
        for (i, c) in clips.iter().enumerate().skip(from) {
            let c = project.map_or_else(|| c.clone(), |f| f.project_all(c));
            Spi::run(&format!("INSERT INTO {table} VALUES ({}, {})", i + 1, pose_array(&c))).unwrap();
        }
    }

    fn rows(sql: &str) -> Vec<(i64, f64)> {
        Spi::connect(|c| {
            c.select(sql, None, &[])
                .unwrap()
                .map(|r| (r.get::<i64>(1).unwrap().unwrap(), r.get::<f64>(2).unwrap().unwrap()))
                .collect()
        })
    }

    fn intervals(sql: &str) -> Vec<(i64, i32, i32, f64)> {
        Spi::connect(|c| {
            c.select(sql, None, &[])
                .unwrap()
                .map(|r| {
                    (
                        r.get::<i64>(1).unwrap().unwrap(),
                        r.get::<i32>(2).unwrap().unwrap(),
                        r.get::<i32>(3).unwrap().unwrap(),
                        r.get::<f64>(4).unwrap().unwrap(),
                    )
                })
                .collect()
        })
    }

    fn same(stage: &str, what: &str, got: &[(i64, f64)], want: &[(i64, f64)]) {
        assert_eq!(
            got.iter().map(|g| g.0).collect::<Vec<_>>(),
            want.iter().map(|w| w.0).collect::<Vec<_>>(),
            "{stage}: {what}: the ranking differs from the index over projected poses"
        );
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g.1 - w.1).abs() < 1e-12,
                "{stage}: {what}: clip {}: score {} vs {}",
                g.0,
                g.1,
                w.1
            );
        }
    }

    /// The index over `set` on table `fs` against the whole-body index on
    /// `masked` (the same clips projected): motion_similar by poses, by key
    /// and by the table with `features =>`, motion_score and motion_locate.
    fn check_against_masked(
        clips: &[Vec<Pose>],
        set: FeatureSet,
        text: &str,
        index: &str,
        masked_table: &str,
        stage: &str,
    ) {
        let masked = format!("{masked_table}_idx");
        for q in [0usize, 4, 11, 17] {
            let query = pose_array(&clips[q]);
            let projected = pose_array(&set.project_all(&clips[q]));
            let want = rows(&format!("SELECT * FROM motion_similar({projected}, '{masked}')"));
            assert_eq!(want.len(), clips.len().min(want.len()));
            let by_poses = rows(&format!("SELECT * FROM motion_similar({query}, '{index}')"));
            same(stage, &format!("query {q} by poses"), &by_poses, &want);
            let by_key = rows(&format!("SELECT * FROM motion_similar({}, '{index}', k => 10)", q + 1));
            let want_key = rows(&format!("SELECT * FROM motion_similar({}, '{masked}', k => 10)", q + 1));
            same(stage, &format!("query {q} by key"), &by_key, &want_key);
            let by_table = rows(&format!(
                "SELECT * FROM motion_similar({query}, 'fs', k => 10, features => '{text}')"
            ));
            same(
                stage,
                &format!("query {q} by table and features"),
                &by_table,
                &want[..10],
            );
            let scores = rows(&format!(
                "SELECT a.id, motion_score('{index}', {query}, a.poses) - motion_score('{masked}', {projected}, b.poses)
                   FROM fs a JOIN {masked_table} b USING (id) ORDER BY a.id"
            ));
            assert!(
                scores.iter().all(|s| s.1.abs() < 1e-12),
                "{stage}: query {q}: motion_score differs: {scores:?}"
            );
            let excerpt = &clips[q][10..40];
            let located = intervals(&format!(
                "SELECT * FROM motion_locate({}, '{index}', k => 5)",
                pose_array(excerpt)
            ));
            let want_located = intervals(&format!(
                "SELECT * FROM motion_locate({}, '{masked}', k => 5)",
                pose_array(&set.project_all(excerpt))
            ));
            assert_eq!(located.len(), want_located.len(), "{stage}: query {q}: motion_locate");
            for (g, w) in located.iter().zip(&want_located) {
                assert_eq!((g.0, g.1, g.2), (w.0, w.1, w.2), "{stage}: query {q}: motion_locate");
                assert!((g.3 - w.3).abs() < 1e-12, "{stage}: query {q}: motion_locate score");
            }
        }
        let check = Spi::get_one::<String>(&format!("SELECT motion_index_check('{index}')"))
            .unwrap()
            .unwrap();
        assert!(check.starts_with("ok"), "{stage}: motion_index_check: {check}");
    }

    #[pg_test]
    fn subset_index_equals_masked_index() {
        let clips = clips();
        assert!(clips.len() >= 27, "{} composed clips", clips.len());
        let upper = FeatureSet::parse("upper_body").unwrap();
        let legs = FeatureSet::parse("F15-F26,F31").unwrap();
        let half = clips.len() * 2 / 3;
        Spi::run("CREATE TABLE fs (id bigint PRIMARY KEY, poses pose[])").unwrap();
        Spi::run("CREATE TABLE fs_upper_masked (id bigint PRIMARY KEY, poses pose[])").unwrap();
        Spi::run("CREATE TABLE fs_legs_masked (id bigint PRIMARY KEY, poses pose[])").unwrap();
        fill("fs", &clips[..half], 0, None);
        fill("fs_upper_masked", &clips[..half], 0, Some(upper));
        fill("fs_legs_masked", &clips[..half], 0, Some(legs));
        Spi::run("CREATE INDEX fs_whole ON fs USING vocabtree (poses)").unwrap();
        Spi::run("CREATE INDEX fs_upper ON fs USING vocabtree (poses) WITH (features = 'upper_body')").unwrap();
        Spi::run("CREATE INDEX fs_legs ON fs USING vocabtree (poses) WITH (features = 'F15-F26, F31')").unwrap();
        Spi::run("CREATE INDEX fs_upper_masked_idx ON fs_upper_masked USING vocabtree (poses)").unwrap();
        Spi::run("CREATE INDEX fs_legs_masked_idx ON fs_legs_masked USING vocabtree (poses)").unwrap();
        let some = &clips[..half];
        check_against_masked(some, upper, "upper_body", "fs_upper", "fs_upper_masked", "built");
        check_against_masked(some, legs, "F15-F26,F31", "fs_legs", "fs_legs_masked", "built");
        // Inserted after the build: pending entries, projected on the way in.
        fill("fs", &clips, half, None);
        fill("fs_upper_masked", &clips, half, Some(upper));
        fill("fs_legs_masked", &clips, half, Some(legs));
        check_against_masked(&clips, upper, "upper_body", "fs_upper", "fs_upper_masked", "pending");
        check_against_masked(&clips, legs, "F15 - F26 , f31", "fs_legs", "fs_legs_masked", "pending");
        // The set has an effect: the whole-body index ranks otherwise.
        let q = pose_array(&clips[4]);
        let whole = rows(&format!("SELECT * FROM motion_similar({q}, 'fs_whole')"));
        let up = rows(&format!("SELECT * FROM motion_similar({q}, 'fs_upper')"));
        assert_ne!(
            whole.iter().map(|r| r.0).collect::<Vec<_>>(),
            up.iter().map(|r| r.0).collect::<Vec<_>>(),
            "an upper_body index ranks exactly as the whole-body one"
        );
        // No features named: the table's whole-body index.
        let by_table = rows(&format!("SELECT * FROM motion_similar({q}, 'fs')"));
        same("default", "the table without features", &by_table, &whole);
        let named_whole = rows(&format!(
            "SELECT * FROM motion_similar({q}, 'fs', features => 'F1-F39')"
        ));
        same("default", "features => F1-F39", &named_whole, &whole);
    }

    /// Created on an empty table and then filled: the tree is built in
    /// memory from the (projected) pending entries, and stored once the
    /// index is large enough; either way the same as over projected poses.
    #[pg_test]
    fn subset_index_filled_after_creation() {
        let clips = clips();
        let upper = FeatureSet::parse("upper_body").unwrap();
        Spi::run("CREATE TABLE fs (id bigint PRIMARY KEY, poses pose[])").unwrap();
        Spi::run("CREATE TABLE fs_masked (id bigint PRIMARY KEY, poses pose[])").unwrap();
        Spi::run(
            "CREATE INDEX fs_upper ON fs USING vocabtree (poses) WITH (features = 'upper_body', autobuild_pages = 0)",
        )
        .unwrap();
        Spi::run("CREATE INDEX fs_masked_idx ON fs_masked USING vocabtree (poses) WITH (autobuild_pages = 0)").unwrap();
        fill("fs", &clips, 0, None);
        fill("fs_masked", &clips, 0, Some(upper));
        check_against_masked(&clips, upper, "upper_body", "fs_upper", "fs_masked", "provisional tree");
        // Stored by an insert once past autobuild_pages.
        Spi::run("ALTER INDEX fs_upper SET (autobuild_pages = 1)").unwrap();
        Spi::run("ALTER INDEX fs_masked_idx SET (autobuild_pages = 1)").unwrap();
        Spi::run(&format!("INSERT INTO fs VALUES (1000, {})", pose_array(&clips[0]))).unwrap();
        Spi::run(&format!(
            "INSERT INTO fs_masked VALUES (1000, {})",
            pose_array(&upper.project_all(&clips[0]))
        ))
        .unwrap();
        let stored = Spi::get_one::<String>("SELECT motion_index_check('fs_upper')")
            .unwrap()
            .unwrap();
        assert!(
            stored.starts_with("ok") && !stored.contains("provisional") && stored.contains("features upper_body"),
            "no tree stored: {stored}"
        );
        let q = pose_array(&clips[7]);
        let got = rows(&format!("SELECT * FROM motion_similar({q}, 'fs_upper')"));
        let want = rows(&format!(
            "SELECT * FROM motion_similar({}, 'fs_masked_idx')",
            pose_array(&upper.project_all(&clips[7]))
        ));
        same("stored by insert", "query 7", &got, &want);
    }
}
