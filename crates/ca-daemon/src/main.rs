//! `ca-daemon`: the collision-avoidance controller and its tool subcommands.
//!
//! `ca-daemon CONFIG` runs a session; `distance`, `fk`, `render`, `replay` and `report` are
//! subcommands with stable JSON output for users and tests. Every error is one line on
//! stderr and exit code 2 (`replay --check` mismatches exit 1).

mod cli;
mod distance_cmd;
mod fk_cmd;
mod render_cmd;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    let result = match cli.command {
        Some(cli::Command::Distance(args)) => distance_cmd::run(&args),
        Some(cli::Command::Fk(args)) => fk_cmd::run(&args),
        Some(cli::Command::Render(args)) => render_cmd::run(&args),
        None => Err(anyhow::anyhow!("running a session is not implemented yet")),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("ca-daemon: error: {err:#}");
            ExitCode::from(2)
        }
    }
}
