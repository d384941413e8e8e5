//! pgmotion: search motion-capture libraries by example, in SQL.
//!
//! This crate is the thin PostgreSQL layer; the algorithms live in the
//! Postgres-free `pgmotion-core` crate (`crates/core`).
//!
//! * [`pose`]: the `pose` type, its operators, casts and operator classes.
//! * [`motion`]: clips (BVH, ASF+AMC) to `pose[]`, segmentation.
//! * [`mapping`]: stored skeleton mappings and `motion_clip_info`.
//! * [`trigger`]: the `motion_extract_poses` trigger.
//! * [`am`]: the `vocabtree` index access method and the search functions
//!   `motion_similar`, `motion_score`, `motion_index_check`.

::pgrx::pg_module_magic!(name, version);

pub mod am;
pub mod excerpt;
pub mod feature_sets;
pub mod mapping;
pub mod motion;
pub mod pose;
pub mod trigger;
pub mod vocabulary;

/// Registers the vocabtree reloptions when the library is loaded.
#[pgrx::pg_guard]
pub extern "C-unwind" fn _PG_init() {
    unsafe { am::options::register() }
    am::build::install_interrupt_hook();
    motion::set_interrupt_hook();
}

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use pgrx::prelude::*;

    #[pg_test]
    fn pose_is_fixed_length_by_value() {
        let row = Spi::get_two::<i16, bool>("SELECT typlen, typbyval FROM pg_type WHERE typname = 'pose'").unwrap();
        assert_eq!(row, (Some(8), Some(true)));
    }

    /// `<~>` equals PostgreSQL's own `bit_count(a::bit(39) # b::bit(39))`.
    #[pg_test]
    fn hamming_matches_bit_count() {
        let mismatches = Spi::get_one::<i64>(
            "WITH r AS (
                 SELECT (floor(random() * 549755813888))::bigint::bit(39) AS a,
                        (floor(random() * 549755813888))::bigint::bit(39) AS b
                 FROM generate_series(1, 100000))
             SELECT count(*) FROM r
             WHERE (a::pose <~> b::pose) <> bit_count(a # b)
                OR (a::pose # b::pose)::bit(39) <> (a # b)
                OR (a::pose & b::pose)::bit(39) <> (a & b)
                OR (a::pose | b::pose)::bit(39) <> (a | b)
                OR (~a::pose)::bit(39) <> ~a
                OR (a::pose = b::pose) <> (a = b)
                OR (a::pose < b::pose) <> (a < b)
                OR pose_count(a::pose) <> bit_count(a)",
        )
        .unwrap();
        assert_eq!(mismatches, Some(0));
    }

    /// DISTINCT and GROUP BY over a million random poses (btree and hash
    /// opclasses, sort and hash plans) give the same counts as over bit(39).
    #[pg_test]
    fn distinct_and_group_by_over_a_million_poses() {
        Spi::run(
            "CREATE TEMP TABLE rp AS
             SELECT b, b::pose AS p FROM (
               SELECT ((floor(random() * 4096))::bigint * 134217728
                       + (floor(random() * 3))::bigint)::bit(39) AS b
               FROM generate_series(1, 1000000)) s;
             ANALYZE rp;",
        )
        .unwrap();
        let by_bit = Spi::get_one::<i64>("SELECT count(DISTINCT b) FROM rp").unwrap();
        for (hashagg, sort) in [("on", "off"), ("off", "on")] {
            Spi::run(&format!("SET enable_hashagg = {hashagg}; SET enable_sort = {sort}")).unwrap();
            let distinct = Spi::get_one::<i64>("SELECT count(*) FROM (SELECT DISTINCT p FROM rp) s").unwrap();
            assert_eq!(distinct, by_bit);
            let groups_differ = Spi::get_one::<i64>(
                "SELECT count(*) FROM
                   (SELECT p::bit(39) AS k, count(*) AS n FROM rp GROUP BY p) a
                   FULL JOIN (SELECT b AS k, count(*) AS n FROM rp GROUP BY b) b USING (k)
                 WHERE a.n IS DISTINCT FROM b.n",
            )
            .unwrap();
            assert_eq!(groups_differ, Some(0));
        }
        Spi::run("RESET enable_hashagg; RESET enable_sort").unwrap();
        // A unique btree index builds over the distinct poses (it would fail
        // on a duplicate), and a hash index answers lookups.
        Spi::run("CREATE TEMP TABLE up AS SELECT DISTINCT p FROM rp; CREATE UNIQUE INDEX ON up (p); CREATE INDEX up_hash ON rp USING hash (p);").unwrap();
        let via_hash = Spi::get_one::<i64>(
            "SET LOCAL enable_seqscan = off; SELECT count(*) FROM rp WHERE p = (SELECT min(p) FROM up)",
        );
        let direct =
            Spi::get_one::<i64>("SELECT count(*) FROM rp WHERE b = (SELECT b FROM rp ORDER BY b LIMIT 1)").unwrap();
        assert_eq!(via_hash.unwrap(), direct);
    }

    /// A hash join on poses finds the same pairs as a join on bit(39).
    #[pg_test]
    fn hash_join_on_poses() {
        Spi::run(
            "CREATE TEMP TABLE a AS SELECT (floor(random() * 300))::bigint::bit(39) AS b FROM generate_series(1, 5000);
             CREATE TEMP TABLE c AS SELECT (floor(random() * 300))::bigint::bit(39) AS b FROM generate_series(1, 5000);
             ANALYZE a; ANALYZE c;
             SET enable_mergejoin = off; SET enable_nestloop = off;",
        )
        .unwrap();
        let plan =
            Spi::get_one::<pgrx::Json>("EXPLAIN (FORMAT JSON) SELECT count(*) FROM a JOIN c ON a.b::pose = c.b::pose")
                .unwrap()
                .unwrap();
        assert!(plan.0.to_string().contains("Hash Join"), "plan: {}", plan.0);
        let by_pose = Spi::get_one::<i64>("SELECT count(*) FROM a JOIN c ON a.b::pose = c.b::pose").unwrap();
        let by_bit = Spi::get_one::<i64>("SELECT count(*) FROM a JOIN c ON a.b = c.b").unwrap();
        assert_eq!(by_pose, by_bit);
    }
}

/// This module is required by `cargo pgrx test` invocations.
/// It must be visible at the root of your extension crate.
#[cfg(test)]
pub mod pg_test {
    pub fn setup(_options: Vec<&str>) {}

    #[must_use]
    pub fn postgresql_conf_options() -> Vec<&'static str> {
        vec![]
    }
}
