//! `pgmotion eval` (in progress).

/// Arguments of `pgmotion eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Arguments, not yet interpreted.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

/// Runs `pgmotion eval`.
pub fn run(_args: Args) -> Result<(), String> {
    Err("pgmotion eval is not implemented yet".into())
}
