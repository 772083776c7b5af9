//! `ca-daemon report FILE.mcap --out DIR`: the report of `ca-report`, reading the session's
//! config as this daemon writes it.

use std::process::ExitCode;

use anyhow::Result;

use crate::cli;
use crate::config::{self, Config};

/// Runs the subcommand.
pub fn run(args: &cli::ReportArgs) -> Result<ExitCode> {
    let parse = |text: &str| -> Result<ca_report::SessionConfig> {
        Ok(report_config(&config::parse_str(
            text,
            "recorded ca_config",
        )?))
    };
    let reader = ca_report::ConfigReader {
        parse: &parse,
        defaults: report_config(&Config::default()),
    };
    ca_report::run(&args.file, &args.out, &reader)?;
    Ok(ExitCode::SUCCESS)
}

/// What the report needs of a config.
fn report_config(c: &Config) -> ca_report::SessionConfig {
    ca_report::SessionConfig {
        intrinsics: c.camera.intrinsics(),
        world_from_camera: c.camera.world_from_camera().map_err(|e| e.to_string()),
        urdf: c.robot.urdf.clone(),
        control_points: c.perception.control_points.clone(),
        support_plane_z_m: c
            .perception
            .support_filter
            .then_some(c.perception.support_plane_z_m),
    }
}
