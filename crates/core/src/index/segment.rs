//! Posting and directory segments: a tag and (number, value) pairs
//! ascending by number, delta-coded varints. A posting segment's tag is
//! its leaf, its numbers are clip ordinals + 1 (see `clips`) and its values
//! the frames (or runs) of the clip that reach the leaf; a directory
//! segment's tag is [`DIRECTORY_TAG`], its numbers heap TIDs
//! ([`super::HeapTid::number`]) and its values clip keys, as zigzag deltas.
//! Every segment decodes on its own.

use super::varint::{get_varint, put_varint, unzigzag, varint_len, zigzag};

/// Bytes before a segment's pairs: tag (u32), number of pairs (u32).
pub const SEGMENT_HEADER: usize = 8;

/// The tag of directory segments (posting segments carry their leaf).
pub const DIRECTORY_TAG: u32 = u32::MAX;

/// Encodes one segment, pair by pair: TIDs (as `HeapTid::number`) as
/// deltas from the previous one (the first from 0), values as varints
/// (directory keys as zigzag deltas).
pub struct SegmentEncoder {
    out: Vec<u8>,
    n: u32,
    prev_tid: u64,
    prev_value: u64,
    directory: bool,
}

impl SegmentEncoder {
    pub fn new(tag: u32) -> SegmentEncoder {
        let mut out = Vec::with_capacity(256);
        out.extend_from_slice(&tag.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        SegmentEncoder {
            out,
            n: 0,
            prev_tid: 0,
            prev_value: 0,
            directory: tag == DIRECTORY_TAG,
        }
    }

    /// Appends a pair if the segment stays within `limit` bytes (the first
    /// pair always goes in).
    pub fn try_push(&mut self, (tid, value): (u64, u64), limit: usize) -> bool {
        debug_assert!(self.n == 0 || tid > self.prev_tid);
        let d = tid - self.prev_tid;
        let v = if self.directory {
            zigzag((value as i64).wrapping_sub(self.prev_value as i64))
        } else {
            value
        };
        if self.n > 0 && self.out.len() + varint_len(d) + varint_len(v) > limit {
            return false;
        }
        put_varint(&mut self.out, d);
        put_varint(&mut self.out, v);
        self.prev_tid = tid;
        self.prev_value = value;
        self.n += 1;
        true
    }

    pub fn finish(mut self) -> Vec<u8> {
        self.out[4..8].copy_from_slice(&self.n.to_le_bytes());
        self.out
    }
}

/// Encodes a whole segment.
pub fn encode_segment(tag: u32, pairs: &[(u64, u64)]) -> Vec<u8> {
    let mut e = SegmentEncoder::new(tag);
    for &p in pairs {
        e.try_push(p, usize::MAX);
    }
    e.finish()
}

/// Cuts a sorted list of pairs into segments of `tag`: `room()` says how
/// many bytes the current page still takes, `new_page()` starts a page when
/// fewer than a useful segment's are left, `put(bytes)` stores a segment.
/// Returns what the first `put` returned (`None` for an empty list).
pub fn cut_segments<B>(
    tag: u32,
    pairs: &[(u64, u64)],
    mut room: impl FnMut() -> usize,
    mut new_page: impl FnMut(),
    mut put: impl FnMut(&[u8]) -> B,
) -> Option<B> {
    let mut first = None;
    let mut i = 0;
    while i < pairs.len() {
        if room() < SEGMENT_HEADER + 64 {
            new_page();
        }
        let limit = room();
        let mut seg = SegmentEncoder::new(tag);
        while i < pairs.len() && seg.try_push(pairs[i], limit) {
            i += 1;
        }
        let at = put(&seg.finish());
        first.get_or_insert(at);
    }
    first
}

/// Decodes a segment: (tag, pairs). `None` when the bytes are not a
/// well-formed segment (TIDs not strictly ascending or not a valid TID, a
/// posting count of 0, trailing bytes).
pub fn decode_segment(b: &[u8]) -> Option<(u32, Vec<(u64, u64)>)> {
    if b.len() < SEGMENT_HEADER {
        return None;
    }
    let tag = u32::from_le_bytes(b[0..4].try_into().unwrap());
    let n = u32::from_le_bytes(b[4..8].try_into().unwrap()) as usize;
    if n == 0 || n > b.len() {
        return None;
    }
    let directory = tag == DIRECTORY_TAG;
    let mut pos = SEGMENT_HEADER;
    let mut pairs = Vec::with_capacity(n);
    let (mut tid, mut value) = (0u64, 0u64);
    for k in 0..n {
        let d = get_varint(b, &mut pos)?;
        let v = get_varint(b, &mut pos)?;
        if (k > 0 && d == 0) || (!directory && v == 0) {
            return None;
        }
        tid = tid.checked_add(d)?;
        // Directory segments hold heap TIDs (offset 0 is none); posting
        // segments clip ordinals + 1, any number from 1.
        if tid >> 48 != 0 || tid == 0 || (directory && tid & 0xFFFF == 0) {
            return None;
        }
        value = if directory {
            (value as i64).wrapping_add(unzigzag(v)) as u64
        } else {
            v
        };
        pairs.push((tid, value));
    }
    (pos == b.len()).then_some((tag, pairs))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::index::HeapTid;
    use proptest::prelude::*;

    #[test]
    fn round_trip_and_damage() {
        let posting: Vec<(u64, u64)> = (1..3000u64)
            .map(|i| (HeapTid::new((i * 37) as u32, (i % 200 + 1) as u16).number(), i % 17 + 1))
            .collect();
        let b = encode_segment(42, &posting);
        assert_eq!(decode_segment(&b), Some((42, posting.clone())));
        let keys: Vec<(u64, u64)> = [
            (5, -3i64),
            (9, i64::MAX),
            (70000 << 16 | 4, i64::MIN),
            (70001 << 16 | 1, 0),
        ]
        .iter()
        .map(|&(t, k)| (t, k as u64))
        .collect();
        let b = encode_segment(DIRECTORY_TAG, &keys);
        assert_eq!(decode_segment(&b), Some((DIRECTORY_TAG, keys)));
        // A cut segment, trailing bytes, a zero count, descending TIDs.
        let b = encode_segment(1, &posting[..10]);
        assert!(decode_segment(&b[..b.len() - 1]).is_none());
        assert!(decode_segment(&[b.as_slice(), &[0]].concat()).is_none());
        assert!(decode_segment(&encode_segment(1, &[(5, 1), (9, 0)])).is_none());
        // Posting segments hold clip ordinals: 65,536 is one (not a TID of
        // offset 0, which a directory segment refuses).
        let ords = vec![(65_535u64, 1u64), (65_536, 2), (131_072, 3)];
        assert_eq!(decode_segment(&encode_segment(1, &ords)), Some((1, ords.clone())));
        assert!(decode_segment(&encode_segment(DIRECTORY_TAG, &ords)).is_none());
        let mut e = SegmentEncoder::new(1);
        assert!(e.try_push((9, 1), usize::MAX));
        let mut bad = e.finish();
        bad.extend_from_slice(&[0, 1]); // delta 0
        bad[4] = 2;
        assert!(decode_segment(&bad).is_none());
        // The size limit cuts a segment after whole pairs.
        let mut e = SegmentEncoder::new(3);
        let mut n = 0;
        while n < posting.len() && e.try_push(posting[n], 100) {
            n += 1;
        }
        let b = e.finish();
        assert!(b.len() <= 100 && n > 10);
        assert_eq!(decode_segment(&b).unwrap().1, posting[..n].to_vec());
    }

    fn pairs_strategy(directory: bool) -> impl Strategy<Value = Vec<(u64, u64)>> {
        prop::collection::btree_map((0u32..1 << 20, 1u16..=u16::MAX), any::<u64>(), 1..300).prop_map(move |m| {
            m.into_iter()
                .map(|((b, o), v)| {
                    let v = if directory { v } else { v % 100_000 + 1 };
                    (HeapTid::new(b, o).number(), v)
                })
                .collect()
        })
    }

    proptest! {
        #[test]
        fn posting_round_trip(pairs in pairs_strategy(false), tag in 0u32..u32::MAX) {
            prop_assert_eq!(decode_segment(&encode_segment(tag, &pairs)), Some((tag, pairs)));
        }

        #[test]
        fn directory_round_trip(pairs in pairs_strategy(true)) {
            prop_assert_eq!(decode_segment(&encode_segment(DIRECTORY_TAG, &pairs)), Some((DIRECTORY_TAG, pairs)));
        }

        #[test]
        fn cut_into_pages_round_trip(pairs in pairs_strategy(false), page in 80usize..600) {
            // Pages of `page` bytes; every segment fits its page and the
            // segments give back the list.
            let pages = std::cell::RefCell::new(vec![0usize]);
            let mut segs = Vec::new();
            let first = cut_segments(
                7,
                &pairs,
                || page - *pages.borrow().last().unwrap(),
                || pages.borrow_mut().push(0),
                |b: &[u8]| {
                    let mut p = pages.borrow_mut();
                    if page - *p.last().unwrap() < b.len() {
                        p.push(0);
                    }
                    *p.last_mut().unwrap() += b.len();
                    segs.push(b.to_vec());
                    p.len() - 1
                },
            );
            prop_assert!(first.is_some());
            let mut back = Vec::new();
            for s in &segs {
                prop_assert!(s.len() <= page);
                let (tag, p) = decode_segment(s).unwrap();
                prop_assert_eq!(tag, 7);
                back.extend(p);
            }
            prop_assert_eq!(back, pairs);
        }

        #[test]
        fn arbitrary_bytes_never_panic(b: Vec<u8>) {
            if let Some((_, pairs)) = decode_segment(&b) {
                prop_assert!(pairs.windows(2).all(|w| w[0].0 < w[1].0));
            }
        }
    }
}
