//! The `vocabtree` index's pure logic, without PostgreSQL (as VectorChord
//! keeps its algorithms in Postgres-free crates): the codecs of what its
//! pages hold and the computations over them. The access method
//! (`src/am` of the extension) reads and writes pages and calls these.
//!
//! * [`varint`]: LEB128 varints and zigzag signs.
//! * [`tid`]: [`HeapTid`], a heap tuple identifier.
//! * [`segment`]: posting and directory segments.
//! * [`entry`]: pending clip entries ([`ClipEntry`], [`Unit`]), their
//!   parts and their grouping into clips.
//! * [`tree`]: the tree pages' bytes, leaf and node counts.
//! * [`clips`]: the clip table and forward records (one clip read alone).
//! * [`topk`]: the best k clips by exact pruning.
//! * [`vocabulary`]: a named vocabulary's bytes (export, import).
//! * [`statistics`]: an index's N and N_i as bytes, summed over indexes.
//! * [`generation`]: a generation's lists and N_i, decoding and checking
//!   one, build points, the combined posting source, merge planning.
//!
//! Every decoder returns `None` or `Err` on malformed bytes, never panics
//! (property tests here, and the `index_items` fuzz target).

pub mod clips;
pub mod entry;
pub mod generation;
pub mod segment;
pub mod statistics;
pub mod tid;
pub mod topk;
pub mod tree;
pub mod varint;
pub mod vocabulary;

pub use clips::{records_per_page, ClipRecord, CLIP_RECORD_BYTES};
pub use entry::{aggregate_units, group_clips, split_entry, ClipEntry, PendingClip, TooManyParts, Unit, PART_BYTES};
pub use generation::{
    build_points, build_tree, plan_generation, plan_merge, ClipRef, Generation, GenerationClip, GenerationDecoder,
    GenerationPlan, MergePlan, Postings, NO_BLOCK,
};
pub use segment::{cut_segments, decode_segment, encode_segment, SegmentEncoder, DIRECTORY_TAG, SEGMENT_HEADER};
pub use tid::HeapTid;
pub use tree::{
    decode_tree, encode_tree, leaf_counts, node_counts_of_leaves, node_counts_of_leaves_linked, Links, NodeStats,
    TreeDecoder, NODE_BYTES,
};
