//! `amcostestimate`: the cost of an ordered scan (`ORDER BY poses <=> q`,
//! see [`super::scan`]).
//!
//! A scan's first rows come from a pruned search (see `super::view`): the
//! tree, a few posting pages and a few hundred clips evaluated, which
//! grows about as the square root of the index; that is its startup cost
//! (√pages random page reads and √clips evaluations, each costed as one
//! `<=>`, 1000 operator costs). A scan the executor keeps asking ends up
//! scoring every clip: its total cost is the whole index (PostgreSQL's
//! `genericcostestimate` over every page and entry, plus one operator
//! cost per clip). The planner interpolates between the two for `LIMIT
//! k`, more when a filter is expected to reject rows, and adds the heap
//! fetches, which follow the rows the executor asks for.
//!
//! A path with no ORDER BY (a partial index whose predicate the query
//! implies) would read every clip for nothing a sequential scan cannot do:
//! its cost is prohibitive. So is ordering through any vocabtree index of
//! the column but one: `<=>` scores differ between indexes (each has its
//! own tree and statistics), and `ORDER BY poses <=> q` means the one that
//! `<=>` computed row by row uses, the column's ordering index
//! ([`ordering_index`]: whole-body and not partial first;
//! `motion_similar(..., features => ...)` searches a subset).

use pgrx::pg_sys;

use super::heap::ordering_index;

/// Prohibitive cost, as PostgreSQL's own `disable_cost`.
const DISABLE_COST: f64 = 1.0e10;

/// An exact evaluation of one clip, in operator costs (as `<=>` declares).
const EVALUATION_COST: f64 = 1000.0;

/// Whether `ORDER BY` on the index's column goes through this index (see
/// [`ordering_index`]).
///
/// # Safety
/// `info` must be the planner's `IndexOptInfo` of a vocabtree index.
unsafe fn orders_its_column(info: *mut pg_sys::IndexOptInfo) -> bool {
    if (*info).ncolumns != 1 || (*info).indexkeys.is_null() {
        return false;
    }
    let attnum = *(*info).indexkeys as i16;
    let table = pg_sys::IndexGetRelation((*info).indexoid, false);
    ordering_index(table, attnum) == Some((*info).indexoid)
}

#[pgrx::pg_guard]
#[allow(clippy::too_many_arguments)] // PostgreSQL's amcostestimate signature
pub unsafe extern "C-unwind" fn amcostestimate(
    root: *mut pg_sys::PlannerInfo,
    path: *mut pg_sys::IndexPath,
    loop_count: f64,
    startup: *mut pg_sys::Cost,
    total: *mut pg_sys::Cost,
    selectivity: *mut pg_sys::Selectivity,
    correlation: *mut f64,
    pages: *mut f64,
) {
    let mut costs: pg_sys::GenericCosts = std::mem::zeroed();
    pg_sys::genericcostestimate(root, path, loop_count, &mut costs);
    let ordered = !(*path).indexorderbys.is_null();
    let info = (*path).indexinfo;
    if !ordered || !orders_its_column(info) {
        *startup = DISABLE_COST;
        *total = DISABLE_COST;
    } else {
        // Scoring every clip: about one operator evaluation each.
        let clips = (*info).tuples.max(1.0);
        *total = costs.indexTotalCost + clips * pg_sys::cpu_operator_cost;
        let pruned = costs.numIndexPages.max(1.0).sqrt() * pg_sys::random_page_cost
            + clips.sqrt() * EVALUATION_COST * pg_sys::cpu_operator_cost;
        *startup = pruned.min(*total);
    }
    *selectivity = costs.indexSelectivity;
    *correlation = 0.0;
    *pages = costs.numIndexPages;
}
