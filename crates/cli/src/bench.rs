//! `pgmotion bench` (in progress).

/// Arguments of `pgmotion bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Arguments, not yet interpreted.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

/// Runs `pgmotion bench`.
pub fn run(_args: Args) -> Result<(), String> {
    Err("pgmotion bench is not implemented yet".into())
}
