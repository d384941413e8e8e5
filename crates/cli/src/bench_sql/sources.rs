//! Sources: the labelled clips of `--data` (or the synthetic corpus), parsed and their poses computed.

use super::*;
use pgmotion_core::dataset::{Dataset, SHARED_DATASETS};

pub(super) fn load_sources(data: &Path, smoke: bool, threads: usize) -> Result<(Vec<Source>, String), String> {
    let sets: &[&str] = if smoke { &SHARED_DATASETS[..1] } else { &SHARED_DATASETS };
    let mut items: Vec<(String, PathBuf, Option<PathBuf>, Option<String>)> = Vec::new();
    let mut used = Vec::new();
    for ds in sets {
        let Some(d) = Dataset::open(&data.join(ds)) else {
            continue;
        };
        let Ok(rows) = d.labels() else {
            continue;
        };
        for r in &rows {
            let label = r.label.clone().filter(|s| !s.is_empty());
            items.push((format!("{ds}/{}", r.file), d.clip_path(r), d.skeleton_path(r), label));
        }
        used.push(format!("{ds} ({} clips)", rows.len()));
    }
    if items.is_empty() {
        let cfg = SynthConfig {
            seed: 1,
            per_action: 10,
            actions: Action::ALL.to_vec(),
        };
        let mut fx = FeatureExtractor::new();
        let mut out = Vec::new();
        for s in corpus(&cfg) {
            let clip = load_bvh(s.bvh.as_bytes(), &LoadOptions::default()).map_err(|e| e.to_string())?;
            let poses = fx.poses(&clip.motion);
            out.push(Source {
                dataset: "synthetic".into(),
                key: s.file_name.clone(),
                label: Some(s.label().to_string()),
                motion: clip.motion,
                poses,
            });
        }
        let d = format!(
            "the synthetic corpus (`pgmotion synth --seed 1`, {} clips; no {} on this machine)",
            out.len(),
            data.display()
        );
        return Ok((out, d));
    }
    let next = AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                let mut fx = FeatureExtractor::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some((key, path, skel, label)) = items.get(i) else {
                        break;
                    };
                    let opts = LoadOptions {
                        file_name: path.file_name().map(|f| f.to_string_lossy().into_owned()),
                        ..Default::default()
                    };
                    match load_path(path, skel.as_deref(), &opts) {
                        Ok(clip) => {
                            let poses = fx.poses(&clip.motion);
                            let ds = key.split('/').next().unwrap_or("").to_string();
                            results.lock().unwrap().push((
                                i,
                                Source {
                                    dataset: ds,
                                    key: key.clone(),
                                    label: label.clone(),
                                    motion: clip.motion,
                                    poses,
                                },
                            ));
                        }
                        Err(e) => eprintln!("skipping {}: {e}", path.display()),
                    }
                }
            });
        }
    });
    let mut v = results.into_inner().unwrap();
    v.sort_by_key(|x| x.0);
    Ok((
        v.into_iter().map(|x| x.1).collect(),
        format!("{} in {}", used.join(", "), data.display()),
    ))
}
