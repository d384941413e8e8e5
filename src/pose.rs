//! The SQL `pose` type: 8 bytes, passed by value, holding the 39 features of
//! one frame (bit i-1 = F_i, as in [`pgmotion_core::Pose`]).
//!
//! Bit order of every form (F_k, k = 1 … 39; the README has the table):
//! * text (`pose_in`/`pose_out`): character k from the left is F_k;
//! * `bit(39)` casts: bit k from the left is F_k (so `p::bit(39)::text` is
//!   the text form), and the btree order is this one (F1 most significant);
//! * `bigint` casts: the stored value, F_k in the bit of value 2^(k-1) (F1
//!   least significant), so `p::bigint` is not `p::bit(39)::bigint`
//!   (PostgreSQL reads a bit string's leftmost bit as the most significant).
//!   Kept so on purpose: it is the datum, the binary wire format below,
//!   `pgmotion_core::Pose::bits()` and the CLI's and Python's `bits`;
//! * binary send/receive: that `bigint`, 8 bytes big-endian.
//!
//! The type itself, its I/O functions and its operators are declared by hand
//! in `sql/pose_type.sql` (run first) and `sql/pose_operators.sql` (run last),
//! because pgrx's derived types are always varlena. This module supplies the
//! Rust functions behind them and the datum conversions that let other
//! `#[pg_extern]`s take `Pose`, `Array<Pose>` and return `Vec<Pose>`.

use core::ffi::CStr;
use pgmotion_core::motion_cues::CUE_CODES;
use pgmotion_core::pose::{PoseError, FEATURE_COUNT};
use pgrx::callconv::{Arg, ArgAbi, BoxRet, FcInfo};
use pgrx::datum::Datum as BorrowedDatum;
use pgrx::datum::UnboxDatum;
use pgrx::pgrx_sql_entity_graph::metadata::{
    ArgumentError, ReturnsError, ReturnsRef, SqlMappingRef, SqlTranslatable, TypeOrigin,
};
use pgrx::prelude::*;

pgrx::extension_sql_file!("../sql/pose_type.sql", name = "pose_type", bootstrap);

/// A pose as PostgreSQL sees it: the 39 features and, optionally, the
/// frame's motion cue (its travel and turning,
/// `pgmotion_core::motion_cues`), which the `enhanced` scoring of a
/// vocabtree index reads and everything else ignores.
///
/// The datum is the features in bits 0–38 (F_k in the bit of value
/// 2^(k-1)) and, in bits 39–45, the cue code + 1 (0: no cue). The text form
/// of a pose with a cue is its 39 characters, `/` and the code (`…0101/17`).
/// Equality, ordering and hashing take the cue into account (features
/// first, then the cue; a pose without a cue sorts first); the bitwise
/// operators, the Hamming distance, the `bit(39)` cast and every feature
/// function act on the features alone, and the bitwise operators' results
/// carry no cue.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, PartialOrd, Ord)]
pub struct Pose(pub pgmotion_core::Pose, pub Cue);

/// A frame's motion cue as a pose carries it: 0 for none, else code + 1.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, Default, PartialOrd, Ord)]
pub struct Cue(u8);

impl Cue {
    /// No cue.
    pub const NONE: Cue = Cue(0);

    /// The cue of code `code` (`0 .. CUE_CODES`).
    pub fn of(code: u8) -> Cue {
        debug_assert!(code < CUE_CODES);
        Cue(code + 1)
    }

    /// The code, if the pose carries one.
    pub fn code(self) -> Option<u8> {
        self.0.checked_sub(1)
    }
}

/// Where the cue sits in the datum.
const CUE_SHIFT: u32 = 39;

impl Pose {
    /// A pose without a cue.
    pub fn plain(p: pgmotion_core::Pose) -> Pose {
        Pose(p, Cue::NONE)
    }

    /// The stored value: features, and the cue above them.
    pub fn datum_bits(self) -> u64 {
        self.0.bits() | (self.1 .0 as u64) << CUE_SHIFT
    }

    /// The pose of a stored value; an ERROR for bits no pose has.
    pub fn from_datum_bits(v: u64) -> Pose {
        let cue = v >> CUE_SHIFT;
        if cue > CUE_CODES as u64 {
            raise(
                PgSqlErrorCode::ERRCODE_NUMERIC_VALUE_OUT_OF_RANGE,
                format!(
                    "pose value {v} is out of range: bits 0-38 hold the features, bits 39-45 a cue code + 1 (at most {CUE_CODES}), higher bits must be 0"
                ),
            );
        }
        Pose(pgmotion_core::Pose::from_bits_truncate(v), Cue(cue as u8))
    }

    #[inline]
    fn from_datum_value(datum: pg_sys::Datum) -> Pose {
        // Mask anyway, so that a corrupt datum cannot produce a pose with
        // bits the operators do not expect.
        let v = datum.value() as u64;
        let cue = ((v >> CUE_SHIFT) & 0x7f) as u8;
        Pose(
            pgmotion_core::Pose::from_bits_truncate(v),
            if cue > CUE_CODES { Cue::NONE } else { Cue(cue) },
        )
    }
}

/// Raises the SQL error for a pose that cannot be built.
pub(crate) fn pose_error(err: PoseError) -> ! {
    let code = match err {
        PoseError::WrongLength(_) => PgSqlErrorCode::ERRCODE_STRING_DATA_LENGTH_MISMATCH,
        PoseError::BadChar { .. } => PgSqlErrorCode::ERRCODE_INVALID_TEXT_REPRESENTATION,
        PoseError::OutOfRange(_) | PoseError::NoSuchFeatureNumber(_) => {
            PgSqlErrorCode::ERRCODE_NUMERIC_VALUE_OUT_OF_RANGE
        }
        PoseError::UnknownFeature(_) => PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
    };
    raise(code, err.to_string());
}

/// The poses of a `pose[]`; a NULL element is an error naming `what`.
pub(crate) fn array_poses(a: Array<Pose>, what: &str) -> Vec<pgmotion_core::Pose> {
    array_cued_poses(a, what).into_iter().map(|p| p.0).collect()
}

/// The poses of a `pose[]` and their cue codes: one per pose when every
/// pose carries a cue, else none (a clip is scored with cues only when all
/// its frames have one). A NULL element is an error naming `what`.
pub(crate) fn array_poses_and_cues(a: Array<Pose>, what: &str) -> (Vec<pgmotion_core::Pose>, Vec<u8>) {
    split_cues(&array_cued_poses(a, what))
}

/// The features of poses, and their cue codes when every one has a cue.
pub(crate) fn split_cues(poses: &[Pose]) -> (Vec<pgmotion_core::Pose>, Vec<u8>) {
    let cues: Option<Vec<u8>> = poses.iter().map(|p| p.1.code()).collect();
    (poses.iter().map(|p| p.0).collect(), cues.unwrap_or_default())
}

/// The poses of a `pose[]` with their cues; a NULL element is an error.
pub(crate) fn array_cued_poses(a: Array<Pose>, what: &str) -> Vec<Pose> {
    // A clip is a list of frames: an array of two or more dimensions
    // (which iterating would flatten) is an error.
    let raw = a.into_array_type();
    // SAFETY: a detoasted array, in the current memory context.
    let ndim = unsafe { (*raw).ndim };
    if ndim > 1 {
        raise(
            PgSqlErrorCode::ERRCODE_ARRAY_ELEMENT_ERROR,
            format!("{what}: a clip is a one-dimensional pose[], not an array of {ndim} dimensions"),
        );
    }
    // No NULL bitmap (the usual clip): the 8-byte values read where they
    // lie, each masked as a datum is.
    // SAFETY: a detoasted array of pose (8 bytes, by value, double
    // aligned): its data starts at the maximally aligned end of the
    // header and holds dims[0] values.
    unsafe {
        if ndim == 1 && (*raw).dataoffset == 0 {
            let header = std::mem::size_of::<pg_sys::ArrayType>() + 2 * std::mem::size_of::<i32>();
            let data = (raw as *const u8).add(header.next_multiple_of(pg_sys::MAXIMUM_ALIGNOF as usize));
            let len = *(raw as *const u8)
                .add(std::mem::size_of::<pg_sys::ArrayType>())
                .cast::<i32>();
            return (0..len.max(0) as usize)
                .map(|i| Pose::from_datum_value(pg_sys::Datum::from(data.cast::<u64>().add(i).read_unaligned())))
                .collect();
        }
    }
    // SAFETY: the same array, wrapped again.
    let a = unsafe { Array::<Pose>::from_datum(pg_sys::Datum::from(raw), false) };
    let Some(a) = a else { return Vec::new() };
    a.iter()
        .map(|p| match p {
            Some(p) => p,
            None => raise(
                PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
                format!("{what}: pose arrays must not contain NULL"),
            ),
        })
        .collect()
}

/// A `pose[]` literal of these poses, for SQL in tests.
#[cfg(any(test, feature = "pg_test"))]
pub(crate) fn pose_array_sql(poses: &[pgmotion_core::Pose]) -> String {
    let body: Vec<String> = poses.iter().map(|p| p.to_string()).collect();
    format!("'{{{}}}'::pose[]", body.join(","))
}

/// Raises an SQL error with this code and message (a NUL in it is written
/// `\0`: PostgreSQL's messages are C strings and would end there).
pub(crate) fn raise(code: PgSqlErrorCode, message: impl Into<String>) -> ! {
    let mut message: String = message.into();
    if message.contains('\0') {
        message = message.replace('\0', "\\0");
    }
    ereport!(ERROR, code, message);
}

unsafe impl SqlTranslatable for Pose {
    const TYPE_IDENT: &'static str = pgrx::pgrx_resolved_type!(Pose);
    // The type is created by the bootstrap SQL above, which pgrx emits first.
    const TYPE_ORIGIN: TypeOrigin = TypeOrigin::External;
    const ARGUMENT_SQL: Result<SqlMappingRef, ArgumentError> = Ok(SqlMappingRef::literal("pose"));
    const RETURN_SQL: Result<ReturnsRef, ReturnsError> = Ok(ReturnsRef::One(SqlMappingRef::literal("pose")));
}

impl FromDatum for Pose {
    #[inline]
    unsafe fn from_polymorphic_datum(datum: pg_sys::Datum, is_null: bool, _typoid: pg_sys::Oid) -> Option<Pose> {
        if is_null {
            None
        } else {
            Some(Pose::from_datum_value(datum))
        }
    }
}

impl IntoDatum for Pose {
    #[inline]
    fn into_datum(self) -> Option<pg_sys::Datum> {
        Some(pg_sys::Datum::from(self.datum_bits()))
    }

    fn type_oid() -> pg_sys::Oid {
        pose_type_oid()
    }
}

unsafe impl<'fcx> ArgAbi<'fcx> for Pose {
    unsafe fn unbox_arg_unchecked(arg: Arg<'_, 'fcx>) -> Self {
        let index = arg.index();
        unsafe {
            arg.unbox_arg_using_from_datum()
                .unwrap_or_else(|| panic!("argument {index} must not be null"))
        }
    }
}

unsafe impl BoxRet for Pose {
    unsafe fn box_into<'fcx>(self, fcinfo: &mut FcInfo<'fcx>) -> BorrowedDatum<'fcx> {
        unsafe { fcinfo.return_raw_datum(pg_sys::Datum::from(self.datum_bits())) }
    }
}

unsafe impl UnboxDatum for Pose {
    type As<'src> = Pose;
    #[inline]
    unsafe fn unbox<'src>(datum: BorrowedDatum<'src>) -> Pose
    where
        Self: 'src,
    {
        Pose::from_datum_value(datum.sans_lifetime())
    }
}

thread_local! {
    static POSE_OID: std::cell::Cell<pg_sys::Oid> = const { std::cell::Cell::new(pg_sys::InvalidOid) };
}

/// The oid of type `pose` in the schema the extension was created in,
/// cached per backend and re-checked against the catalog cache (the
/// extension may have been dropped and created again).
pub fn pose_type_oid() -> pg_sys::Oid {
    let cached = POSE_OID.with(|c| c.get());
    if cached != pg_sys::InvalidOid && type_is_named(cached, c"pose") {
        return cached;
    }
    let oid = extension_type_oid(c"pose");
    POSE_OID.with(|c| c.set(oid));
    oid
}

fn type_is_named(oid: pg_sys::Oid, name: &CStr) -> bool {
    unsafe {
        let tup = pg_sys::SearchSysCache1(pg_sys::SysCacheIdentifier::TYPEOID as i32, pg_sys::Datum::from(oid));
        if tup.is_null() {
            return false;
        }
        let form = pg_sys::GETSTRUCT(tup) as *const pg_sys::FormData_pg_type;
        let same = CStr::from_ptr((*form).typname.data.as_ptr()) == name;
        pg_sys::ReleaseSysCache(tup);
        same
    }
}

/// The schema of extension pgmotion, read from pg_extension (PostgreSQL 15
/// has no `get_extension_schema`).
pub fn extension_schema() -> Option<pg_sys::Oid> {
    unsafe {
        let rel = pg_sys::table_open(pg_sys::ExtensionRelationId, pg_sys::AccessShareLock as i32);
        let mut key = pg_sys::ScanKeyData::default();
        pg_sys::ScanKeyInit(
            &mut key,
            pg_sys::Anum_pg_extension_extname as pg_sys::AttrNumber,
            pg_sys::BTEqualStrategyNumber as pg_sys::StrategyNumber,
            pg_sys::F_NAMEEQ.into(),
            pg_sys::Datum::from(c"pgmotion".as_ptr()),
        );
        let scan = pg_sys::systable_beginscan(
            rel,
            pg_sys::Oid::from(pg_sys::ExtensionNameIndexId),
            true,
            std::ptr::null_mut(),
            1,
            &mut key,
        );
        let tup = pg_sys::systable_getnext(scan);
        let nsp = if tup.is_null() {
            None
        } else {
            let form = pg_sys::GETSTRUCT(tup) as *const pg_sys::FormData_pg_extension;
            Some((*form).extnamespace)
        };
        pg_sys::systable_endscan(scan);
        pg_sys::table_close(rel, pg_sys::AccessShareLock as i32);
        nsp
    }
}

/// The oid of a type of this extension, by name, looked up in the
/// extension's own schema (so it does not depend on `search_path`).
pub fn extension_type_oid(name: &CStr) -> pg_sys::Oid {
    unsafe {
        let oid = match extension_schema() {
            Some(nsp) => pg_sys::GetSysCacheOid(
                pg_sys::SysCacheIdentifier::TYPENAMENSP as i32,
                pg_sys::Anum_pg_type_oid as pg_sys::AttrNumber,
                pg_sys::Datum::from(name.as_ptr()),
                pg_sys::Datum::from(nsp),
                pg_sys::Datum::from(0),
                pg_sys::Datum::from(0),
            ),
            // Inside CREATE EXTENSION itself the row is not there yet.
            None => pg_sys::TypenameGetTypid(name.as_ptr()),
        };
        if oid == pg_sys::InvalidOid {
            raise(
                PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
                format!("type {} of extension pgmotion not found", name.to_string_lossy()),
            );
        }
        oid
    }
}

// ---------------------------------------------------------------------------
// I/O

#[pg_extern(sql = false, immutable, parallel_safe)]
fn pose_in(input: &CStr) -> Pose {
    let text = match input.to_str() {
        Ok(t) => t,
        Err(_) => raise(
            PgSqlErrorCode::ERRCODE_INVALID_TEXT_REPRESENTATION,
            "pose text must be 39 characters of 0 and 1",
        ),
    };
    let text = text.trim();
    let (features, cue) = match text.split_once('/') {
        None => (text, Cue::NONE),
        Some((f, c)) => match c.trim().parse::<u8>() {
            Ok(code) if code < CUE_CODES => (f.trim_end(), Cue::of(code)),
            _ => raise(
                PgSqlErrorCode::ERRCODE_INVALID_TEXT_REPRESENTATION,
                format!(
                    "pose text: the cue after \"/\" must be a code from 0 to {}, got \"{}\"",
                    CUE_CODES - 1,
                    c.trim()
                ),
            ),
        },
    };
    match pgmotion_core::Pose::parse(features) {
        Ok(p) => Pose(p, cue),
        Err(e) => pose_error(e),
    }
}

#[pg_extern(sql = false, immutable, parallel_safe)]
fn pose_out(pose: Pose) -> pgrx::ffi::CString {
    let text = match pose.1.code() {
        None => pose.0.to_string(),
        Some(c) => format!("{}/{c}", pose.0),
    };
    pgrx::ffi::CString::new(text).expect("no NUL in a pose")
}

/// Binary form: the packed integer as an int8 in network byte order.
#[pg_extern(sql = false, immutable, strict, parallel_safe)]
fn pose_recv(internal: pgrx::datum::Internal) -> Pose {
    let buf = unsafe { internal.get::<pg_sys::StringInfoData>() };
    let Some(buf) = buf else {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_BINARY_REPRESENTATION,
            "pose_recv: no buffer",
        )
    };
    let remaining = buf.len - buf.cursor;
    if remaining < 8 {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_BINARY_REPRESENTATION,
            format!("binary pose needs 8 bytes, got {remaining}"),
        );
    }
    let v = unsafe { pg_sys::pq_getmsgint64(buf as *const _ as *mut _) } as u64;
    Pose::from_datum_bits(v)
}

#[pg_extern(sql = false, immutable, parallel_safe)]
fn pose_send(pose: Pose) -> Vec<u8> {
    pose.datum_bits().to_be_bytes().to_vec()
}

// ---------------------------------------------------------------------------
// bit(39) and bigint casts

/// A `bit` / `bit varying` value, read into bytes.
pub struct BitString {
    /// Number of bits.
    pub len: usize,
    /// The bits, most significant first, padded with zeros to whole bytes.
    pub bytes: Vec<u8>,
}

unsafe impl SqlTranslatable for BitString {
    const TYPE_IDENT: &'static str = pgrx::pgrx_resolved_type!(BitString);
    const TYPE_ORIGIN: TypeOrigin = TypeOrigin::External;
    const ARGUMENT_SQL: Result<SqlMappingRef, ArgumentError> = Ok(SqlMappingRef::literal("bit"));
    const RETURN_SQL: Result<ReturnsRef, ReturnsError> = Ok(ReturnsRef::One(SqlMappingRef::literal("bit")));
}

impl FromDatum for BitString {
    unsafe fn from_polymorphic_datum(datum: pg_sys::Datum, is_null: bool, _typoid: pg_sys::Oid) -> Option<BitString> {
        if is_null {
            return None;
        }
        let v = pg_sys::pg_detoast_datum(datum.cast_mut_ptr());
        let total = pgrx::varsize(v);
        let base = v as *const u8;
        let hdr = pg_sys::VARHDRSZ + 4;
        if total < hdr {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_BINARY_REPRESENTATION,
                "malformed bit string",
            );
        }
        let len = i32::from_ne_bytes(*(base.add(pg_sys::VARHDRSZ) as *const [u8; 4]));
        let nbytes = total - hdr;
        if len < 0 || (len as usize).div_ceil(8) > nbytes {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_BINARY_REPRESENTATION,
                "malformed bit string",
            );
        }
        let bytes = std::slice::from_raw_parts(base.add(hdr), (len as usize).div_ceil(8)).to_vec();
        Some(BitString {
            len: len as usize,
            bytes,
        })
    }
}

unsafe impl<'fcx> ArgAbi<'fcx> for BitString {
    unsafe fn unbox_arg_unchecked(arg: Arg<'_, 'fcx>) -> Self {
        let index = arg.index();
        unsafe {
            arg.unbox_arg_using_from_datum()
                .unwrap_or_else(|| panic!("argument {index} must not be null"))
        }
    }
}

unsafe impl BoxRet for BitString {
    unsafe fn box_into<'fcx>(self, fcinfo: &mut FcInfo<'fcx>) -> BorrowedDatum<'fcx> {
        match self.into_datum() {
            Some(d) => unsafe { fcinfo.return_raw_datum(d) },
            None => fcinfo.return_null(),
        }
    }
}

impl IntoDatum for BitString {
    fn into_datum(self) -> Option<pg_sys::Datum> {
        let hdr = pg_sys::VARHDRSZ + 4;
        let total = hdr + self.bytes.len();
        unsafe {
            let p = pg_sys::palloc0(total) as *mut u8;
            pgrx::set_varsize_4b(p as *mut pg_sys::varlena, total as i32);
            std::ptr::write_unaligned(p.add(pg_sys::VARHDRSZ) as *mut i32, self.len as i32);
            std::ptr::copy_nonoverlapping(self.bytes.as_ptr(), p.add(hdr), self.bytes.len());
            Some(pg_sys::Datum::from(p))
        }
    }

    fn type_oid() -> pg_sys::Oid {
        pg_sys::BITOID
    }
}

impl From<Pose> for BitString {
    fn from(p: Pose) -> BitString {
        // 39 bits, F1 first: shift the F1-most-significant key into 40 bits.
        let key = p.0.bit_string_key() << 1;
        let bytes = (0..5).map(|k| (key >> (32 - 8 * k)) as u8).collect();
        BitString {
            len: FEATURE_COUNT,
            bytes,
        }
    }
}

impl TryFrom<&BitString> for Pose {
    type Error = PoseError;
    fn try_from(b: &BitString) -> Result<Pose, PoseError> {
        if b.len != FEATURE_COUNT || b.bytes.len() != 5 {
            return Err(PoseError::WrongLength(b.len));
        }
        let key = b.bytes.iter().fold(0u64, |acc, &x| acc << 8 | x as u64) >> 1;
        Ok(Pose::plain(pgmotion_core::Pose::from_bit_string_key(key)))
    }
}

/// `pose::bit(39)`: F1 leftmost, as the text form.
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_to_bit(pose: Pose) -> BitString {
    BitString::from(pose)
}

/// `bit::pose`: from exactly 39 bits, F1 leftmost.
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_from_bit(bits: BitString) -> Pose {
    Pose::try_from(&bits).unwrap_or_else(|e| pose_error(e))
}

/// `pose::bigint`: the packed value, F_k in the bit of value 2^(k-1) (and
/// the cue + 1 from bit 39 up, for a pose that carries one).
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_to_int8(pose: Pose) -> i64 {
    pose.datum_bits() as i64
}

/// `bigint::pose`: from the packed value (features in 0 … 2^39 - 1, a cue
/// + 1 above them); other values are an error.
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_from_int8(v: i64) -> Pose {
    if v < 0 {
        raise(
            PgSqlErrorCode::ERRCODE_NUMERIC_VALUE_OUT_OF_RANGE,
            format!("pose value {v} is out of range: a pose is not negative"),
        );
    }
    Pose::from_datum_bits(v as u64)
}

// ---------------------------------------------------------------------------
// Operators

/// Hamming distance (the `<~>` operator).
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_hamming(a: Pose, b: Pose) -> i32 {
    a.0.hamming(b.0) as i32
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_xor(a: Pose, b: Pose) -> Pose {
    Pose::plain(a.0 ^ b.0)
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_and(a: Pose, b: Pose) -> Pose {
    Pose::plain(a.0 & b.0)
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_or(a: Pose, b: Pose) -> Pose {
    Pose::plain(a.0 | b.0)
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_not(a: Pose) -> Pose {
    Pose::plain(!a.0)
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_eq(a: Pose, b: Pose) -> bool {
    a == b
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_ne(a: Pose, b: Pose) -> bool {
    a != b
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_lt(a: Pose, b: Pose) -> bool {
    a < b
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_le(a: Pose, b: Pose) -> bool {
    a <= b
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_gt(a: Pose, b: Pose) -> bool {
    a > b
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_ge(a: Pose, b: Pose) -> bool {
    a >= b
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_smaller(a: Pose, b: Pose) -> Pose {
    if b < a {
        b
    } else {
        a
    }
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_larger(a: Pose, b: Pose) -> Pose {
    if b > a {
        b
    } else {
        a
    }
}

/// btree support: the order of the `bit(39)` form, then the cue.
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_cmp(a: Pose, b: Pose) -> i32 {
    a.cmp(&b) as i32
}

/// A 64-bit mix (splitmix64's finaliser), fixed so that hash partitioning by
/// pose is stable across versions.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_hash(a: Pose) -> i32 {
    mix64(a.datum_bits()) as u32 as i32
}

#[pg_extern(immutable, strict, parallel_safe)]
fn pose_hash_extended(a: Pose, seed: i64) -> i64 {
    mix64(a.datum_bits() ^ mix64(seed as u64)) as i64
}

// ---------------------------------------------------------------------------
// Functions

/// Number of features set.
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_count(pose: Pose) -> i32 {
    pose.0.count() as i32
}

/// Feature `n` (1-based: 1 … 39).
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_feature(pose: Pose, n: i32) -> bool {
    if !(1..=FEATURE_COUNT as i32).contains(&n) {
        pose_error(PoseError::NoSuchFeatureNumber(n as i64));
    }
    pose.0.feature(n as usize)
}

/// Names of the set features, in feature order.
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_features(pose: Pose) -> Vec<String> {
    pose.0.feature_names().into_iter().map(String::from).collect()
}

/// The pose with exactly the named features set; unknown names are an error.
#[pg_extern(immutable, strict, parallel_safe)]
fn pose_from_features(names: Array<&str>) -> Pose {
    let mut list = Vec::with_capacity(names.len());
    for name in names.iter() {
        match name {
            Some(n) => list.push(n),
            None => raise(
                PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
                "pose_from_features: feature names must not be NULL",
            ),
        }
    }
    match pgmotion_core::Pose::from_feature_names(&list) {
        Ok(p) => Pose::plain(p),
        Err(e) => pose_error(e),
    }
}

/// All feature names, numbered: `(n, name)` for F1 … F39.
#[pg_extern(immutable, parallel_safe)]
fn pose_feature_names() -> TableIterator<'static, (name!(n, i32), name!(name, String))> {
    TableIterator::new(
        pgmotion_core::pose::FEATURE_NAMES
            .iter()
            .enumerate()
            .map(|(i, n)| (i as i32 + 1, n.to_string())),
    )
}

pgrx::extension_sql_file!("../sql/pose_operators.sql", name = "pose_operators", finalize);
