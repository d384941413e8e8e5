//! A generation's clip table and forward records: what a search reads of
//! one clip without decoding the generation (format 4).
//!
//! * The **clip table** holds one fixed-size [`ClipRecord`] per clip of
//!   the generation, in directory order (ascending TID), packed
//!   [`records_per_page`] to a page so that clip k is found at page
//!   k / per_page, byte (k % per_page) · [`CLIP_RECORD_BYTES`]: its TID,
//!   its key, and where its forward record starts.
//! * The **forward records** are one byte stream over the pages of a
//!   chain (each page's whole contents, the stream going on at the start
//!   of the next page): per clip, a varint count n, then n pairs (leaf as
//!   a delta from the previous leaf, frames), varints, leaves ascending —
//!   the clip's (leaf, frames) counts, the transpose of the posting lists.
//!
//! Posting lists name clips by ordinal (k + 1, so that the segments' TIDs
//! stay above 0), so that a posting leads to its clip's record directly.

use super::generation::Generation;
use super::tid::HeapTid;
use super::varint::{get_varint, put_varint};

/// Bytes of one clip record.
pub const CLIP_RECORD_BYTES: usize = 24;

/// Clip records a page of `capacity` content bytes holds.
pub const fn records_per_page(capacity: usize) -> usize {
    capacity / CLIP_RECORD_BYTES
}

/// One clip of the clip table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClipRecord {
    pub tid: HeapTid,
    pub key: i64,
    /// Block and byte offset (in its contents) where the forward record
    /// starts.
    pub forward_block: u32,
    pub forward_offset: u16,
}

impl ClipRecord {
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.tid.number().to_le_bytes());
        out.extend_from_slice(&self.key.to_le_bytes());
        out.extend_from_slice(&self.forward_block.to_le_bytes());
        out.extend_from_slice(&self.forward_offset.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
    }

    /// The record at the start of `b`; `None` when `b` is too short or its
    /// reserved bytes are not 0.
    pub fn decode(b: &[u8]) -> Option<ClipRecord> {
        let b = b.get(..CLIP_RECORD_BYTES)?;
        let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap());
        if b[22..24] != [0, 0] || u64_at(0) >> 48 != 0 {
            return None;
        }
        Some(ClipRecord {
            tid: HeapTid::from_number(u64_at(0)),
            key: u64_at(8) as i64,
            forward_block: u32::from_le_bytes(b[16..20].try_into().unwrap()),
            forward_offset: u16::from_le_bytes(b[20..22].try_into().unwrap()),
        })
    }
}

/// Appends a clip's forward record: its (leaf, frames) counts, ascending
/// by leaf.
pub fn encode_forward(leaves: &[(u32, u64)], out: &mut Vec<u8>) {
    put_varint(out, leaves.len() as u64);
    let mut prev = 0u32;
    for &(leaf, m) in leaves {
        put_varint(out, (leaf - prev) as u64);
        put_varint(out, m);
        prev = leaf;
    }
}

/// Decodes a forward record at the start of `b`: `Ok(Some(leaves))`,
/// `Ok(None)` when `b` ends before the record does (the caller appends
/// the next page), `Err` when it is malformed (leaves not ascending, a
/// count of 0, a leaf at or past `num_nodes`).
pub fn decode_forward(b: &[u8], num_nodes: usize) -> Result<Option<Vec<(u32, u64)>>, String> {
    let mut pos = 0;
    let Some(n) = get_varint(b, &mut pos) else {
        return Ok(None);
    };
    if n > num_nodes as u64 {
        return Err(format!(
            "a forward record of {n} leaves, the tree has {num_nodes} nodes"
        ));
    }
    let mut leaves = Vec::with_capacity(n as usize);
    let mut prev = 0u64;
    for i in 0..n {
        let (Some(d), Some(m)) = (get_varint(b, &mut pos), get_varint(b, &mut pos)) else {
            return Ok(None);
        };
        let leaf = prev.saturating_add(d);
        if (i > 0 && d == 0) || leaf >= num_nodes as u64 || m == 0 {
            return Err("a forward record's leaves are not ascending, or a count is 0".into());
        }
        prev = leaf;
        leaves.push((leaf as u32, m));
    }
    Ok(Some(leaves))
}

/// The forward stream and each clip's offset in it.
pub fn forward_stream(clips: impl Iterator<Item = Vec<(u32, u64)>>) -> (Vec<u8>, Vec<usize>) {
    let mut out = Vec::new();
    let mut starts = Vec::new();
    for leaves in clips {
        starts.push(out.len());
        encode_forward(&leaves, &mut out);
    }
    (out, starts)
}

/// Checks a generation's clip table and forward records against its
/// directory and posting lists: `table` is the clip table's pages'
/// contents in chain order, `forward` the forward chain's (block,
/// contents) in chain order.
pub fn verify_clip_table(g: &Generation, table: &[&[u8]], forward: &[(u32, &[u8])]) -> Result<(), String> {
    let capacity_records = |p: &[u8]| p.len() / CLIP_RECORD_BYTES;
    let mut k = 0usize;
    let at_block: std::collections::HashMap<u32, usize> =
        forward.iter().enumerate().map(|(i, &(b, _))| (b, i)).collect();
    let num_nodes = g.tree.nodes.len();
    for (p, page) in table.iter().enumerate() {
        for r in 0..capacity_records(page) {
            if k == g.clips.len() {
                if page[r * CLIP_RECORD_BYTES..].iter().any(|&b| b != 0) {
                    return Err(format!("clip table page {p} has records past the last clip"));
                }
                break;
            }
            let Some(rec) = ClipRecord::decode(&page[r * CLIP_RECORD_BYTES..]) else {
                return Err(format!("clip record {k} is malformed"));
            };
            if rec.tid != g.clips[k].tid || rec.key != g.clips[k].key {
                return Err(format!(
                    "clip record {k} names {} (key {}), the directory {} (key {})",
                    rec.tid, rec.key, g.clips[k].tid, g.clips[k].key
                ));
            }
            let Some(&at) = at_block.get(&rec.forward_block) else {
                return Err(format!(
                    "clip record {k} points at block {}, not a forward page",
                    rec.forward_block
                ));
            };
            let leaves = read_forward(forward, at, rec.forward_offset as usize, num_nodes)
                .map_err(|e| format!("clip {k}'s forward record: {e}"))?;
            if leaves != g.leaves(k) {
                return Err(format!("clip {k}'s forward record differs from its postings"));
            }
            k += 1;
        }
    }
    if k != g.clips.len() {
        return Err(format!("the clip table has {k} clips, the directory {}", g.clips.len()));
    }
    Ok(())
}

/// Reads a forward record starting at page `at`, byte `offset`, of the
/// chain's pages (in chain order).
pub fn read_forward(
    pages: &[(u32, &[u8])],
    at: usize,
    offset: usize,
    num_nodes: usize,
) -> Result<Vec<(u32, u64)>, String> {
    let first = pages.get(at).ok_or("past the last forward page")?.1;
    if offset >= first.len() {
        return Err(format!("offset {offset} is past its page's contents"));
    }
    let mut bytes = first[offset..].to_vec();
    let mut next = at + 1;
    loop {
        if let Some(leaves) = decode_forward(&bytes, num_nodes)? {
            return Ok(leaves);
        }
        let Some(&(_, page)) = pages.get(next) else {
            return Err("the forward stream ends inside it".into());
        };
        bytes.extend_from_slice(page);
        next += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn record_round_trip() {
        let r = ClipRecord {
            tid: HeapTid::new(123_456, 77),
            key: -42,
            forward_block: 99,
            forward_offset: 8000,
        };
        let mut b = Vec::new();
        r.encode(&mut b);
        assert_eq!(b.len(), CLIP_RECORD_BYTES);
        assert_eq!(ClipRecord::decode(&b), Some(r));
        b[23] = 1;
        assert_eq!(ClipRecord::decode(&b), None);
        assert_eq!(ClipRecord::decode(&b[..20]), None);
    }

    #[test]
    fn forward_across_pages() {
        let clips: Vec<Vec<(u32, u64)>> = (0..50u32)
            .map(|c| {
                (0..(c * 7 % 40))
                    .map(|i| (i * 3 + c % 3, 1 + (i as u64 * c as u64) % 300))
                    .collect()
            })
            .collect();
        let (stream, starts) = forward_stream(clips.iter().cloned());
        let cap = 37;
        let pages: Vec<(u32, &[u8])> = stream
            .chunks(cap)
            .enumerate()
            .map(|(i, c)| (1000 + i as u32, c))
            .collect();
        for (k, c) in clips.iter().enumerate() {
            let got = read_forward(&pages, starts[k] / cap, starts[k] % cap, 200).unwrap();
            assert_eq!(&got, c);
        }
        // Cut short: an error, not a panic.
        let short = &pages[..pages.len() - 1];
        let last = clips.len() - 1;
        if starts[last] / cap < short.len() {
            assert!(read_forward(short, starts[last] / cap, starts[last] % cap, 200).is_err());
        }
    }

    #[test]
    fn malformed_forward_is_an_error() {
        let mut b = Vec::new();
        encode_forward(&[(5, 1), (9, 2)], &mut b);
        assert_eq!(decode_forward(&b, 20).unwrap(), Some(vec![(5, 1), (9, 2)]));
        assert!(decode_forward(&b, 8).is_err());
        assert_eq!(decode_forward(&b[..b.len() - 1], 20).unwrap(), None);
        let mut zero = Vec::new();
        encode_forward(&[(5, 0)], &mut zero);
        assert!(decode_forward(&zero, 20).is_err());
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(b: Vec<u8>, n in 0usize..5000) {
            let _ = decode_forward(&b, n);
            let _ = ClipRecord::decode(&b);
        }
    }
}
