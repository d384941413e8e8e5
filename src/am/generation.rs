//! Reading and writing a generation: its tree, directory, posting, clip
//! table and forward chains. What the pages hold is worked out and checked
//! by the core's
//! `index::generation`; this module follows and writes the chains.

use pgmotion_core::index::clips::verify_clip_table;
use pgmotion_core::index::{
    plan_generation, records_per_page, ClipRecord, Generation, GenerationClip, GenerationDecoder, CLIP_RECORD_BYTES,
    DIRECTORY_TAG, NODE_BYTES,
};
use pgmotion_core::vocabtree::VocabTree;
use pgrx::pg_sys;

use super::meta::{update_meta, MetaData};
use super::page::{nblocks, page_capacity, ChainWriter, Locked, PageKind, PageRef, Share, INVALID_BLOCK, META_BLOCK};

/// Follows a chain of generation pages, calling `f` on each; an error when
/// a page is not of the kind and generation the metapage names.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
unsafe fn read_chain(
    index: pg_sys::Relation,
    meta: &MetaData,
    head: pg_sys::BlockNumber,
    kind: PageKind,
    blocks: &mut Vec<pg_sys::BlockNumber>,
    mut f: impl FnMut(pg_sys::BlockNumber, PageRef) -> Result<(), String>,
) -> Result<(), String> {
    let nblocks = nblocks(index);
    let name = kind.name();
    let mut blk = head;
    let mut seen = 0u32;
    while blk != INVALID_BLOCK {
        // No page is locked here: a cancel or statement_timeout stops a
        // long first read.
        pg_sys::check_for_interrupts!();
        if blk == META_BLOCK || blk >= nblocks || seen >= nblocks {
            return Err(format!(
                "the {name} pages of generation {} lead to block {blk}",
                meta.generation
            ));
        }
        let b = Locked::<Share>::read(index, blk);
        let page = b.page();
        if !page.is_of(kind, meta.generation) {
            return Err(format!(
                "block {blk} is not a {name} page of generation {}",
                meta.generation
            ));
        }
        f(blk, page)?;
        blocks.push(blk);
        blk = page.next();
        seen += 1;
    }
    Ok(())
}

/// Reads the generation the metapage names, checking it: its pages, the
/// tree, the directory, the posting lists (each TID in the directory, each
/// list ascending) and N_i. An error means a damaged index, or (on a
/// standby) a generation freed while it was read.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn read_generation(index: pg_sys::Relation, meta: &MetaData) -> Result<Generation, String> {
    let mut blocks = Vec::new();
    let mut bytes = Vec::with_capacity(meta.tree_nodes as usize * NODE_BYTES);
    read_chain(index, meta, meta.tree_head, PageKind::Tree, &mut blocks, |_, page| {
        bytes.extend_from_slice(page.contents());
        Ok(())
    })?;
    let mut d = GenerationDecoder::new(meta.generation, &bytes, meta.tree_nodes, meta.generation_clips)?;
    drop(bytes);
    read_chain(
        index,
        meta,
        meta.directory_head,
        PageKind::Directory,
        &mut blocks,
        |blk, page| {
            page.items()
                .try_for_each(|(off, item)| d.directory_item(blk, off, item))
        },
    )?;
    d.end_directory()?;
    read_chain(
        index,
        meta,
        meta.posting_head,
        PageKind::Posting,
        &mut blocks,
        |blk, page| page.items().try_for_each(|(off, item)| d.posting_item(blk, off, item)),
    )?;
    let mut table = Vec::new();
    let mut chain = Vec::new();
    read_chain(index, meta, meta.clips_head, PageKind::Clips, &mut chain, |_, page| {
        table.push(page.contents().to_vec());
        Ok(())
    })?;
    blocks.extend(chain);
    let mut forward = Vec::new();
    let mut chain = Vec::new();
    read_chain(
        index,
        meta,
        meta.forward_head,
        PageKind::Forward,
        &mut chain,
        |blk, page| {
            forward.push((blk, page.contents().to_vec()));
            Ok(())
        },
    )?;
    blocks.extend(chain);
    let g = d.finish(blocks)?;
    let table: Vec<&[u8]> = table.iter().map(|t| t.as_slice()).collect();
    let forward: Vec<(u32, &[u8])> = forward.iter().map(|(b, f)| (*b, f.as_slice())).collect();
    verify_clip_table(&g, &table, &forward)?;
    Ok(g)
}

/// Where a written generation is.
pub struct GenerationHeads {
    pub generation: u32,
    pub tree_head: u32,
    pub posting_head: u32,
    pub directory_head: u32,
    pub clips_head: u32,
    pub forward_head: u32,
    pub clips: u64,
    pub blocks: Vec<pg_sys::BlockNumber>,
}

impl GenerationHeads {
    /// Points the metapage at this generation; `new_tree` when its tree is
    /// not the one the metapage named before.
    pub fn apply(&self, m: &mut MetaData, tree: &VocabTree, new_tree: bool) {
        m.generation = self.generation;
        m.last_generation = m.last_generation.max(self.generation);
        m.tree_head = self.tree_head;
        m.tree_nodes = tree.nodes.len() as u32;
        m.posting_head = self.posting_head;
        m.directory_head = self.directory_head;
        m.clips_head = self.clips_head;
        m.forward_head = self.forward_head;
        m.generation_clips = self.clips;
        if new_tree {
            m.tree_version += 1;
            m.tree_frames = tree.nodes[0].build_frames;
        }
    }
}

/// Writes a generation to free or new pages (the blocks of `free` first,
/// lowest first): the directory (`clips` must be ascending by TID), every
/// leaf's posting list, and the tree with N_i and the leaves' first posting
/// blocks. The metapage is not touched.
///
/// # Safety
/// `index` must be an open vocabtree index relation; the caller holds no
/// page lock of it.
pub unsafe fn write_generation(
    index: pg_sys::Relation,
    tree: &VocabTree,
    generation: u32,
    clips: &[GenerationClip],
    free: Vec<pg_sys::BlockNumber>,
) -> GenerationHeads {
    let plan = plan_generation(tree, clips);
    let mut stats = plan.stats;
    let mut blocks = Vec::new();
    // Directory.
    let mut w = ChainWriter::new(index, PageKind::Directory, generation).with_free(free);
    w.add_segments(DIRECTORY_TAG, &plan.directory);
    let (directory_head, b, free) = w.finish();
    blocks.extend(b);
    // Posting lists, per leaf.
    let mut w = ChainWriter::new(index, PageKind::Posting, generation).with_free(free);
    for (leaf, list) in plan.lists.iter().enumerate() {
        if !list.is_empty() {
            stats[leaf].posting_block = w.add_segments(leaf as u32, list);
        }
    }
    let (posting_head, b, free) = w.finish();
    blocks.extend(b);
    // Forward records: the stream cut into whole pages.
    let cap = page_capacity();
    let mut w = ChainWriter::new(index, PageKind::Forward, generation).with_free(free);
    for chunk in plan.forward.chunks(cap) {
        w.add_contents(chunk);
    }
    let (forward_head, forward_blocks, free) = w.finish();
    // The clip table: fixed records, whole records to a page.
    let per_page = records_per_page(cap);
    let mut w = ChainWriter::new(index, PageKind::Clips, generation).with_free(free);
    for (n, chunk) in clips.chunks(per_page).enumerate() {
        let mut bytes = Vec::with_capacity(chunk.len() * CLIP_RECORD_BYTES);
        for (j, c) in chunk.iter().enumerate() {
            let start = plan.forward_starts[n * per_page + j];
            ClipRecord {
                tid: c.tid,
                key: c.key,
                forward_block: forward_blocks[start / cap],
                forward_offset: (start % cap) as u16,
            }
            .encode(&mut bytes);
        }
        w.add_contents(&bytes);
    }
    let (clips_head, b, free) = w.finish();
    blocks.extend(forward_blocks);
    blocks.extend(b);
    // Tree.
    let bytes = pgmotion_core::index::encode_tree(tree, &stats);
    let cap = page_capacity() / NODE_BYTES * NODE_BYTES;
    let mut w = ChainWriter::new(index, PageKind::Tree, generation).with_free(free);
    for chunk in bytes.chunks(cap) {
        w.add_contents(chunk);
    }
    let (tree_head, b, _) = w.finish();
    blocks.extend(b);
    GenerationHeads {
        generation,
        tree_head,
        posting_head,
        directory_head,
        clips_head,
        forward_head,
        clips: clips.len() as u64,
        blocks,
    }
}

/// Reserves the next generation number (logged, so that pages of a merge
/// a crash interrupts never share a number with a later generation's).
///
/// # Safety
/// As [`update_meta`].
pub unsafe fn start_generation(index: pg_sys::Relation) -> u32 {
    update_meta(index, |m| {
        m.last_generation = m.last_generation.max(m.generation) + 1;
        m.last_generation
    })
}

/// Switches the metapage to a written generation.
///
/// # Safety
/// As [`update_meta`].
pub unsafe fn switch_to(index: pg_sys::Relation, heads: &GenerationHeads, tree: &VocabTree, new_tree: bool) {
    update_meta(index, |m| heads.apply(m, tree, new_tree));
}

/// Whether a page is one of the given generation's.
pub fn is_generation_page(page: PageRef, generation: u32) -> bool {
    page.kind().is_some_and(PageKind::in_generation) && page.generation() == generation
}
