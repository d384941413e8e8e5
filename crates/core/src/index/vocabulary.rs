//! A named vocabulary's bytes: a vocabulary tree built once and shared by
//! any number of indexes (`motion_tree_build`, `CREATE INDEX … WITH (tree
//! = name)`), exported and imported between servers as one `bytea`.
//!
//! Layout, little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 4 | magic `PGMV` |
//! | 4 | format version ([`FORMAT`]) |
//! | 8 | the feature mask the tree was built over (its exemplars are projected onto it) |
//! | 8 | build frames |
//! | 4 | number of nodes |
//! | 4 | 0 |
//! | 32 × nodes | the nodes, as the tree pages hold them ([`super::tree`]), with N_i and the posting block 0 |
//! | 8 | checksum: FNV-1a 64 of every byte before it |
//!
//! [`decode`] checks every field and the tree's shape, and says what is
//! wrong; it never panics on any input.

use super::statistics::fnv64;
use super::tree::{decode_tree, encode_tree, NodeStats, NODE_BYTES};
use crate::vocabtree::VocabTree;

/// The vocabulary format this code writes and reads.
pub const FORMAT: u32 = 1;

const MAGIC: &[u8; 4] = b"PGMV";
const HEADER: usize = 4 + 4 + 8 + 8 + 4 + 4;

/// A vocabulary: the tree, the features it was built over, its build
/// frames.
#[derive(Clone, Debug, PartialEq)]
pub struct Vocabulary {
    pub tree: VocabTree,
    /// The feature mask (`FeatureSet::mask`) of the poses it was built from.
    pub features: u64,
    pub build_frames: u64,
}

/// The vocabulary's bytes.
pub fn encode(v: &Vocabulary) -> Vec<u8> {
    let stats = vec![NodeStats::default(); v.tree.nodes.len()];
    let nodes = encode_tree(&v.tree, &stats);
    let mut out = Vec::with_capacity(HEADER + nodes.len() + 8);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(&v.features.to_le_bytes());
    out.extend_from_slice(&v.build_frames.to_le_bytes());
    out.extend_from_slice(&(v.tree.nodes.len() as u32).to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&nodes);
    let sum = fnv64(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// A vocabulary from its bytes, checked.
pub fn decode(b: &[u8]) -> Result<Vocabulary, String> {
    if b.len() < HEADER + NODE_BYTES + 8 {
        return Err(format!("{} bytes is too short for a vocabulary", b.len()));
    }
    if &b[0..4] != MAGIC {
        return Err("not a pgmotion vocabulary (no PGMV magic)".into());
    }
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap());
    let version = u32_at(4);
    if version != FORMAT {
        return Err(format!(
            "vocabulary format version {version}, this pgmotion reads version {FORMAT}"
        ));
    }
    let nodes = u32_at(24) as usize;
    let want = nodes
        .checked_mul(NODE_BYTES)
        .and_then(|n| n.checked_add(HEADER + 8))
        .ok_or("node count out of range")?;
    if b.len() != want {
        return Err(format!(
            "vocabulary of {nodes} nodes needs {want} bytes, got {}",
            b.len()
        ));
    }
    let (body, sum) = b.split_at(b.len() - 8);
    if fnv64(body) != u64::from_le_bytes(sum.try_into().unwrap()) {
        return Err("vocabulary checksum mismatch: the bytes were changed or cut".into());
    }
    if u32_at(28) != 0 {
        return Err("vocabulary header: reserved field is not 0".into());
    }
    let features = u64_at(8);
    if features == 0 || features >> crate::pose::FEATURE_COUNT != 0 {
        return Err(format!(
            "vocabulary feature mask {features:#x} is not a set of the 39 features"
        ));
    }
    let (tree, stats) = decode_tree(&body[HEADER..]).map_err(|e| format!("vocabulary tree: {e}"))?;
    if stats.iter().any(|s| *s != NodeStats::default()) {
        return Err("vocabulary tree: node statistics are not 0".into());
    }
    if let Some(k) = tree.nodes.iter().position(|n| n.exemplar.bits() & !features != 0) {
        return Err(format!(
            "vocabulary tree: node {k}'s exemplar has features outside the vocabulary's set"
        ));
    }
    Ok(Vocabulary {
        tree,
        features,
        build_frames: u64_at(16),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::{Pose, POSE_MASK};
    use crate::vocabtree::TreeParams;

    fn vocabulary() -> Vocabulary {
        let points: Vec<(Pose, u64)> = (0..300u64)
            .map(|i| (Pose::from_bits_truncate(i.wrapping_mul(2654435761) & 0xfff), 1 + i % 3))
            .collect();
        Vocabulary {
            tree: VocabTree::build(&points, &TreeParams::default()),
            features: POSE_MASK,
            build_frames: 600,
        }
    }

    #[test]
    fn round_trip() {
        let v = vocabulary();
        assert!(v.tree.nodes.len() > 10);
        let b = encode(&v);
        let back = decode(&b).unwrap();
        assert_eq!(back.features, v.features);
        assert_eq!(back.build_frames, 600);
        assert_eq!(back.tree.nodes, v.tree.nodes);
        assert_eq!(encode(&back), b);
    }

    #[test]
    fn every_change_is_refused() {
        let b = encode(&vocabulary());
        // Any single flipped byte, and any cut, is an error, never a panic.
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x41;
            assert!(decode(&c).is_err(), "byte {i} flipped");
        }
        for n in [0, 1, 7, HEADER, b.len() - 1] {
            assert!(decode(&b[..n]).is_err(), "cut at {n}");
        }
        let mut longer = b.clone();
        longer.push(0);
        assert!(decode(&longer).is_err());
    }

    #[test]
    fn other_versions_say_so() {
        let mut b = encode(&vocabulary());
        b[4..8].copy_from_slice(&2u32.to_le_bytes());
        let n = b.len() - 8;
        let sum = fnv64(&b[..n]);
        b[n..].copy_from_slice(&sum.to_le_bytes());
        let e = decode(&b).unwrap_err();
        assert!(e.contains("version 2"), "{e}");
    }

    #[test]
    fn exemplars_outside_the_features_are_refused() {
        let mut v = vocabulary();
        v.features = 0xff;
        let e = decode(&encode(&v)).unwrap_err();
        assert!(e.contains("outside"), "{e}");
    }
}
