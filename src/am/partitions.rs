//! A partitioned table searched as one library (issue 16, item 3):
//! `motion_similar(q, 'clips', k => 20)` and `motion_score('clips', q, c)`
//! on a partitioned parent search the vocabtree index of every leaf
//! partition (over the features asked for), scoring each with the **sum**
//! of their statistics ([`super::statistics`]), and merge the results into
//! one ranking: the scores, and the top k, that one index over all the
//! partitions' rows would give. The partitions' indexes must share a
//! vocabulary (`CREATE INDEX … WITH (tree = name)` on each, or on the
//! parent, which creates it on every partition); otherwise, and for a
//! partition without a vocabtree index, an ERROR says which.
//!
//! Privileges and row-level security are each partition's (the caller
//! needs SELECT on every partition, and a partition's policies filter its
//! clips), which is stricter than a query through the parent.
//! Foreign-table partitions (postgres_fdw shards) are not searched yet.

use pgmotion_core::features::sets::FeatureSet;
use pgmotion_core::index::statistics::Statistics;
use pgmotion_core::scoring::rank_key;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::heap::{open_target, rel_name, Target};
use crate::pose::raise;

/// Whether the relation is a partitioned table.
pub fn is_partitioned(oid: pg_sys::Oid) -> bool {
    // SAFETY: a catalog lookup.
    unsafe { pg_sys::get_rel_relkind(oid) == pg_sys::RELKIND_PARTITIONED_TABLE as std::ffi::c_char }
}

/// The leaf partitions of a partitioned table, each with its vocabtree
/// index, and the sum of their statistics.
pub struct Library {
    pub parts: Vec<Target>,
    pub statistics: Statistics,
}

/// Opens every leaf partition's index over `features` and sums their
/// statistics.
pub fn open(parent: pg_sys::Oid, features: Option<FeatureSet>, caller: &str) -> Library {
    let leaves: Vec<(pg_sys::Oid, i8)> = Spi::connect(|c| {
        c.select(
            "SELECT p.relid, c.relkind::text FROM pg_catalog.pg_partition_tree($1) p
               JOIN pg_catalog.pg_class c ON c.oid OPERATOR(pg_catalog.=) p.relid
              WHERE p.isleaf ORDER BY p.relid",
            None,
            &[parent.into()],
        )
        .map(|rows| {
            rows.map(|r| {
                let oid = r.get::<pg_sys::Oid>(1).ok().flatten().unwrap_or(pg_sys::InvalidOid);
                let kind = r.get::<String>(2).ok().flatten().unwrap_or_default();
                (oid, kind.bytes().next().unwrap_or(0) as i8)
            })
            .collect()
        })
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, format!("{caller}: {e}")));
    let name = super::heap::rel_name_of(parent);
    if leaves.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{caller}: partitioned table \"{name}\" has no partitions"),
        );
    }
    let mut parts = Vec::with_capacity(leaves.len());
    let mut statistics: Option<Statistics> = None;
    for (oid, kind) in leaves {
        if kind == pg_sys::RELKIND_FOREIGN_TABLE as i8 {
            raise(
                PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
                format!("{caller}: partition {oid:?} of \"{name}\" is a foreign table; searching foreign partitions is not supported yet"),
            );
        }
        let t = open_target(Some(oid), features, caller);
        // SAFETY: an open index.
        let s = unsafe { super::statistics::of_index(t.index) };
        statistics = Some(match statistics {
            None => s,
            Some(sum) => sum.add(&s).unwrap_or_else(|_| {
                raise(
                    PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                    format!(
                        "{caller}: the partitions of \"{name}\" are indexed over different trees (\"{}\" differs from \"{}\"); create their indexes on one vocabulary, WITH (tree = name)",
                        // SAFETY: open indexes.
                        unsafe { rel_name(t.index) },
                        unsafe { rel_name(parts.first().map_or(t.index, |p: &Target| p.index)) },
                    ),
                )
            }),
        });
        parts.push(t);
    }
    Library {
        parts,
        statistics: statistics.expect("at least one partition"),
    }
}

impl Library {
    /// The best `k` visible clips of all partitions (all of them for
    /// `None`), best first, each partition scored with `statistics` (the
    /// partitions' sum when `None`).
    pub fn rank(
        &self,
        query: &super::ranking::QueryClip,
        k: Option<usize>,
        statistics: Option<&[u8]>,
    ) -> Vec<(i64, f64)> {
        let own = self.statistics.encode();
        let s = statistics.unwrap_or(&own);
        let mut all: Vec<(i64, f64)> = Vec::new();
        for t in &self.parts {
            all.extend(super::search::rank(t, query, k, Some(s)));
        }
        all.sort_by(|a, b| rank_key(a.1).cmp(&rank_key(b.1)).then(a.0.cmp(&b.0)));
        if let Some(k) = k {
            all.truncate(k);
        }
        all
    }
}
