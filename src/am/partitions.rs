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
//!
//! Foreign-table partitions (postgres_fdw shards) are searched on their
//! servers, with the same summed statistics ([`super::shards`]).
//! `ORDER BY poses <=> q` on a parent ranks each partition's scan with the
//! library's statistics ([`statement_statistics`], [`super::scan`]).
//! `motion_locate` on a parent searches every partition and shard with the
//! library's summed counts ([`super::locate`]).

use pgmotion_core::features::sets::FeatureSet;
use pgmotion_core::index::statistics::{Counts, Statistics};
use pgmotion_core::scoring::rank_key;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::heap::{open_target, open_through_parent, rel_name, statement_key, Target};
use super::ranking::QueryClip;
use super::shards::{literal, Shard};
use crate::pose::{raise, Cue, Pose};

/// Whether the relation is a partitioned table.
pub fn is_partitioned(oid: pg_sys::Oid) -> bool {
    // SAFETY: a catalog lookup.
    unsafe { pg_sys::get_rel_relkind(oid) == pg_sys::RELKIND_PARTITIONED_TABLE as std::ffi::c_char }
}

/// The leaf partitions of a partitioned table: the local ones, each with
/// its vocabtree index, and the postgres_fdw shards.
pub struct Library {
    /// The parent's name, for messages.
    pub name: String,
    pub parts: Vec<Target>,
    pub shards: Vec<Shard>,
    features: Option<FeatureSet>,
    caller: &'static str,
}

/// Opens every local leaf partition's index over `features` and describes
/// every foreign one (a shard).
pub fn open(parent: pg_sys::Oid, features: Option<FeatureSet>, caller: &'static str) -> Library {
    open_library(parent, features, caller, true)
}

fn open_library(parent: pg_sys::Oid, features: Option<FeatureSet>, caller: &'static str, privileges: bool) -> Library {
    let leaves = leaf_partitions(parent);
    let name = super::heap::rel_name_of(parent);
    if leaves.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{caller}: partitioned table \"{name}\" has no partitions"),
        );
    }
    let (mut parts, mut shards) = (Vec::new(), Vec::new());
    for (oid, kind) in leaves {
        if kind == pg_sys::RELKIND_FOREIGN_TABLE as std::ffi::c_char {
            shards.push(super::shards::describe(oid, &name, caller));
        } else {
            parts.push(if privileges {
                open_target(Some(oid), features, caller)
            } else {
                open_through_parent(Some(oid), features, caller)
            });
        }
    }
    Library {
        name,
        parts,
        shards,
        features,
        caller,
    }
}

/// What `ORDER BY poses <=> q` and `<=>` on a partitioned parent score
/// with: the library's summed statistics, and a local partition's index
/// (for its tree), if there is one.
#[derive(Clone)]
pub struct Summed {
    pub statistics: std::rc::Rc<Statistics>,
    pub tree_index: Option<pg_sys::Oid>,
    /// A shard of the library (its partition's name), if it has any.
    pub shard: Option<String>,
}

type SummedKey = (pg_sys::Oid, Option<FeatureSet>, (u32, u32, u32, u32));

thread_local! {
    /// The statement's sums, by (parent, features): the partitions' scans
    /// ask with their index's features, `<=>` row by row with none, in
    /// turn, so one slot would gather again at each switch.
    static SUMMED: std::cell::RefCell<Vec<(SummedKey, Summed)>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The library statistics of `parent` over `features`, gathered once a
/// statement (every partition's scan of one `ORDER BY` scores with the
/// same sum, and a row-by-row `<=>` with it too). The caller's privileges
/// are those on the parent, checked by the executor: the partitions'
/// indexes are read without checking them again.
pub fn statement_statistics(parent: pg_sys::Oid, features: Option<FeatureSet>, caller: &'static str) -> Summed {
    let key = (parent, features, statement_key());
    let found = SUMMED.with(|c| {
        let mut c = c.borrow_mut();
        c.retain(|(k, _)| k.2 == key.2);
        c.iter().find(|(k, _)| *k == key).map(|(_, s)| s.clone())
    });
    if let Some(found) = found {
        return found;
    }
    let library = open_library(parent, features, caller, false);
    let summed = Summed {
        statistics: std::rc::Rc::new(library.statistics()),
        // SAFETY: an open index.
        tree_index: library.parts.first().map(|t| unsafe { (*t.index).rd_id }),
        shard: library.shards.first().map(|s| s.partition.clone()),
    };
    SUMMED.with(|c| c.borrow_mut().push((key, summed.clone())));
    summed
}

/// Whether `table` is a leaf partition of `parent` (at any depth).
pub fn is_leaf_of(parent: pg_sys::Oid, table: pg_sys::Oid) -> bool {
    // SAFETY: a catalog lookup.
    let partition = unsafe { pg_sys::get_rel_relispartition(table) };
    partition && leaf_partitions(parent).iter().any(|l| l.0 == table)
}

/// Every leaf partition of a partitioned table (under any depth of
/// partitioned ones), by OID, with its relkind; from the relation cache's
/// partition descriptors (detached partitions left out).
fn leaf_partitions(parent: pg_sys::Oid) -> Vec<(pg_sys::Oid, std::ffi::c_char)> {
    let mut leaves = Vec::new();
    let mut todo = vec![parent];
    while let Some(oid) = todo.pop() {
        // SAFETY: relation-cache lookups; each partitioned table is opened
        // with a share lock, kept to the end of the transaction.
        unsafe {
            let rel = pg_sys::relation_open(oid, pg_sys::AccessShareLock as i32);
            let desc = pg_sys::RelationGetPartitionDesc(rel, true);
            for i in 0..(*desc).nparts as usize {
                let child = *(*desc).oids.add(i);
                if *(*desc).is_leaf.add(i) {
                    leaves.push((child, pg_sys::get_rel_relkind(child)));
                } else {
                    todo.push(child);
                }
            }
            pg_sys::relation_close(rel, pg_sys::NoLock as i32);
        }
    }
    leaves.sort_by_key(|l| l.0.to_u32());
    leaves
}

/// The pose values of a query clip, as an SQL `pose[]` expression.
pub(super) fn query_sql(query: &QueryClip) -> String {
    let values: Vec<String> = query
        .poses
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let pose = match query.cues.get(i) {
                Some(&code) => Pose(p, Cue::of(code)),
                None => Pose::plain(p),
            };
            pose.datum_bits().to_string()
        })
        .collect();
    format!("'{{{}}}'::pg_catalog.int8[]::pose[]", values.join(","))
}

/// Statistics as an SQL `bytea` expression.
pub(super) fn bytes_sql(bytes: &[u8]) -> String {
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    format!("pg_catalog.decode('{hex}', 'hex')")
}

impl Library {
    pub(super) fn features_sql(&self) -> String {
        self.features.map_or("NULL::text".into(), |f| literal(&f.to_string()))
    }

    /// The sum of every partition's and shard's statistics, and, for `key`,
    /// that clip's poses (read where it lives: through the parent for a
    /// local partition, in its shard otherwise). Shards are asked all at
    /// once, the local partitions read while they answer.
    fn gather(&self, key: Option<i64>, parent: pg_sys::Oid, kind: Counts) -> (Statistics, Option<QueryClip>) {
        let features = self.features_sql();
        let sql: Vec<String> = self
            .shards
            .iter()
            .map(|s| {
                let table = format!("{}::regclass", literal(&s.remote));
                let poses = key.map_or("NULL::bigint[]".into(), |k| {
                    format!("motion_clip_poses({table}, {k})::pg_catalog.int8[]")
                });
                format!(
                    "SELECT motion_index_statistics({table}, {features}, statistics => '{}'), {poses}",
                    kind.name()
                )
            })
            .collect();
        let mut local: Vec<(String, Statistics)> = Vec::new();
        let mut local_query = None;
        let answers = super::shards::exchange(
            &self.shards,
            &self.name,
            self.caller,
            &sql,
            "statistics bytea, poses bigint[]",
            |r| Ok((r.get::<Vec<u8>>(1)?.unwrap_or_default(), r.get::<Vec<Option<i64>>>(2)?)),
            || {
                for t in &self.parts {
                    // SAFETY: open indexes.
                    local.push((unsafe { rel_name(t.index) }, unsafe {
                        super::statistics::counts_of_index(t.index, kind)
                    }));
                }
                if let (Some(k), Some(t)) = (key, self.parts.first()) {
                    // SAFETY: an open target; the key is looked up through the parent.
                    local_query = unsafe { super::search::clip_row_poses(t, k, Some(parent), self.caller) };
                }
            },
        );
        let mut sum: Option<(String, Statistics)> = None;
        let mut add = |what: String, s: Statistics| {
            sum = Some(match sum.take() {
                None => (what, s),
                Some((first, total)) => match total.add(&s) {
                    Ok(t) => (first, t),
                    Err(_) => raise(
                        PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                        format!(
                            "{}: the partitions of \"{}\" are indexed over different trees ({what} differs from {first}); create their indexes on one vocabulary, WITH (tree = name)",
                            self.caller, self.name
                        ),
                    ),
                },
            });
        };
        for (index, s) in local {
            add(format!("index \"{index}\""), s);
        }
        let mut query = local_query.map(|p| super::search::clip_of_poses(&p, key.unwrap_or(0), self.caller));
        for (shard, rows) in self.shards.iter().zip(answers) {
            let (bytes, poses) = rows.into_iter().next().unwrap_or_default();
            add(
                format!("shard {}'s index", shard.partition),
                super::statistics::decode_counts(&bytes, kind, self.caller),
            );
            if let Some(values) = poses.filter(|_| query.is_none()) {
                let poses: Vec<Pose> = values
                    .into_iter()
                    .map(|v| Pose::from_datum_bits(v.unwrap_or(0) as u64))
                    .collect();
                query = Some(super::search::clip_of_poses(&poses, key.unwrap_or(0), self.caller));
            }
        }
        if let (Some(k), None) = (key, &query) {
            raise(
                PgSqlErrorCode::ERRCODE_NO_DATA_FOUND,
                format!("{}: no clip with key {k} in table \"{}\"", self.caller, self.name),
            );
        }
        (sum.expect("at least one partition").1, query)
    }

    /// The sum of the partitions' and shards' statistics.
    pub fn statistics(&self) -> Statistics {
        self.counts(Counts::Clips)
    }

    /// The sum of the partitions' and shards' counts of that kind.
    pub fn counts(&self, kind: Counts) -> Statistics {
        self.gather(None, pg_sys::InvalidOid, kind).0
    }

    /// The poses of the clip with this key, and the sum of the statistics.
    pub fn clip(&self, key: i64, parent: pg_sys::Oid) -> (QueryClip, Statistics) {
        let (s, q) = self.gather(Some(key), parent, Counts::Clips);
        (q.expect("found, or an ERROR"), s)
    }

    /// The best `k` visible clips of all partitions and shards (all of them
    /// for `None`), best first, each scored with `statistics` (the sum of
    /// the partitions' and shards' when `None`).
    pub fn rank(&self, query: &QueryClip, k: Option<usize>, statistics: Option<&[u8]>) -> Vec<(i64, f64)> {
        let own;
        let s = match statistics {
            Some(s) => s,
            None => {
                own = self.statistics().encode();
                &own
            }
        };
        let sql: Vec<String> = self
            .shards
            .iter()
            .map(|shard| {
                format!(
                    "SELECT clip_id, score FROM motion_similar({}, {}::regclass, k => {}, features => {}, statistics => {})",
                    query_sql(query),
                    literal(&shard.remote),
                    k.map_or("NULL::int".into(), |k| k.to_string()),
                    self.features_sql(),
                    bytes_sql(s)
                )
            })
            .collect();
        let mut all: Vec<(i64, f64)> = Vec::new();
        let answers = super::shards::exchange(
            &self.shards,
            &self.name,
            self.caller,
            &sql,
            "clip_id bigint, score double precision",
            |r| Ok((r.get::<i64>(1)?.unwrap_or(0), r.get::<f64>(2)?.unwrap_or(f64::NAN))),
            || {
                for t in &self.parts {
                    all.extend(super::search::rank(t, query, k, Some(s)));
                }
            },
        );
        all.extend(answers.into_iter().flatten());
        all.sort_by(|a, b| rank_key(a.1).cmp(&rank_key(b.1)).then(a.0.cmp(&b.0)));
        if let Some(k) = k {
            all.truncate(k);
        }
        all
    }

    /// The score of `clip` against `query` under statistics `s`: with a
    /// local partition's tree, or else computed by the first shard.
    pub fn score(&self, query: Array<Pose>, clip: Array<Pose>, s: &Statistics) -> f64 {
        let caller = self.caller;
        if let Some(t) = self.parts.first() {
            return super::search::score_with_statistics(t, query, clip, s);
        }
        let (q, c) = (
            super::ranking::query_clip(query, caller),
            super::ranking::query_clip(clip, caller),
        );
        let shard = &self.shards[..1];
        let sql = format!(
            "SELECT motion_score({}::regclass, {}, {}, {})",
            literal(&shard[0].remote),
            query_sql(&q),
            query_sql(&c),
            bytes_sql(&s.encode())
        );
        let answers = super::shards::exchange(
            shard,
            &self.name,
            caller,
            &[sql],
            "score double precision",
            |r| Ok(r.get::<f64>(1)?.unwrap_or(f64::NAN)),
            || {},
        );
        answers.into_iter().flatten().next().unwrap_or(f64::NAN)
    }
}
