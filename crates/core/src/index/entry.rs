//! Clip entries: what the pending pages hold, one per row inserted since
//! the generation was written (or several *parts* for a clip with very
//! many distinct poses), and their grouping back into clips.

use std::collections::{BTreeMap, HashMap};

use super::varint::{get_varint, put_varint, varint_len};
use super::HeapTid;
use crate::pose::{Pose, POSE_MASK};
use crate::vocabtree::Sampling;

/// Most bytes of units one clip entry part holds, so that parts pack pages.
pub const PART_BYTES: usize = 2000;

/// Bytes of an entry before its units.
pub const ENTRY_HEADER: usize = 4 + 2 + 2 + 2 + 2 + 8 + 4;

/// A distinct pose of a clip.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Unit {
    /// The pose's bits.
    pub pose: u64,
    /// Its count in scoring: frames, or runs when segmented.
    pub count: u32,
    /// How many times the build-frame sampling picks it (at most `count`).
    pub samples: u32,
}

impl Unit {
    pub fn core_pose(&self) -> Pose {
        Pose::from_bits_truncate(self.pose)
    }
}

/// One clip entry (or part of one), as stored on a pending page.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipEntry {
    pub tid: HeapTid,
    pub part: u16,
    pub nparts: u16,
    pub key: i64,
    /// Distinct poses ascending.
    pub units: Vec<Unit>,
}

impl ClipEntry {
    /// The entry's bytes: block (u32), offset, part, number of parts, 0
    /// (u16 each), key (i64), number of units (u32), then per unit the pose
    /// (delta from the previous one), count and build samples as varints.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(ENTRY_HEADER + self.units.len() * 4);
        out.extend_from_slice(&self.tid.block.to_le_bytes());
        out.extend_from_slice(&self.tid.offset.to_le_bytes());
        out.extend_from_slice(&self.part.to_le_bytes());
        out.extend_from_slice(&self.nparts.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(&self.key.to_le_bytes());
        out.extend_from_slice(&(self.units.len() as u32).to_le_bytes());
        let mut prev = 0u64;
        for u in &self.units {
            put_varint(&mut out, u.pose - prev);
            put_varint(&mut out, u.count as u64);
            put_varint(&mut out, u.samples as u64);
            prev = u.pose;
        }
        out
    }

    /// Decodes an entry; `None` when the bytes are not a well-formed entry.
    pub fn decode(b: &[u8]) -> Option<ClipEntry> {
        if b.len() < ENTRY_HEADER {
            return None;
        }
        let u16_at = |i: usize| u16::from_le_bytes(b[i..i + 2].try_into().unwrap());
        let block = u32::from_le_bytes(b[0..4].try_into().unwrap());
        let offset = u16_at(4);
        let part = u16_at(6);
        let nparts = u16_at(8);
        let key = i64::from_le_bytes(b[12..20].try_into().unwrap());
        let n = u32::from_le_bytes(b[20..24].try_into().unwrap()) as usize;
        if part >= nparts || n > b.len() {
            return None;
        }
        let mut pos = ENTRY_HEADER;
        let mut units = Vec::with_capacity(n);
        let mut prev = 0u64;
        for k in 0..n {
            let d = get_varint(b, &mut pos)?;
            let c = get_varint(b, &mut pos)?;
            let r = get_varint(b, &mut pos)?;
            if (k > 0 && d == 0) || c == 0 || c > u32::MAX as u64 || r > c {
                return None;
            }
            prev = prev.checked_add(d)?;
            if prev > POSE_MASK {
                return None;
            }
            units.push(Unit {
                pose: prev,
                count: c as u32,
                samples: r as u32,
            });
        }
        if pos != b.len() {
            return None;
        }
        Some(ClipEntry {
            tid: HeapTid::new(block, offset),
            part,
            nparts,
            key,
            units,
        })
    }
}

/// The units of a clip's poses, aggregated per distinct pose (ascending).
/// Build samples follow the core's `sample_build_segments` rule (what
/// `pgmotion eval` builds trees from), so a tree built from stored entries
/// is the one the core builds from the same clips.
pub fn aggregate_units(poses: &[Pose], segmented: bool, sampling: &Sampling) -> Vec<Unit> {
    let mut m: BTreeMap<u64, (u64, u64)> = BTreeMap::new();
    for (p, c) in crate::segment::units(poses, segmented) {
        m.entry(p.bits()).or_insert((0, 0)).0 += c as u64;
    }
    for p in crate::vocabtree::sample_build_segments(poses, sampling) {
        if let Some(e) = m.get_mut(&p.bits()) {
            e.1 += 1;
        }
    }
    let sat = |v: u64| v.min(u32::MAX as u64) as u32;
    m.into_iter()
        .map(|(p, (c, s))| Unit {
            pose: p,
            count: sat(c),
            samples: sat(s).min(sat(c)),
        })
        .collect()
}

/// A clip with more distinct poses than `u16::MAX` entry parts hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TooManyParts;

/// Splits a clip's units into entry parts of at most [`PART_BYTES`].
pub fn split_entry(tid: HeapTid, key: i64, units: Vec<Unit>) -> Result<Vec<ClipEntry>, TooManyParts> {
    let cost =
        |u: &Unit, prev: u64| varint_len(u.pose - prev) + varint_len(u.count as u64) + varint_len(u.samples as u64);
    let mut parts: Vec<Vec<Unit>> = vec![Vec::new()];
    let mut bytes = 0usize;
    let mut prev = 0u64;
    for u in units {
        if bytes + cost(&u, prev) > PART_BYTES && !parts.last().unwrap().is_empty() {
            parts.push(Vec::new());
            bytes = 0;
            prev = 0;
        }
        bytes += cost(&u, prev);
        prev = u.pose;
        parts.last_mut().unwrap().push(u);
    }
    if parts.len() > u16::MAX as usize {
        return Err(TooManyParts);
    }
    let nparts = parts.len() as u16;
    Ok(parts
        .into_iter()
        .enumerate()
        .map(|(i, units)| ClipEntry {
            tid,
            part: i as u16,
            nparts,
            key,
            units,
        })
        .collect())
}

/// A pending clip: all parts of its entry read so far.
#[derive(Clone, Debug, PartialEq)]
pub struct PendingClip {
    pub tid: HeapTid,
    pub key: i64,
    pub units: Vec<Unit>,
    /// Parts read, of `nparts`.
    pub parts: u16,
    pub nparts: u16,
}

impl PendingClip {
    /// Whether every part of the entry was read.
    pub fn complete(&self) -> bool {
        self.parts == self.nparts
    }

    /// The units as the core scores them: (pose, count).
    pub fn core_units(&self) -> Vec<(Pose, u32)> {
        self.units.iter().map(|u| (u.core_pose(), u.count)).collect()
    }
}

/// Entries grouped into clips by heap TID (and key), in the order of their
/// first part.
pub fn group_clips(entries: impl Iterator<Item = ClipEntry>) -> Vec<PendingClip> {
    let mut clips: Vec<PendingClip> = Vec::new();
    let mut at: HashMap<HeapTid, usize> = HashMap::new();
    for e in entries {
        match at.get(&e.tid) {
            Some(&k) if clips[k].key == e.key => {
                let c = &mut clips[k];
                c.units.extend(e.units);
                c.parts += 1;
            }
            _ => {
                at.insert(e.tid, clips.len());
                clips.push(PendingClip {
                    tid: e.tid,
                    key: e.key,
                    units: e.units,
                    parts: 1,
                    nparts: e.nparts,
                });
            }
        }
    }
    for c in &mut clips {
        if c.parts > 1 {
            c.units.sort_unstable();
        }
    }
    clips
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn round_trip_and_split() {
        let units: Vec<Unit> = (0..5000u64)
            .map(|i| Unit {
                pose: i * 7919 % (1 << 39),
                count: (i % 13 + 1) as u32,
                samples: (i % 3 + 1).min(i % 13 + 1) as u32,
            })
            .collect();
        let mut sorted = units.clone();
        sorted.sort();
        sorted.dedup_by_key(|u| u.pose);
        let tid = HeapTid::new(70000, 3);
        let parts = split_entry(tid, -5, sorted.clone()).unwrap();
        assert!(parts.len() > 1);
        let mut back = Vec::new();
        for p in &parts {
            let b = p.encode();
            assert!(b.len() <= PART_BYTES + 64);
            let d = ClipEntry::decode(&b).unwrap();
            assert_eq!(&d, p);
            assert_eq!(d.tid, tid);
            back.extend(d.units);
        }
        assert_eq!(back, sorted);
        assert!(ClipEntry::decode(&[1, 2, 3]).is_none());
        // Grouped (in any part order), the parts are the clip again.
        let mut rev = parts.clone();
        rev.reverse();
        let g = group_clips(rev.into_iter());
        assert_eq!(g.len(), 1);
        assert!(g[0].complete());
        assert_eq!(g[0].units, sorted);
    }

    fn units_strategy() -> impl Strategy<Value = Vec<Unit>> {
        prop::collection::btree_map(0u64..=POSE_MASK, (1u32..=u32::MAX, any::<u32>()), 0..1500).prop_map(|m| {
            m.into_iter()
                .map(|(pose, (count, s))| Unit {
                    pose,
                    count,
                    samples: s % (count as u64 + 1) as u32,
                })
                .collect()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

        #[test]
        fn split_encode_decode_group(units in units_strategy(), block: u32, offset: u16, key: i64) {
            let tid = HeapTid::new(block, offset);
            let parts = split_entry(tid, key, units.clone()).unwrap();
            let mut decoded = Vec::new();
            for p in &parts {
                let b = p.encode();
                prop_assert!(b.len() <= ENTRY_HEADER + PART_BYTES + 30);
                decoded.push(ClipEntry::decode(&b).unwrap());
            }
            prop_assert_eq!(&decoded, &parts);
            let g = group_clips(decoded.into_iter());
            prop_assert_eq!(g.len(), 1);
            prop_assert!(g[0].complete());
            prop_assert_eq!(&g[0].units, &units);
        }

        #[test]
        fn aggregate_counts_every_frame(bits in prop::collection::vec(0u64..64, 0..400), segmented: bool) {
            let poses: Vec<Pose> = bits.iter().map(|&b| Pose::from_bits_truncate(b)).collect();
            let units = aggregate_units(&poses, segmented, &Sampling::default());
            prop_assert!(units.windows(2).all(|w| w[0].pose < w[1].pose));
            let total: u64 = units.iter().map(|u| u.count as u64).sum();
            let expect: u64 = crate::segment::units(&poses, segmented).iter().map(|u| u.1 as u64).sum();
            prop_assert_eq!(total, expect);
            prop_assert!(units.iter().all(|u| u.samples <= u.count));
        }

        #[test]
        fn arbitrary_bytes_never_panic(b: Vec<u8>) {
            if let Some(e) = ClipEntry::decode(&b) {
                prop_assert!(e.part < e.nparts);
                prop_assert!(e.units.windows(2).all(|w| w[0].pose < w[1].pose));
            }
        }
    }
}
