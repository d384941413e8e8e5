//! `pgmotion`: the command-line tool.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("--version") | Some("-V") => println!("pgmotion {}", env!("CARGO_PKG_VERSION")),
        _ => {
            eprintln!("usage: pgmotion <features|load|eval|render|bench> ...");
            std::process::exit(2);
        }
    }
}
