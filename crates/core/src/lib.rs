//! pgmotion-core: everything pgmotion does that does not need PostgreSQL.
//!
//! * [`pose`]: the 39-bit pose (one frame's boolean geometric features).
//! * [`canonical`]: the 22 canonical joints the features are defined on, and
//!   a clip's motion expressed on them (what the formats produce and the
//!   features consume).
//! * [`geom`]: the vector and rotation math every module uses.
//! * [`formats`]: BVH and ASF/AMC readers; [`kinematics`]: forward
//!   kinematics; [`skeleton`]: mapping a rig's joints onto the canonical ones.
//! * [`features`]: the 39 features of `docs/features-spec.md`; [`segment`]:
//!   adaptive segmentation (runs of identical poses); [`augment`]: motion
//!   augmentations for the benchmarks.
//! * [`dataset`]: labelled data folders (`labels.csv`,
//!   `poses-reference.csv`).
//! * [`ap`]: affinity propagation; [`vocabtree`]: the vocabulary tree;
//!   [`scoring`]: IDF-weighted L1 scoring; [`metrics`] and [`eval`]:
//!   retrieval evaluation; [`locate`]: the best intervals of long clips
//!   for a short query; [`excerpt`]: a BVH of a clip's frames start..end;
//!   [`enhanced`], [`enhanced_eval`] and [`motion_cues`]: the opt-in
//!   enhanced scoring and its per-frame cues.

pub mod ap;
pub mod augment;
pub mod canonical;
pub mod dataset;
pub mod enhanced;
pub mod enhanced_eval;
pub mod enhanced_learn;
pub mod eval;
pub mod excerpt;
pub mod features;
pub mod formats;
pub mod geom;
pub mod index;
pub mod kinematics;
pub mod locate;
pub mod metrics;
pub mod motion_cues;
pub mod pose;
pub mod scoring;
pub mod segment;
pub mod skeleton;
pub mod vocabtree;

pub use pose::Pose;
