//! Byte-level lexing shared by the readers: a [`Cursor`] with line
//! tracking, blanks, tokens and the token shown in an error message.

use super::error::{ErrorKind, MotionError};
use super::number::{parse_f64, parse_uint};

/// A position in a byte buffer with line tracking. Lines end at `\n`, at
/// `\r\n`, or at a lone `\r`.
#[derive(Debug, Clone)]
pub(crate) struct Cursor<'a> {
    pub b: &'a [u8],
    pub pos: usize,
    /// 1-based line of `pos`.
    pub line: usize,
    /// Offset of the first byte of the current line.
    pub line_start: usize,
}

#[inline]
pub(crate) fn is_blank(c: u8) -> bool {
    // Space, tab, vertical tab, form feed: one bit test instead of four
    // compares (the readers skip a blank before every value).
    const BLANKS: u64 = (1 << b' ') | (1 << b'\t') | (1 << 0x0b) | (1 << 0x0c);
    c <= b' ' && (BLANKS >> c) & 1 != 0
}

impl<'a> Cursor<'a> {
    pub fn new(b: &'a [u8]) -> Cursor<'a> {
        // Skip a UTF-8 byte-order mark.
        let pos = if b.starts_with(&[0xef, 0xbb, 0xbf]) { 3 } else { 0 };
        Cursor {
            b,
            pos,
            line: 1,
            line_start: 0,
        }
    }

    /// 1-based byte column of `pos`.
    pub fn col(&self) -> usize {
        self.pos.saturating_sub(self.line_start) + 1
    }

    pub fn at_end(&self) -> bool {
        self.pos >= self.b.len()
    }

    pub fn err(&self, kind: ErrorKind, msg: impl Into<String>) -> MotionError {
        MotionError::at(kind, self.line, self.col(), msg)
    }

    pub fn err_line(&self, kind: ErrorKind, msg: impl Into<String>) -> MotionError {
        MotionError::at(kind, self.line, 0, msg)
    }

    /// If a line break starts at `pos`, its length (1 or 2).
    #[inline]
    pub fn newline_len(&self) -> usize {
        match self.b.get(self.pos) {
            Some(b'\n') => 1,
            Some(b'\r') => {
                if self.b.get(self.pos + 1) == Some(&b'\n') {
                    2
                } else {
                    1
                }
            }
            _ => 0,
        }
    }

    /// Consumes a line break at `pos`, if any.
    #[inline]
    pub fn eat_newline(&mut self) -> bool {
        let n = self.newline_len();
        if n == 0 {
            return false;
        }
        self.pos += n;
        self.line += 1;
        self.line_start = self.pos;
        true
    }

    /// Skips spaces and tabs (not line breaks).
    #[inline]
    pub fn skip_blanks(&mut self) {
        while let Some(&c) = self.b.get(self.pos) {
            if is_blank(c) {
                self.pos += 1;
            } else {
                break;
            }
        }
    }

    /// Skips all whitespace including line breaks.
    pub fn skip_ws(&mut self) {
        loop {
            self.skip_blanks();
            if !self.eat_newline() {
                break;
            }
        }
    }

    /// True at a line break or the end (after blanks were skipped).
    #[inline]
    pub fn at_eol(&self) -> bool {
        matches!(self.b.get(self.pos), None | Some(b'\n') | Some(b'\r'))
    }

    /// The next whitespace-delimited token on this line (empty at end of line).
    pub fn token(&mut self) -> &'a [u8] {
        self.skip_blanks();
        let start = self.pos;
        while let Some(&c) = self.b.get(self.pos) {
            if is_blank(c) || c == b'\n' || c == b'\r' {
                break;
            }
            self.pos += 1;
        }
        self.b.get(start..self.pos).unwrap_or(&[])
    }

    /// The rest of the current line, without the line break (not consumed).
    pub fn rest_of_line(&mut self) -> &'a [u8] {
        let start = self.pos;
        while let Some(&c) = self.b.get(self.pos) {
            if c == b'\n' || c == b'\r' {
                break;
            }
            self.pos += 1;
        }
        self.b.get(start..self.pos).unwrap_or(&[])
    }

    /// Skips to just past the next line break (or to the end).
    pub fn next_line(&mut self) {
        self.rest_of_line();
        self.eat_newline();
    }

    /// A finite number at `pos` (after blanks), ending at whitespace or the
    /// end. `what` names it in errors.
    #[inline]
    pub fn number(&mut self, what: &str) -> Result<f64, MotionError> {
        self.skip_blanks();
        match parse_f64(self.b, self.pos) {
            Some((v, end)) if end_of_token(self.b, end) => {
                if !v.is_finite() {
                    return Err(self.err(
                        ErrorKind::BadNumber,
                        format!("{what}: value {} is out of range", show(&self.b[self.pos..end])),
                    ));
                }
                self.pos = end;
                Ok(v)
            }
            _ => {
                let save = self.pos;
                let tok = self.clone().token().to_vec();
                let e = if tok.is_empty() {
                    self.err(
                        ErrorKind::Truncated,
                        format!("expected {what}, found the end of the line"),
                    )
                } else {
                    self.err(
                        ErrorKind::BadNumber,
                        format!("expected {what}, found \"{}\"", show(&tok)),
                    )
                };
                self.pos = save;
                Err(e)
            }
        }
    }

    /// A non-negative integer token at `pos` (after blanks).
    pub fn integer(&mut self, what: &str) -> Result<u64, MotionError> {
        self.skip_blanks();
        let save = self.pos;
        let tok = self.token();
        match parse_uint(tok) {
            Some(v) => Ok(v),
            None => {
                self.pos = save;
                if tok.is_empty() {
                    Err(self.err(
                        ErrorKind::Truncated,
                        format!("expected {what}, found the end of the line"),
                    ))
                } else {
                    Err(self.err(ErrorKind::Syntax, format!("expected {what}, found \"{}\"", show(tok))))
                }
            }
        }
    }
}

/// A token for an error message: lossy UTF-8, at most 40 characters,
/// control characters (NUL among them) escaped as `\xNN` so that a message
/// is never cut at a NUL byte.
pub(crate) fn show(tok: &[u8]) -> String {
    let s = String::from_utf8_lossy(tok);
    let mut out = String::new();
    for (k, ch) in s.chars().enumerate() {
        if k == 40 {
            out.push('…');
            break;
        }
        if ch.is_control() {
            out.push_str(&format!("\\x{:02x}", ch as u32));
        } else {
            out.push(ch);
        }
    }
    out
}

#[inline]
pub(crate) fn end_of_token(b: &[u8], i: usize) -> bool {
    // A blank or a line break (one bit test), or the end.
    const ENDS: u64 = (1 << b' ') | (1 << b'\t') | (1 << 0x0b) | (1 << 0x0c) | (1 << b'\n') | (1 << b'\r');
    match b.get(i) {
        None => true,
        Some(&c) => c <= b' ' && (ENDS >> c) & 1 != 0,
    }
}
