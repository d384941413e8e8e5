//! `pgmotion load` (in progress).

/// Arguments of `pgmotion load`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Arguments, not yet interpreted.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

/// Runs `pgmotion load`.
pub fn run(_args: Args) -> Result<(), String> {
    Err("pgmotion load is not implemented yet".into())
}
