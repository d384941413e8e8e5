//! The `enhanced` scoring of a vocabtree index (`WITH (scoring =
//! 'enhanced')`): the core's [`pgmotion_core::enhanced`] score — the
//! thesis's IDF-weighted L1 over more channels of words (tree nodes,
//! n-grams of nodes, motion cues joined with nodes, phases of the clip),
//! with the channel weights `weights`, the term-frequency transform `tf`
//! and the alignment term `dtw_weight` of the index's options.
//!
//! # What it reads
//!
//! The index keeps what the thesis's score keeps (the tree, the clips'
//! TIDs and keys, posting lists); the enhanced words depend on the order of
//! each clip's frames and on their motion cues, which the index does not
//! store, so they are computed from the clips' rows: every clip of the
//! index (its generation and its pending entries) is read from the heap by
//! its TID — any row version, so the statistics do not depend on the
//! snapshot —, its poses projected onto the index's features and turned
//! into words under the index's tree. The words and their statistics (N,
//! N_w per channel) are held by the backend, as [`super::reader`] holds the
//! index read whole, and reused by every search until the index changes
//! (an insert, a VACUUM) or its options do. Nothing on disk depends on the
//! enhanced options, so `ALTER INDEX ... SET (weights = ...)` takes effect
//! at the next search, without REINDEX.
//!
//! A clip's statistics count the clips of the index whose row the heap
//! still holds: as in the thesis mode, a deleted clip counts until VACUUM
//! removes it, unless the heap pruned its row first.
//!
//! Motion cues come with the poses: `motion_cued_poses_from_bvh` (or the
//! trigger's `cues=on`) stores each frame's cue in its pose. A clip (or a
//! query) whose poses do not all carry a cue has no cue words; its cue
//! channel scores the same against every clip.
//!
//! Exactness: a search's scores are [`EnhancedIndex::scores`] and
//! `motion_score` is [`EnhancedIndex::pair_score`] over the same words and
//! statistics, the dense definition; the core's tests prove them equal, and
//! the oracle tests here check them through SQL.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use pgmotion_core::enhanced::{clip_words, ClipWords, EnhancedIndex, EnhancedParams};
use pgmotion_core::index::ClipRef;
use pgmotion_core::scoring::rank_key;
use pgmotion_core::vocabtree::VocabTree;
use pgmotion_core::Pose as CorePose;
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::heap::{rel_name, snapshot_any, KeyFetcher};
use super::ranking::{Candidates, RankedClip};
use super::reader::{read_contents, Contents};
use crate::pose::raise;

/// A clip's frames: the poses (projected onto the index's features) and,
/// when every frame has one, their cue codes.
pub struct Frames {
    pub poses: Vec<CorePose>,
    pub cues: Vec<u8>,
}

/// The enhanced words of every clip of an index, with their statistics.
pub struct Words {
    /// What they were computed from: the index as read, and the options.
    contents: Rc<Contents>,
    pub params: EnhancedParams,
    pub index: EnhancedIndex,
    /// The clip of each core clip id.
    pub clips: Vec<ClipRef>,
    /// Core clip ids by a hash of their frames, and each clip's frames (as
    /// [`Frames::packed`]): the operator `<=>`, computed row by row on the
    /// rows an index scan returns, finds a row's words here instead of
    /// computing them again.
    by_frames: HashMap<u64, Vec<u32>>,
    frames: Vec<Vec<u64>>,
}

impl Frames {
    /// Pose bits with the cue code + 1 above them (0: none).
    fn packed(&self) -> Vec<u64> {
        self.poses
            .iter()
            .enumerate()
            .map(|(i, p)| p.bits() | self.cues.get(i).map_or(0, |&c| (c as u64 + 1) << 39))
            .collect()
    }
}

/// FNV-1a over the packed frames.
fn frames_hash(packed: &[u64]) -> u64 {
    packed.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
        (h ^ x).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Words {
    /// The words of a query clip under the index's tree and options.
    pub fn query(&self, frames: &Frames) -> ClipWords {
        words_of(&self.contents.tree, frames, &self.params)
    }

    /// The words of a clip: those the index holds for a clip with exactly
    /// these frames, else computed.
    pub fn clip(&self, frames: &Frames) -> std::borrow::Cow<'_, ClipWords> {
        let packed = frames.packed();
        if let Some(ids) = self.by_frames.get(&frames_hash(&packed)) {
            for &id in ids {
                if self.frames[id as usize] == packed {
                    if let Some(w) = self.index.clip_words(id) {
                        return std::borrow::Cow::Borrowed(w);
                    }
                }
            }
        }
        std::borrow::Cow::Owned(self.query(frames))
    }

    /// Frames of a clip or query with their poses projected onto the
    /// index's features.
    pub fn project(&self, poses: Vec<CorePose>, cues: Vec<u8>) -> Frames {
        project(poses, cues, &self.contents)
    }

    /// Every clip of the index scored against the query.
    pub fn candidates(&self, q: &ClipWords) -> Candidates {
        let scores = self.index.scores(q);
        let clips = self
            .clips
            .iter()
            .zip(scores)
            .map(|(c, s)| RankedClip {
                grid: rank_key(s),
                key: c.key,
                tid: c.tid,
                score_bits: s.to_bits(),
            })
            .collect();
        Candidates::new(clips)
    }

    /// `motion_score`: the score of a clip's frames against a query's, from
    /// the definition, with this index's statistics.
    pub fn pair_score(&self, query: &Frames, clip: &Frames) -> f64 {
        self.index.pair_score(&self.query(query), &self.query(clip))
    }
}

fn words_of(tree: &VocabTree, frames: &Frames, params: &EnhancedParams) -> ClipWords {
    clip_words(tree, &frames.poses, &frames.cues, params)
}

/// A `pose[]` datum's frames, projected onto the index's features.
///
/// # Safety
/// `d` must be a non-NULL `pose[]` datum.
pub unsafe fn datum_frames(d: pg_sys::Datum, what: &str, contents: &Contents) -> Frames {
    use pgrx::FromDatum;
    let Some(a) = pgrx::Array::<crate::pose::Pose>::from_datum(d, false) else {
        return Frames {
            poses: Vec::new(),
            cues: Vec::new(),
        };
    };
    let (poses, cues) = crate::pose::array_poses_and_cues(a, what);
    project(poses, cues, contents)
}

/// Frames with their poses projected onto the index's features.
pub fn project(mut poses: Vec<CorePose>, cues: Vec<u8>, contents: &Contents) -> Frames {
    let features = contents.meta.features();
    if !features.is_whole_body() {
        poses.iter_mut().for_each(|p| *p = features.project(*p));
    }
    Frames { poses, cues }
}

thread_local! {
    static CACHE: RefCell<HashMap<u32, Rc<Words>>> = RefCell::new(HashMap::new());
}

/// The enhanced words of every clip of the index under `params`, from the
/// backend's cache when neither the index nor the options changed.
///
/// # Safety
/// `index` must be an open vocabtree index relation whose table is open
/// and locked by the caller.
pub unsafe fn words(index: pg_sys::Relation, params: &EnhancedParams) -> Rc<Words> {
    let contents = read_contents(index);
    let oid = (*index).rd_id.to_u32();
    let cached = CACHE.with(|c| c.borrow().get(&oid).cloned());
    if let Some(w) = cached.filter(|w| Rc::ptr_eq(&w.contents, &contents) && w.params == *params) {
        return w;
    }
    CACHE.with(|c| c.borrow_mut().remove(&oid));
    let w = Rc::new(compute(index, contents, params));
    CACHE.with(|c| c.borrow_mut().insert(oid, w.clone()));
    w
}

/// Reads every clip's row and computes its words.
unsafe fn compute(index: pg_sys::Relation, contents: Rc<Contents>, params: &EnhancedParams) -> Words {
    let pose_att = *(*(*index).rd_index).indkey.values.as_ptr();
    if pose_att <= 0 {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!(
                "vocabtree index \"{}\": enhanced scoring needs an index on a pose[] column, not on an expression",
                rel_name(index)
            ),
        );
    }
    let heap = pg_sys::relation_open((*(*index).rd_index).indrelid, pg_sys::AccessShareLock as i32);
    let meta = contents.meta;
    let mut fetcher = KeyFetcher::new(heap, meta.pk_attnum, pg_sys::Oid::from(meta.pk_type));
    let mut core = EnhancedIndex::new(params);
    let mut clips = Vec::with_capacity(contents.clips.len());
    let mut by_frames: HashMap<u64, Vec<u32>> = HashMap::new();
    let mut all_frames = Vec::with_capacity(contents.clips.len());
    for (n, c) in contents.clips.iter().enumerate() {
        if n % 256 == 0 {
            pg_sys::check_for_interrupts!();
        }
        // Any version of the row: the index entry is there until VACUUM
        // removes it, and the indexed column is the same in every version
        // the TID reaches (a HOT chain never changes it).
        let Some(d) = fetcher.clip_column(c.tid, c.key, pose_att, snapshot_any()) else {
            continue;
        };
        let frames = datum_frames(d, "vocabtree", &contents);
        if frames.poses.is_empty() {
            continue;
        }
        let id = core.insert(words_of(&contents.tree, &frames, params));
        let packed = frames.packed();
        by_frames.entry(frames_hash(&packed)).or_default().push(id);
        all_frames.push(packed);
        clips.push(*c);
    }
    drop(fetcher);
    pg_sys::relation_close(heap, pg_sys::AccessShareLock as i32);
    core.refresh();
    Words {
        contents,
        params: params.clone(),
        index: core,
        clips,
        by_frames,
        frames: all_frames,
    }
}
