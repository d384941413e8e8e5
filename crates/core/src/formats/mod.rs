//! Motion file formats: BVH and ASF/AMC (in progress).

pub mod asf;
pub mod bvh;
