//! Excerpts of motion files: frames `start ..= end` (1-based, inclusive, as
//! `pose[]` subscripts) of a BVH or an AMC, as a valid file of the same
//! format that any DCC tool opens.
//!
//! * [`bvh_excerpt`]: the hierarchy exactly as written (every byte up to and
//!   including `MOTION`), `Frames:` the excerpt's count, `Frame Time:` as
//!   written, and the chosen frame rows as written (same text, so the same
//!   values to the bit). The file is parsed first, so a malformed one is the
//!   reader's error.
//! * [`amc_excerpt`]: the header lines (`#` comments, `:` keywords) as
//!   written, then the chosen frames renumbered from 1 with their bone lines
//!   as written.
//!
//! The excerpt holds the same frames as the source; its poses are the poses
//! of those frames taken as a clip of their own. They can differ from the
//! source clip's poses at the same frames, since the features are
//! clip-relative (body measures from the first frame, hysteresis starting
//! off, velocities mirrored at the clip's ends): see `docs/locate-report.md`.

use crate::formats::bvh;
use crate::formats::{ErrorKind, MotionError};

/// A range error or the reader's error.
fn range(start: i64, end: i64, frames: usize) -> Result<(usize, usize), MotionError> {
    if start < 1 || end < start || end as u64 > frames as u64 {
        return Err(MotionError::new(
            ErrorKind::Syntax,
            if end < start {
                format!("start frame {start} is after end frame {end}")
            } else {
                format!("frames {start}..{end} are not within the clip's frames 1..{frames}")
            },
        ));
    }
    Ok((start as usize, end as usize))
}

/// The line break a file uses first (`\n` when it has none).
fn newline_of(b: &[u8]) -> &'static str {
    match b.iter().position(|&c| c == b'\n' || c == b'\r') {
        Some(i) if b[i] == b'\r' && b.get(i + 1) == Some(&b'\n') => "\r\n",
        Some(i) if b[i] == b'\r' => "\r",
        _ => "\n",
    }
}

fn is_blank(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | 0x0b | 0x0c)
}

/// Splits `b` into lines (without their breaks), breaks `\n`, `\r\n`, `\r`;
/// each with its start offset.
fn lines(b: &[u8]) -> Vec<(usize, &[u8])> {
    let mut out = Vec::new();
    let mut i = 0;
    let mut s = 0;
    while i < b.len() {
        if b[i] == b'\n' || b[i] == b'\r' {
            out.push((s, &b[s..i]));
            if b[i] == b'\r' && b.get(i + 1) == Some(&b'\n') {
                i += 1;
            }
            s = i + 1;
        }
        i += 1;
    }
    if s < b.len() {
        out.push((s, &b[s..]));
    }
    out
}

fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|&c| is_blank(c)).filter(|t| !t.is_empty())
}

fn internal(msg: &str) -> MotionError {
    MotionError::new(ErrorKind::Syntax, format!("cannot cut the file: {msg}"))
}

/// Frames `start ..= end` (1-based, inclusive) of a BVH file, as BVH bytes.
pub fn bvh_excerpt(bytes: &[u8], start: i64, end: i64) -> Result<Vec<u8>, MotionError> {
    let file = bvh::parse(bytes)?;
    let (s, e) = range(start, end, file.frames)?;
    let body = if bytes.starts_with(&[0xef, 0xbb, 0xbf]) { 3 } else { 0 };
    let ls = lines(bytes);
    // Find the MOTION keyword: the hierarchy's tokens, with joint names and
    // "Site" skipped, at brace depth 0.
    let mut depth = 0i64;
    let mut skip_next = false;
    let mut motion: Option<(usize, usize)> = None; // (line index, byte offset after MOTION)
    'outer: for (li, &(off, line)) in ls.iter().enumerate() {
        let mut pos = 0usize;
        while pos < line.len() {
            while pos < line.len() && is_blank(line[pos]) {
                pos += 1;
            }
            let t0 = pos;
            while pos < line.len() && !is_blank(line[pos]) {
                pos += 1;
            }
            if t0 == pos {
                break;
            }
            let tok = &line[t0..pos];
            if skip_next {
                skip_next = false;
                continue;
            }
            if tok == b"{" {
                depth += 1;
            } else if tok == b"}" {
                depth -= 1;
            } else if tok.eq_ignore_ascii_case(b"ROOT")
                || tok.eq_ignore_ascii_case(b"JOINT")
                || tok.eq_ignore_ascii_case(b"End")
            {
                skip_next = true;
            } else if depth == 0 && tok.eq_ignore_ascii_case(b"MOTION") {
                motion = Some((li, off + pos));
                break 'outer;
            }
        }
    }
    let (mli, after_motion) = motion.ok_or_else(|| internal("no MOTION keyword"))?;
    // After MOTION: "Frames:" [n], "Frame Time:" t, then the rows.
    let mut rest: Vec<(usize, &[u8])> = Vec::new();
    let tail_of_motion_line = &bytes[after_motion..ls[mli].0 + ls[mli].1.len()];
    if tokens(tail_of_motion_line).next().is_some() {
        return Err(internal("text after MOTION on its line"));
    }
    rest.extend(ls[mli + 1..].iter().copied());
    let mut it = rest.into_iter().filter(|(_, l)| tokens(l).next().is_some());
    let frames_line = it.next().ok_or_else(|| internal("no Frames: line"))?;
    let ft_line = {
        let mut t = tokens(frames_line.1);
        let first = t.next().unwrap_or(b"");
        if first.len() < 7 || !first[..7].eq_ignore_ascii_case(b"Frames:") {
            return Err(internal("no Frames: line"));
        }
        it.next().ok_or_else(|| internal("no Frame Time: line"))?
    };
    let mut ft = tokens(ft_line.1);
    let (t1, t2, t3) = (ft.next(), ft.next(), ft.next());
    let frame_time = match (t1, t2, t3) {
        (Some(a), Some(b), Some(v)) if a.eq_ignore_ascii_case(b"Frame") && b.eq_ignore_ascii_case(b"Time:") => v,
        _ => return Err(internal("no Frame Time: line")),
    };
    let rows: Vec<&[u8]> = it.map(|(_, l)| l).collect();
    if rows.len() != file.frames {
        return Err(internal(&format!(
            "{} frame lines for {} frames",
            rows.len(),
            file.frames
        )));
    }
    let nl = newline_of(bytes);
    let mut out = Vec::with_capacity(after_motion + (e - s + 1) * (rows[0].len() + 2) + 64);
    out.extend_from_slice(&bytes[body..after_motion]);
    out.extend_from_slice(nl.as_bytes());
    out.extend_from_slice(format!("Frames: {}{nl}Frame Time: ", e - s + 1).as_bytes());
    out.extend_from_slice(frame_time);
    out.extend_from_slice(nl.as_bytes());
    for r in &rows[s - 1..e] {
        out.extend_from_slice(r);
        out.extend_from_slice(nl.as_bytes());
    }
    Ok(out)
}

/// Frames `start ..= end` (1-based, inclusive) of an AMC file, renumbered
/// from 1. The frames are those of the file's frame-number lines (a line
/// holding one unsigned integer); the header is every line before the first.
pub fn amc_excerpt(bytes: &[u8], start: i64, end: i64) -> Result<Vec<u8>, MotionError> {
    let ls = lines(bytes);
    let is_frame_number = |l: &[u8]| {
        let mut t = tokens(l);
        matches!((t.next(), t.next()), (Some(n), None) if n.iter().all(|c| c.is_ascii_digit()))
    };
    let mut header_end = ls.len();
    let mut frames: Vec<usize> = Vec::new(); // line index of each frame number
    for (i, &(_, l)) in ls.iter().enumerate() {
        let first = tokens(l).next();
        if header_end == ls.len() {
            match first {
                None => continue,
                Some(t) if t.starts_with(b"#") || t.starts_with(b":") => continue,
                _ => header_end = i,
            }
        }
        if is_frame_number(l) {
            frames.push(i);
        }
    }
    if frames.is_empty() || frames[0] != header_end {
        return Err(MotionError::new(ErrorKind::NoFrames, "the AMC file has no frames"));
    }
    let (s, e) = range(start, end, frames.len())?;
    let nl = newline_of(bytes);
    let mut out = Vec::new();
    for &(_, l) in &ls[..header_end] {
        out.extend_from_slice(l);
        out.extend_from_slice(nl.as_bytes());
    }
    for (n, f) in (s - 1..e).enumerate() {
        let from = frames[f];
        let to = frames.get(f + 1).copied().unwrap_or(ls.len());
        out.extend_from_slice(format!("{}{nl}", n + 1).as_bytes());
        for &(_, l) in &ls[from + 1..to] {
            if tokens(l).next().is_some() {
                out.extend_from_slice(l);
                out.extend_from_slice(nl.as_bytes());
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const BVH: &str =
        "HIERARCHY\r\nROOT MOTION\r\n{\r\n OFFSET 0 0 0\r\n CHANNELS 3 Xposition Yposition Zposition\r\n \
                       End Site\r\n {\r\n  OFFSET 0 1 0\r\n }\r\n}\r\nMOTION\r\nFrames: 3\r\nFrame Time: 0.0333333\r\n\
                       1 2 3\r\n\r\n4 5 6\r\n7.5 8 9e0\r\n";

    #[test]
    fn bvh_cut_keeps_rows_and_header() {
        let out = bvh_excerpt(BVH.as_bytes(), 2, 3).unwrap();
        let text = String::from_utf8(out.clone()).unwrap();
        assert!(text.starts_with("HIERARCHY\r\nROOT MOTION\r\n"), "{text}");
        assert!(
            text.ends_with("MOTION\r\nFrames: 2\r\nFrame Time: 0.0333333\r\n4 5 6\r\n7.5 8 9e0\r\n"),
            "{text}"
        );
        let f = bvh::parse(&out).unwrap();
        assert_eq!(f.frames, 2);
        assert_eq!(f.values, vec![4.0, 5.0, 6.0, 7.5, 8.0, 9.0]);
        assert_eq!(
            bvh_excerpt(BVH.as_bytes(), 1, 1)
                .map(|o| bvh::parse(&o).unwrap().values)
                .unwrap(),
            vec![1.0, 2.0, 3.0]
        );
    }

    #[test]
    fn bad_ranges_are_errors() {
        let e = bvh_excerpt(BVH.as_bytes(), 3, 2).unwrap_err().to_string();
        assert!(e.contains("start frame 3 is after end frame 2"), "{e}");
        let e = bvh_excerpt(BVH.as_bytes(), 0, 2).unwrap_err().to_string();
        assert!(e.contains("not within the clip's frames 1..3"), "{e}");
        let e = bvh_excerpt(BVH.as_bytes(), 2, 4).unwrap_err().to_string();
        assert!(e.contains("not within"), "{e}");
        assert!(bvh_excerpt(b"HIERARCHY\nROOT a\n{", 1, 1).is_err());
    }

    #[test]
    fn amc_cut_renumbers() {
        let amc = "# c\n:FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\nlfemur 1\n2\nroot 1 1 1 0 0 0\nlfemur 2\n3\nroot 2 2 2 0 0 0\nlfemur 3\n";
        let out = String::from_utf8(amc_excerpt(amc.as_bytes(), 2, 3).unwrap()).unwrap();
        assert_eq!(
            out,
            "# c\n:FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 1 1 0 0 0\nlfemur 2\n2\nroot 2 2 2 0 0 0\nlfemur 3\n"
        );
        assert!(amc_excerpt(amc.as_bytes(), 3, 4).is_err());
    }
}
