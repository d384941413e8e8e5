//! Motion file formats: BVH and ASF/AMC, read into a [`CanonicalMotion`].
//!
//! [`load_bvh`], [`load_asf_amc`] and [`load_path`] parse a file, run
//! forward kinematics ([`crate::kinematics`]), map the rig onto the 22
//! canonical joints ([`crate::skeleton`]) and bring the result to Y up. The
//! `*_with_rig` variants also return the world positions of every rig point
//! ([`RigMotion`]), for drawing stick figures. The parsers themselves are
//! [`bvh::parse`], [`asf::parse_asf`] and [`asf::parse_amc`].
//!
//! All readers work on bytes (files need not be UTF-8), never panic on any
//! input and report malformed input as a [`MotionError`] that names the
//! line (and column where useful) and what was expected. Sizes are capped
//! ([`MAX_POINTS`], [`MAX_FRAMES`], [`MAX_VALUES`]) so that a hostile file
//! cannot make a backend allocate without bound.
//!
//! Frame rate (`docs/features-spec.md` §0, `reference-poses.md`): the caller's
//! [`LoadOptions::frame_rate`] if given; BVH: 1/`Frame Time`, snapped to the
//! nearest integer when within 0.1 %; AMC: `:SAMPLES-PER-SECOND` if the file
//! says it, else an HDM05-style `_NNN.amc` file-name suffix, else 120 Hz.
//!
//! The module is cut by purpose: [`error`] (the error type), [`lex`]
//! (cursor and tokens), [`number`] (number parsing), [`load`] (bytes to a
//! clip) and the two parsers [`bvh`] and [`asf`]. Everything public is
//! re-exported here, so `formats::load_bvh`, `formats::MotionError` and so
//! on are the paths to use.

pub mod asf;
pub mod bvh;
pub mod error;
pub(crate) mod lex;
pub mod load;
pub(crate) mod number;

pub use error::{ErrorKind, MotionError};
pub(crate) use lex::{end_of_token, is_blank, show, Cursor};
pub use load::{
    load_asf_amc, load_asf_amc_with_rig, load_bvh, load_bvh_with_rig, load_path, load_path_with_rig,
    rate_from_frame_time, Clip, ClipInfo, LoadOptions, RigMotion,
};
pub use number::parse_f64;
pub(crate) use number::{parse_short_f64, parse_uint, short_token};

/// Most rig points (joints, End Sites, bones) a file may declare.
pub const MAX_POINTS: usize = 4096;
/// Most frames a clip may have (over 2 hours at 120 Hz).
pub const MAX_FRAMES: usize = 1_000_000;
/// Most values (frames × channels) a clip may have: 512 MiB of `f64`.
pub const MAX_VALUES: usize = 64 * 1024 * 1024;
/// Deepest nesting of a hierarchy.
pub const MAX_DEPTH: usize = 256;
/// Highest frame rate (frames per second) a file or a caller may give: the
/// SQL functions' `frame_rate` cap. A `Frame Time:` below its inverse is an
/// error, not an infinite rate.
pub const MAX_FRAME_RATE: f64 = 10_000.0;
/// Largest magnitude of a length (an OFFSET, a bone length) and of a joint
/// position after forward kinematics, in the file's units. Motion capture
/// is metres or centimetres; anything near this is a broken file whose
/// squares would overflow in the features.
pub const MAX_MAGNITUDE: f64 = 1.0e9;

/// Checks for a cancel request between frames: the hook the caller set
/// with [`set_interrupt_hook`], if any. The core is Postgres-free; the
/// extension sets a hook that calls `CHECK_FOR_INTERRUPTS()` (which may
/// unwind with the query's cancel error).
#[inline]
pub fn check_interrupts() {
    let p = INTERRUPT_HOOK.load(std::sync::atomic::Ordering::Relaxed);
    if !p.is_null() {
        // SAFETY: only `set_interrupt_hook` stores into the hook, and it
        // stores a `fn()`.
        let f: fn() = unsafe { std::mem::transmute::<*mut (), fn()>(p) };
        f();
    }
}

/// Sets the function [`check_interrupts`] calls (every few thousand frames
/// of parsing, forward kinematics and feature extraction).
pub fn set_interrupt_hook(hook: fn()) {
    INTERRUPT_HOOK.store(hook as *mut (), std::sync::atomic::Ordering::Relaxed);
}

static INTERRUPT_HOOK: std::sync::atomic::AtomicPtr<()> = std::sync::atomic::AtomicPtr::new(std::ptr::null_mut());

/// How many frames pass between two [`check_interrupts`] calls.
pub(crate) const INTERRUPT_EVERY: usize = 4096;

/// Reserves room for `additional` more elements of `v`, or an
/// [`ErrorKind::OutOfMemory`] error naming `what` (never an abort): every
/// buffer whose size depends on the input is reserved this way.
pub fn try_reserve<T>(v: &mut Vec<T>, additional: usize, what: &str) -> Result<(), MotionError> {
    v.try_reserve_exact(additional).map_err(|_| {
        MotionError::new(
            ErrorKind::OutOfMemory,
            format!(
                "out of memory: cannot allocate {} MB for {what}",
                (additional.saturating_mul(std::mem::size_of::<T>()) >> 20).max(1)
            ),
        )
    })
}

/// An empty vector with room for `n` elements (see [`try_reserve`]).
pub fn try_vec<T>(n: usize, what: &str) -> Result<Vec<T>, MotionError> {
    let mut v = Vec::new();
    try_reserve(&mut v, n, what)?;
    Ok(v)
}
