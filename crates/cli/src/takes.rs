//! `pgmotion takes`: long takes assembled from labelled clips, with the
//! ground-truth interval of every clip in them.
//!
//! ```text
//! pgmotion takes --labels ../shared/data/hdm05-train/labels.csv --out /tmp/takes
//!                [--poses-csv …] [--min-clips 8] [--max-clips 15] [--seed 0] [--blend 0] [--frame-step 1]
//! ```
//!
//! * The clips of the labels CSV (poses computed from their files, or read
//!   from `--poses-csv`) are shuffled by a seeded shuffle and dealt, in that
//!   order, into takes of between `--min-clips` and `--max-clips` clips
//!   (sizes drawn from the same seed; a remainder too small for a take is
//!   spread over the last takes), so a take mixes labels and actors.
//! * A take is its clips' poses one after the other. With `--blend N`, N
//!   transition frames go between two clips: each of the 39 features
//!   switches from the last pose of one clip to the first pose of the next
//!   at its own frame of the transition (drawn from the seed). Transition
//!   frames belong to no interval.
//! * The takes are pose sequences: the clips' poses are computed on each
//!   clip alone (their actors and skeletons differ, so their files cannot
//!   be joined into one BVH or AMC).
//! * Output: `takes-poses.csv` (`file,frame,pose`: the take's name, the
//!   frame from 1, the packed pose, the form of `poses-reference.csv`) and
//!   `takes-truth.csv` (`take,label,source,start_frame,end_frame`, frames
//!   1-based inclusive as `pose[]` subscripts).

use pgmotion_core::eval::EvalClip;
use pgmotion_core::segment::downsample;
use pgmotion_core::Pose;
use std::io::Write as _;
use std::path::PathBuf;

/// Arguments of `pgmotion takes`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Labels CSV: `file,label[,skeleton]` with a header row.
    #[arg(long)]
    pub labels: PathBuf,
    /// Take each clip's poses from this CSV instead of the motion files.
    #[arg(long)]
    pub poses_csv: Option<PathBuf>,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub spec: TakeSpec,
    /// Keep every N-th frame of each clip before assembling.
    #[arg(long, default_value_t = 1)]
    pub frame_step: usize,
}

/// How takes are assembled.
#[derive(clap::Args, Debug, Clone, PartialEq, serde::Serialize)]
pub struct TakeSpec {
    /// Fewest clips in a take.
    #[arg(long, default_value_t = 8)]
    pub min_clips: usize,
    /// Most clips in a take.
    #[arg(long, default_value_t = 15)]
    pub max_clips: usize,
    /// Seed of the shuffle, the take sizes and the blends.
    #[arg(long, default_value_t = 0)]
    pub take_seed: u64,
    /// Transition frames between two clips (0: none).
    #[arg(long, default_value_t = 0)]
    pub blend: usize,
}

/// One clip inside a take.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Part {
    pub label: String,
    /// The source clip's key (its file in the labels CSV).
    pub source: String,
    /// Index of the source clip in the clip list.
    pub clip: usize,
    /// First frame, 1-based.
    pub start: u32,
    /// Last frame, 1-based inclusive.
    pub end: u32,
}

/// A take: poses and its clips' intervals.
#[derive(Clone, Debug, PartialEq)]
pub struct Take {
    pub name: String,
    pub poses: Vec<Pose>,
    pub parts: Vec<Part>,
}

/// Deals `clips` into takes (see the module documentation).
pub fn assemble(clips: &[EvalClip], spec: &TakeSpec) -> Result<Vec<Take>, String> {
    if spec.min_clips == 0 || spec.min_clips > spec.max_clips {
        return Err(format!(
            "takes need 1 ≤ --min-clips ≤ --max-clips (got {} and {})",
            spec.min_clips, spec.max_clips
        ));
    }
    let n = clips.len();
    if n == 0 {
        return Err("no clips to assemble".into());
    }
    let mut state = spec.take_seed ^ 0x7a6b_5c4d_3e2f_1a0b;
    let mut next = || {
        state = splitmix64(state);
        state
    };
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (next() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    // Take sizes.
    let span = (spec.max_clips - spec.min_clips + 1) as u64;
    let mut sizes: Vec<usize> = Vec::new();
    let mut left = n;
    while left > 0 {
        let s = spec.min_clips + (next() % span) as usize;
        if left < spec.min_clips && !sizes.is_empty() {
            // Spread the remainder over the last takes, up to max_clips each.
            let mut i = sizes.len();
            while left > 0 {
                i = if i == 0 { sizes.len() - 1 } else { i - 1 };
                // Past max_clips only when every take is full.
                if sizes[i] >= spec.max_clips && sizes.iter().any(|&x| x < spec.max_clips) {
                    continue;
                }
                sizes[i] += 1;
                left -= 1;
            }
            break;
        }
        let s = s.min(left);
        sizes.push(s);
        left -= s;
    }
    let mut takes = Vec::with_capacity(sizes.len());
    let mut at = 0usize;
    for (t, &size) in sizes.iter().enumerate() {
        let mut poses: Vec<Pose> = Vec::new();
        let mut parts = Vec::with_capacity(size);
        for &c in &order[at..at + size] {
            let clip = &clips[c];
            if clip.poses.is_empty() {
                continue;
            }
            if spec.blend > 0 {
                if let Some(&last) = poses.last() {
                    let first = clip.poses[0];
                    let switch: Vec<usize> = (0..39).map(|_| (next() % spec.blend as u64) as usize).collect();
                    for f in 0..spec.blend {
                        let mut bits = 0u64;
                        for (b, &sw) in switch.iter().enumerate() {
                            let src = if f < sw { last } else { first };
                            bits |= src.bits() & (1 << b);
                        }
                        poses.push(Pose::from_bits_truncate(bits));
                    }
                }
            }
            let start = poses.len() as u32 + 1;
            poses.extend_from_slice(&clip.poses);
            parts.push(Part {
                label: clip.label.clone(),
                source: clip.key.clone(),
                clip: c,
                start,
                end: poses.len() as u32,
            });
        }
        at += size;
        takes.push(Take {
            name: format!("take-{:03}", t + 1),
            poses,
            parts,
        });
    }
    Ok(takes)
}

/// The clips of a labels CSV, every `frame_step`-th frame kept.
pub fn load(
    labels: &std::path::Path,
    poses_csv: Option<&std::path::Path>,
    frame_step: usize,
) -> Result<Vec<EvalClip>, String> {
    let mut clips = crate::eval::load_clips(labels, poses_csv)?;
    for c in clips.iter_mut() {
        c.poses = downsample(&c.poses, frame_step.max(1));
    }
    Ok(clips)
}

/// Runs `pgmotion takes`.
pub fn run(args: Args) -> Result<(), String> {
    let clips = load(&args.labels, args.poses_csv.as_deref(), args.frame_step)?;
    let takes = assemble(&clips, &args.spec)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let open = |name: &str| {
        let p = args.out.join(name);
        std::fs::File::create(&p)
            .map(std::io::BufWriter::new)
            .map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    let mut poses = open("takes-poses.csv")?;
    let mut truth = open("takes-truth.csv")?;
    let io = |e: std::io::Error| e.to_string();
    writeln!(poses, "file,frame,pose").map_err(io)?;
    writeln!(truth, "take,label,source,start_frame,end_frame").map_err(io)?;
    let mut frames = 0usize;
    for t in &takes {
        for (i, p) in t.poses.iter().enumerate() {
            writeln!(poses, "{},{},{}", t.name, i + 1, p.bits()).map_err(io)?;
        }
        frames += t.poses.len();
        for p in &t.parts {
            writeln!(
                truth,
                "{},{},{},{},{}",
                t.name,
                csv_field(&p.label),
                csv_field(&p.source),
                p.start,
                p.end
            )
            .map_err(io)?;
        }
    }
    poses.flush().map_err(io)?;
    truth.flush().map_err(io)?;
    eprintln!(
        "wrote {} takes ({} clips, {frames} frames) to {}",
        takes.len(),
        clips.len(),
        args.out.display()
    );
    Ok(())
}

/// SplitMix64 (the shuffle's generator).
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clips(n: usize) -> Vec<EvalClip> {
        (0..n)
            .map(|i| EvalClip {
                key: format!("c{i}"),
                label: format!("l{}", i % 4),
                poses: (0..(10 + i as u64))
                    .map(|f| Pose::from_bits_truncate(i as u64 * 1000 + f))
                    .collect(),
            })
            .collect()
    }

    #[test]
    fn every_clip_once_at_its_frames() {
        let cs = clips(47);
        for blend in [0usize, 5] {
            let spec = TakeSpec {
                min_clips: 8,
                max_clips: 15,
                take_seed: 3,
                blend,
            };
            let takes = assemble(&cs, &spec).unwrap();
            let mut seen: Vec<usize> = takes.iter().flat_map(|t| t.parts.iter().map(|p| p.clip)).collect();
            seen.sort_unstable();
            assert_eq!(seen, (0..47).collect::<Vec<_>>());
            for t in &takes {
                assert!(t.parts.len() >= 8 && t.parts.len() <= 15, "{}", t.parts.len());
                for p in &t.parts {
                    assert_eq!(
                        &t.poses[p.start as usize - 1..p.end as usize],
                        cs[p.clip].poses.as_slice()
                    );
                }
                for w in t.parts.windows(2) {
                    assert_eq!(w[1].start, w[0].end + 1 + blend as u32);
                }
            }
            // Same seed, same takes; another seed, another order.
            assert_eq!(assemble(&cs, &spec).unwrap(), takes);
            let other = assemble(
                &cs,
                &TakeSpec {
                    take_seed: 4,
                    ..spec.clone()
                },
            )
            .unwrap();
            assert_ne!(other[0].parts, takes[0].parts);
        }
        assert!(assemble(
            &cs,
            &TakeSpec {
                min_clips: 9,
                max_clips: 8,
                take_seed: 0,
                blend: 0
            }
        )
        .is_err());
    }
}
