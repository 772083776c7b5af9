//! `ca-daemon sim-node CONFIG`: the simulated Kinect and LWR as a ROS 2 peer of `node`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};

use crate::cli::NodeArgs;

/// Prints nothing more; writes `summary` as pretty JSON to `path` if given.
pub fn write_summary(summary: &serde_json::Value, path: Option<&Path>) -> Result<()> {
    if let Some(p) = path {
        let json = serde_json::to_string_pretty(summary).context("cannot encode the summary")?;
        std::fs::write(p, json + "\n").with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

/// Runs the simulated cell as a ROS 2 peer.
pub fn run(args: &NodeArgs) -> Result<ExitCode> {
    let _ = args;
    bail!("sim-node is not implemented yet")
}
