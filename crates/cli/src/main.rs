//! `pgmotion`: the command-line tool. Each subcommand lives in its own
//! module with its `Args` and `run`.

mod bench;
mod bench_ingest;
mod bench_sql;
mod eval;
mod eval_locate;
mod eval_scoring;
mod features;
mod index;
mod load;
mod pg;
mod render;
mod search;
mod serve;
mod synth;
mod takes;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "pgmotion", version, about = "Search motion-capture clips by example")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Args structs are parsed once per run: their sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
enum Command {
    /// Print one pose per frame of each motion file.
    Features(features::Args),
    /// Load a folder or labels CSV of clips into a PostgreSQL table.
    Load(load::Args),
    /// Evaluate retrieval quality in memory on a labels CSV.
    Eval(eval::Args),
    /// Draw clips as stick-figure key frames.
    Render(render::Args),
    /// Run benchmarks.
    Bench(bench::Args),
    /// Run the SQL benchmark suite (bench/run.sh).
    BenchSql(bench_sql::Args),
    /// Write the synthetic demo corpus (labelled BVH clips).
    Synth(synth::Args),
    /// Serve the web page: search by example and watch the results move.
    Serve(serve::Args),
    /// Find the clips most similar to a file or a clip key (motion_similar).
    Search(search::Args),
    /// CREATE INDEX ... USING vocabtree, with a progress counter.
    Index(index::Args),
    /// Assemble labelled clips into long takes with their ground truth.
    Takes(takes::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Features(a) => features::run(a),
        Command::Load(a) => load::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Render(a) => render::run(a),
        Command::Bench(a) => bench::run(a),
        Command::BenchSql(a) => bench_sql::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Serve(a) => serve::run(a),
        Command::Search(a) => search::run(a),
        Command::Index(a) => index::run(a),
        Command::Takes(a) => takes::run(a),
    };
    if let Err(e) = result {
        eprintln!("pgmotion: {}", pg::printable(&e));
        std::process::exit(1);
    }
}
