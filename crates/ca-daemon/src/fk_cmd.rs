//! `ca-daemon fk` (not implemented yet).

use std::process::ExitCode;

use crate::cli;

/// Runs the subcommand.
pub fn run(_args: &cli::FkArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("fk is not implemented yet")
}
