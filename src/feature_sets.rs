//! Feature sets (issue 14): the named subsets of F1–F39 an index can be
//! restricted to (`WITH (features = 'upper_body')`), listed and checked in SQL.
//! The sets and the syntax are `pgmotion_core::features::sets`'.
//!
//! * `motion_feature_sets()`: every named set, its features and what it means.
//! * `motion_feature_set(text)`: a set name or a list (`F15-F26,F31`,
//!   `rknee_bent,lknee_bent`) checked and written canonically; an invalid set
//!   is an ERROR naming what is wrong.
//! * `pose_project(pose, text)`: the pose with every feature outside the set
//!   cleared, what an index over the set sees.

use crate::pose::{raise, Pose};
use pgmotion_core::features::sets::{feature_ranges, FeatureSet, NAMED_SETS};
use pgrx::prelude::*;

/// The set `text` names, or the ERROR saying why it is not one.
pub(crate) fn parse_feature_set(text: &str) -> FeatureSet {
    FeatureSet::parse(text).unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE, e.to_string()))
}

/// The set a `features =>` argument of `caller` names, or the ERROR saying
/// why it is not one.
pub(crate) fn parse_features_argument(text: &str, caller: &str) -> FeatureSet {
    FeatureSet::parse(text).unwrap_or_else(|e| {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{caller}: features: {e}"),
        )
    })
}

fn numbers(set: FeatureSet) -> Vec<i32> {
    set.features().iter().map(|&n| n as i32).collect()
}

/// Every named feature set: `(name, features, feature_numbers, description)`,
/// `features` as ranges (`F15-F26,F29-F31`).
#[pg_extern(immutable, parallel_safe)]
fn motion_feature_sets() -> TableIterator<
    'static,
    (
        name!(name, String),
        name!(features, String),
        name!(feature_numbers, Vec<i32>),
        name!(description, String),
    ),
> {
    TableIterator::new(NAMED_SETS.iter().map(|s| {
        (
            s.name.to_string(),
            feature_ranges(s.features),
            s.features.iter().map(|&n| n as i32).collect(),
            s.description.to_string(),
        )
    }))
}

/// A feature set checked: `(name, features, feature_numbers)`, `name` the
/// named set with exactly these features (NULL if none), `features` the
/// canonical text. An invalid set is an ERROR.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_feature_set(
    features: &str,
) -> TableIterator<
    'static,
    (
        name!(name, Option<String>),
        name!(features, String),
        name!(feature_numbers, Vec<i32>),
    ),
> {
    let set = parse_feature_set(features);
    TableIterator::once((
        set.name().map(str::to_string),
        feature_ranges(&set.features()),
        numbers(set),
    ))
}

/// The pose with every feature outside the set cleared.
#[pg_extern(immutable, parallel_safe, strict)]
fn pose_project(pose: Pose, features: &str) -> Pose {
    Pose(parse_feature_set(features).project(pose.0), pose.1)
}
