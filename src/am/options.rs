//! Reloptions of `vocabtree` indexes (`CREATE INDEX ... WITH (...)`), with
//! the core's defaults:
//!
//! | option | default | meaning |
//! |---|---|---|
//! | `min_children` | 5 | fewest clusters AP aims for per node |
//! | `max_children` | 20 | most clusters AP aims for per node |
//! | `leaf_size` | 20 | a node with fewer build frames is a leaf |
//! | `max_points` | 1000 | most distinct poses AP clusters at once (more are subsampled) |
//! | `sample_stride` | 10 | build frames: 1 in this many for long clips |
//! | `sample_min` | 20 | … but at least this many per clip (denser for short clips) |
//! | `build_clips` | 0 | how many clips (in table order) build the tree; 0 = all |
//! | `segmentation` | off | count runs of identical poses once (adaptive segmentation) |
//! | `autobuild_pages` | 16 | an index without a tree builds and stores one at the insert that takes it past this many pages; 0 = only `VACUUM` builds it |
//! | `features` | `whole_body` | the features the index keeps: a named set or a list (`upper_body`, `F15-F26,F31`; `pgmotion_core::features::sets`); every pose is projected onto them first |
//! | `scoring` | `thesis` | `thesis` (the founding thesis's score) or `enhanced` (`pgmotion_core::enhanced`: more channels of words, motion cues, optional alignment) |
//! | `weights` | `1,0,1,1` | `enhanced` only: the channel weights α of nodes, n-grams, cues and phases |
//! | `dtw_weight` | 0 | `enhanced` only: β of the alignment term (0: off) |
//! | `tf` | `sqrt` | `enhanced` only: the term-frequency transform (`raw`, `sqrt`, `log`) |
//! | `tree` | none | a named vocabulary (`motion_tree_build`, table `motion_vocabulary`): the build takes its tree, and the index never builds one of its own |
//!
//! The `enhanced` options are read by every search (nothing the index
//! stores depends on them, see [`super::enhanced`]), so `ALTER INDEX ...
//! SET (weights = ...)` takes effect at the next search, without REINDEX.
//!
//! `max_points` is at most 5000: affinity propagation holds five
//! `max_points²` matrices of f32 (20 bytes × max_points², 500 MB at 5000),
//! and `CREATE INDEX` refuses a build whose clustering would need more than
//! `maintenance_work_mem` ([`clustering_fits`]); `VACUUM`, which builds the
//! tree of an index created empty, leaves it unbuilt with a WARNING instead.
//!
//! `features` is read once, by the build, which stores the set in the
//! metapage; from then on the metapage is what the index is. An
//! `ALTER INDEX ... SET (features = ...)` that changes it leaves a
//! mismatch every search reports as an error naming REINDEX
//! ([`check_features`]).

use pgmotion_core::enhanced::{EnhancedParams, Tf, CHANNELS, CHANNEL_NAMES};
use pgmotion_core::features::sets::FeatureSet;
use pgmotion_core::vocabtree::{Sampling, TreeParams};
use pgrx::pg_sys;
use std::ffi::{c_char, CStr};

/// The options as `build_reloptions` lays them out.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct VocabtreeOptions {
    vl_len_: i32,
    pub min_children: i32,
    pub max_children: i32,
    pub leaf_size: i32,
    pub max_points: i32,
    pub sample_stride: i32,
    pub sample_min: i32,
    pub build_clips: i32,
    pub segmentation: bool,
    pub autobuild_pages: i32,
    /// Offset of the `features` string from the start of the options, 0
    /// when it was not given (`build_reloptions`' layout of a string).
    features: i32,
    /// Offsets of the `scoring`, `weights` and `tf` strings (0: not given).
    scoring: i32,
    weights: i32,
    tf: i32,
    pub dtw_weight: f64,
    /// Offset of the `tree` string (0: not given).
    tree: i32,
}

impl Default for VocabtreeOptions {
    fn default() -> Self {
        let t = TreeParams::default();
        let s = Sampling::default();
        VocabtreeOptions {
            vl_len_: 0,
            min_children: t.ap.min_clusters as i32,
            max_children: t.ap.max_clusters as i32,
            leaf_size: t.min_node_frames as i32,
            max_points: t.ap.max_points as i32,
            sample_stride: s.max_stride as i32,
            sample_min: s.min_per_clip as i32,
            build_clips: 0,
            segmentation: false,
            autobuild_pages: AUTOBUILD_PAGES,
            features: 0,
            scoring: 0,
            weights: 0,
            tf: 0,
            dtw_weight: 0.0,
            tree: 0,
        }
    }
}

impl VocabtreeOptions {
    /// The tree parameters these options give.
    pub fn tree_params(&self) -> TreeParams {
        let mut t = TreeParams::default();
        t.ap.min_clusters = self.min_children as usize;
        t.ap.max_clusters = self.max_children as usize;
        t.ap.max_points = self.max_points as usize;
        t.min_node_frames = self.leaf_size as u64;
        t
    }

    /// The build-frame sampling these options give.
    pub fn sampling(&self) -> Sampling {
        Sampling {
            max_stride: self.sample_stride as usize,
            min_per_clip: self.sample_min as usize,
        }
    }
}

/// Default of `autobuild_pages`: 16 pages (128 kB) of pending entries,
/// a few hundred clips.
const AUTOBUILD_PAGES: i32 = 16;

/// Largest `max_points` (see the module documentation).
pub const MAX_POINTS_LIMIT: i32 = 5000;

static mut KIND: pg_sys::relopt_kind::Type = 0;

const NAMES: [&CStr; 15] = [
    c"min_children",
    c"max_children",
    c"leaf_size",
    c"max_points",
    c"sample_stride",
    c"sample_min",
    c"build_clips",
    c"segmentation",
    c"autobuild_pages",
    c"features",
    c"scoring",
    c"weights",
    c"tf",
    c"dtw_weight",
    c"tree",
];

/// Registers the options (from `_PG_init`).
///
/// # Safety
/// Call once per process, from `_PG_init` (it writes the reloption kind
/// this module keeps in a static).
pub unsafe fn register() {
    let d = VocabtreeOptions::default();
    KIND = pg_sys::add_reloption_kind();
    let lock = pg_sys::AccessExclusiveLock as pg_sys::LOCKMODE;
    let ints: [(&CStr, &CStr, i32, i32, i32); 8] = [
        (NAMES[0], c"fewest clusters per tree node", d.min_children, 2, 1000),
        (NAMES[1], c"most clusters per tree node", d.max_children, 2, 1000),
        (
            NAMES[2],
            c"a node with fewer build frames is a leaf",
            d.leaf_size,
            2,
            1_000_000,
        ),
        (
            NAMES[3],
            c"most distinct poses affinity propagation clusters at once",
            d.max_points,
            10,
            MAX_POINTS_LIMIT,
        ),
        (
            NAMES[4],
            c"build frames: one in this many for long clips",
            d.sample_stride,
            1,
            1000,
        ),
        (
            NAMES[5],
            c"build frames: at least this many per clip",
            d.sample_min,
            1,
            100000,
        ),
        (
            NAMES[6],
            c"clips (in table order) that build the tree, 0 for all",
            0,
            0,
            i32::MAX,
        ),
        (
            NAMES[8],
            c"an index without a tree builds one once it has this many pages, 0 for VACUUM only",
            d.autobuild_pages,
            0,
            i32::MAX,
        ),
    ];
    for (name, desc, def, min, max) in ints {
        pg_sys::add_int_reloption(KIND, name.as_ptr(), desc.as_ptr(), def, min, max, lock);
    }
    pg_sys::add_bool_reloption(
        KIND,
        NAMES[7].as_ptr(),
        c"count runs of identical poses once (adaptive segmentation)".as_ptr(),
        d.segmentation,
        lock,
    );
    pg_sys::add_string_reloption(
        KIND,
        NAMES[9].as_ptr(),
        c"the features the index keeps: a named set (upper_body, legs, ...) or a list (F15-F26,F31)".as_ptr(),
        std::ptr::null(),
        Some(validate_features),
        lock,
    );
    pg_sys::add_string_reloption(
        KIND,
        NAMES[10].as_ptr(),
        c"thesis (the founding thesis's score) or enhanced".as_ptr(),
        std::ptr::null(),
        Some(validate_scoring),
        lock,
    );
    pg_sys::add_string_reloption(
        KIND,
        NAMES[11].as_ptr(),
        c"enhanced scoring: the weights of the nodes, n-grams, cues and phases channels".as_ptr(),
        std::ptr::null(),
        Some(validate_weights),
        lock,
    );
    pg_sys::add_string_reloption(
        KIND,
        NAMES[12].as_ptr(),
        c"enhanced scoring: the term-frequency transform (raw, sqrt, log)".as_ptr(),
        std::ptr::null(),
        Some(validate_tf),
        lock,
    );
    pg_sys::add_string_reloption(
        KIND,
        NAMES[14].as_ptr(),
        c"a named vocabulary (motion_tree_build) whose tree the index takes".as_ptr(),
        std::ptr::null(),
        Some(validate_tree),
        lock,
    );
    pg_sys::add_real_reloption(
        KIND,
        NAMES[13].as_ptr(),
        c"enhanced scoring: the weight of the alignment term, 0 for none".as_ptr(),
        0.0,
        0.0,
        1000.0,
        lock,
    );
}

/// The `scoring` validator.
#[pgrx::pg_guard]
unsafe extern "C-unwind" fn validate_scoring(value: *const c_char) {
    if !value.is_null() {
        parse_scoring(&CStr::from_ptr(value).to_string_lossy());
    }
}

/// The `weights` validator.
#[pgrx::pg_guard]
unsafe extern "C-unwind" fn validate_weights(value: *const c_char) {
    if !value.is_null() {
        parse_weights(&CStr::from_ptr(value).to_string_lossy());
    }
}

/// The `tree` validator: a name (that it exists is checked by the build).
#[pgrx::pg_guard]
unsafe extern "C-unwind" fn validate_tree(value: *const c_char) {
    if !value.is_null() && CStr::from_ptr(value).to_bytes().iter().all(u8::is_ascii_whitespace) {
        invalid("vocabtree: tree must name a vocabulary (table motion_vocabulary)".into());
    }
}

/// The index's `tree` option: the named vocabulary it takes its tree from.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn tree_name(index: pg_sys::Relation) -> Option<String> {
    let p = (*index).rd_options as *const u8;
    if p.is_null() {
        return None;
    }
    let o = &*(p as *const VocabtreeOptions);
    (o.tree > 0).then(|| {
        CStr::from_ptr(p.add(o.tree as usize) as *const c_char)
            .to_string_lossy()
            .trim()
            .to_string()
    })
}

/// The `tf` validator.
#[pgrx::pg_guard]
unsafe extern "C-unwind" fn validate_tf(value: *const c_char) {
    if !value.is_null() {
        parse_tf(&CStr::from_ptr(value).to_string_lossy());
    }
}

fn invalid(message: String) -> ! {
    crate::pose::raise(pgrx::PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE, message)
}

/// `true` for `enhanced`, `false` for `thesis`.
fn parse_scoring(text: &str) -> bool {
    match text.trim() {
        "thesis" => false,
        "enhanced" => true,
        other => invalid(format!("vocabtree: invalid scoring \"{other}\": thesis or enhanced")),
    }
}

fn parse_weights(text: &str) -> [f64; CHANNELS] {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let mut w = [0.0; CHANNELS];
    if parts.len() != CHANNELS {
        invalid(format!(
            "vocabtree: invalid weights \"{text}\": {CHANNELS} numbers, the weights of {}",
            CHANNEL_NAMES.join(", ")
        ));
    }
    for (x, p) in w.iter_mut().zip(&parts) {
        *x = match p.parse::<f64>() {
            Ok(v) if v.is_finite() && (0.0..=1000.0).contains(&v) => v,
            _ => invalid(format!(
                "vocabtree: invalid weights \"{text}\": \"{p}\" is not a number from 0 to 1000"
            )),
        };
    }
    w
}

fn parse_tf(text: &str) -> Tf {
    Tf::parse(text.trim()).unwrap_or_else(|e| invalid(format!("vocabtree: invalid tf: {e}")))
}

/// The index's scoring parameters: `None` for the thesis's score, else the
/// `enhanced` parameters its options give (the core's defaults for what
/// they leave out).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn enhanced(index: pg_sys::Relation) -> Option<EnhancedParams> {
    let p = (*index).rd_options as *const u8;
    if p.is_null() {
        return None;
    }
    let o = &*(p as *const VocabtreeOptions);
    let text = |off: i32| (off > 0).then(|| CStr::from_ptr(p.add(off as usize) as *const c_char).to_string_lossy());
    if !text(o.scoring).is_some_and(|s| parse_scoring(&s)) {
        return None;
    }
    let mut e = EnhancedParams::default();
    if let Some(w) = text(o.weights) {
        e.weights = parse_weights(&w);
    }
    if let Some(t) = text(o.tf) {
        e.tf = parse_tf(&t);
    }
    e.dtw_weight = o.dtw_weight;
    if e.weights.iter().all(|&w| w == 0.0) && e.dtw_weight == 0.0 {
        invalid(format!(
            "vocabtree index \"{}\": enhanced scoring with every weight 0 and dtw_weight 0 scores nothing",
            super::heap::rel_name(index)
        ));
    }
    Some(e)
}

/// The `features` validator: a set `FeatureSet::parse` takes, else an
/// ERROR saying why (NULL is the default, every feature).
#[pgrx::pg_guard]
unsafe extern "C-unwind" fn validate_features(value: *const c_char) {
    if !value.is_null() {
        parse(&CStr::from_ptr(value).to_string_lossy());
    }
}

fn parse(text: &str) -> FeatureSet {
    FeatureSet::parse(text).unwrap_or_else(|e| {
        crate::pose::raise(
            pgrx::PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("vocabtree: invalid features \"{text}\": {e}"),
        )
    })
}

/// `amoptions`.
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn amoptions(reloptions: pg_sys::Datum, validate: bool) -> *mut pg_sys::bytea {
    let off = |f: usize| f as i32;
    let tab: [pg_sys::relopt_parse_elt; 15] = [
        elt(
            NAMES[0],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, min_children)),
        ),
        elt(
            NAMES[1],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, max_children)),
        ),
        elt(
            NAMES[2],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, leaf_size)),
        ),
        elt(
            NAMES[3],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, max_points)),
        ),
        elt(
            NAMES[4],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, sample_stride)),
        ),
        elt(
            NAMES[5],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, sample_min)),
        ),
        elt(
            NAMES[6],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, build_clips)),
        ),
        elt(
            NAMES[7],
            pg_sys::relopt_type::RELOPT_TYPE_BOOL,
            off(std::mem::offset_of!(VocabtreeOptions, segmentation)),
        ),
        elt(
            NAMES[8],
            pg_sys::relopt_type::RELOPT_TYPE_INT,
            off(std::mem::offset_of!(VocabtreeOptions, autobuild_pages)),
        ),
        elt(
            NAMES[9],
            pg_sys::relopt_type::RELOPT_TYPE_STRING,
            off(std::mem::offset_of!(VocabtreeOptions, features)),
        ),
        elt(
            NAMES[10],
            pg_sys::relopt_type::RELOPT_TYPE_STRING,
            off(std::mem::offset_of!(VocabtreeOptions, scoring)),
        ),
        elt(
            NAMES[11],
            pg_sys::relopt_type::RELOPT_TYPE_STRING,
            off(std::mem::offset_of!(VocabtreeOptions, weights)),
        ),
        elt(
            NAMES[12],
            pg_sys::relopt_type::RELOPT_TYPE_STRING,
            off(std::mem::offset_of!(VocabtreeOptions, tf)),
        ),
        elt(
            NAMES[13],
            pg_sys::relopt_type::RELOPT_TYPE_REAL,
            off(std::mem::offset_of!(VocabtreeOptions, dtw_weight)),
        ),
        elt(
            NAMES[14],
            pg_sys::relopt_type::RELOPT_TYPE_STRING,
            off(std::mem::offset_of!(VocabtreeOptions, tree)),
        ),
    ];
    let r = pg_sys::build_reloptions(
        reloptions,
        validate,
        KIND,
        std::mem::size_of::<VocabtreeOptions>(),
        tab.as_ptr(),
        tab.len() as i32,
    );
    if validate && !r.is_null() {
        let o = &*(r as *const VocabtreeOptions);
        if o.min_children > o.max_children {
            crate::pose::raise(
                pgrx::PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!(
                    "vocabtree: min_children ({}) must not exceed max_children ({})",
                    o.min_children, o.max_children
                ),
            );
        }
    }
    r as *mut pg_sys::bytea
}

fn elt(name: &CStr, t: pg_sys::relopt_type::Type, offset: i32) -> pg_sys::relopt_parse_elt {
    pg_sys::relopt_parse_elt {
        optname: name.as_ptr(),
        opttype: t,
        offset,
    }
}

/// The options of an index relation (defaults where none were given).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn of(index: pg_sys::Relation) -> VocabtreeOptions {
    let p = (*index).rd_options as *const VocabtreeOptions;
    if p.is_null() {
        VocabtreeOptions::default()
    } else {
        *p
    }
}

/// The feature set the index's `features` option names (every feature when
/// it has none).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn features(index: pg_sys::Relation) -> FeatureSet {
    let p = (*index).rd_options as *const u8;
    if p.is_null() {
        return FeatureSet::WHOLE_BODY;
    }
    let o = &*(p as *const VocabtreeOptions);
    if o.features <= 0 {
        return FeatureSet::WHOLE_BODY;
    }
    parse(&CStr::from_ptr(p.add(o.features as usize) as *const c_char).to_string_lossy())
}

/// The set the index was built over (its metapage's), checked against its
/// `features` option: a set changed by `ALTER INDEX ... SET` since the
/// build is an ERROR that says to REINDEX.
///
/// # Safety
/// `index` must be an open vocabtree index relation whose metapage is `meta`.
pub unsafe fn check_features(index: pg_sys::Relation, meta: &super::meta::MetaData) -> FeatureSet {
    let built = meta.features();
    let now = features(index);
    if built != now {
        crate::pose::raise(
            pgrx::PgSqlErrorCode::ERRCODE_OBJECT_NOT_IN_PREREQUISITE_STATE,
            format!(
                "vocabtree index \"{}\" was built over features {}, its features option now says {}: REINDEX it",
                super::heap::rel_name(index),
                describe(built),
                describe(now)
            ),
        );
    }
    built
}

/// A set as a name when it has one, else as ranges.
pub fn describe(set: FeatureSet) -> String {
    set.name()
        .map(str::to_string)
        .unwrap_or_else(|| pgmotion_core::features::sets::feature_ranges(&set.features()))
}

/// Whether clustering `distinct` distinct build poses (at most
/// `max_points` at once) fits into `maintenance_work_mem`; the bytes it
/// needs.
pub fn clustering_fits(distinct: usize, max_points: i32) -> (bool, u64) {
    let n = distinct.min(max_points.max(2) as usize);
    let need = pgmotion_core::ap::clustering_bytes(n);
    // SAFETY: a GUC variable, read in the backend's thread.
    let limit = unsafe { pg_sys::maintenance_work_mem } as u64 * 1024;
    (need <= limit, need)
}

/// What to say of a clustering that does not fit into `maintenance_work_mem`.
pub fn clustering_too_large(name: &str, distinct: usize, max_points: i32, need: u64) -> String {
    // SAFETY: a GUC variable, read in the backend's thread.
    let mwm = unsafe { pg_sys::maintenance_work_mem } as u64;
    format!(
        "vocabtree index \"{name}\": clustering {} distinct poses at once (max_points = {max_points}) needs about {} MB, more than maintenance_work_mem ({} MB); raise maintenance_work_mem or lower max_points",
        distinct.min(max_points.max(2) as usize),
        need.div_ceil(1 << 20),
        mwm / 1024
    )
}
