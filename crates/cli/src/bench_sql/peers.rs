//! The peers in plain SQL: the exact-pose inverted file (peer c) and per-frame Hamming NN (peer b).

use super::*;

/// Builds `{p}_post (pose, clip_id, cnt)` under a btree, `{p}_df` and
/// `{p}_norm` from `table`; returns seconds and bytes.
pub(super) fn build_inverted(c: &mut postgres::Client, table: &str, p: &str) -> Result<(f64, i64), String> {
    let t = exec(
        c,
        &format!(
            "DROP TABLE IF EXISTS {p}_post, {p}_df, {p}_norm;
             CREATE TABLE {p}_post AS SELECT u::bigint AS pose, id AS clip_id, count(*)::int AS cnt
               FROM {table}, unnest(poses) u GROUP BY 1, 2;
             CREATE INDEX {p}_post_pose ON {p}_post (pose, clip_id, cnt);
             CREATE TABLE {p}_df AS SELECT pose, count(*)::int AS df FROM {p}_post GROUP BY pose;
             ALTER TABLE {p}_df ADD PRIMARY KEY (pose);
             CREATE TABLE {p}_norm AS SELECT s.clip_id, sum(s.cnt * ln((SELECT count(*) FROM {table})::float8 / d.df)) AS norm
               FROM {p}_post s JOIN {p}_df d USING (pose) GROUP BY 1;
             ALTER TABLE {p}_norm ADD PRIMARY KEY (clip_id);"
        ),
    )? + exec(c, &format!("VACUUM ANALYZE {p}_post, {p}_df, {p}_norm"))?;
    let b: i64 = c
        .query_one(&format!("SELECT pg_total_relation_size('{p}_post') + pg_total_relation_size('{p}_df') + pg_total_relation_size('{p}_norm')"), &[])
        .map_err(|e| db_err("size", e))?
        .get(0);
    Ok((t, b))
}

/// The inverted file's query: IDF-L1 over the flat vocabulary, clips that
/// share a pose with the query, best first.
pub(super) fn inverted_sql(p: &str, limit: Option<usize>) -> String {
    format!(
        "WITH n AS (SELECT count(*)::float8 AS n FROM {p}_norm),
         q AS (SELECT u::bigint AS pose, count(*)::float8 AS m FROM unnest($1::text::pose[]) u GROUP BY 1),
         qw AS (SELECT q.pose, ln(n.n / d.df) AS lw, q.m * ln(n.n / d.df) AS w FROM q JOIN {p}_df d USING (pose), n),
         qn AS (SELECT pose, lw, w / sum(w) OVER () AS qv FROM qw WHERE w > 0)
         SELECT s.clip_id, 2 - 2 * sum(least(qn.qv, s.cnt * qn.lw / nm.norm)) AS score
         FROM qn JOIN {p}_post s USING (pose) JOIN {p}_norm nm USING (clip_id)
         WHERE nm.norm > 0
         GROUP BY s.clip_id ORDER BY score, s.clip_id {}",
        limit.map(|l| format!("LIMIT {l}")).unwrap_or_default()
    )
}

/// Per-frame Hamming nearest neighbours over `{frames}` (clip_id, pose
/// bit(39)): each distinct query pose finds the frames at the smallest
/// distance and gives its count as votes, split among their clips.
pub(super) fn hamming_sql(frames: &str, limit: usize) -> String {
    format!(
        "WITH q AS (SELECT u::bit(39) AS b, count(*)::float8 AS m FROM unnest($1::text::pose[]) u GROUP BY 1),
         nn AS (SELECT q.m, c.clip_id, count(*) OVER (PARTITION BY q.b) AS k
                FROM q
                CROSS JOIN LATERAL (SELECT min(bit_count(f.pose # q.b)) AS d FROM {frames} f) md
                CROSS JOIN LATERAL (SELECT DISTINCT f.clip_id FROM {frames} f WHERE bit_count(f.pose # q.b) = md.d) c)
         SELECT clip_id, sum(m / k) AS votes FROM nn GROUP BY clip_id ORDER BY votes DESC, clip_id LIMIT {limit}"
    )
}
