//! Named vocabularies (issue 16): a vocabulary tree built once, stored in
//! the table `motion_vocabulary` (WAL-logged, dumped and restored with the
//! database: an extension configuration table), exported and imported as
//! bytes with a format version and a checksum
//! (`pgmotion_core::index::vocabulary`), and used by any number of
//! vocabtree indexes, `CREATE INDEX … WITH (tree = 'name')`: such an index
//! takes the vocabulary's tree at its build and never builds one of its
//! own, so the indexes sharing it descend every pose alike.
//!
//! Privileges: the functions run as their caller (no SECURITY DEFINER);
//! everyone may read the table, and building or importing a vocabulary
//! needs INSERT on it (the extension's owner has it; `GRANT INSERT ON
//! motion_vocabulary TO …` gives it to others).

use pgmotion_core::features::sets::FeatureSet;
use pgmotion_core::index::vocabulary::{decode, encode, Vocabulary};
use pgmotion_core::index::{aggregate_units, build_points};
use pgmotion_core::vocabtree::{Sampling, TreeParams, VocabTree};
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use crate::pose::{raise, Pose};

/// The bytes as a vocabulary, or an ERROR saying what is wrong with them.
fn checked(bytes: &[u8], what: &str) -> Vocabulary {
    decode(bytes).unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_DATA_CORRUPTED, format!("{what}: {e}")))
}

/// The CHECK of `motion_vocabulary.vocabulary`: true for the bytes of a
/// vocabulary, else an ERROR saying what is wrong.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_vocabulary_check(vocabulary: &[u8]) -> bool {
    checked(vocabulary, "vocabulary");
    true
}

pgrx::extension_sql!(
    r#"
CREATE TABLE motion_vocabulary (
    name text PRIMARY KEY,
    vocabulary bytea NOT NULL CHECK (@extschema@.motion_vocabulary_check(vocabulary)),
    features text NOT NULL,
    nodes integer NOT NULL,
    build_frames bigint NOT NULL,
    created timestamptz NOT NULL DEFAULT pg_catalog.now()
);
COMMENT ON TABLE motion_vocabulary IS
  'Named vocabulary trees (motion_tree_build, motion_tree_import), shared by vocabtree indexes created WITH (tree = name)';
SELECT pg_catalog.pg_extension_config_dump('motion_vocabulary', '');
GRANT SELECT ON motion_vocabulary TO PUBLIC;
"#,
    name = "motion_vocabulary_table",
    requires = [motion_vocabulary_check]
);

/// The extension's schema, quoted, for SQL.
fn schema(what: &str) -> String {
    let schema = crate::pose::extension_schema().and_then(|nsp| unsafe {
        let n = pg_sys::get_namespace_name(nsp);
        (!n.is_null()).then(|| std::ffi::CStr::from_ptr(n).to_string_lossy().into_owned())
    });
    match schema {
        Some(s) => pgrx::spi::quote_identifier(&s),
        None => raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{what}: the pgmotion extension's schema was not found"),
        ),
    }
}

fn spi_error(what: &str, e: pgrx::spi::SpiError) -> ! {
    raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, format!("{what}: {e}"))
}

/// The stored vocabulary of that name, checked; an ERROR naming the table
/// when there is none.
pub fn stored(name: &str, what: &str) -> Vocabulary {
    let q = format!(
        "SELECT t.vocabulary FROM {}.motion_vocabulary t WHERE t.name = $1",
        schema(what)
    );
    match Spi::get_one_with_args::<Vec<u8>>(&q, &[name.into()]) {
        Ok(Some(b)) => checked(&b, &format!("{what}: vocabulary \"{name}\"")),
        Ok(None) | Err(pgrx::spi::SpiError::InvalidPosition) => raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{what}: no vocabulary named \"{name}\" (table motion_vocabulary)"),
        ),
        Err(e) => spi_error(what, e),
    }
}

/// Stores a vocabulary under a new name.
fn store(name: &str, v: &Vocabulary, what: &str) -> i32 {
    if name.trim().is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{what}: a vocabulary needs a name"),
        );
    }
    let s = schema(what);
    let exists = Spi::get_one_with_args::<bool>(
        &format!("SELECT EXISTS (SELECT 1 FROM {s}.motion_vocabulary WHERE name = $1)"),
        &[name.into()],
    )
    .unwrap_or_else(|e| spi_error(what, e));
    if exists == Some(true) {
        raise(
            PgSqlErrorCode::ERRCODE_DUPLICATE_OBJECT,
            format!("{what}: a vocabulary named \"{name}\" exists; DELETE FROM motion_vocabulary WHERE name = '{name}' first"),
        );
    }
    let features = FeatureSet::from_mask(v.features)
        .map(crate::am::options::describe)
        .unwrap_or_else(|| format!("{:#x}", v.features));
    let nodes = v.tree.nodes.len() as i32;
    Spi::run_with_args(
        &format!("INSERT INTO {s}.motion_vocabulary (name, vocabulary, features, nodes, build_frames) VALUES ($1, $2, $3, $4, $5)"),
        &[
            name.into(),
            encode(v).into(),
            features.into(),
            nodes.into(),
            (v.build_frames.min(i64::MAX as u64) as i64).into(),
        ],
    )
    .unwrap_or_else(|e| spi_error(what, e));
    nodes
}

/// Builds a vocabulary from the clips a query returns (its first column,
/// `pose[]`) with the index build's sampling and clustering options, and
/// stores it under `name`. Returns its number of nodes.
#[allow(clippy::too_many_arguments)]
#[pg_extern(volatile, parallel_unsafe)]
fn motion_tree_build(
    name: &str,
    query: &str,
    features: default!(Option<&str>, "NULL"),
    min_children: default!(i32, 5),
    max_children: default!(i32, 20),
    leaf_size: default!(i32, 20),
    max_points: default!(i32, 1000),
    sample_stride: default!(i32, 10),
    sample_min: default!(i32, 20),
) -> i32 {
    const WHAT: &str = "motion_tree_build";
    let set = features.map_or(FeatureSet::WHOLE_BODY, |f| {
        crate::feature_sets::parse_features_argument(f, WHAT)
    });
    let bad = |m: String| -> ! { raise(PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE, format!("{WHAT}: {m}")) };
    if !(2..=1000).contains(&min_children) || !(2..=1000).contains(&max_children) || min_children > max_children {
        bad(format!(
            "min_children ({min_children}) and max_children ({max_children}) must be from 2 to 1000, the first not above the second"
        ));
    }
    if !(2..=1_000_000).contains(&leaf_size) {
        bad(format!("leaf_size ({leaf_size}) must be from 2 to 1000000"));
    }
    if !(10..=crate::am::options::MAX_POINTS_LIMIT).contains(&max_points) {
        bad(format!(
            "max_points ({max_points}) must be from 10 to {}",
            crate::am::options::MAX_POINTS_LIMIT
        ));
    }
    if !(1..=1000).contains(&sample_stride) || !(1..=100_000).contains(&sample_min) {
        bad(format!(
            "sample_stride ({sample_stride}) must be from 1 to 1000 and sample_min ({sample_min}) from 1 to 100000"
        ));
    }
    let sampling = Sampling {
        max_stride: sample_stride as usize,
        min_per_clip: sample_min as usize,
    };
    let mut params = TreeParams::default();
    params.ap.min_clusters = min_children as usize;
    params.ap.max_clusters = max_children as usize;
    params.ap.max_points = max_points as usize;
    params.min_node_frames = leaf_size as u64;
    let mut units = Vec::new();
    Spi::connect(|c| {
        let rows = c.select(query, None, &[]).unwrap_or_else(|e| spi_error(WHAT, e));
        if rows.columns().unwrap_or(0) < 1 {
            bad("the query returns no column".into());
        }
        let want = unsafe { pg_sys::get_array_type(crate::pose::pose_type_oid()) };
        let got = rows.column_type_oid(1).map(|o| o.value()).unwrap_or(pg_sys::InvalidOid);
        if got != want {
            // SAFETY: a type oid from the query's result.
            let name = unsafe { std::ffi::CStr::from_ptr(pg_sys::format_type_be(got)) };
            bad(format!(
                "the query's first column must be pose[], not {}",
                name.to_string_lossy()
            ));
        }
        for row in rows {
            pg_sys::check_for_interrupts!();
            let poses: Option<Array<Pose>> = row
                .get(1)
                .unwrap_or_else(|e| bad(format!("the query's first column: {e}")));
            let Some(poses) = poses else { continue };
            let mut poses = crate::pose::array_poses(poses, WHAT);
            if !set.is_whole_body() {
                poses.iter_mut().for_each(|p| *p = set.project(*p));
            }
            units.push(aggregate_units(&poses, false, &sampling));
        }
    });
    let points = build_points(units.iter().map(|u| u.as_slice()), 0);
    if points.is_empty() {
        bad("the query returned no poses to build from".into());
    }
    let (fits, need) = crate::am::options::clustering_fits(points.len(), max_points);
    if !fits {
        raise(
            PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
            crate::am::options::clustering_too_large(WHAT, points.len(), max_points, need),
        );
    }
    let tree = VocabTree::build_weighted(points, &params, &mut |_, _| {
        pg_sys::check_for_interrupts!();
    });
    let build_frames = tree.nodes[0].build_frames;
    store(
        name,
        &Vocabulary {
            tree,
            features: set.mask(),
            build_frames,
        },
        WHAT,
    )
}

/// The stored vocabulary's bytes (format version and checksum included),
/// to import on another server with `motion_tree_import`.
#[pg_extern(stable, parallel_safe, strict)]
fn motion_tree_export(name: &str) -> Vec<u8> {
    encode(&stored(name, "motion_tree_export"))
}

/// Stores the bytes `motion_tree_export` gave (checked: magic, format
/// version, checksum, the tree's shape) under `name`. Returns its number of
/// nodes.
#[pg_extern(volatile, parallel_unsafe, strict)]
fn motion_tree_import(name: &str, vocabulary: &[u8]) -> i32 {
    const WHAT: &str = "motion_tree_import";
    store(name, &checked(vocabulary, WHAT), WHAT)
}

/// The tree of the vocabulary an index's `tree` option names (`None`
/// without the option), checked against the features the index keeps.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn index_tree(index: pg_sys::Relation) -> Option<VocabTree> {
    let name = crate::am::options::tree_name(index)?;
    let what = format!("vocabtree index \"{}\"", crate::am::heap::rel_name(index));
    let v = stored(&name, &what);
    let keeps = crate::am::options::features(index);
    if v.features != keeps.mask() {
        let built = FeatureSet::from_mask(v.features)
            .map(crate::am::options::describe)
            .unwrap_or_else(|| format!("{:#x}", v.features));
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "{what}: vocabulary \"{name}\" was built over features {built}, the index keeps {}; build the vocabulary with features => or give the index its features",
                crate::am::options::describe(keeps)
            ),
        );
    }
    Some(v.tree)
}

/// The tree an index searches with, as the bytes of a vocabulary (the
/// features it keeps; the root's build frames): equal to
/// `motion_tree_export(name)` for an index created `WITH (tree = name)`,
/// and comparable between indexes, partitions and servers.
#[pg_extern(stable, parallel_safe, strict)]
fn motion_index_vocabulary(index: pgrx::PgRelation) -> Vec<u8> {
    const WHAT: &str = "motion_index_vocabulary";
    let t = crate::am::heap::open_target(Some(index.oid()), None, WHAT);
    // SAFETY: an open vocabtree index.
    let (tree, features) = unsafe {
        let meta = crate::am::meta::read_meta(t.index);
        if meta.generation == 0 {
            raise(
                PgSqlErrorCode::ERRCODE_OBJECT_NOT_IN_PREREQUISITE_STATE,
                format!(
                    "{WHAT}: vocabtree index \"{}\" has no tree yet (VACUUM builds it)",
                    crate::am::heap::rel_name(t.index)
                ),
            );
        }
        let c = crate::am::reader::read_contents(t.index);
        ((*c.tree).clone(), meta.features())
    };
    let build_frames = tree.nodes[0].build_frames;
    encode(&Vocabulary {
        tree,
        features: features.mask(),
        build_frames,
    })
}
