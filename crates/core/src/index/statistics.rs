//! An index's statistics as bytes: N (the clips) and N_i (the clips
//! through each node of its tree), with the fingerprint of the tree they
//! count over. Statistics of indexes on one vocabulary add up (N and every
//! N_i are sums over clips), so partitions or shards scored with the sum of
//! their statistics score exactly as one index over the union.
//!
//! Layout, little-endian: magic `PGMS`, format version ([`FORMAT`], u32),
//! the tree's fingerprint ([`tree_fingerprint`], u64), the number of nodes
//! (u32), N (varint), then N_i of every node in arena order (varints), and
//! an FNV-1a 64 checksum of everything before it.
//!
//! The same layout under the magic `PGMU` holds an index's **unit counts**
//! ([`Counts::Units`]: U, the units of every clip, and U_i, those through
//! each node), which weigh `motion_locate`'s default interval score; each
//! kind is refused where the other is expected.

use super::tree::{encode_tree, NodeStats};
use super::varint::{get_varint, put_varint};
use crate::vocabtree::VocabTree;

/// The statistics format this code writes and reads.
pub const FORMAT: u32 = 1;

const MAGIC: &[u8; 4] = b"PGMS";
const UNITS_MAGIC: &[u8; 4] = b"PGMU";

/// What statistics count: clips (N, N_i, the default) or units (U, U_i).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Counts {
    Clips,
    Units,
}

impl Counts {
    fn magic(self) -> &'static [u8; 4] {
        match self {
            Counts::Clips => MAGIC,
            Counts::Units => UNITS_MAGIC,
        }
    }
    fn noun(self) -> &'static str {
        match self {
            Counts::Clips => "clip statistics (N, N_i)",
            Counts::Units => "unit counts (U, U_i)",
        }
    }
    /// As `motion_locate`'s `statistics` argument names it.
    pub fn name(self) -> &'static str {
        match self {
            Counts::Clips => "clips",
            Counts::Units => "units",
        }
    }
}

/// N and N_i over a tree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Statistics {
    pub tree: u64,
    pub clips: u64,
    pub node_clips: Vec<u64>,
}

pub(crate) fn fnv64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Statistics' fingerprint: FNV-1a 64 of their bytes (equal statistics,
/// equal fingerprints).
pub fn fingerprint(s: &Statistics) -> u64 {
    fnv64(&s.encode())
}

/// A tree's fingerprint: FNV-1a 64 of its nodes as the tree pages hold them
/// (without N_i): equal for the trees of indexes on one vocabulary.
pub fn tree_fingerprint(tree: &VocabTree) -> u64 {
    fnv64(&encode_tree(tree, &vec![NodeStats::default(); tree.nodes.len()]))
}

impl Statistics {
    /// The bytes.
    pub fn encode(&self) -> Vec<u8> {
        self.encode_counts(Counts::Clips)
    }

    /// The bytes, as counts of that kind.
    pub fn encode_counts(&self, kind: Counts) -> Vec<u8> {
        let mut out = Vec::with_capacity(24 + self.node_clips.len() * 2);
        out.extend_from_slice(kind.magic());
        out.extend_from_slice(&FORMAT.to_le_bytes());
        out.extend_from_slice(&self.tree.to_le_bytes());
        out.extend_from_slice(&(self.node_clips.len() as u32).to_le_bytes());
        put_varint(&mut out, self.clips);
        for &n in &self.node_clips {
            put_varint(&mut out, n);
        }
        let sum = fnv64(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Statistics (clip counts) from their bytes, checked.
    pub fn decode(b: &[u8]) -> Result<Statistics, String> {
        Statistics::decode_counts(b, Counts::Clips)
    }

    /// Counts of that kind from their bytes, checked.
    pub fn decode_counts(b: &[u8], kind: Counts) -> Result<Statistics, String> {
        let (found, s) = Statistics::decode_any(b)?;
        if found != kind {
            return Err(format!(
                "these are {}, not {}: take them with motion_index_statistics(index, statistics => '{}')",
                found.noun(),
                kind.noun(),
                kind.name()
            ));
        }
        Ok(s)
    }

    /// Counts of either kind from their bytes, checked, with their kind.
    pub fn decode_any(b: &[u8]) -> Result<(Counts, Statistics), String> {
        if b.len() < 20 + 1 + 8 {
            return Err(format!("{} bytes is too short for index statistics", b.len()));
        }
        let kind = match &b[0..4] {
            m if m == MAGIC => Counts::Clips,
            m if m == UNITS_MAGIC => Counts::Units,
            _ => return Err("not pgmotion index statistics (no PGMS or PGMU magic)".into()),
        };
        let (body, sum) = b.split_at(b.len() - 8);
        if fnv64(body) != u64::from_le_bytes(sum.try_into().unwrap()) {
            return Err("statistics checksum mismatch: the bytes were changed or cut".into());
        }
        let version = u32::from_le_bytes(b[4..8].try_into().unwrap());
        if version != FORMAT {
            return Err(format!(
                "statistics format version {version}, this pgmotion reads version {FORMAT}"
            ));
        }
        let tree = u64::from_le_bytes(b[8..16].try_into().unwrap());
        let nodes = u32::from_le_bytes(b[16..20].try_into().unwrap()) as usize;
        if nodes == 0 || nodes > body.len() {
            return Err(format!("statistics of {nodes} nodes in {} bytes", b.len()));
        }
        let mut pos = 20;
        let mut next = |what: &str| -> Result<u64, String> {
            get_varint(body, &mut pos).ok_or_else(|| format!("statistics: {what} is cut"))
        };
        let clips = next("N")?;
        let mut node_clips = Vec::with_capacity(nodes);
        for _ in 0..nodes {
            let n = next("N_i")?;
            if n > clips {
                return Err(format!("statistics: a node holds {n} clips of {clips}"));
            }
            node_clips.push(n);
        }
        if pos != body.len() {
            return Err("statistics: bytes after the last node".into());
        }
        Ok((
            kind,
            Statistics {
                tree,
                clips,
                node_clips,
            },
        ))
    }

    /// The statistics of the union of the clips of both (same tree).
    pub fn add(&self, other: &Statistics) -> Result<Statistics, String> {
        if self.tree != other.tree || self.node_clips.len() != other.node_clips.len() {
            return Err(format!(
                "statistics of different trees ({:016x}, {} nodes and {:016x}, {} nodes): only indexes on one vocabulary add up",
                self.tree,
                self.node_clips.len(),
                other.tree,
                other.node_clips.len()
            ));
        }
        Ok(Statistics {
            tree: self.tree,
            clips: self.clips + other.clips,
            node_clips: self
                .node_clips
                .iter()
                .zip(&other.node_clips)
                .map(|(a, b)| a + b)
                .collect(),
        })
    }
}

/// A posting source scored under other statistics: the postings of `src`
/// with N and N_i of `statistics` (and every clip's norm ‖d‖₁ under those
/// weights, summed as the index sums its own). Under an index's own
/// statistics it scores bit for bit as the index, so partitions and shards
/// scored with their sum give exactly the scores of one index over them.
pub struct Restated<'a, S> {
    src: &'a S,
    statistics: &'a Statistics,
    norms: std::rc::Rc<Vec<f64>>,
}

impl<'a, S: crate::scoring::PostingSource> Restated<'a, S> {
    /// `counts(d)`: clip `d`'s node counts (ascending nodes), for every
    /// clip slot of `src`.
    pub fn new<'c>(
        src: &'a S,
        statistics: &'a Statistics,
        counts: impl Fn(u32) -> &'c [(u32, u64)],
    ) -> Restated<'a, S> {
        let w: Vec<f64> = statistics
            .node_clips
            .iter()
            .map(|&n| crate::scoring::idf(statistics.clips, n))
            .collect();
        let norms = crate::scoring::clip_norms(&w, (0..src.clip_slots() as u32).map(|d| Some(counts(d)))).collect();
        Restated {
            src,
            statistics,
            norms: std::rc::Rc::new(norms),
        }
    }

    /// The same with the norms computed before (by [`Restated::norms`] of
    /// the same source and statistics).
    pub fn with_norms(src: &'a S, statistics: &'a Statistics, norms: std::rc::Rc<Vec<f64>>) -> Restated<'a, S> {
        assert_eq!(norms.len(), src.clip_slots(), "norms of another source");
        Restated { src, statistics, norms }
    }

    /// Every clip slot's norm ‖d‖₁ under the statistics.
    pub fn norms(&self) -> std::rc::Rc<Vec<f64>> {
        self.norms.clone()
    }
}

impl<S: crate::scoring::PostingSource> crate::scoring::PostingSource for Restated<'_, S> {
    fn num_clips(&self) -> u64 {
        self.statistics.clips
    }
    fn clip_slots(&self) -> usize {
        self.src.clip_slots()
    }
    fn node_clips(&self, node: u32) -> u64 {
        self.statistics.node_clips.get(node as usize).copied().unwrap_or(0)
    }
    fn clip_norm(&self, clip: crate::scoring::ClipId) -> f64 {
        self.norms[clip as usize]
    }
    fn for_each_posting<F: FnMut(crate::scoring::ClipId, u64)>(&self, node: u32, f: F) {
        self.src.for_each_posting(node, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(tree: u64, clips: u64, n: &[u64]) -> Statistics {
        Statistics {
            tree,
            clips,
            node_clips: n.to_vec(),
        }
    }

    #[test]
    fn round_trip_and_sum() {
        let a = stats(7, 10, &[10, 4, 6, 300_000 % 11]);
        let b = stats(7, 1_000_000, &[1_000_000, 3, 999_990, 0]);
        for s in [&a, &b] {
            assert_eq!(&Statistics::decode(&s.encode()).unwrap(), s);
        }
        let c = a.add(&b).unwrap();
        assert_eq!(c, stats(7, 1_000_010, &[1_000_010, 7, 999_996, 300_000 % 11]));
        assert!(a.add(&stats(8, 1, &[1, 0, 0, 0])).is_err());
        assert!(a.add(&stats(7, 1, &[1, 0, 0])).is_err());
    }

    #[test]
    fn unit_counts_are_their_own_kind() {
        let a = stats(7, 25, &[25, 9, 16, 3]);
        let u = a.encode_counts(Counts::Units);
        assert_eq!(Statistics::decode_counts(&u, Counts::Units).unwrap(), a);
        assert_eq!(Statistics::decode_any(&u).unwrap(), (Counts::Units, a.clone()));
        let e = Statistics::decode(&u).unwrap_err();
        assert!(
            e.contains("unit counts (U, U_i), not clip statistics") && e.contains("statistics => 'clips'"),
            "{e}"
        );
        assert!(Statistics::decode_counts(&a.encode(), Counts::Units).is_err());
        assert_ne!(u, a.encode());
    }

    #[test]
    fn every_change_is_refused() {
        let b = stats(7, 10, &[10, 4, 6, 2]).encode();
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x41;
            assert!(Statistics::decode(&c).is_err(), "byte {i}");
        }
        for n in 0..b.len() {
            assert!(Statistics::decode(&b[..n]).is_err(), "cut at {n}");
        }
    }

    /// Restated under an index's own statistics scores bit for bit as the
    /// index; two halves restated under their sum score as the union.
    #[test]
    fn restated_scores_as_the_union() {
        use crate::scoring::{FastScorer, MemIndex, PostingSource};
        let nodes = 12usize;
        let clip = |c: u64| -> Vec<(u32, u64)> {
            (0..nodes as u32)
                .filter(|i| (c * 7 + *i as u64 * 3) % 5 < 2)
                .map(|i| (i, 1 + (c + i as u64) % 4))
                .collect()
        };
        let of = |m: &MemIndex| Statistics {
            tree: 1,
            clips: m.num_clips(),
            node_clips: (0..nodes as u32).map(|i| m.node_clips(i)).collect(),
        };
        let (mut all, mut a, mut b) = (MemIndex::new(nodes), MemIndex::new(nodes), MemIndex::new(nodes));
        for c in 0..40u64 {
            all.insert(clip(c));
            if c % 3 == 0 {
                a.insert(clip(c))
            } else {
                b.insert(clip(c))
            };
        }
        for m in [&mut all, &mut a, &mut b] {
            m.refresh();
        }
        let q = clip(41);
        let scores = |src: &dyn Fn(&mut FastScorer) -> crate::scoring::QueryResult| {
            let r = src(&mut FastScorer::new());
            r.touched.iter().map(|&(d, s)| (d, s.to_bits())).collect::<Vec<_>>()
        };
        let own = of(&all);
        let restated = Restated::new(&all, &own, |d| all.clip_counts(d).unwrap_or(&[]));
        assert_eq!(scores(&|f| f.query(&all, &q)), scores(&|f| f.query(&restated, &q)));
        let sum = of(&a).add(&of(&b)).unwrap();
        assert_eq!(sum, own);
        let union: std::collections::HashMap<u32, u64> = scores(&|f| f.query(&all, &q)).into_iter().collect();
        let ra = Restated::new(&a, &sum, |d| a.clip_counts(d).unwrap_or(&[]));
        let rb = Restated::new(&b, &sum, |d| b.clip_counts(d).unwrap_or(&[]));
        let (sa, sb) = (scores(&|f| f.query(&ra, &q)), scores(&|f| f.query(&rb, &q)));
        assert!(!sa.is_empty() && !sb.is_empty());
        for (d, s) in sa {
            assert_eq!(union[&(d * 3)], s, "clip {d} of a");
        }
        for (d, s) in sb {
            assert_eq!(union[&(d / 2 * 3 + 1 + d % 2)], s, "clip {d} of b");
        }
        // Under the half's own statistics the scores differ.
        let ra_own = of(&a);
        let alone = Restated::new(&a, &ra_own, |d| a.clip_counts(d).unwrap_or(&[]));
        assert_ne!(scores(&|f| f.query(&alone, &q)), scores(&|f| f.query(&ra, &q)));
    }
}
