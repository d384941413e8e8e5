//! BVH (Biovision Hierarchy) reader.
//!
//! Accepts `HIERARCHY` with one or more `ROOT`s (including wrapper roots
//! such as iClone's `RL_BoneRoot` or Bandai's `joint_Root`), `JOINT`s with
//! any `CHANNELS` list (up to three of `Xposition Yposition Zposition` and up
//! to three of `Xrotation Yrotation Zrotation`, in any order, any case),
//! `End Site`s, then `MOTION`, `Frames:`, `Frame Time:` and exactly that many
//! rows of exactly as many values as there are channels. Lines may end in
//! LF, CRLF or CR; blanks may be spaces or tabs; numbers may use scientific
//! notation.
//!
//! Kinematics ([`BvhFile::fk_program`]): rotation channels compose in the
//! order listed (`Zrotation Xrotation Yrotation` gives `Rz·Rx·Ry`, the usual
//! intrinsic reading), in degrees. A joint's position is its parent's
//! position plus the parent's world rotation applied to its translation.
//! The translation is OFFSET, except that position channels *replace* the
//! matching OFFSET components (the Bandai rig gives every joint six
//! channels whose positions are the real bone vectors; roots' OFFSET is the
//! rest position that the channels supersede). End Sites are rig points at
//! their OFFSET from the last joint.

use crate::canonical::Vec3;
use crate::kinematics::{Axis, FkNode, FkProgram, OffsetFrame, TranslationMode};
use crate::skeleton::{Rig, RigKind, RigPoint};

use super::{
    parse_f64, parse_short_f64, short_token, show, Cursor, ErrorKind, MotionError, MAX_DEPTH, MAX_FRAMES,
    MAX_FRAME_RATE, MAX_MAGNITUDE, MAX_POINTS, MAX_VALUES,
};

/// One BVH channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Translation along an axis.
    Position(Axis),
    /// Rotation about an axis, in degrees.
    Rotation(Axis),
}

impl Channel {
    fn parse(tok: &[u8]) -> Option<Channel> {
        if tok.len() != 9 {
            return None;
        }
        let axis = Axis::from_letter(tok[0])?;
        let rest = tok.get(1..)?;
        if rest.eq_ignore_ascii_case(b"position") {
            Some(Channel::Position(axis))
        } else if rest.eq_ignore_ascii_case(b"rotation") {
            Some(Channel::Rotation(axis))
        } else {
            None
        }
    }
}

/// A joint or End Site of the hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhNode {
    /// The joint name; End Sites are named `"<parent>/End Site"`.
    pub name: String,
    /// Parent node index (always smaller).
    pub parent: Option<usize>,
    /// OFFSET.
    pub offset: Vec3,
    /// CHANNELS, in file order (empty for End Sites).
    pub channels: Vec<Channel>,
    /// Index of this node's first channel in a frame row.
    pub first_channel: usize,
    /// True for an End Site.
    pub end_site: bool,
    /// Line of its ROOT/JOINT/End keyword.
    pub line: usize,
}

/// A parsed BVH file.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhFile {
    /// Joints and End Sites in file order (parents first).
    pub nodes: Vec<BvhNode>,
    /// Values per frame row.
    pub channels: usize,
    /// `Frame Time:` in seconds.
    pub frame_time: f64,
    /// Number of frames.
    pub frames: usize,
    /// `frames × channels` values, frame-major.
    pub values: Vec<f64>,
}

impl BvhFile {
    /// The values of frame `t` (empty past the end).
    pub fn frame(&self, t: usize) -> &[f64] {
        self.values
            .get(t * self.channels..(t + 1) * self.channels)
            .unwrap_or(&[])
    }

    /// The skeleton as a [`Rig`] (one point per node, same indices).
    pub fn rig(&self) -> Rig {
        Rig {
            kind: RigKind::Bvh,
            points: self
                .nodes
                .iter()
                .map(|n| RigPoint {
                    name: n.name.clone(),
                    parent: n.parent,
                    offset: n.offset,
                    end_site: n.end_site,
                })
                .collect(),
        }
    }

    /// The forward-kinematics program (one node per BVH node).
    pub fn fk_program(&self) -> FkProgram {
        let deg = std::f64::consts::PI / 180.0;
        let nodes = self
            .nodes
            .iter()
            .map(|n| {
                let mut f = FkNode::fixed(n.parent, n.offset, OffsetFrame::Parent);
                f.translation_mode = TranslationMode::Replace;
                f.angle_scale = deg;
                for (k, ch) in n.channels.iter().enumerate() {
                    let idx = (n.first_channel + k) as u32;
                    match ch {
                        Channel::Position(a) => f.translation[a.index()] = Some(idx),
                        Channel::Rotation(a) => f.rotations.push((*a, idx)),
                    }
                }
                f
            })
            .collect();
        FkProgram {
            nodes,
            channels: self.channels,
        }
    }
}

fn expect_keyword(c: &mut Cursor<'_>, kw: &str) -> Result<(), MotionError> {
    c.skip_ws();
    let save = c.clone();
    let tok = c.token();
    if tok.eq_ignore_ascii_case(kw.as_bytes()) {
        Ok(())
    } else {
        let found = if tok.is_empty() {
            "the end of the file".to_string()
        } else {
            format!("\"{}\"", show(tok))
        };
        let kind = if tok.is_empty() {
            ErrorKind::Truncated
        } else {
            ErrorKind::Syntax
        };
        Err(save.err(kind, format!("expected {kw}, found {found}")))
    }
}

/// Parses a whole BVH file.
pub fn parse(bytes: &[u8]) -> Result<BvhFile, MotionError> {
    let mut c = Cursor::new(bytes);
    expect_keyword(&mut c, "HIERARCHY")?;
    let mut nodes: Vec<BvhNode> = Vec::new();
    let mut channels = 0usize;
    // Stack of open nodes: (index, saw OFFSET, saw CHANNELS).
    struct Open {
        idx: usize,
        offset: bool,
        channels: bool,
        children: bool,
    }
    let mut stack: Vec<Open> = Vec::new();
    loop {
        c.skip_ws();
        let at = c.clone();
        let tok = c.token();
        if tok.is_empty() {
            return Err(at.err(
                ErrorKind::Truncated,
                if stack.is_empty() {
                    "expected ROOT or MOTION, found the end of the file"
                } else {
                    "expected \"}\", found the end of the file"
                },
            ));
        }
        // The keyword in capitals (tokens that are none of them: empty).
        let upper: &[u8] = [&b"MOTION"[..], b"ROOT", b"JOINT", b"END", b"OFFSET", b"CHANNELS", b"}"]
            .into_iter()
            .find(|k| tok.eq_ignore_ascii_case(k))
            .unwrap_or(b"");
        match upper {
            b"MOTION" if stack.is_empty() => {
                if nodes.is_empty() {
                    return Err(at.err(ErrorKind::Syntax, "expected ROOT before MOTION"));
                }
                break;
            }
            b"ROOT" | b"JOINT" | b"END" => {
                let is_end = upper == b"END";
                if upper == b"ROOT" && !stack.is_empty() {
                    return Err(at.err(ErrorKind::Syntax, "ROOT inside a joint (missing \"}\"?)"));
                }
                if upper != b"ROOT" && stack.is_empty() {
                    return Err(at.err(ErrorKind::Syntax, format!("{} outside any ROOT", show(tok))));
                }
                if let Some(top) = stack.last_mut() {
                    if nodes.get(top.idx).is_some_and(|n| n.end_site) {
                        return Err(at.err(
                            ErrorKind::Syntax,
                            format!("expected \"}}\" closing the End Site, found {}", show(tok)),
                        ));
                    }
                    if !top.offset || !top.channels {
                        let what = if top.offset { "CHANNELS" } else { "OFFSET" };
                        return Err(at.err(ErrorKind::Syntax, format!("expected {what} before {}", show(tok))));
                    }
                    top.children = true;
                }
                if nodes.len() >= MAX_POINTS {
                    return Err(at.err(ErrorKind::TooLarge, format!("more than {MAX_POINTS} joints")));
                }
                if stack.len() >= MAX_DEPTH {
                    return Err(at.err(ErrorKind::TooLarge, format!("joints nested deeper than {MAX_DEPTH}")));
                }
                let parent = stack.last().map(|o| o.idx);
                let name = if is_end {
                    let site = c.token();
                    if !site.eq_ignore_ascii_case(b"Site") {
                        return Err(c.err(
                            ErrorKind::Syntax,
                            format!("expected \"Site\" after End, found \"{}\"", show(site)),
                        ));
                    }
                    let pname = parent.and_then(|p| nodes.get(p)).map(|n| n.name.as_str()).unwrap_or("");
                    let count = parent.map_or(0, |p| {
                        nodes.iter().filter(|n| n.end_site && n.parent == Some(p)).count()
                    });
                    if count == 0 {
                        format!("{pname}/End Site")
                    } else {
                        format!("{pname}/End Site {}", count + 1)
                    }
                } else {
                    // The name is the rest of the line up to a "{" token:
                    // 3ds Max writes `JOINT Bip01 L Thigh`, one-line files
                    // `JOINT Spine { OFFSET …`.
                    c.skip_blanks();
                    let start = c.pos;
                    let mut name: &[u8] = &[];
                    loop {
                        let before = c.clone();
                        let t = c.token();
                        if t.is_empty() || t == b"{" {
                            c = before;
                            break;
                        }
                        name = c.b.get(start..c.pos).unwrap_or(&[]);
                    }
                    if name.is_empty() {
                        return Err(c.err(ErrorKind::Syntax, format!("expected a joint name after {}", show(tok))));
                    }
                    if name.len() > 256 {
                        return Err(c.err(ErrorKind::TooLarge, "joint name longer than 256 bytes"));
                    }
                    String::from_utf8_lossy(name).into_owned()
                };
                if !is_end && nodes.iter().any(|n| !n.end_site && n.name == name) {
                    return Err(at.err(ErrorKind::UnknownJoint, format!("duplicate joint name \"{name}\"")));
                }
                expect_keyword(&mut c, "{")?;
                nodes.push(BvhNode {
                    name,
                    parent,
                    offset: [0.0; 3],
                    channels: Vec::new(),
                    first_channel: channels,
                    end_site: is_end,
                    line: at.line,
                });
                stack.push(Open {
                    idx: nodes.len() - 1,
                    offset: false,
                    channels: is_end,
                    children: false,
                });
            }
            b"OFFSET" if !stack.is_empty() => {
                let top = stack
                    .last_mut()
                    .ok_or_else(|| at.err(ErrorKind::Syntax, "OFFSET outside a joint"))?;
                if top.offset || top.children {
                    return Err(at.err(
                        ErrorKind::Syntax,
                        "unexpected OFFSET (one per joint, before its children)",
                    ));
                }
                let mut v = [0.0; 3];
                for (k, slot) in v.iter_mut().enumerate() {
                    c.skip_blanks();
                    let vat = c.clone();
                    *slot = c.number(["OFFSET X value", "OFFSET Y value", "OFFSET Z value"][k])?;
                    if slot.abs() > MAX_MAGNITUDE {
                        return Err(vat.err(
                            ErrorKind::BadNumber,
                            format!("OFFSET value {slot} is larger than {MAX_MAGNITUDE:e} in magnitude"),
                        ));
                    }
                }
                if let Some(n) = nodes.get_mut(top.idx) {
                    n.offset = v;
                }
                top.offset = true;
            }
            b"CHANNELS" if !stack.is_empty() => {
                let top = stack
                    .last_mut()
                    .ok_or_else(|| at.err(ErrorKind::Syntax, "CHANNELS outside a joint"))?;
                if top.channels || top.children {
                    let what = if nodes.get(top.idx).is_some_and(|n| n.end_site) {
                        "an End Site has no CHANNELS"
                    } else {
                        "one CHANNELS per joint, before its children"
                    };
                    return Err(at.err(ErrorKind::Syntax, format!("unexpected CHANNELS ({what})")));
                }
                let count_at = c.clone();
                let count = c.integer("the number of channels")?;
                if count > 6 {
                    return Err(count_at.err(ErrorKind::TooLarge, format!("{count} channels; a joint has at most 6")));
                }
                let mut list = Vec::with_capacity(count as usize);
                for _ in 0..count {
                    c.skip_ws();
                    let ch_at = c.clone();
                    let t = c.token();
                    let ch = Channel::parse(t).ok_or_else(|| {
                        ch_at.err(
                            if t.is_empty() {
                                ErrorKind::Truncated
                            } else {
                                ErrorKind::Syntax
                            },
                            format!("expected a channel name (Xposition … Zrotation), found \"{}\"", show(t)),
                        )
                    })?;
                    if list.contains(&ch) {
                        return Err(ch_at.err(ErrorKind::Syntax, format!("channel {} listed twice", show(t))));
                    }
                    list.push(ch);
                }
                if let Some(n) = nodes.get_mut(top.idx) {
                    n.first_channel = channels;
                    n.channels = list;
                }
                channels += count as usize;
                top.channels = true;
            }
            b"}" if !stack.is_empty() => {
                let top = stack
                    .pop()
                    .ok_or_else(|| at.err(ErrorKind::Syntax, "unbalanced \"}\""))?;
                if !top.offset {
                    return Err(at.err(ErrorKind::Syntax, "expected OFFSET before \"}\""));
                }
                if !top.channels {
                    return Err(at.err(ErrorKind::Syntax, "expected CHANNELS before \"}\""));
                }
            }
            _ => {
                let expected = if stack.is_empty() {
                    "ROOT or MOTION"
                } else {
                    "OFFSET, CHANNELS, JOINT, End Site or \"}\""
                };
                return Err(at.err(
                    ErrorKind::Syntax,
                    format!("expected {expected}, found \"{}\"", show(tok)),
                ));
            }
        }
    }
    if channels == 0 {
        return Err(c.err_line(ErrorKind::Syntax, "the hierarchy has no channels"));
    }
    // MOTION header.
    c.skip_ws();
    let at = c.clone();
    let tok = c.token();
    let frames = if tok.eq_ignore_ascii_case(b"Frames:") {
        c.integer("the number of frames")?
    } else if tok.len() > 7 && tok[..7].eq_ignore_ascii_case(b"Frames:") {
        super::parse_uint(&tok[7..]).ok_or_else(|| {
            at.err(
                ErrorKind::Syntax,
                format!("expected \"Frames: <count>\", found \"{}\"", show(tok)),
            )
        })?
    } else {
        let kind = if tok.is_empty() {
            ErrorKind::Truncated
        } else {
            ErrorKind::Syntax
        };
        return Err(at.err(kind, format!("expected \"Frames:\", found \"{}\"", show(tok))));
    };
    if frames == 0 {
        return Err(at.err(ErrorKind::NoFrames, "the file has no frames (Frames: 0)"));
    }
    if frames > MAX_FRAMES as u64 {
        return Err(at.err(
            ErrorKind::TooLarge,
            format!("{frames} frames; at most {MAX_FRAMES} are accepted"),
        ));
    }
    let frames = frames as usize;
    let total = frames
        .checked_mul(channels)
        .filter(|&t| t <= MAX_VALUES)
        .ok_or_else(|| {
            at.err(
                ErrorKind::TooLarge,
                format!("{frames} frames of {channels} channels; at most {MAX_VALUES} values are accepted"),
            )
        })?;
    c.skip_ws();
    let at = c.clone();
    let t1 = c.token();
    let t2 = if t1.eq_ignore_ascii_case(b"Frame") {
        c.token()
    } else {
        &[][..]
    };
    if !t1.eq_ignore_ascii_case(b"Frame") || !t2.eq_ignore_ascii_case(b"Time:") {
        let kind = if t1.is_empty() {
            ErrorKind::Truncated
        } else {
            ErrorKind::Syntax
        };
        return Err(at.err(kind, format!("expected \"Frame Time:\", found \"{}\"", show(t1))));
    }
    let ft_at = {
        let mut x = c.clone();
        x.skip_blanks();
        x
    };
    let frame_time = c.number("the frame time in seconds")?;
    if !(frame_time > 0.0 && frame_time <= 3600.0) {
        return Err(ft_at.err(
            ErrorKind::BadNumber,
            format!("frame time {frame_time} is not a positive number of seconds"),
        ));
    }
    if frame_time < 1.0 / MAX_FRAME_RATE {
        return Err(ft_at.err(
            ErrorKind::BadNumber,
            format!(
                "frame time {frame_time:e} s is more than {MAX_FRAME_RATE} frames per second \
                 (pass frame_rate to override it)"
            ),
        ));
    }
    c.skip_blanks();
    if !c.at_eol() {
        return Err(c.err(ErrorKind::Syntax, "expected the end of the line after the frame time"));
    }
    c.eat_newline();
    // Every value needs at least two bytes ("0 "), so a short file cannot
    // make us reserve much more than it holds.
    let remaining = bytes.len().saturating_sub(c.pos);
    let mut values: Vec<f64> = super::try_vec(total.min(remaining / 2 + 1), "the frame values")?;
    read_rows(&mut c, frames, channels, &mut values)?;
    c.skip_ws();
    if !c.at_end() {
        let tok = c.clone().token();
        return Err(c.err(
            ErrorKind::ChannelCount,
            format!(
                "expected the end of the file after {frames} frames (Frames: says {frames}), found \"{}\"",
                show(tok)
            ),
        ));
    }
    Ok(BvhFile {
        nodes,
        channels,
        frame_time,
        frames,
        values,
    })
}

/// Reads `frames` rows of `channels` values, one row per line (blank lines
/// between rows are allowed). The hot loop of the reader.
///
/// A row is read into a buffer of one row's values, which is then appended
/// to `values`; the buffer keeps the previous row's values. Many channels
/// repeat the same text in every row (the Bandai rig's position channels
/// are its constant bone vectors), so each column remembers where its
/// previous value's text was: when the bytes of this row's token and the
/// byte after it are those of the previous row's, the value is the
/// previous row's (same text, same number) and stays in the buffer without
/// parsing. The remembered bytes start where the previous column's token
/// ended, so that the blanks before the token are compared rather than
/// skipped. Only tokens of at most 15 bytes with their blanks that parsed
/// are remembered, and a column whose text keeps changing is left alone
/// for 32 rows at a time.
///
/// The other values are read by [`short_token`], which finds the end of the
/// token before converting it, and otherwise by the general parser (which
/// also finds the errors).
fn read_rows(c: &mut Cursor<'_>, frames: usize, channels: usize, values: &mut Vec<f64>) -> Result<(), MotionError> {
    let b = c.b;
    let n = b.len();
    let mut i = c.pos;
    // Per column: the previous row's token.
    let mut memo = vec![Memo::NONE; channels];
    // The row being read; between rows, the previous row's values.
    let mut row = vec![0.0f64; channels];
    for f in 0..frames {
        // Skip blank lines.
        loop {
            while i < n && super::is_blank(b[i]) {
                i += 1;
            }
            c.pos = i;
            if c.eat_newline() {
                i = c.pos;
            } else {
                break;
            }
        }
        if i >= n {
            c.pos = i;
            return Err(c.err_line(
                ErrorKind::Truncated,
                format!("the file ends after {f} of {frames} frames (Frames: says {frames})"),
            ));
        }
        // The rest of the file from the current value: values are read from
        // its start, and it advances past them.
        let mut rest = b.get(i..).unwrap_or(&[]);
        for (k, (m, slot)) in memo.iter_mut().zip(row.iter_mut()).enumerate() {
            // The next 32 bytes (not near the end of the file): the memo
            // compares the first 16, the short parser reads them all.
            let short = match rest.first_chunk::<32>() {
                Some(w) => {
                    // The memo covers the blanks before the token too.
                    if m.len != 0 && m.matches(w) {
                        // Same text as the previous row's: `slot` holds its value.
                        // (m.len < 16.)
                        rest = rest.get(m.len & 15..).unwrap_or(&[]);
                        m.misses = 0;
                        continue;
                    }
                    // Usually at most one space, then a short number.
                    short_token(rest, w)
                }
                None => None,
            };
            let (v, len) = match short {
                // (e < 16.)
                Some((v, e)) => (v, e & 15),
                None => {
                    let start = n - rest.len();
                    let (v, end) = read_value(c, start, f, k, channels)?;
                    (v, end - start)
                }
            };
            *slot = v;
            if m.len != 0 {
                m.misses += 1;
            }
            if f >= m.skip_until {
                *m = if m.misses >= 3 {
                    // A column that keeps changing: stop comparing for 32 rows.
                    Memo {
                        skip_until: f + 33,
                        ..Memo::NONE
                    }
                } else {
                    Memo {
                        misses: m.misses,
                        ..Memo::of(rest, len)
                    }
                };
            }
            rest = rest.get(len..).unwrap_or(&[]);
        }
        i = n - rest.len();
        if values.capacity() - values.len() < channels {
            // (Not when the file holds what it declares: see the reservation.)
            super::try_reserve(values, channels.max(values.len()), "the frame values")?;
        }
        values.extend_from_slice(&row);
        if f % super::INTERRUPT_EVERY == super::INTERRUPT_EVERY - 1 {
            super::check_interrupts();
        }
        while i < n && super::is_blank(b[i]) {
            i += 1;
        }
        c.pos = i;
        if !c.at_eol() {
            return Err(c.err(
                ErrorKind::ChannelCount,
                format!("frame {} has more than {channels} values (one per channel)", f + 1),
            ));
        }
        c.eat_newline();
        i = c.pos;
    }
    c.pos = i;
    Ok(())
}

/// Value `k` (0-based) of frame `f` (0-based) after the blanks at `i`, and
/// the index just past it, when [`parse_short_token`] did not read it.
#[inline(never)]
fn read_value(
    c: &mut Cursor<'_>,
    mut i: usize,
    f: usize,
    k: usize,
    channels: usize,
) -> Result<(f64, usize), MotionError> {
    let b = c.b;
    while i < b.len() && super::is_blank(b[i]) {
        i += 1;
    }
    match parse_short_f64(b, i)
        .filter(|&(_, end)| super::end_of_token(b, end))
        .or_else(|| parse_f64(b, i))
    {
        Some((v, end)) if super::end_of_token(b, end) && v.is_finite() => Ok((v, end)),
        _ => Err(value_error(c, i, f, k, channels)),
    }
}

/// The error for value `k` (0-based) of frame `f` (0-based), which does not
/// start at `i` or is not a finite number: a row that ends early, or the
/// token that is not a number.
#[cold]
#[inline(never)]
fn value_error(c: &mut Cursor<'_>, i: usize, f: usize, k: usize, channels: usize) -> MotionError {
    c.pos = i;
    if c.at_eol() {
        return c.err(
            if i >= c.b.len() {
                ErrorKind::Truncated
            } else {
                ErrorKind::ChannelCount
            },
            format!("frame {} has {k} values, expected {channels} (one per channel)", f + 1),
        );
    }
    let tok = c.clone().token();
    let what = match parse_f64(tok, 0) {
        Some((v, e)) if e == tok.len() && !v.is_finite() => "is out of range",
        _ => "is not a number",
    };
    c.err(
        ErrorKind::BadNumber,
        format!(
            "frame {}, value {} of {channels}: \"{}\" {what}",
            f + 1,
            k + 1,
            show(tok)
        ),
    )
}

/// Eight bytes of `b` from `at`, little-endian (the caller checked the range).
#[inline(always)]
fn load8(b: &[u8], at: usize) -> u64 {
    match b.get(at..at + 8) {
        Some(c) => {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            u64::from_le_bytes(a)
        }
        None => 0,
    }
}

/// A column's previous token: its `len + 1 ≤ 16` bytes (the blanks before
/// the token, the token and the blank or line break after it) as two masked
/// words.
#[derive(Clone, Copy)]
struct Memo {
    lo: u64,
    hi: u64,
    mask_lo: u64,
    mask_hi: u64,
    /// Token length; 0 when there is nothing to compare with.
    len: usize,
    /// Rows in a row whose token differed from the previous row's.
    misses: u32,
    /// The row from which the column is compared again (when `len` is 0).
    skip_until: usize,
}

impl Memo {
    const NONE: Memo = Memo {
        lo: 0,
        hi: 0,
        mask_lo: 0,
        mask_hi: 0,
        len: 0,
        misses: 0,
        skip_until: 0,
    };

    /// The token of `len` bytes at the start of `tail` and the byte after
    /// it (none when the token is too long or too close to the end).
    #[inline(always)]
    fn of(tail: &[u8], len: usize) -> Memo {
        let Some(w) = tail.first_chunk::<16>() else {
            return Memo::NONE;
        };
        if len >= 16 {
            return Memo::NONE;
        }
        let k = 8 * (len as u32 + 1);
        let mask_lo = if k >= 64 { u64::MAX } else { (1u64 << k) - 1 };
        let mask_hi = if k <= 64 {
            0
        } else if k >= 128 {
            u64::MAX
        } else {
            (1u64 << (k - 64)) - 1
        };
        Memo {
            lo: load8(w, 0) & mask_lo,
            hi: load8(w, 8) & mask_hi,
            mask_lo,
            mask_hi,
            len,
            misses: 0,
            skip_until: 0,
        }
    }

    /// True when the bytes of `w` are this token and the same byte after it.
    #[inline(always)]
    fn matches(&self, w: &[u8; 32]) -> bool {
        (load8(w, 0) & self.mask_lo) == self.lo && (load8(w, 8) & self.mask_hi) == self.hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n1 2 3 0 0 0 0 0 0\n0 0 0 90 0 0 0 0 0\n";

    #[test]
    fn parses_a_tiny_file() {
        let f = parse(TINY.as_bytes()).unwrap();
        assert_eq!(f.nodes.len(), 3);
        assert_eq!(f.nodes[2].name, "Spine/End Site");
        assert_eq!(f.channels, 9);
        assert_eq!(f.frames, 2);
        assert_eq!(f.frame(1)[3], 90.0);
        assert_eq!(f.nodes[1].channels[0], Channel::Rotation(Axis::Z));
    }

    /// 3ds Max Biped names have spaces: the name is the rest of the line
    /// (blanks inside kept, at the ends dropped), or the text before a "{"
    /// on the same line.
    #[test]
    fn names_with_spaces() {
        let spaced = TINY
            .replace("ROOT Hips\n", "ROOT Bip01 Pelvis \t\n")
            .replace("JOINT Spine\n", "JOINT Bip01  Spine\n");
        let f = parse(spaced.as_bytes()).unwrap();
        assert_eq!(f.nodes[0].name, "Bip01 Pelvis");
        assert_eq!(f.nodes[1].name, "Bip01  Spine");
        assert_eq!(f.nodes[2].name, "Bip01  Spine/End Site");
        let one_line = TINY
            .replace("ROOT Hips\n{", "ROOT Bip01 Pelvis {")
            .replace("JOINT Spine\n  {", "JOINT Bip01 Spine {");
        let f = parse(one_line.as_bytes()).unwrap();
        assert_eq!(f.nodes[0].name, "Bip01 Pelvis");
        assert_eq!(f.nodes[1].name, "Bip01 Spine");
        let e = parse(TINY.replace("JOINT Spine\n", "JOINT\n").as_bytes()).unwrap_err();
        assert!(e.message.contains("expected a joint name"), "{e}");
    }

    #[test]
    fn crlf_tabs_and_cr() {
        let crlf = TINY.replace('\n', "\r\n").replace("  ", "\t");
        assert_eq!(parse(crlf.as_bytes()).unwrap().frames, 2);
        let cr = TINY.replace('\n', "\r");
        assert_eq!(parse(cr.as_bytes()).unwrap().frames, 2);
    }

    /// A file of `rows` frames over TINY's hierarchy with the given rows.
    fn with_rows(rows: &[String]) -> String {
        let head = TINY.split("Frames:").next().unwrap_or("");
        format!(
            "{head}Frames: {}\nFrame Time: 0.0333333\n{}\n",
            rows.len(),
            rows.join("\n")
        )
    }

    #[test]
    fn repeated_columns_read_like_the_others() {
        // Constant, alternating and changing columns, tokens that share a
        // prefix with the previous row's ("1.5" / "1.50" / "1.5e1"), and
        // blanks of several kinds, over enough rows for the reader to stop
        // and resume comparing a changing column.
        let mut rows = Vec::new();
        for r in 0..200u32 {
            let alt = if r % 2 == 0 { "1.5" } else { "1.50" };
            let pre = ["1.5", "1.5e1", "1.55", "-1.5"][(r / 7 % 4) as usize];
            let sep = if r % 5 == 0 { "\t" } else { " " };
            rows.push(format!(
                "15.7357 5.1072e-06{sep}-5.51765e-07 {} {alt} {pre} 0 -0 {}",
                f64::from(r) * 0.25 - 3.0,
                if r > 100 { "2" } else { "2.0" }
            ));
        }
        let text = with_rows(&rows);
        let f = parse(text.as_bytes()).unwrap();
        for (t, row) in rows.iter().enumerate() {
            let want: Vec<u64> = row
                .split_whitespace()
                .map(|x| x.parse::<f64>().unwrap().to_bits())
                .collect();
            let got: Vec<u64> = f.frame(t).iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, want, "row {t}");
        }
        // An error in a column that repeated until then is still found.
        let mut bad = rows.clone();
        bad[150] = bad[150].replacen("15.7357", "15.7357x", 1);
        let e = parse(with_rows(&bad).as_bytes()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadNumber);
        assert!(
            e.message.contains("frame 151, value 1 of 9: \"15.7357x\""),
            "{}",
            e.message
        );
        // A 15-byte token (16 with its blank) followed by a longer one
        // that starts with the same bytes, and one of 14 (15 with its
        // blank, the longest remembered) followed by a longer one.
        for (a, b) in [
            ("-24.32890000000", "-24.328900000001"),
            ("4.980390000000", "4.9803900000001"),
        ] {
            let mut long = rows.clone();
            for (t, row) in long.iter_mut().enumerate().skip(60).take(20) {
                *row = row.replacen("15.7357", if t % 2 == 0 { a } else { b }, 1);
            }
            let f = parse(with_rows(&long).as_bytes()).unwrap();
            for (t, row) in long.iter().enumerate() {
                let want: Vec<u64> = row
                    .split_whitespace()
                    .map(|x| x.parse::<f64>().unwrap().to_bits())
                    .collect();
                let got: Vec<u64> = f.frame(t).iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, want, "row {t}");
            }
        }
        let mut short = rows.clone();
        short[120] = short[120]
            .rsplit_once(' ')
            .map(|(a, _)| a.to_string())
            .unwrap_or_default();
        let e = parse(with_rows(&short).as_bytes()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::ChannelCount);
    }

    #[test]
    fn bytes_that_are_not_blanks_end_no_value() {
        // Control and high bytes right after a value make it "not a number".
        for byte in [0u8, 0x01, 0x1f, 0x7f, 0x80, 0x8a, 0xa0, 0xa1, 0xff] {
            let mut text = TINY.as_bytes().to_vec();
            let at = text
                .windows(9)
                .position(|w| w == b"0 0 0 90 ")
                .map(|p| p + 8)
                .unwrap_or(0);
            text.insert(at, byte);
            let e = parse(&text).unwrap_err();
            assert_eq!(e.kind, ErrorKind::BadNumber, "{byte:#x}: {e}");
            assert!(
                e.message.contains("frame 2, value 4 of 9: \"90"),
                "{byte:#x}: {}",
                e.message
            );
        }
    }

    #[test]
    fn errors_name_lines() {
        let short = TINY.replace("0 0 0 90 0 0 0 0 0", "0 0 0 90 0 0 0 0");
        let e = parse(short.as_bytes()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::ChannelCount);
        assert_eq!(e.line, Some(20));
        let nan = TINY.replace("0 0 0 90", "0 0 nan 90");
        let e = parse(nan.as_bytes()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadNumber);
        assert_eq!((e.line, e.column), (Some(20), Some(5)));
    }
}
