//! Global statistics (issue 16): an index's N and N_i as bytes
//! (`motion_index_statistics`), their sum over indexes on one vocabulary
//! (`motion_statistics_sum`, an aggregate), and searches that score with
//! statistics passed in (`motion_similar(…, statistics => s)`,
//! `motion_score(index, q, clip, s)`), so that partitions or shards
//! searched one by one with the sum of their statistics give exactly the
//! scores of one index over all their clips.
//!
//! A search with statistics scores every clip of the index from its node
//! counts under the given weights (w_i = ln(N/N_i) of the statistics; the
//! clip norms with them too), so its cost grows with the index, not with
//! the query (no pruning). Statistics of another tree are an ERROR: only
//! indexes on one vocabulary (`WITH (tree = name)`) add up.

use pgmotion_core::index::statistics::{tree_fingerprint, Counts, Restated, Statistics};
use pgmotion_core::vocabtree::VocabTree;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::heap::{open_target, rel_name};
use super::ranking::Candidates;
use super::reader::Contents;
use super::view::IndexStatistics;
use crate::pose::raise;

/// Statistics from bytes, or an ERROR saying what is wrong.
pub fn decode(bytes: &[u8], what: &str) -> Statistics {
    Statistics::decode(bytes).unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_DATA_CORRUPTED, format!("{what}: {e}")))
}

/// Counts of that kind from bytes, or an ERROR saying what is wrong.
pub fn decode_counts(bytes: &[u8], kind: Counts, what: &str) -> Statistics {
    Statistics::decode_counts(bytes, kind)
        .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_DATA_CORRUPTED, format!("{what}: {e}")))
}

/// The kind of counts an argument names: `'clips'` or `'units'`.
pub fn parse_counts(s: Option<&str>, what: &str) -> Counts {
    match s.map(|s| s.trim().to_ascii_lowercase()).as_deref() {
        Some("units") => Counts::Units,
        Some("clips") => Counts::Clips,
        _ => raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "{what}: statistics must be 'units' or 'clips' (got {})",
                s.map_or("NULL".to_string(), |s| format!("'{s}'"))
            ),
        ),
    }
}

/// An index's counts of that kind: [`of_index`] for clips; for units U and
/// U_i of its postings (the index read whole).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn counts_of_index(index: pg_sys::Relation, kind: Counts) -> Statistics {
    match kind {
        Counts::Clips => of_index(index),
        Counts::Units => {
            let contents = super::reader::read_contents(index);
            let (clips, node_clips) = pgmotion_core::locate::unit_counts(&contents.postings, contents.tree.nodes.len());
            Statistics {
                tree: tree_fingerprint(&contents.tree),
                clips,
                node_clips,
            }
        }
    }
}

/// Checks that statistics count over this index's tree.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn check_tree(index: pg_sys::Relation, tree: &VocabTree, s: &Statistics, what: &str) {
    if s.tree != tree_fingerprint(tree) || s.node_clips.len() != tree.nodes.len() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "{what}: the statistics count over another tree than index \"{}\"'s ({} nodes, {:016x}; the statistics: {} nodes, {:016x}); indexes share statistics when they share a vocabulary (WITH (tree = name))",
                rel_name(index),
                tree.nodes.len(),
                tree_fingerprint(tree),
                s.node_clips.len(),
                s.tree
            ),
        );
    }
}

/// Every clip of `contents` scored against the query's node counts with
/// the statistics `s` (checked by the caller): as the index scores with its
/// own statistics, bit for bit, but with N and N_i of `s`.
pub fn candidates(contents: &Contents, s: &Statistics, query: &[(u32, u64)]) -> Candidates {
    // The clips' norms under the statistics are kept with the index's
    // state for the next search with the same statistics (a shard or a
    // partition is sent the same sum search after search).
    let fingerprint = pgmotion_core::index::statistics::fingerprint(s);
    let kept = contents
        .given_norms
        .borrow()
        .as_ref()
        .filter(|(f, _)| *f == fingerprint)
        .map(|(_, norms)| norms.clone());
    let src = match kept {
        Some(norms) => Restated::with_norms(&contents.postings, s, norms),
        None => {
            let src = Restated::new(&contents.postings, s, |d| contents.postings.counts(d));
            *contents.given_norms.borrow_mut() = Some((fingerprint, src.norms()));
            src
        }
    };
    Candidates::score_source(contents, &src, query)
}

/// An index's statistics: N, N_i of every node of its tree (the clips
/// present, pending ones included, as its searches count them), and the
/// tree's fingerprint.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn of_index(index: pg_sys::Relation) -> Statistics {
    let st = IndexStatistics::of(index);
    let tree = st.tree();
    Statistics {
        tree: tree_fingerprint(tree),
        clips: st.num_clips(),
        node_clips: (0..tree.nodes.len() as u32).map(|i| st.node_clips(i)).collect(),
    }
}

/// The index's statistics ([`of_index`]) as bytes; for a table, of its
/// vocabtree index over `features`; for a partitioned table, the sum over
/// its partitions and shards (what a search of it scores with). With
/// `statistics => 'units'`, the unit counts U, U_i instead (what
/// `motion_locate` weighs with by default), in their own bytes (magic
/// `PGMU`, refused where N, N_i are expected).
#[pg_extern(stable, parallel_restricted)]
fn motion_index_statistics(
    index: Option<pgrx::PgRelation>,
    features: default!(Option<&str>, "NULL"),
    statistics: default!(Option<&str>, "'clips'"),
) -> Option<Vec<u8>> {
    const WHAT: &str = "motion_index_statistics";
    let index = index?;
    let features = features.map(|f| crate::feature_sets::parse_features_argument(f, WHAT));
    let kind = parse_counts(statistics, WHAT);
    if super::partitions::is_partitioned(index.oid()) {
        return Some(
            super::partitions::open(index.oid(), features, WHAT)
                .counts(kind)
                .encode_counts(kind),
        );
    }
    let t = open_target(Some(index.oid()), features, WHAT);
    // SAFETY: an open index.
    Some(unsafe { counts_of_index(t.index, kind) }.encode_counts(kind))
}

/// Counts of either kind from bytes, or an ERROR.
fn decode_any(bytes: &[u8], what: &str) -> (Counts, Statistics) {
    Statistics::decode_any(bytes)
        .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_DATA_CORRUPTED, format!("{what}: {e}")))
}

/// The statistics of the union of two indexes' clips (same tree); the
/// transition function of `motion_statistics_sum`.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_statistics_add(a: &[u8], b: &[u8]) -> Vec<u8> {
    const WHAT: &str = "motion_statistics_sum";
    let (kind, a) = decode_any(a, WHAT);
    let b = decode_counts(b, kind, WHAT);
    a.add(&b)
        .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE, format!("{WHAT}: {e}")))
        .encode_counts(kind)
}

/// What statistics hold: N, the number of nodes, the tree's fingerprint.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_statistics_info(
    statistics: &[u8],
) -> TableIterator<'static, (name!(clips, i64), name!(nodes, i32), name!(tree, String))> {
    let (_, s) = decode_any(statistics, "motion_statistics_info");
    TableIterator::once((s.clips as i64, s.node_clips.len() as i32, format!("{:016x}", s.tree)))
}

pgrx::extension_sql!(
    r#"
CREATE AGGREGATE motion_statistics_sum(bytea) (
    SFUNC = motion_statistics_add, STYPE = bytea, COMBINEFUNC = motion_statistics_add, PARALLEL = SAFE
);
COMMENT ON AGGREGATE motion_statistics_sum(bytea) IS
  'the sum of indexes'' statistics (motion_index_statistics) over one vocabulary: N and N_i of the union of their clips';
"#,
    name = "motion_statistics_sum",
    requires = [motion_statistics_add]
);
