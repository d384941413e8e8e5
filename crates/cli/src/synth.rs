//! `pgmotion synth`: writes the synthetic demo corpus.
//!
//! ```text
//! pgmotion synth --out demo-corpus                  # 12 actions × 10 clips, seed 1
//! pgmotion synth --out DIR --seed 7 --per-action 20 --actions walk,run,hop
//! pgmotion synth --out DIR --composed --per-action 10   # 3 upper × 3 lower actions
//! ```
//!
//! Writes `DIR/<label>_<NNN>.bvh`, `DIR/labels.csv` (`file,label`) and
//! `DIR/meta.csv` (the parameters each clip was drawn with). See
//! `pgmotion_synth` for what varies between clips.

use std::path::PathBuf;

use pgmotion_synth::{write_corpus, Action, SynthConfig};

/// Arguments of `pgmotion synth`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed: the same seed writes byte-identical clips.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Clips per action.
    #[arg(long, default_value_t = 10)]
    pub per_action: usize,
    /// Comma-separated labels to synthesize (default: all). Labels: walk,
    /// run, hop, squat, wave_right, wave_left, kick_right, kick_left, bow,
    /// jumping_jack, punch, sit.
    #[arg(long, value_delimiter = ',')]
    pub actions: Vec<String>,
    /// Write composed clips instead: each upper-body action (wave_right,
    /// wave_left, punch) over each lower-body one (stand, walk, squat),
    /// --per-action clips per pair, labelled `upper=A;lower=B`.
    #[arg(long)]
    pub composed: bool,
}

/// Runs `pgmotion synth`.
pub fn run(args: Args) -> Result<(), String> {
    if args.composed {
        let clips = pgmotion_synth::write_composed_corpus(&args.out, args.seed, args.per_action)
            .map_err(|e| format!("{}: {e}", args.out.display()))?;
        eprintln!(
            "wrote {} composed clips and labels.csv to {}",
            clips.len(),
            args.out.display()
        );
        return Ok(());
    }
    let actions = if args.actions.is_empty() {
        Action::ALL.to_vec()
    } else {
        args.actions
            .iter()
            .map(|l| {
                Action::from_label(l.trim()).ok_or_else(|| {
                    let all: Vec<&str> = Action::ALL.iter().map(|a| a.label()).collect();
                    format!("unknown action {l:?} (known: {})", all.join(", "))
                })
            })
            .collect::<Result<Vec<_>, _>>()?
    };
    let cfg = SynthConfig {
        seed: args.seed,
        per_action: args.per_action,
        actions,
    };
    let clips = write_corpus(&args.out, &cfg).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let frames: usize = clips.iter().map(|c| c.params.frames).sum();
    eprintln!(
        "wrote {} clips ({} actions, {frames} frames) and labels.csv to {}",
        clips.len(),
        cfg.actions.len(),
        args.out.display()
    );
    Ok(())
}
