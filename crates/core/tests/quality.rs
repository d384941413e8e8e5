//! Retrieval quality on the real data of `../shared/data`, when present
//! (each test prints a note and passes when its data is missing). Run in
//! release: `cargo test --release -p pgmotion-core --test quality` (about
//! ten seconds; much longer in a debug build).
//!
//! Protocol: every clip builds the tree and populates the index; every clip
//! of a label with at least 5 clips queries it, leave-one-out; averages are
//! over labels. Targets (issue 4): hdm05-train rank-weighted ≥ 0.90 and
//! mAP ≥ 0.88, bandai-namco-1 rank-weighted ≥ 0.37 — an independent
//! implementation of the same method measured 0.92/0.91 and 0.39/0.37.
//! The tree must also beat the flat vocabulary (which that implementation
//! measured at 0.69/0.61 and 0.30/0.26).
//!
//! Two sources of poses: the shared `poses-reference.csv` (an independent
//! implementation of `docs/features-spec.md`: this isolates the retrieval engine),
//! and the project's own parsers and features on the motion files.

use pgmotion_core::dataset::Dataset;
use pgmotion_core::eval::{evaluate, EvalClip, EvalConfig, EvalReport, Method};
use pgmotion_core::scoring::{node_counts, reference_scores, FastScorer, MemIndex};
use pgmotion_core::segment::units;
use pgmotion_core::vocabtree::{Sampling, TreeParams, VocabTree};
use pgmotion_core::Pose;
use std::path::{Path, PathBuf};

fn data_dir(ds: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(ds)
}

/// The data folder, or `None` (with a note) without it.
fn dataset(ds: &str) -> Option<Dataset> {
    let d = Dataset::open(&data_dir(ds));
    if d.is_none() {
        println!("note: {} not found; skipping", data_dir(ds).display());
    }
    d
}

/// The clips with the reference poses, or `None` (with a note) without data.
fn reference_clips(ds: &str) -> Option<Vec<EvalClip>> {
    let d = dataset(ds)?;
    let Some(by_file) = d.reference_poses() else {
        println!("note: {} has no poses-reference.csv; skipping", d.dir.display());
        return None;
    };
    let mut by_file = by_file.expect("poses-reference.csv");
    Some(
        d.labels()
            .expect("labels.csv")
            .into_iter()
            .map(|r| EvalClip {
                poses: by_file
                    .remove(&r.file)
                    .unwrap_or_else(|| panic!("{}: no reference poses", r.file)),
                label: r.label_or_empty().to_string(),
                key: r.file,
            })
            .collect(),
    )
}

/// The clips with the project's own poses (parsed and computed here).
fn own_clips(ds: &str) -> Option<Vec<EvalClip>> {
    let d = dataset(ds)?;
    Some(
        d.labels()
            .expect("labels.csv")
            .into_iter()
            .map(|r| {
                let clip = d.load_clip(&r).unwrap_or_else(|e| panic!("{}: {e}", r.file));
                EvalClip {
                    label: r.label_or_empty().to_string(),
                    key: r.file,
                    poses: pgmotion_core::features::extract_poses(&clip.motion),
                }
            })
            .collect(),
    )
}

fn run(clips: &[EvalClip], method: Method) -> EvalReport {
    evaluate(
        clips,
        &EvalConfig {
            method,
            ..EvalConfig::default()
        },
    )
}

fn check(ds: &str, clips: &[EvalClip], min_rank: f64, min_map: f64, source: &str) {
    let tree = run(clips, Method::Tree);
    let flat = run(clips, Method::Flat);
    let (t, f) = (&tree.average, &flat.average);
    println!(
        "{ds} ({source}): tree rank {:.4} mAP {:.4} P@10 {:.4}; flat rank {:.4} mAP {:.4}; {} queries; tree stats {:?}",
        t.rank_score, t.map, t.p_at_10, f.rank_score, f.map, t.queries, tree.tree_stats
    );
    assert_eq!(tree.skipped_queries, 0);
    assert!(
        t.rank_score >= min_rank,
        "{ds} ({source}): rank-weighted {:.4} < {min_rank}",
        t.rank_score
    );
    assert!(t.map >= min_map, "{ds} ({source}): mAP {:.4} < {min_map}", t.map);
    assert!(
        t.rank_score > f.rank_score + 0.05,
        "{ds} ({source}): tree {:.4} does not beat flat {:.4}",
        t.rank_score,
        f.rank_score
    );
    assert!(
        t.map > f.map + 0.05,
        "{ds} ({source}): tree mAP {:.4} does not beat flat {:.4}",
        t.map,
        f.map
    );
    let stats = tree.tree_stats.as_ref().unwrap();
    assert_eq!(stats.off_target_nodes, 0, "{ds}: nodes whose AP missed 5..20 clusters");
}

#[test]
fn hdm05_reference_poses() {
    let Some(clips) = reference_clips("hdm05-train") else {
        return;
    };
    assert_eq!(clips.len(), 189);
    check("hdm05-train", &clips, 0.90, 0.88, "reference poses");
}

#[test]
fn bandai_reference_poses() {
    let Some(clips) = reference_clips("bandai-namco-1") else {
        return;
    };
    assert_eq!(clips.len(), 174);
    check("bandai-namco-1", &clips, 0.37, 0.0, "reference poses");
}

#[test]
fn hdm05_own_features() {
    let Some(clips) = own_clips("hdm05-train") else { return };
    check("hdm05-train", &clips, 0.90, 0.88, "own features");
}

#[test]
fn bandai_own_features() {
    let Some(clips) = own_clips("bandai-namco-1") else {
        return;
    };
    check("bandai-namco-1", &clips, 0.37, 0.0, "own features");
}

/// On a real tree and real clips, the fast scorer returns the exhaustive
/// reference's scores for a few queries (the property test covers random
/// trees; this covers a tree of the real shape, 1,000+ nodes, depth 5).
#[test]
fn fast_scorer_equals_reference_on_real_data() {
    let Some(clips) = reference_clips("hdm05-train") else {
        return;
    };
    let seqs: Vec<&[Pose]> = clips.iter().map(|c| c.poses.as_slice()).collect();
    let tree = VocabTree::build_from_clips(seqs.iter().copied(), &Sampling::default(), &TreeParams::default());
    for segmented in [false, true] {
        let db: Vec<Option<Vec<(Pose, u32)>>> = clips.iter().map(|c| Some(units(&c.poses, segmented))).collect();
        let mut idx = MemIndex::new(tree.len());
        for u in db.iter().flatten() {
            idx.insert_units(&tree, u);
        }
        idx.refresh();
        let live = idx.live_clips();
        let mut fs = FastScorer::new();
        for q in [0usize, 37, 101, 188] {
            let qu = db[q].as_ref().unwrap();
            let refs = reference_scores(&tree, &db, qu);
            let fast = fs.rank(&idx, &node_counts(&tree, qu), &live);
            for &(c, s) in &fast {
                assert!(
                    (s - refs[c as usize]).abs() < 1e-9,
                    "query {q} clip {c}: {s} vs {}",
                    refs[c as usize]
                );
            }
            let own = fast.iter().find(|x| x.0 == q as u32).unwrap().1;
            assert!(
                own.abs() < 1e-12 && fast[0].1.abs() < 1e-12,
                "query {q}: own score {own}, best {:?}",
                fast[0]
            );
        }
    }
}
