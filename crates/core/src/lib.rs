//! pgmotion-core: everything pgmotion does that does not need PostgreSQL.
//!
//! * [`pose`]: the 39-bit pose (one frame's boolean geometric features).
//! * [`canonical`]: the 22 canonical joints the features are defined on, and
//!   a clip's motion expressed on them (what the formats produce and the
//!   features consume).
//! * [`formats`]: BVH and ASF/AMC readers; [`kinematics`]: forward
//!   kinematics; [`skeleton`]: mapping a rig's joints onto the canonical ones.
//! * [`features`]: the 39 features of `features.md`; [`segment`]: adaptive
//!   segmentation (runs of identical poses).
//! * [`ap`]: affinity propagation; [`vocabtree`]: the vocabulary tree;
//!   [`scoring`]: IDF-weighted L1 scoring; [`metrics`] and [`eval`]:
//!   retrieval evaluation; [`enhanced`], [`enhanced_eval`] and
//!   [`motion_cues`]: the opt-in enhanced scoring and its per-frame cues.

pub mod ap;
pub mod augment;
pub mod canonical;
pub mod enhanced;
pub mod enhanced_eval;
pub mod eval;
pub mod features;
pub mod formats;
pub mod kinematics;
pub mod metrics;
pub mod motion_cues;
pub mod pose;
pub mod scoring;
pub mod segment;
pub mod skeleton;
pub mod synth;
pub mod vocabtree;

pub use pose::Pose;
