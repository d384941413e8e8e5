//! The scaled corpus: originals then augmentations, COPYed into clip tables.

use super::*;

pub(super) struct GenClip {
    pub(super) src: usize,
    pub(super) poses: Vec<Pose>,
}

/// Clips 0.. until their frames reach `target`: originals, then augmentations.
pub(super) fn generate(sources: &[Source], target: u64, threads: usize) -> Vec<GenClip> {
    let n = sources.len();
    let mut out: Vec<GenClip> = Vec::new();
    let mut frames = 0u64;
    let chunk = 512usize;
    while frames < target {
        let base = out.len();
        let next = AtomicUsize::new(0);
        let res = std::sync::Mutex::new(Vec::with_capacity(chunk));
        std::thread::scope(|s| {
            for _ in 0..threads {
                s.spawn(|| {
                    let mut fx = FeatureExtractor::new();
                    loop {
                        let j = next.fetch_add(1, Ordering::Relaxed);
                        if j >= chunk {
                            break;
                        }
                        let k = base + j;
                        let src = k % n;
                        let poses = if k < n {
                            sources[src].poses.clone()
                        } else {
                            fx.poses(&apply(&sources[src].motion, &Augment::random(k as u64)))
                        };
                        res.lock().unwrap().push((k, GenClip { src, poses }));
                    }
                });
            }
        });
        let mut v = res.into_inner().unwrap();
        v.sort_by_key(|x| x.0);
        for (_, g) in v {
            if frames >= target {
                break;
            }
            frames += g.poses.len() as u64;
            out.push(g);
        }
        if out.len().is_multiple_of(chunk * 20) {
            log(&format!("generated {} clips, {frames} frames", out.len()));
        }
    }
    out
}

/// COPYs clips `range` into `table` (id = k + 1), in transactions of about
/// 50,000 frames; returns (seconds in COPY, frames).
pub(super) fn copy_clips(
    c: &mut postgres::Client,
    table: &str,
    sources: &[Source],
    clips: &[GenClip],
    range: std::ops::Range<usize>,
) -> Result<(f64, u64), String> {
    let mut secs = 0.0;
    let mut frames = 0u64;
    let mut k = range.start;
    while k < range.end {
        let mut buf = String::new();
        let mut f = 0u64;
        while k < range.end && f < 50_000 {
            let g = &clips[k];
            let label = sources[g.src].label.as_deref().unwrap_or("\\N");
            let _ = writeln!(
                buf,
                "{}\t{}\t{}\t{}\t{}",
                k + 1,
                g.src,
                label.replace(['\t', '\n', '\\'], " "),
                g.poses.len(),
                pose_text(&g.poses)
            );
            f += g.poses.len() as u64;
            k += 1;
        }
        let t = Instant::now();
        let mut tx = c.transaction().map_err(|e| db_err("BEGIN", e))?;
        {
            let mut w = tx
                .copy_in(&format!("COPY {table} (id, src, label, frame_count, poses) FROM STDIN"))
                .map_err(|e| db_err("COPY", e))?;
            w.write_all(buf.as_bytes()).map_err(|e| format!("COPY: {e}"))?;
            w.finish().map_err(|e| db_err("COPY", e))?;
        }
        tx.commit().map_err(|e| db_err("COMMIT", e))?;
        secs += t.elapsed().as_secs_f64();
        frames += f;
    }
    Ok((secs, frames))
}

pub(super) fn create_clip_table(c: &mut postgres::Client, table: &str) -> Result<(), String> {
    exec(c, &format!("DROP TABLE IF EXISTS {table} CASCADE; CREATE TABLE {table} (id bigint PRIMARY KEY, src int, label text, frame_count int, poses pose[])"))?;
    Ok(())
}
