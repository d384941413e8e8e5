//! The search functions `motion_similar` and `motion_score`.
//!
//! The query's `(node, n_i)` list is scored against the index as read by
//! [`super::reader`] by the core's `FastScorer`, which touches only the
//! nodes the query reaches. The result is exactly the core's score, with
//! the statistics of the clips present.
//!
//! # Visibility and privileges
//!
//! Results are verified against the heap in rank order, in growing batches,
//! with the query's snapshot (following HOT chains): rows rolled back,
//! deleted, or not yet visible never appear. The caller needs SELECT on the
//! table (or on its key and pose columns); with row-level security on, the
//! keys the caller may see are read through SQL, so policies apply.

use pgmotion_core::vocabtree::VocabTree;
use pgmotion_core::Pose as CorePose;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::heap::{open_target, rls_keys, sql_names, KeyFetcher, Target};
use super::meta::read_meta;
use super::ranking::{query_clip, QueryClip, Ranking};
use super::reader::Interlock;
use super::view::IndexStatistics;
use crate::pose::{raise, Pose};

// ---------------------------------------------------------------------------
// motion_similar

/// The result of a search: the best visible clips, best first, already
/// verified against the heap (see [`rank`]).
pub struct Ranked {
    rows: std::collections::VecDeque<(i64, f64)>,
}

impl Iterator for Ranked {
    type Item = (i64, f64);
    fn next(&mut self) -> Option<(i64, f64)> {
        self.rows.pop_front()
    }
}

/// Ranks the clips of the index against the query and returns the best
/// `k` visible ones (all of them for `None`), best first.
///
/// The clips come from a [`Ranking`]: for a small `k` the best by exact
/// pruning (only the clips the posting lists of the query's most
/// selective nodes reach are scored), otherwise every clip scored and the
/// best taken by a partial selection. The `k` best are verified against
/// the heap; when some of them turn out invisible to the snapshot
/// (deleted, rolled back, not yet committed) or hidden by row-level
/// security, the next best are taken, as many as are still missing,
/// until `k` visible clips are found or none is left.
/// So the heap is visited for the clips returned plus those found
/// invisible, and nothing else.
///
/// Reader interlock: a search trusts the visibility map for clips it read
/// from the index, so VACUUM must not mark a heap page all-visible (after
/// removing dead tuples whose entries it deleted) while a search that read
/// those entries is still verifying. A search holds a share lock on the
/// metapage's page lock from before reading the index until its last clip
/// is verified, which is before it returns its first row: an idle cursor
/// or a set-returning function in the select list left half-read holds
/// nothing. `ambulkdelete`, when it removed entries, waits for the
/// searches in progress with a momentary exclusive lock before the heap's
/// second pass can run.
///
/// On a standby there is no such interlock (replay takes no heavyweight
/// locks, and may replay a VACUUM and a later insert that reuses a TID while
/// a search verifies), so there every clip is fetched from the heap and its
/// key compared, and the visibility map is not used.
pub fn rank(t: &Target, query: &QueryClip, k: Option<usize>, statistics: Option<&[u8]>) -> Ranked {
    unsafe {
        let mut interlock = Interlock::take(t.index);
        let t0 = std::time::Instant::now();
        let meta = read_meta(t.index);
        let t1 = t0.elapsed();
        let mut ranking = Ranking::new(t.index, Some(query));
        if let Some(s) = statistics {
            ranking = ranking.with_statistics(super::statistics::decode(s, "motion_similar"), "motion_similar");
        }
        let want = k.unwrap_or(usize::MAX);
        let allowed = rls_keys(t, meta.pk_attnum);
        let mut rows = std::collections::VecDeque::new();
        let mut visited = 0usize;
        let mut t2 = None;
        let heap = t.heap;
        let snapshot = pg_sys::GetActiveSnapshot();
        let mut vmbuf: pg_sys::Buffer = pg_sys::InvalidBuffer as pg_sys::Buffer;
        {
            let mut f = KeyFetcher::new(heap, meta.pk_attnum, pg_sys::Oid::from(meta.pk_type));
            while rows.len() < want {
                pg_sys::check_for_interrupts!();
                let batch = ranking.next(want - rows.len());
                t2.get_or_insert_with(|| t0.elapsed());
                if batch.is_empty() {
                    break;
                }
                for c in batch {
                    if allowed.as_ref().is_some_and(|a| !a.contains(&c.key)) {
                        continue;
                    }
                    if visited % 4096 == 4095 {
                        pg_sys::check_for_interrupts!();
                    }
                    visited += 1;
                    // No shortcut without the interlock (on a standby).
                    let all_visible = interlock.held()
                        && pg_sys::visibilitymap_get_status(heap, c.tid.block, &mut vmbuf)
                            & pg_sys::VISIBILITYMAP_ALL_VISIBLE as u8
                            != 0;
                    if all_visible || f.key(c.tid, snapshot) == Some(c.key) {
                        rows.push_back((c.key, ranking.score_of(&c)));
                    }
                }
            }
        }
        if vmbuf != pg_sys::InvalidBuffer as pg_sys::Buffer {
            pg_sys::ReleaseBuffer(vmbuf);
        }
        interlock.release();
        let t2 = t2.unwrap_or_else(|| t0.elapsed());
        pgrx::debug1!(
            "motion_similar: metapage read in {:.3} ms, {} clips scored ({}) in {:.3} ms, {} selected and verified ({} heap visits) in {:.3} ms",
            t1.as_secs_f64() * 1e3,
            ranking.scored,
            ranking.path,
            (t2 - t1).as_secs_f64() * 1e3,
            rows.len(),
            visited,
            (t0.elapsed() - t2).as_secs_f64() * 1e3
        );
        Ranked { rows }
    }
}

/// The `k` argument: `None` (all clips) or a count, never negative.
fn top_k(k: Option<i32>) -> Option<usize> {
    match k {
        Some(k) if k < 0 => raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("motion_similar: k must be at least 0 (or NULL for every clip), not {k}"),
        ),
        k => k.map(|k| k as usize),
    }
}

/// A planner support function's request, when it is of the node type
/// `tag` (a support function answers NULL to any other).
fn support_request<T>(request: pgrx::datum::Internal, tag: pg_sys::NodeTag) -> Option<*mut T> {
    let node = request.unwrap()?.cast_mut_ptr::<pg_sys::Node>();
    // SAFETY: the planner passes a node (or NULL).
    (!node.is_null() && unsafe { (*node).type_ } == tag).then(|| node.cast::<T>())
}

/// The planner's row estimate for `motion_similar` (its support function,
/// `SupportRequestRows`): `k` when it is a constant; otherwise the clips of
/// the named index or table (its `reltuples`, kept by CREATE INDEX and
/// VACUUM); otherwise (no index named, or one not yet counted) the
/// function's default of 1000 rows.
#[pg_extern(immutable, parallel_safe)]
fn motion_similar_support(request: pgrx::datum::Internal) -> pgrx::datum::Internal {
    let none = pgrx::datum::Internal::from(Some(pg_sys::Datum::from(0usize)));
    let Some(r) = support_request::<pg_sys::SupportRequestRows>(request, pg_sys::NodeTag::T_SupportRequestRows) else {
        return none;
    };
    unsafe {
        let f = (*r).node;
        if f.is_null() || (*f).type_ != pg_sys::NodeTag::T_FuncExpr {
            return none;
        }
        // Arguments in declaration order, defaults filled in: (query or
        // key, index, k).
        let args = (*f.cast::<pg_sys::FuncExpr>()).args;
        let constant = |i: i32| -> Option<pg_sys::Datum> {
            if args.is_null() || i >= (*args).length {
                return None;
            }
            let a = (*(*args).elements.add(i as usize)).ptr_value.cast::<pg_sys::Node>();
            if a.is_null() || (*a).type_ != pg_sys::NodeTag::T_Const {
                return None;
            }
            let c = a.cast::<pg_sys::Const>();
            (!(*c).constisnull).then_some((*c).constvalue)
        };
        let rows = if let Some(k) = constant(2) {
            Some((k.value() as i32).max(0) as f64)
        } else if let Some(oid) = constant(1) {
            let oid = pg_sys::Oid::from(oid.value() as u32);
            let rel = pg_sys::RelationIdGetRelation(oid);
            if rel.is_null() {
                None
            } else {
                let n = (*(*rel).rd_rel).reltuples as f64;
                pg_sys::RelationClose(rel);
                (n >= 0.0).then_some(n)
            }
        } else {
            None
        };
        match rows {
            Some(n) => {
                (*r).rows = n.max(1.0);
                pgrx::datum::Internal::from(Some(pg_sys::Datum::from(r)))
            }
            None => none,
        }
    }
}

/// Clips ranked by similarity to the query clip's poses, best first
/// (ascending score, ties by clip id), from the given vocabtree index or
/// the database's only one: the best `k` visible clips, or all of them
/// when `k` is NULL. `features` (a set name or list) picks, of the table's
/// (or the database's) vocabtree indexes, the one over those features.
#[pg_extern(stable, parallel_restricted, name = "motion_similar", support = motion_similar_support)]
fn motion_similar_poses_k(
    query: Option<Array<Pose>>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
    k: default!(Option<i32>, "NULL"),
    features: default!(Option<&str>, "NULL"),
    statistics: default!(Option<&[u8]>, "NULL"),
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    let Some(query) = query else {
        raise(
            PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
            "motion_similar: the query clip is NULL",
        )
    };
    let k = top_k(k);
    let query = query_clip(query, "motion_similar");
    let features = features.map(|f| crate::feature_sets::parse_features_argument(f, "motion_similar"));
    if let Some(parent) = index
        .as_ref()
        .map(|r| r.oid())
        .filter(|&o| super::partitions::is_partitioned(o))
    {
        let lib = super::partitions::open(parent, features, "motion_similar");
        return TableIterator::new(lib.rank(&query, k, statistics));
    }
    let t = open_target(index.map(|r| r.oid()), features, "motion_similar");
    TableIterator::new(rank(&t, &query, k, statistics))
}

/// The same, for the clip with this key in the index's table.
#[pg_extern(stable, parallel_restricted, name = "motion_similar", support = motion_similar_support)]
fn motion_similar_key_k(
    clip_key: Option<i64>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
    k: default!(Option<i32>, "NULL"),
    features: default!(Option<&str>, "NULL"),
    statistics: default!(Option<&[u8]>, "NULL"),
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    let Some(key) = clip_key else {
        raise(
            PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
            "motion_similar: the clip key is NULL",
        )
    };
    let k = top_k(k);
    let features = features.map(|f| crate::feature_sets::parse_features_argument(f, "motion_similar"));
    if let Some(parent) = index
        .as_ref()
        .map(|r| r.oid())
        .filter(|&o| super::partitions::is_partitioned(o))
    {
        let lib = super::partitions::open(parent, features, "motion_similar");
        let (query, sum) = lib.clip(key, parent);
        let sum = sum.encode();
        return TableIterator::new(lib.rank(&query, k, Some(statistics.unwrap_or(&sum))));
    }
    let t = open_target(index.map(|r| r.oid()), features, "motion_similar");
    let query = unsafe { clip_poses_by_key(&t, key, None, "motion_similar") };
    TableIterator::new(rank(&t, &query, k, statistics))
}

// The 0.1.0 forms, without k, under their old C symbols: the functions a
// database still at 0.1.0 (before ALTER EXTENSION pgmotion UPDATE) calls
// with two arguments. No SQL of this version declares them.

#[pg_extern(sql = false)]
fn motion_similar_poses(
    query: Option<Array<Pose>>,
    index: Option<pgrx::PgRelation>,
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    motion_similar_poses_k(query, index, None, None, None)
}

#[pg_extern(sql = false)]
fn motion_similar_key(
    clip_key: Option<i64>,
    index: Option<pgrx::PgRelation>,
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    motion_similar_key_k(clip_key, index, None, None, None)
}

/// The poses of the row with this key (read through SQL, so privileges and
/// row-level security apply), in `t`'s table or, with `parent`, in that
/// partitioned table (the columns named as in `t`'s table, a partition).
unsafe fn clip_poses_by_key(t: &Target, key: i64, parent: Option<pg_sys::Oid>, caller: &str) -> QueryClip {
    let Some(poses) = clip_row_poses(t, key, parent, caller) else {
        let (table, _) = sql_names(t.heap, read_meta(t.index).pk_attnum);
        raise(
            PgSqlErrorCode::ERRCODE_NO_DATA_FOUND,
            format!(
                "{caller}: no clip with key {key} in table {}",
                parent.map_or(table, super::heap::rel_name_of)
            ),
        )
    };
    clip_of_poses(&poses, key, caller)
}

/// A clip's poses as a query: its features and, when every pose has one,
/// its cues; an ERROR for a clip without poses.
pub(super) fn clip_of_poses(poses: &[Pose], key: i64, caller: &str) -> QueryClip {
    if poses.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{caller}: clip {key} has no poses"),
        );
    }
    let (poses, cues) = crate::pose::split_cues(poses);
    QueryClip { poses, cues }
}

/// The poses of the row with this key ([`clip_poses_by_key`]), or `None`
/// when no row visible to the caller has it.
///
/// # Safety
/// `t` must be an open target.
pub(super) unsafe fn clip_row_poses(
    t: &Target,
    key: i64,
    parent: Option<pg_sys::Oid>,
    caller: &str,
) -> Option<Vec<Pose>> {
    let meta = read_meta(t.index);
    let pose_att = t.pose_attnum();
    if pose_att <= 0 {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!("{caller}: the index is on an expression; pass the query poses"),
        );
    }
    let (table, pk) = sql_names(t.heap, meta.pk_attnum);
    let (_, col) = sql_names(t.heap, pose_att);
    let table = match parent {
        None => table,
        Some(p) => {
            let nsp = pg_sys::get_namespace_name(pg_sys::get_rel_namespace(p));
            let q = pg_sys::quote_qualified_identifier(nsp, pg_sys::get_rel_name(p));
            std::ffi::CStr::from_ptr(q).to_string_lossy().into_owned()
        }
    };
    let poses: Option<Vec<Option<Pose>>> = Spi::connect(|c| {
        let mut r = c.select(
            &format!("SELECT {col} FROM {table} WHERE {pk} OPERATOR(pg_catalog.=) $1"),
            Some(1),
            &[key.into()],
        )?;
        match r.next() {
            Some(row) => Ok::<_, pgrx::spi::Error>(row.get::<Vec<Option<Pose>>>(1)?.or(Some(vec![]))),
            None => Ok(None),
        }
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
    poses.map(|poses| {
        poses
            .into_iter()
            .map(|p| {
                p.unwrap_or_else(|| {
                    raise(
                        PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
                        format!("{caller}: clip {key} has a NULL pose"),
                    )
                })
            })
            .collect()
    })
}

/// The poses of the clip with this key in the index's table (or the
/// table's vocabtree index), read with the caller's privileges and
/// row-level security; NULL when no visible row has the key. What a
/// coordinator asks a shard for when searching by key.
#[pg_extern(stable, parallel_restricted, strict)]
fn motion_clip_poses(index: pgrx::PgRelation, clip_key: i64) -> Option<Vec<Pose>> {
    let t = open_target(Some(index.oid()), None, "motion_clip_poses");
    // SAFETY: an open target.
    unsafe { clip_row_poses(&t, clip_key, None, "motion_clip_poses") }
}

/// The score of one clip against a query, computed from scratch with the
/// index's tree and current statistics (N, N_i of the entries present): the
/// oracle `motion_similar` must agree with.
#[pg_extern(stable, parallel_restricted)]
fn motion_score(index: Option<pgrx::PgRelation>, query: Option<Array<Pose>>, clip: Option<Array<Pose>>) -> Option<f64> {
    let index = index?;
    let (query, clip) = (query?, clip?);
    if super::partitions::is_partitioned(index.oid()) {
        let lib = super::partitions::open(index.oid(), None, "motion_score");
        return Some(lib.score(query, clip, &lib.statistics()));
    }
    let (q, q_cues) = crate::pose::array_poses_and_cues(query, "motion_score");
    let (d, d_cues) = crate::pose::array_poses_and_cues(clip, "motion_score");
    if q.is_empty() || d.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "motion_score: the {} has no poses",
                if q.is_empty() { "query" } else { "clip" }
            ),
        );
    }
    let t = open_target(Some(index.oid()), None, "motion_score");
    // SAFETY: an open index, its table open and locked.
    if let Some(params) = unsafe { super::options::enhanced(t.index) } {
        return Some(unsafe { enhanced_pair(&t, &params, (q, q_cues), (d, d_cues)) });
    }
    // SAFETY: an open index.
    let c = unsafe { IndexStatistics::of(t.index) };
    Some(pgmotion_core::scoring::pair_score(
        c.num_clips(),
        |i| c.node_clips(i),
        &c.query_counts(&q),
        &c.query_counts(&d),
    ))
}

/// `motion_score(index, query, clip, statistics)`: the score with the
/// statistics given (`motion_index_statistics`, `motion_statistics_sum`)
/// instead of the index's own, with the index's tree; what
/// `motion_similar(…, statistics => s)` must agree with.
#[pg_extern(stable, parallel_restricted, name = "motion_score")]
fn motion_score_with_statistics(
    index: Option<pgrx::PgRelation>,
    query: Option<Array<Pose>>,
    clip: Option<Array<Pose>>,
    statistics: Option<&[u8]>,
) -> Option<f64> {
    let (index, query, clip, statistics) = (index?, query?, clip?, statistics?);
    const WHAT: &str = "motion_score";
    let s = super::statistics::decode(statistics, WHAT);
    // A partitioned table: its first partition's index (they share a
    // tree), or its first shard's.
    if super::partitions::is_partitioned(index.oid()) {
        return Some(super::partitions::open(index.oid(), None, WHAT).score(query, clip, &s));
    }
    let t = open_target(Some(index.oid()), None, WHAT);
    Some(score_with_statistics(&t, query, clip, &s))
}

/// The pair score under statistics `s`, with `t`'s tree (checked to be the
/// tree `s` counts over).
pub(super) fn score_with_statistics(
    t: &Target,
    query: Array<Pose>,
    clip: Array<Pose>,
    s: &pgmotion_core::index::statistics::Statistics,
) -> f64 {
    const WHAT: &str = "motion_score";
    let q = super::ranking::query_clip(query, WHAT).poses;
    let d = super::ranking::query_clip(clip, WHAT).poses;
    // SAFETY: an open index.
    unsafe {
        if super::options::enhanced(t.index).is_some() {
            raise(
                PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
                "motion_score: statistics apply to the thesis's scoring, not to an index WITH (scoring = 'enhanced')",
            );
        }
        let c = IndexStatistics::of(t.index);
        super::statistics::check_tree(t.index, c.tree(), s, WHAT);
        pgmotion_core::scoring::pair_score(
            s.clips,
            |i| s.node_clips[i as usize],
            &c.query_counts(&q),
            &c.query_counts(&d),
        )
    }
}

/// `motion_score` of an index with `enhanced` scoring.
///
/// # Safety
/// `t` must be an open target.
unsafe fn enhanced_pair(
    t: &Target,
    params: &pgmotion_core::enhanced::EnhancedParams,
    q: (Vec<CorePose>, Vec<u8>),
    d: (Vec<CorePose>, Vec<u8>),
) -> f64 {
    super::options::check_features(t.index, &read_meta(t.index));
    let words = super::enhanced::words(t.index, params);
    let contents = super::reader::read_contents(t.index);
    let q = super::enhanced::project(q.0, q.1, &contents);
    let d = super::enhanced::project(d.0, d.1, &contents);
    words.pair_score(&q, &d)
}

// ---------------------------------------------------------------------------
// The operator <=>

/// The schema-qualified name `name` in the schema of function `func` (the
/// extension's), as a parser name list.
unsafe fn qualified(func: pg_sys::Oid, name: &std::ffi::CStr) -> *mut pg_sys::List {
    let nsp = pg_sys::get_namespace_name(pg_sys::get_func_namespace(func));
    let mut l = pgrx::PgList::<pg_sys::Node>::new();
    l.push(pg_sys::makeString(nsp).cast());
    l.push(pg_sys::makeString(pg_sys::pstrdup(name.as_ptr())).cast());
    l.into_pg()
}

/// The index named by `motion_query(q, index)` when `node` is that call.
unsafe fn query_index(node: *mut pg_sys::Node) -> Option<pg_sys::Oid> {
    if node.is_null() || (*node).type_ != pg_sys::NodeTag::T_FuncExpr {
        return None;
    }
    let f = node.cast::<pg_sys::FuncExpr>();
    let args = pgrx::PgList::<pg_sys::Node>::from_pg((*f).args);
    let c = args.get_ptr(1)?;
    if args.len() != 2 || (*c).type_ != pg_sys::NodeTag::T_Const {
        return None;
    }
    let c = c.cast::<pg_sys::Const>();
    if (*c).consttype != pg_sys::REGCLASSOID || (*c).constisnull {
        return None;
    }
    let name = pg_sys::get_func_name((*f).funcid);
    (!name.is_null() && std::ffi::CStr::from_ptr(name) == c"motion_query")
        .then(|| pg_sys::Oid::from((*c).constvalue.value() as u32))
}

/// The second argument of a call of `<=>` (an operator or a function call).
unsafe fn right_argument(expr: *mut pg_sys::Node) -> *mut pg_sys::Node {
    let args = match expr.as_ref().map(|n| n.type_) {
        Some(pg_sys::NodeTag::T_OpExpr) => (*expr.cast::<pg_sys::OpExpr>()).args,
        Some(pg_sys::NodeTag::T_FuncExpr) => (*expr.cast::<pg_sys::FuncExpr>()).args,
        _ => return std::ptr::null_mut(),
    };
    pgrx::PgList::<pg_sys::Node>::from_pg(args)
        .get_ptr(1)
        .unwrap_or(std::ptr::null_mut())
}

/// The planner support of `<=>` (`SupportRequestSimplify`): in
/// `col <=> q` where `col` is a pose column of a table, `q` becomes
/// `motion_query(q, index)` with the column's ordering index
/// ([`super::heap::ordering_index`]), so that `<=>` computed row by row
/// scores with the index an ordered scan of the column reads. The operator
/// stays `<=>`, so `ORDER BY col <=> q` still matches the index.
#[pg_extern(immutable, parallel_safe)]
fn motion_score_support(request: pgrx::datum::Internal) -> pgrx::datum::Internal {
    let none = pgrx::datum::Internal::from(Some(pg_sys::Datum::from(0usize)));
    let Some(r) = support_request::<pg_sys::SupportRequestSimplify>(request, pg_sys::NodeTag::T_SupportRequestSimplify)
    else {
        return none;
    };
    unsafe {
        let (root, f) = ((*r).root, (*r).fcall);
        if root.is_null() || f.is_null() || (*root).parse.is_null() {
            return none;
        }
        let args = pgrx::PgList::<pg_sys::Node>::from_pg((*f).args);
        let (Some(col), Some(q)) = (args.get_ptr(0), args.get_ptr(1)) else {
            return none;
        };
        if args.len() != 2 || query_index(q).is_some() || (*col).type_ != pg_sys::NodeTag::T_Var {
            return none;
        }
        let v = col.cast::<pg_sys::Var>();
        let rtable = pgrx::PgList::<pg_sys::RangeTblEntry>::from_pg((*(*root).parse).rtable);
        if (*v).varlevelsup != 0 || (*v).varno < 1 {
            return none;
        }
        let Some(rte) = rtable.get_ptr((*v).varno as usize - 1) else {
            return none;
        };
        if (*rte).rtekind != pg_sys::RTEKind::RTE_RELATION {
            return none;
        }
        // A partitioned parent names itself: its partitions' scans, and
        // `<=>` row by row, score with the library's statistics.
        let index = if super::partitions::is_partitioned((*rte).relid) {
            (*rte).relid
        } else {
            match super::heap::ordering_index((*rte).relid, (*v).varattno) {
                Some(index) => index,
                None => return none,
            }
        };
        let pose_array = pg_sys::get_array_type(crate::pose::pose_type_oid());
        let wrapper = pg_sys::LookupFuncName(
            qualified((*f).funcid, c"motion_query"),
            2,
            [pose_array, pg_sys::REGCLASSOID].as_ptr(),
            true,
        );
        let operator = pg_sys::OpernameGetOprid(qualified((*f).funcid, c"<=>"), pose_array, pose_array);
        if wrapper == pg_sys::InvalidOid || operator == pg_sys::InvalidOid {
            return none;
        }
        let c = pg_sys::makeConst(
            pg_sys::REGCLASSOID,
            -1,
            pg_sys::InvalidOid,
            4,
            pg_sys::Datum::from(index),
            false,
            true,
        );
        let mut wargs = pgrx::PgList::<pg_sys::Node>::new();
        wargs.push(q);
        wargs.push(c.cast());
        let wrapped = pg_sys::makeFuncExpr(
            wrapper,
            pose_array,
            wargs.into_pg(),
            pg_sys::InvalidOid,
            pg_sys::InvalidOid,
            pg_sys::CoercionForm::COERCE_EXPLICIT_CALL,
        );
        let op = pg_sys::palloc0(std::mem::size_of::<pg_sys::OpExpr>()).cast::<pg_sys::OpExpr>();
        (*op).xpr.type_ = pg_sys::NodeTag::T_OpExpr;
        (*op).opno = operator;
        (*op).opfuncid = (*f).funcid;
        (*op).opresulttype = pg_sys::FLOAT8OID;
        (*op).location = (*f).location;
        let mut oargs = pgrx::PgList::<pg_sys::Node>::new();
        oargs.push(col);
        oargs.push(wrapped.cast());
        (*op).args = oargs.into_pg();
        pgrx::datum::Internal::from(Some(pg_sys::Datum::from(op)))
    }
}

/// A library's statistics apply to the thesis's scoring only.
///
/// # Safety
/// `index` must be an open vocabtree index.
pub(super) unsafe fn check_library_scoring(index: pg_sys::Relation, parent: pg_sys::Oid) {
    if super::options::enhanced(index).is_some() {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!(
                "<=>: partitioned table \"{}\" ranks with its partitions' summed statistics, which apply to the thesis's scoring, not to index \"{}\" WITH (scoring = 'enhanced'); search each partition",
                super::heap::rel_name_of(parent),
                super::heap::rel_name(index)
            ),
        );
    }
}

/// `motion_query(query pose[], index regclass) RETURNS pose[]`: the query
/// itself. The planner wraps the query of `col <=> query` in it to name the
/// index `<=>` scores with (see [`motion_score_support`]).
#[no_mangle]
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn motion_query_wrapper(fcinfo: pg_sys::FunctionCallInfo) -> pg_sys::Datum {
    let args = (*fcinfo).args.as_slice(2);
    let (a, index) = (args[0], args[1]);
    (*fcinfo).isnull = a.isnull;
    if a.isnull {
        ORDERED_QUERY.with(|q| q.set(None));
        return a.value;
    }
    // Detoasted here, so that the index scan's key (which the executor
    // detoasts) is this very pointer.
    let value = pg_sys::Datum::from(pg_sys::pg_detoast_datum(a.value.cast_mut_ptr()));
    let index = if index.isnull {
        pg_sys::InvalidOid
    } else {
        pg_sys::Oid::from(index.value.value() as u32)
    };
    ORDERED_QUERY.with(|q| q.set(Some((value.value(), index))));
    value
}

thread_local! {
    /// The value `motion_query` returned last, and the relation it named.
    static ORDERED_QUERY: std::cell::Cell<Option<(usize, pg_sys::Oid)>> = const { std::cell::Cell::new(None) };
}

/// The partitioned table whose library an index scan ranks with: the one
/// `motion_query(q, parent)` named when it computed this scan's key. The
/// executor computes an ordered scan's key (`poses <=> motion_query(q,
/// parent)` in each partition's scan of `ORDER BY poses <=> q` on the
/// parent) and then restarts the scan with it, nothing in between: the
/// value `motion_query` returned last, if it is the key itself, was
/// computed for this scan. `None` when the key came otherwise, named
/// something else, or the index's table is not a partition of the parent.
///
/// # Safety
/// `index` must be an open index relation.
pub(super) unsafe fn ordered_library(key: pg_sys::Datum, index: pg_sys::Relation) -> Option<pg_sys::Oid> {
    let (value, parent) = ORDERED_QUERY.with(|q| q.take())?;
    if value != key.value() || !super::partitions::is_partitioned(parent) {
        return None;
    }
    let table = (*(*index).rd_index).indrelid;
    super::partitions::is_leaf_of(parent, table).then_some(parent)
}

#[no_mangle]
#[doc(hidden)]
pub extern "C" fn pg_finfo_motion_query_wrapper() -> &'static pg_sys::Pg_finfo_record {
    const V1: pg_sys::Pg_finfo_record = pg_sys::Pg_finfo_record { api_version: 1 };
    &V1
}

/// The index `a <=> b` scores with: the one the planner named (see
/// [`motion_score_support`]), else the database's, cached for the
/// statement (transaction and command).
unsafe fn operator_index(fcinfo: pg_sys::FunctionCallInfo) -> pg_sys::Oid {
    thread_local! {
        static RESOLVED: std::cell::Cell<Option<((u32, u32), pg_sys::Oid)>> = const { std::cell::Cell::new(None) };
    }
    let flinfo = (*fcinfo).flinfo;
    if !flinfo.is_null() {
        // The call site's expression does not change: its index is kept in
        // fn_extra (the call's memory) after the first row.
        if !(*flinfo).fn_extra.is_null() {
            return *(*flinfo).fn_extra.cast::<pg_sys::Oid>();
        }
        if let Some(oid) = query_index(right_argument((*flinfo).fn_expr)) {
            let slot = pg_sys::MemoryContextAlloc((*flinfo).fn_mcxt, std::mem::size_of::<pg_sys::Oid>());
            *slot.cast::<pg_sys::Oid>() = oid;
            (*flinfo).fn_extra = slot;
            return oid;
        }
    }
    let statement = ((*pg_sys::MyProc).lxid, pg_sys::GetCurrentCommandId(false));
    if let Some((s, oid)) = RESOLVED.with(|r| r.get()) {
        if s == statement {
            return oid;
        }
    }
    let t = open_target(None, None, "<=>");
    let oid = (*t.index).rd_id;
    RESOLVED.with(|r| r.set(Some((statement, oid))));
    oid
}

/// What `<=>` keeps between calls of one statement: the index's
/// statistics (N, N_i, the tree) and the counts of the last right-hand argument (the query of `poses <=>
/// q`, the same on every row).
struct OperatorCache {
    /// The index (or partitioned table) and the statement
    /// ([`super::heap::statement_key`]).
    key: (pg_sys::Oid, (u32, u32, u32, u32)),
    /// The index's tree and statistics (on a partitioned parent, a
    /// partition's: only its tree is used, the weights are the library's).
    statistics: IndexStatistics,
    query: Vec<CorePose>,
    query_weights: pgmotion_core::scoring::Weighted,
    /// w_i under the statistics scored with: the index's own as the
    /// backend keeps them, or on a partitioned parent the library's
    /// (every partition's statistics summed).
    weights: std::rc::Rc<Vec<f64>>,
    /// Each distinct pose's leaf, as rows descend (clips share most
    /// poses): the backend's memo for this tree ([`leaf_memo`]).
    leaves: std::rc::Rc<std::cell::RefCell<pgmotion_core::scoring::LeafMemo>>,
    /// One zero per node (counting a row's nodes in a tree not numbered
    /// breadth first).
    scratch: Vec<u64>,
    /// For an index with `enhanced` scoring: its words, and the last
    /// right-hand argument with its words.
    enhanced: Option<std::rc::Rc<super::enhanced::Words>>,
    enhanced_query: Option<(Vec<Pose>, pgmotion_core::enhanced::ClipWords)>,
}

/// Distinct poses whose leaf `<=>` remembers (about 24 bytes each).
const LEAF_MEMO: usize = 1 << 17;

/// A tree and the leaves of the poses `<=>` descended through it.
type Memo = (
    std::rc::Rc<VocabTree>,
    std::rc::Rc<std::cell::RefCell<pgmotion_core::scoring::LeafMemo>>,
);

thread_local! {
    static OPERATOR_CACHE: std::cell::RefCell<Option<OperatorCache>> = const { std::cell::RefCell::new(None) };
    /// The last tree's memo, kept across statements: a session that scores
    /// rows with `<=>` statement after statement descends each pose once
    /// while the index's tree stays the same (the backend keeps the same
    /// tree while the index's generation does not change).
    static LEAF_MEMOS: std::cell::RefCell<Option<Memo>> = const { std::cell::RefCell::new(None) };
}

/// The backend's memo of leaves for this tree: the one kept when it is
/// the same tree (the same `Rc`, which the memo holds so that it cannot be
/// another tree at the same address), else a new one, kept instead.
fn leaf_memo(tree: &std::rc::Rc<VocabTree>) -> std::rc::Rc<std::cell::RefCell<pgmotion_core::scoring::LeafMemo>> {
    LEAF_MEMOS.with(|m| {
        let mut m = m.borrow_mut();
        match &*m {
            Some((t, memo)) if std::rc::Rc::ptr_eq(t, tree) => memo.clone(),
            _ => {
                let memo = std::rc::Rc::new(std::cell::RefCell::new(Default::default()));
                *m = Some((tree.clone(), memo.clone()));
                memo
            }
        }
    })
}

/// `a <=> b`, the ordering operator of the vocabtree operator class:
/// `motion_score(index, b, a)` computed as a search of the index computes
/// it (bit for bit the ordered scan's value). On a table's pose column
/// (`poses <=> q`) the index is the column's ordering index, the one `ORDER BY poses <=> q`
/// is scanned through (its whole-body, non-partial vocabtree index first),
/// and on a partitioned parent's column the parent's library (every
/// partition's statistics summed, a partition's tree); otherwise the
/// database's only vocabtree index (its whole-body one when there are
/// several), and an error asking to name the index with
/// `motion_score(index, a, b)` when that is ambiguous.
///
/// Within a statement the index is opened, checked and read once, and the
/// right-hand argument descended once while it stays the same; a row's
/// poses descend to their leaves through the backend's memo of the tree
/// ([`leaf_memo`]: at most [`LEAF_MEMO`] poses, kept from statement to
/// statement while the index's tree is the same), so a select list or a
/// sort computing `poses <=> q` row by row descends each distinct pose
/// once.
#[pg_extern(stable, parallel_restricted, name = "motion_score", cost = 1000, support = motion_score_support)]
fn motion_score_pair(a: Option<Array<Pose>>, b: Option<Array<Pose>>, fcinfo: pg_sys::FunctionCallInfo) -> Option<f64> {
    let (a, b) = (a?, b?);
    // motion_score(index, a, b), b kept descended between calls.
    let (d, d_cues) = crate::pose::array_poses_and_cues(a, "<=>");
    let b = crate::pose::array_cued_poses(b, "<=>");
    let (q, _) = crate::pose::split_cues(&b);
    if q.is_empty() || d.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "<=>: the {} clip has no poses",
                if d.is_empty() { "left" } else { "right" }
            ),
        );
    }
    // SAFETY: the call's own fcinfo.
    let key = (unsafe { operator_index(fcinfo) }, super::heap::statement_key());
    OPERATOR_CACHE.with(|cache| {
        let mut cache = cache.borrow_mut();
        if cache.as_ref().is_none_or(|c| c.key != key) {
            // A partitioned parent: the library's statistics, with a
            // partition's tree.
            let (t, given) = if super::partitions::is_partitioned(key.0) {
                let summed = super::partitions::statement_statistics(key.0, None, "<=>");
                let (Some(tree), None) = (summed.tree_index, &summed.shard) else {
                    raise(
                        PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
                        format!(
                            "<=>: scoring the rows of partitioned table \"{}\" one by one would fetch its shards' rows (partition {} is a postgres_fdw shard) and score them here; use motion_similar(q, '{}', k => n), which searches every shard on its server",
                            super::heap::rel_name_of(key.0),
                            summed.shard.as_deref().unwrap_or("?"),
                            super::heap::rel_name_of(key.0)
                        ),
                    )
                };
                let t = super::heap::open_through_parent(Some(tree), None, "<=>");
                // SAFETY: an open index.
                unsafe { check_library_scoring(t.index, key.0) };
                (t, Some(summed.statistics))
            } else {
                (open_target(Some(key.0), None, "<=>"), None)
            };
            // SAFETY: an open index.
            let statistics = unsafe { IndexStatistics::of(t.index) };
            let leaves = leaf_memo(statistics.shared_tree());
            // SAFETY: an open index, its table open and locked.
            let enhanced = unsafe {
                super::options::enhanced(t.index).map(|p| {
                    super::options::check_features(t.index, &read_meta(t.index));
                    super::enhanced::words(t.index, &p)
                })
            };
            let weights = match &given {
                Some(g) => std::rc::Rc::new(super::ranking::given_weights(g)),
                None => statistics.weights(),
            };
            *cache = Some(OperatorCache {
                key,
                statistics,
                query: Vec::new(),
                query_weights: Default::default(),
                weights,
                leaves,
                scratch: Vec::new(),
                enhanced,
                enhanced_query: None,
            });
        }
        let c = cache.as_mut().unwrap();
        if let Some(words) = &c.enhanced {
            let project = |(p, cues): (Vec<CorePose>, Vec<u8>)| words.project(p, cues);
            if c.enhanced_query.as_ref().is_none_or(|(p, _)| *p != b) {
                let qw = words.clip(&project(crate::pose::split_cues(&b))).into_owned();
                c.enhanced_query = Some((b, qw));
            }
            let (_, qw) = c.enhanced_query.as_ref().unwrap();
            return Some(words.index.pair_score(qw, &words.clip(&project((d, d_cues)))));
        }
        let OperatorCache {
            statistics: s,
            weights,
            leaves,
            scratch,
            query,
            query_weights,
            ..
        } = c;
        let (s, weights) = (&*s, &**weights);
        let weight = |i: u32| weights[i as usize];
        let mut leaves = leaves.borrow_mut();
        let memo = pgmotion_core::scoring::MemoTree::new(s.tree(), &mut leaves, LEAF_MEMO);
        let mut weigh = |poses: &[CorePose]| {
            let counts = memo.node_counts(&super::reader::units_in(s.meta(), poses), scratch);
            pgmotion_core::scoring::Weighted::with_weights(weight, &counts)
        };
        if *query != q {
            *query_weights = weigh(&q);
            *query = q;
        }
        // As a search scores the clip (so as the ordered scan, and
        // motion_similar, return it), not as motion_score's definition
        // rounds it.
        Some(super::ranking::returned_score(query_weights.index_score(&weigh(&d))))
    })
}

pgrx::extension_sql!(
    r#"
CREATE FUNCTION motion_query(query pose[], index regclass) RETURNS pose[]
    AS 'MODULE_PATHNAME', 'motion_query_wrapper' LANGUAGE c STABLE PARALLEL SAFE;
COMMENT ON FUNCTION motion_query(pose[], regclass) IS
  'the query itself; the planner writes col <=> q as col <=> motion_query(q, index) to name the index <=> scores with';
"#,
    name = "motion_query",
    requires = ["pose_type"]
);
