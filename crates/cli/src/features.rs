//! `pgmotion features` (in progress).

/// Arguments of `pgmotion features`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Arguments, not yet interpreted.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

/// Runs `pgmotion features`.
pub fn run(_args: Args) -> Result<(), String> {
    Err("pgmotion features is not implemented yet".into())
}
