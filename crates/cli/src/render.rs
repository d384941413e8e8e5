//! `pgmotion render` (in progress).

/// Arguments of `pgmotion render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Arguments, not yet interpreted.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

/// Runs `pgmotion render`.
pub fn run(_args: Args) -> Result<(), String> {
    Err("pgmotion render is not implemented yet".into())
}
