//! `ca-daemon render` (not implemented yet).

use std::process::ExitCode;

use crate::cli;

/// Runs the subcommand.
pub fn run(_args: &cli::RenderArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("render is not implemented yet")
}
