//! `pgmotion bench ingest`: parse + kinematics + features throughput
//! (in progress; owned by the ingestion work).

/// Runs the ingestion benchmark with the shared `pgmotion bench` arguments.
#[allow(dead_code)]
pub fn run(_args: &crate::bench::Args) -> Result<(), String> {
    Err("pgmotion bench ingest: not yet implemented".into())
}
