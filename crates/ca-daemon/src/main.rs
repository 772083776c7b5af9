//! `ca-daemon`: the collision-avoidance controller and its tool subcommands.
//!
//! `ca-daemon CONFIG` runs a session; `distance`, `fk`, `render`, `replay` and `report` are
//! subcommands with stable JSON output for users and tests. Exit codes: 0 success, 1 a
//! `replay --check` mismatch, 2 any error (one line on stderr).

mod cli;
mod config;
mod distance_cmd;
mod distance_multi;
mod fk_cmd;
mod live;
mod lockstep;
mod node_cmd;
mod pacer;
mod plant;
mod progress;
mod realtime;
mod recording;
mod records;
mod render_cmd;
mod replay;
mod report_cmd;
mod sched;
mod sensor;
mod session;
mod sim_node_cmd;
mod ssm_truth;
mod summary;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Parser;

/// Counts allocations per thread when `session.count_allocations` asks for it (the realtime
/// control thread's count is in the summary); otherwise it only forwards to the system
/// allocator.
#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

fn main() -> ExitCode {
    ca_testkit::set_counting(false);
    let cli = cli::Cli::parse();
    init_logging();
    let result = match cli.command {
        Some(cli::Command::Distance(args)) => distance_cmd::run(&args),
        Some(cli::Command::Fk(args)) => fk_cmd::run(&args),
        Some(cli::Command::Render(args)) => render_cmd::run(&args),
        Some(cli::Command::Replay(args)) => replay::run(&args),
        Some(cli::Command::Report(args)) => report_cmd::run(&args),
        Some(cli::Command::Node(args)) => node_cmd::run(&args),
        Some(cli::Command::SimNode(args)) => sim_node_cmd::run(&args),
        None => run_session(cli.config.as_deref(), &cli.run),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("ca-daemon: error: {}", one_line(&err));
            ExitCode::from(2)
        }
    }
}

fn one_line(err: &anyhow::Error) -> String {
    format!("{err:#}").replace('\n', " ")
}

fn init_logging() {
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    use tracing_subscriber::Layer as _;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        // RustDDS logs every discovery step at info and warn: errors only, unless asked.
        .unwrap_or_else(|_| {
            tracing_subscriber::EnvFilter::new("info,rustdds=error,ros2_client=error")
        });
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .compact()
        .with_filter(filter);
    tracing_subscriber::registry()
        .with(fmt)
        .with(live::count_sdk_overflows())
        .init();
}

fn run_session(config_path: Option<&Path>, args: &cli::RunArgs) -> Result<ExitCode> {
    if args.print_default_config {
        let text = toml::to_string_pretty(&config::Config::default())
            .context("cannot print the default config")?;
        print!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    let Some(path) = config_path else {
        bail!("no config given: try `ca-daemon config/lab.toml` or `ca-daemon --help`");
    };
    let mut config = config::load(path, &args.overrides)?;
    if let Some(clock) = args.clock {
        config.session.clock = clock;
    }
    config.live.apply_flag(args.live.as_deref())?;
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration-s must be a number > 0, got {d}");
        }
        config.session.duration_s = d;
    }
    let record_path = if args.no_record || !config.record.enabled {
        None
    } else {
        Some(
            match (&args.record, config.record.path.as_os_str().is_empty()) {
                (Some(p), _) => p.clone(),
                (None, false) => config.record.path.clone(),
                (None, true) => default_record_path(path, config.session.clock),
            },
        )
    };
    let options = session::RunOptions {
        record_path,
        progress: !args.quiet,
    };
    tracing::info!(
        config = %path.display(),
        clock = ?config.session.clock,
        duration_s = config.session.duration_s,
        "starting session"
    );
    let summary = session::run(config, &options)?;
    print!("{}", summary.table());
    if let Some(p) = &args.summary_json {
        let json = serde_json::to_string_pretty(&summary).context("cannot encode the summary")?;
        std::fs::write(p, json + "\n").with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `runs/<config stem>-<clock>.mcap` (runs/ is git-ignored).
fn default_record_path(config: &Path, clock: config::ClockMode) -> PathBuf {
    let stem = config
        .file_stem()
        .map_or_else(|| "session".into(), |s| s.to_string_lossy().into_owned());
    let clock = match clock {
        config::ClockMode::Realtime => "realtime",
        config::ClockMode::Lockstep => "lockstep",
    };
    PathBuf::from("runs").join(format!("{stem}-{clock}.mcap"))
}
