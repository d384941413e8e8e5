//! The canonical joints of `docs/features-spec.md` §1 and a clip's motion on them.
//!
//! Format readers (BVH, ASF/AMC) and skeleton mapping produce a
//! [`CanonicalMotion`]; feature extraction consumes it. Positions are world
//! coordinates, **Y up**, right-handed with *forward = left × up* (left
//! joints at +X, toes toward +Z on a character facing +Z). Units are
//! whatever the file used: every feature threshold is relative to a body
//! measure of the same clip.

/// One of the 22 points of the joint set J (`docs/features-spec.md` §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Joint {
    Root = 0,
    LHip,
    RHip,
    LKnee,
    RKnee,
    LAnkle,
    RAnkle,
    LToes,
    RToes,
    Belly,
    Chest,
    Neck,
    Head,
    HeadTop,
    LShoulder,
    RShoulder,
    LElbow,
    RElbow,
    LWrist,
    RWrist,
    LFingers,
    RFingers,
}

/// Number of canonical joints.
pub const JOINT_COUNT: usize = 22;

impl Joint {
    /// All joints, in index order.
    pub const ALL: [Joint; JOINT_COUNT] = [
        Joint::Root,
        Joint::LHip,
        Joint::RHip,
        Joint::LKnee,
        Joint::RKnee,
        Joint::LAnkle,
        Joint::RAnkle,
        Joint::LToes,
        Joint::RToes,
        Joint::Belly,
        Joint::Chest,
        Joint::Neck,
        Joint::Head,
        Joint::HeadTop,
        Joint::LShoulder,
        Joint::RShoulder,
        Joint::LElbow,
        Joint::RElbow,
        Joint::LWrist,
        Joint::RWrist,
        Joint::LFingers,
        Joint::RFingers,
    ];

    /// Index into a [`Frame`].
    #[inline]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The toolbox's name for the joint (`docs/features-spec.md` §1).
    pub const fn name(self) -> &'static str {
        match self {
            Joint::Root => "root",
            Joint::LHip => "lhip",
            Joint::RHip => "rhip",
            Joint::LKnee => "lknee",
            Joint::RKnee => "rknee",
            Joint::LAnkle => "lankle",
            Joint::RAnkle => "rankle",
            Joint::LToes => "ltoes",
            Joint::RToes => "rtoes",
            Joint::Belly => "belly",
            Joint::Chest => "chest",
            Joint::Neck => "neck",
            Joint::Head => "head",
            Joint::HeadTop => "headtop",
            Joint::LShoulder => "lshoulder",
            Joint::RShoulder => "rshoulder",
            Joint::LElbow => "lelbow",
            Joint::RElbow => "relbow",
            Joint::LWrist => "lwrist",
            Joint::RWrist => "rwrist",
            Joint::LFingers => "lfingers",
            Joint::RFingers => "rfingers",
        }
    }

    /// The same joint on the other side of the body (itself for the midline).
    pub const fn mirror(self) -> Joint {
        match self {
            Joint::LHip => Joint::RHip,
            Joint::RHip => Joint::LHip,
            Joint::LKnee => Joint::RKnee,
            Joint::RKnee => Joint::LKnee,
            Joint::LAnkle => Joint::RAnkle,
            Joint::RAnkle => Joint::LAnkle,
            Joint::LToes => Joint::RToes,
            Joint::RToes => Joint::LToes,
            Joint::LShoulder => Joint::RShoulder,
            Joint::RShoulder => Joint::LShoulder,
            Joint::LElbow => Joint::RElbow,
            Joint::RElbow => Joint::LElbow,
            Joint::LWrist => Joint::RWrist,
            Joint::RWrist => Joint::LWrist,
            Joint::LFingers => Joint::RFingers,
            Joint::RFingers => Joint::LFingers,
            j => j,
        }
    }
}

/// A 3-D point or vector (defined in [`crate::geom`]).
pub use crate::geom::Vec3;

/// The world positions of the 22 canonical joints in one frame, indexed by
/// [`Joint::index`].
pub type Frame = [Vec3; JOINT_COUNT];

/// A clip's motion on the canonical joints: what feature extraction needs.
#[derive(Debug, Clone, PartialEq)]
pub struct CanonicalMotion {
    /// Frames per second, already snapped as `docs/features-spec.md` §0 says.
    pub frame_rate: f64,
    /// One entry per frame, in time order. Never empty.
    pub frames: Vec<Frame>,
}

impl CanonicalMotion {
    /// Position of `joint` in frame `t`.
    #[inline]
    pub fn at(&self, t: usize, joint: Joint) -> Vec3 {
        self.frames[t][joint.index()]
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}
