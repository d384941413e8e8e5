//! The vocabtree index's decoders on arbitrary bytes: a pending clip entry,
//! a posting or directory segment, the tree pages' bytes, and a generation
//! decoder fed the input as directory and posting items. They must return
//! `None`/`Err` on malformed bytes; any panic is a bug.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pgmotion_core::index::{decode_segment, decode_tree, ClipEntry, GenerationDecoder};

fuzz_target!(|data: &[u8]| {
    if let Some(e) = ClipEntry::decode(data) {
        assert!(e.part < e.nparts);
        assert_eq!(ClipEntry::decode(&e.encode()), Some(e));
    }
    if let Some((_, pairs)) = decode_segment(data) {
        assert!(pairs.windows(2).all(|w| w[0].0 < w[1].0));
    }
    // The first bytes, a whole number of nodes, as a tree; the rest as
    // items (split at 0xFF bytes) of its generation.
    let cut = (data.first().copied().unwrap_or(0) as usize * 32).min(data.len() / 32 * 32);
    let (tree, rest) = data.split_at(cut);
    if let Ok((t, stats)) = decode_tree(tree) {
        let clips = rest.len() as u64 % 8;
        if let Ok(mut d) = GenerationDecoder::new(1, tree, t.nodes.len() as u32, clips) {
            let items: Vec<&[u8]> = rest.split(|&b| b == 0xFF).collect();
            let half = items.len() / 2;
            for (k, it) in items[..half].iter().enumerate() {
                let _ = d.directory_item(1, k as u16, it);
            }
            if d.end_directory().is_ok() {
                for (k, it) in items[half..].iter().enumerate() {
                    let blk = stats.get(k).map_or(2, |s| s.posting_block);
                    let _ = d.posting_item(blk, k as u16, it);
                }
                let _ = d.finish(vec![1, 2]);
            }
        }
    }
});
