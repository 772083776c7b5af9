//! `ca-daemon distance` (not implemented yet).

use std::process::ExitCode;

use crate::cli;

/// Runs the subcommand.
pub fn run(_args: &cli::DistanceArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("distance is not implemented yet")
}
