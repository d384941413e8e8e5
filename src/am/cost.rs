//! `amcostestimate`. A vocabtree index serves no operator (its operator
//! class has none, and it has neither `amgettuple` nor `amgetbitmap`), so
//! the planner never considers a path through it; should it ask anyway,
//! the cost is prohibitive.

use pgrx::pg_sys;

/// Prohibitive cost, as PostgreSQL's own `disable_cost`.
const DISABLE_COST: f64 = 1.0e10;

#[pgrx::pg_guard]
#[allow(clippy::too_many_arguments)] // PostgreSQL's amcostestimate signature
pub unsafe extern "C-unwind" fn amcostestimate(
    _root: *mut pg_sys::PlannerInfo,
    _path: *mut pg_sys::IndexPath,
    _loop_count: f64,
    startup: *mut pg_sys::Cost,
    total: *mut pg_sys::Cost,
    selectivity: *mut pg_sys::Selectivity,
    correlation: *mut f64,
    pages: *mut f64,
) {
    *startup = DISABLE_COST;
    *total = DISABLE_COST;
    *selectivity = 1.0;
    *correlation = 0.0;
    *pages = 1.0;
}
