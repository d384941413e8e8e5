//! Number parsing for the readers: plain integers, a correctly rounded
//! decimal floating-point parser ([`parse_f64`]) and the fast paths for the
//! short numbers of motion files ([`parse_short_f64`], [`parse_short_token`]).

/// A plain decimal integer (digits only, no sign), at most 18 digits.
pub(crate) fn parse_uint(tok: &[u8]) -> Option<u64> {
    if tok.is_empty() || tok.len() > 18 || !tok.iter().all(u8::is_ascii_digit) {
        return None;
    }
    Some(tok.iter().fold(0u64, |a, &d| a * 10 + u64::from(d - b'0')))
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// Parses a decimal floating-point number (`-1.5`, `+2`, `.5`, `3.`,
/// `1e-7`, `6.02E23`) starting at `b[start]`. Returns the value and the
/// index just past it, or `None` when there is no number there. Does not
/// accept `inf`/`nan`. Correctly rounded: a number of at most 19 digits
/// whose digits form an integer m ≤ 2⁵³ and whose decimal exponent e
/// (after moving the point behind the last digit) is within ±22 takes
/// Clinger's exact fast path (m and 10^|e| are exact doubles, so one
/// multiplication or division rounds correctly); all others fall back to
/// the standard library's parser.
#[inline(always)]
pub fn parse_f64(b: &[u8], start: usize) -> Option<(f64, usize)> {
    let n = b.len();
    let mut i = start;
    let neg = match b.get(i) {
        Some(b'-') => {
            i += 1;
            true
        }
        Some(b'+') => {
            i += 1;
            false
        }
        _ => false,
    };
    // Digits, accumulated with wrapping arithmetic: only used when there
    // are at most 19 of them (10^19 − 1 < 2^64).
    let mut mant: u64 = 0;
    let int_start = i;
    while let Some(&c) = b.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        mant = mant.wrapping_mul(10).wrapping_add(u64::from(d));
        i += 1;
    }
    let mut digits = i - int_start;
    let mut frac = 0usize;
    if i < n && b[i] == b'.' {
        i += 1;
        let frac_start = i;
        while let Some(&c) = b.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            mant = mant.wrapping_mul(10).wrapping_add(u64::from(d));
            i += 1;
        }
        frac = i - frac_start;
        digits += frac;
    }
    if digits == 0 {
        return None;
    }
    let mut exp10: i64 = 0;
    if i < n && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        let eneg = match b.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let mut e: i64 = 0;
        let mut edig = false;
        while let Some(&c) = b.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            edig = true;
            if e < 1_000_000 {
                e = e * 10 + i64::from(d);
            }
            i += 1;
        }
        if !edig {
            return None;
        }
        exp10 = if eneg { -e } else { e };
    }
    let e = exp10 - frac as i64;
    if digits <= 19 && mant <= (1u64 << 53) && (-22..=22).contains(&e) {
        let m = mant as f64;
        let v = if e >= 0 {
            m * POW10[e as usize]
        } else {
            m / POW10[(-e) as usize]
        };
        return Some((if neg { -v } else { v }, i));
    }
    if digits <= 19 && mant == 0 {
        return Some((if neg { -0.0 } else { 0.0 }, i));
    }
    let s = std::str::from_utf8(b.get(start..i)?).ok()?;
    let v: f64 = s.parse().ok()?;
    Some((v, i))
}

/// Eight bytes of `b` from `at`, little-endian (zeros past the end).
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

/// How many of the eight bytes of `x` (first byte lowest) are ASCII
/// digits before the first one that is not (8 when all are).
#[inline(always)]
fn leading_digits(x: u64) -> usize {
    let t = x ^ 0x3030_3030_3030_3030; // digits become 0..=9
                                       // High bit of a byte set when it is above 9 (a carry out of a byte can
                                       // only disturb the bytes after the first such byte).
    let m = (t.wrapping_add(0x7676_7676_7676_7676) | t) & 0x8080_8080_8080_8080;
    (m.trailing_zeros() / 8) as usize
}

/// The bytes of `x` that are not ASCII digits: their high bit set, all
/// other bits clear (exactly, unlike the mask in [`leading_digits`]).
#[inline(always)]
fn non_digits(x: u64) -> u64 {
    let t = x ^ 0x3030_3030_3030_3030; // digits become 0..=9
                                       // (t & 0x7f) + 0x76 reaches 0x80 exactly when t & 0x7f ≥ 10, without a
                                       // carry into the next byte; t ≥ 0x80 has its high bit set anyway.
    (((t & 0x7F7F_7F7F_7F7F_7F7F) + 0x7676_7676_7676_7676) | t) & 0x8080_8080_8080_8080
}

/// The value of the first `n ≤ 8` bytes of `x`, all ASCII digits, with
/// three multiplications.
#[inline(always)]
fn digits_value(x: u64, n: usize) -> u64 {
    let v = x.checked_shl(64 - 8 * n as u32).unwrap_or(0);
    let v = ((v & 0x0F0F_0F0F_0F0F_0F0F).wrapping_mul(2561)) >> 8;
    let v = ((v & 0x00FF_00FF_00FF_00FF).wrapping_mul(6_553_601)) >> 16;
    ((v & 0x0000_FFFF_0000_FFFF).wrapping_mul(42_949_672_960_001)) >> 32
}

/// [`parse_f64`] for the short numbers of motion files: at most 7 integer
/// and 15 fraction digits (19 in all) and an exponent of at most 3 digits,
/// read eight bytes at a time. Returns `None` (the caller then uses
/// [`parse_f64`]) for anything else, including within 32 bytes of the end;
/// when it returns a value, it is [`parse_f64`]'s (the same mantissa and
/// exponent through the same exact step) and so `str::parse`'s, and the
/// same end.
#[inline(always)]
pub(crate) fn parse_short_f64(b: &[u8], i: usize) -> Option<(f64, usize)> {
    let tail = b.get(i..)?;
    short_number(tail, tail.first_chunk::<32>()?, 0).map(|(v, p)| (v, i + p))
}

/// The row reader's [`parse_short_f64`]: the number after at most one
/// space at `b[i]`, which must end at a blank or a line break. Returns the
/// value and the index of that byte, or `None` (the caller then skips the
/// blanks and uses [`parse_f64`], which also finds the errors).
///
/// The end of the token is found first, by a word search for the first
/// byte of at most `b' '`, independently of the digits: the next token's
/// position then does not wait for this one's conversion. The usual
/// numbers (a sign, at most eight digits and a point) are then converted
/// knowing their length; the others go through [`short_number`], which must
/// end at the same place.
#[cfg(test)]
pub(crate) fn parse_short_token(b: &[u8], i: usize) -> Option<(f64, usize)> {
    let tail = b.get(i..)?;
    short_token(tail, tail.first_chunk::<32>()?).map(|(v, e)| (v, i + e))
}

/// [`parse_short_token`] at the start of `tail`, given its first 32 bytes
/// `w`; the end is relative to `tail` and below 16.
#[inline(always)]
pub(crate) fn short_token(tail: &[u8], w: &[u8; 32]) -> Option<(f64, usize)> {
    const ENDS: u64 = (1 << b' ') | (1 << b'\t') | (1 << 0x0b) | (1 << 0x0c) | (1 << b'\n') | (1 << b'\r');
    let at = |k: usize| w[k & 31];
    // The first byte of at most b' ' after w[0] (w[0] is the token's first
    // byte or the space before it): at offset 1..=15, else 16.
    let seps = (u128::from(low_bytes(load8(w, 0))) | u128::from(low_bytes(load8(w, 8))) << 64) & !0xFF;
    // (Bytes 0x80 to 0xa0 count too, see `low_bytes`; the test below then
    // turns them away.)
    let e = (seps.trailing_zeros() / 8) as usize;
    // (Bytes 0x80 to 0xa0 are found too: they are not ENDS, which a byte
    // above b' ' must not be shifted by.)
    let t = at(e);
    if e >= 16 || t > b' ' || (ENDS >> t) & 1 == 0 {
        return None;
    }
    let sp = usize::from(at(0) == b' ');
    let neg = at(sp) == b'-';
    let s = sp + usize::from(neg);
    // e ≥ s: w[s − 1] is a space or a sign, not a byte of at most b' '
    // after w[0].
    let n = e - s;
    let x = load8(w, s);
    // The bytes of x that are not digits; d, the first of them.
    let nd = non_digits(x);
    let d = (nd.trailing_zeros() / 8) as usize;
    // The second of them (8 when there is none).
    let d2 = (nd & nd.wrapping_sub(1)).trailing_zeros() as usize / 8;
    if n.wrapping_sub(2) < 7 && d < n && d2 >= n && (x >> (8 * d)) as u8 == b'.' {
        // n in 2..=8, all in x: a point at d and digits at the other n − 1
        // places. Squeeze the point out: the bytes after it move down by one.
        let below = (1u64 << (8 * d)) - 1;
        let z = (x & below) | ((x >> 8) & !below);
        // Below 10^7 and 10^−(n − 1 − d) with n − 1 − d in 0..=6: exact, as
        // in `parse_f64`.
        let v = digits_value(z, n - 1) as f64 / POW10[(n - 1 - d) & 15];
        return Some((with_sign(v, neg), e));
    }
    if n.wrapping_sub(1) < 8 {
        // n in 1..=8: all in x.
        if d >= n {
            // An integer of at most 8 digits.
            return Some((with_sign(digits_value(x, n) as f64, neg), e));
        }
    } else if n == 9 && d < 8 && at(s + d) == b'.' {
        // Eight digits and a point: the same with the ninth byte.
        let t = u128::from(x) | u128::from(load8(w, s + 8)) << 64;
        let below = (1u128 << (8 * d)) - 1;
        let z = ((t & below) | ((t >> 8) & !below)) as u64;
        if leading_digits(z) == 8 {
            let v = digits_value(z, 8) as f64 / POW10[(8 - d) & 15];
            return Some((with_sign(v, neg), e));
        }
    }
    match short_number(tail, w, sp) {
        Some((v, p)) if p == e => Some((v, e)),
        _ => None,
    }
}

/// The bytes of `x` that are at most `b' '` (blanks, line breaks and other
/// control bytes) and those from 0x80 to 0xa0: their high bit set, all
/// other bits clear.
#[inline(always)]
fn low_bytes(x: u64) -> u64 {
    // (b | 0x80) − 0x21 is at least 0x5f (no borrow from the next byte) and
    // below 0x80 exactly when b & 0x7f < 0x21 and b < 0xa1.
    !((x | 0x8080_8080_8080_8080) - 0x2121_2121_2121_2121) & 0x8080_8080_8080_8080
}

/// The number at `w[s]` (`s` ≤ 1; `w` is the first 32 bytes of `tail`) and
/// the offset in `w` of the byte after it, at most 30: `s` + sign (1) + 7
/// integer digits + point + 15 fraction digits + `e` + exponent sign + 3
/// exponent digits (the exponent digits are loaded from `tail`, zeros past
/// its end).
///
/// The usual case, a number of at most eight digits with a point and no
/// exponent (`-48.0172`), squeezes the point out of the two digit runs,
/// converts all digits with one [`digits_value`] and needs no range checks.
#[inline(always)]
fn short_number(tail: &[u8], w: &[u8; 32], s: usize) -> Option<(f64, usize)> {
    let at = |k: usize| w[k & 31];
    let neg = at(s) == b'-';
    let s = s + usize::from(neg);
    let x = load8(w, s);
    let n1 = leading_digits(x);
    if n1 == 8 {
        return None;
    }
    let mut p = s + n1;
    let mant;
    let mut e: i64;
    if at(p) == b'.' {
        let y = load8(w, p + 1);
        let n2 = leading_digits(y);
        if n2 < 8 && n1 + n2 <= 8 {
            if n1 + n2 == 0 {
                return None;
            }
            // The integer digits, then the fraction digits in the bytes
            // where the point and the integer digits' successors were.
            let int = x & !(u64::MAX << (8 * n1 as u32));
            mant = digits_value(int | (y << (8 * n1 as u32)), n1 + n2);
            p += 1 + n2;
            if at(p) | 0x20 != b'e' {
                // Below 10^8 and e = −n2 in −7..=0: exact, as in `parse_f64`.
                let v = mant as f64 / POW10[n2];
                return Some((with_sign(v, neg), p));
            }
            e = -(n2 as i64);
        } else {
            let (frac, nf) = if n2 < 8 {
                (digits_value(y, n2), n2)
            } else {
                let y2 = load8(w, p + 9);
                let n3 = leading_digits(y2);
                if n3 == 8 {
                    return None;
                }
                (digits_value(y, 8) * POW10_U64[n3] + digits_value(y2, n3), 8 + n3)
            };
            if n1 + nf > 19 {
                return None;
            }
            // Below 10^19 < 2^64.
            mant = digits_value(x, n1) * POW10_U64[nf] + frac;
            e = -(nf as i64);
            p += 1 + nf;
        }
    } else {
        if n1 == 0 {
            return None;
        }
        mant = digits_value(x, n1);
        e = 0;
    }
    if at(p) | 0x20 == b'e' {
        let es = at(p + 1);
        let signed = usize::from(es == b'-' || es == b'+');
        let z = load8(tail, p + 1 + signed);
        let n3 = leading_digits(z);
        if n3 == 0 || n3 > 3 {
            return None;
        }
        let ev = digits_value(z, n3) as i64;
        e += if es == b'-' { -ev } else { ev };
        p += 1 + signed + n3;
    }
    if mant > (1u64 << 53) || !(-22..=22).contains(&e) {
        return None;
    }
    let m = mant as f64;
    let v = if e > 0 {
        m * POW10[e as usize]
    } else {
        m / POW10[(-e) as usize]
    };
    Some((with_sign(v, neg), p))
}

/// `v` (not negative), negated when `neg`: the sign is one bit (and "-0"
/// gives −0.0, as `parse_f64`).
#[inline(always)]
fn with_sign(v: f64, neg: bool) -> f64 {
    f64::from_bits(v.to_bits() | u64::from(neg) << 63)
}

const POW10_U64: [u64; 16] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
    10_000_000_000,
    100_000_000_000,
    1_000_000_000_000,
    10_000_000_000_000,
    100_000_000_000_000,
    1_000_000_000_000_000,
];

#[cfg(test)]
mod tests {
    use super::super::lex::end_of_token;
    use super::*;

    #[test]
    fn float_parser_matches_std() {
        let cases = [
            "0",
            "-0",
            "1",
            "-1.5",
            "+2",
            ".5",
            "3.",
            "1e-7",
            "6.02E23",
            "-5.51765e-07",
            "0.000000",
            "105.214226",
            "1.87007e-05",
            "-176.511",
            "123456789012345678901234",
            "0.1234567890123456789",
            "1e308",
            "1e-320",
            "9007199254740993",
            "4.9e-324",
            "0.0333333",
            "00012.50",
            "1E+2",
        ];
        for c in cases {
            let (v, end) = parse_f64(c.as_bytes(), 0).unwrap();
            assert_eq!(end, c.len(), "{c}");
            let want: f64 = c.parse().unwrap();
            assert_eq!(v.to_bits(), want.to_bits(), "{c}");
        }
        for bad in ["", "-", ".", "e5", "1e", "1e+", "nan", "inf", "+"] {
            assert!(parse_f64(bad.as_bytes(), 0).is_none(), "{bad}");
        }
        // Overflow gives infinity, which readers reject.
        assert!(parse_f64(b"1e999", 0).unwrap().0.is_infinite());
        // Stops at the first non-number byte.
        assert_eq!(parse_f64(b"1.5abc", 0), Some((1.5, 3)));
    }

    #[test]
    fn float_parser_random_round_trip() {
        // Deterministic LCG; values printed the ways mocap writers do.
        let mut s: u64 = 0x1234_5678;
        for _ in 0..20000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let x = f64::from_bits(s >> 2) % 1000.0;
            let x = if x.is_finite() { x } else { 1.0 };
            for t in [
                format!("{x}"),
                format!("{x:.6}"),
                format!("{x:e}"),
                format!("{:.4e}", x * 1e-9),
            ] {
                let (v, _) = parse_f64(t.as_bytes(), 0).unwrap();
                assert_eq!(v.to_bits(), t.parse::<f64>().unwrap().to_bits(), "{t}");
            }
        }
    }

    #[test]
    fn float_parser_same_with_bytes_after() {
        // Each number alone and followed by more text, in several alignments.
        let mut s: u64 = 0x9e37_79b9;
        let mut cases: Vec<String> = [
            "0",
            "-0",
            "1234567890123456789",
            "12345678.87654321",
            "00000000.00000001",
            "99999999",
            "1e-7",
            "123456789012345678901234",
            "7.5e+300",
            "0.1",
        ]
        .iter()
        .map(|c| c.to_string())
        .collect();
        for _ in 0..5000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let x = f64::from_bits(s >> 2) % 1.0e6;
            let x = if x.is_finite() { x } else { 2.5 };
            cases.push(format!("{x}"));
            cases.push(format!("{x:.6}"));
            cases.push(format!("{x:e}"));
        }
        for c in &cases {
            let alone = parse_f64(c.as_bytes(), 0);
            let want: f64 = c.parse().unwrap();
            assert_eq!(
                alone.map(|(v, e)| (v.to_bits(), e)),
                Some((want.to_bits(), c.len())),
                "{c}"
            );
            for pad in ["", " ", "a", "\t12 34 56 78 90 12"] {
                for pre in ["", " ", "1 "] {
                    let t = format!("{pre}{c}{pad} 0.0000000 1 2 3");
                    let got = parse_f64(t.as_bytes(), pre.len());
                    assert_eq!(
                        got.map(|(v, e)| (v.to_bits(), e)),
                        Some((want.to_bits(), pre.len() + c.len())),
                        "{t:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn short_parser_agrees_with_the_general_one() {
        // Whenever the eight-bytes-at-a-time parser answers, it gives the
        // general parser's value and end; it answers for the usual forms.
        let mut s: u64 = 0x5151_7e3a;
        let mut cases: Vec<String> = [
            "0",
            "-0",
            "1",
            "-1.5",
            "+2",
            ".5",
            "3.",
            "1e-7",
            "6.02E23",
            "-5.51765e-07",
            "0.000000",
            "105.214226",
            "1.87007e-05",
            "-176.511",
            "1234567",
            "12345678",
            "0.1234567",
            "0.12345678",
            "1e",
            "1e+",
            "1e1234",
            "-",
            ".",
            "e5",
            "1.5.3",
            "1.5x",
            "9.5e-22",
            "9.5e-23",
            "4e22",
            "0.000322201",
            "-0.00012345678",
            "0.123456789012345",
            "1234567.12345678",
            "1.234567890123456",
            "9999999.999999999999",
            "12345678.5",
            "0.1234567890123456",
            "-0.000322201e-3",
            ".12345678",
            ".123456789",
            "-.5",
            "5.",
            "-0.",
            "0.00000000",
            "1234567.1",
            "12.123456e5",
            "12345678",
            "-12345678",
            "1234567.8",
            "-1234567.8",
            "123.45678",
            "-.12345678",
            "12345678.",
            "1.2e",
            "-1.2e+",
            "1-2",
            "1.-2",
            "00000000.0",
            "-0.0000000",
            "9.9999999",
            "99999999",
        ]
        .iter()
        .map(|c| c.to_string())
        .collect();
        for _ in 0..20000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let x = (f64::from_bits(s >> 2) % 1000.0) * if s & 1 == 0 { 1.0 } else { -1.0 };
            let x = if x.is_finite() { x } else { 1.0 };
            cases.push(format!("{x}"));
            cases.push(format!("{x:.6}"));
            cases.push(format!("{x:.4e}"));
            cases.push(format!("{:.5e}", x * 1e-9));
            cases.push(format!("{}", (x * 1e4).round() / 1e4));
            cases.push(format!("{:.9}", x * 1e-3));
            cases.push(format!("{:.12}", x));
        }
        let mut answered = 0usize;
        for c in &cases {
            for pad in [" ", "\n", "x 1", "e", "."] {
                let t = format!("{c}{pad}{}", " 0".repeat(20));
                if let Some((v, end)) = parse_short_f64(t.as_bytes(), 0) {
                    let want = parse_f64(t.as_bytes(), 0).map(|(w, e)| (w.to_bits(), e));
                    assert_eq!(Some((v.to_bits(), end)), want, "{t:?}");
                    answered += 1;
                }
            }
            let t = format!("{c} {}", " 0".repeat(20));
            let mantissa = c.trim_start_matches('-').split('e').next().unwrap_or("");
            let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
            let exp_ok = c
                .split_once('e')
                .map_or(Some(0), |(_, x)| {
                    if x.trim_start_matches('-').len() <= 3 {
                        x.parse::<i64>().ok()
                    } else {
                        None
                    }
                })
                .is_some_and(|x| (-22..=22).contains(&(x - frac.len() as i64)));
            if c.parse::<f64>().is_ok()
                && int.len() <= 7
                && frac.len() <= 15
                && int.len() + frac.len() <= 15
                && exp_ok
                && !c.starts_with('+')
                && !c.contains('E')
            {
                assert!(parse_short_f64(t.as_bytes(), 0).is_some(), "{c}");
            }
        }
        assert!(answered > 100_000, "{answered}");
        // The row reader's form: after at most one space, ending at a blank
        // or a line break, otherwise nothing.
        for c in &cases {
            for pre in ["", " ", "  ", "\t"] {
                for pad in [" ", "\n", "\r", "\t", "x", "e", ".", "-"] {
                    let t = format!("{pre}{c}{pad}{}", " 0".repeat(20));
                    let short = parse_short_f64(t.as_bytes(), pre.len()).map(|(w, e)| (w.to_bits(), e));
                    let ends = |e: usize| end_of_token(t.as_bytes(), e);
                    match parse_short_token(t.as_bytes(), 0) {
                        Some((v, end)) => {
                            assert!(pre.is_empty() || pre == " ", "{t:?}");
                            assert!(ends(end), "{t:?}");
                            let want = parse_f64(t.as_bytes(), pre.len()).map(|(w, e)| (w.to_bits(), e));
                            assert_eq!(Some((v.to_bits(), end)), want, "{t:?}");
                            if short.is_some() {
                                assert_eq!(short, want, "{t:?}");
                            }
                        }
                        // It answers whenever the eight-bytes-at-a-time
                        // parser does, short of the 16 bytes it looks at.
                        None => assert!(
                            !(pre.is_empty() || pre == " ") || !short.is_some_and(|(_, e)| ends(e) && e < 16),
                            "{t:?}"
                        ),
                    }
                }
            }
        }
        // Every byte after a number: only blanks and line breaks end it.
        for c in ["1.5", "-48.0172", "7", "-5.51765e-07", "0.000322201", " 2.25"] {
            for byte in 0..=255u8 {
                let mut t = c.as_bytes().to_vec();
                t.push(byte);
                t.extend_from_slice(" 0".repeat(20).as_bytes());
                let got = parse_short_token(&t, 0).map(|(v, e)| (v.to_bits(), e));
                let start = usize::from(t[0] == b' ');
                let want = parse_f64(&t, start)
                    .filter(|&(_, e)| end_of_token(&t, e))
                    .map(|(v, e)| (v.to_bits(), e));
                if got.is_some() || end_of_token(&[byte], 0) {
                    assert_eq!(got, want, "{c:?} then byte {byte:#x}");
                }
                if !end_of_token(&[byte], 0) && !byte.is_ascii_alphanumeric() && !b".+-".contains(&byte) {
                    assert_eq!(got, None, "{c:?} then byte {byte:#x}");
                }
            }
        }
        // Not within 32 bytes of the end.
        assert_eq!(parse_short_f64(b"1.5 ", 0), None);
    }
}
