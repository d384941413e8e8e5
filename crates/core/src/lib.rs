//! pgmotion-core: everything pgmotion does that does not need PostgreSQL.
//!
//! * [`pose`]: the 39-bit pose (one frame's boolean geometric features).
//! * [`canonical`]: the 22 canonical joints the features are defined on, and
//!   a clip's motion expressed on them (what the formats produce and the
//!   features consume).

pub mod canonical;
pub mod pose;

pub use pose::Pose;
