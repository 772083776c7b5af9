//! `ca-daemon report FILE.mcap --out DIR` (not implemented yet).

use std::process::ExitCode;

use crate::cli;

/// Runs the subcommand.
pub fn run(_args: &cli::ReportArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("report is not implemented yet")
}
