//! Command-line interface definition (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Real-time collision avoidance for a KUKA LWR IV in depth space.
#[derive(Debug, Parser)]
#[command(name = "ca-daemon", version, args_conflicts_with_subcommands = true)]
pub struct Cli {
    /// Session config (TOML), e.g. config/lab.toml.
    pub config: Option<PathBuf>,
    /// Options of a session run.
    #[command(flatten)]
    pub run: RunArgs,
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Options of `ca-daemon CONFIG`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Clock mode; overrides `session.clock`.
    #[arg(long, value_enum)]
    pub clock: Option<crate::config::ClockMode>,
    /// Session length in seconds; overrides `session.duration_s`.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Recording path; overrides `record.path` (default runs/<config>-<clock>.mcap).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Do not record the session.
    #[arg(long)]
    pub no_record: bool,
    /// Write the summary as JSON to this path.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Override a config key with a TOML value, e.g. --set perception.rho_m=0.3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Print the default configuration (every key, with its default) and exit.
    #[arg(long)]
    pub print_default_config: bool,
    /// No progress line while running.
    #[arg(long, short)]
    pub quiet: bool,
    /// Serve a Foxglove live view of a realtime session (default address `live.address`,
    /// 127.0.0.1:8765; port 0 = a free port). Turns `live.enabled` on.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "")]
    pub live: Option<String>,
}

/// Tool subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the depth-space distance kernel on one depth image and print JSON.
    Distance(DistanceArgs),
    /// Forward kinematics and tool Jacobian of the arm at one configuration, as JSON.
    Fk(FkArgs),
    /// Render the simulated Kinect frame of a config at a scene time.
    Render(RenderArgs),
    /// Re-run perception and control on a recorded session (lockstep).
    Replay(ReplayArgs),
    /// Draw PNG plots and a summary.md of a recorded session.
    Report(ReportArgs),
    /// Run perception and control as the ROS 2 node `/ca` (realtime; config/node.toml).
    Node(NodeArgs),
    /// Run the simulated Kinect and LWR as a ROS 2 peer of `node`.
    SimNode(NodeArgs),
}

/// `ca-daemon node` and `ca-daemon sim-node`.
#[derive(Debug, Args)]
pub struct NodeArgs {
    /// Session config (TOML), e.g. config/node.toml.
    pub config: PathBuf,
    /// Session length in seconds; overrides `session.duration_s`.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Record the session here (`node` only; `replay --check` reads it).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write the summary as JSON to this path.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Override a config key with a TOML value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// No progress line while running.
    #[arg(long, short)]
    pub quiet: bool,
    /// `node` only: serve a Foxglove live view (as for realtime sessions; default address
    /// `live.address`, port 0 = a free port).
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "")]
    pub live: Option<String>,
}

/// `ca-daemon replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Recording (ours) or a ROS 2 MCAP bag with depth + camera info.
    pub file: PathBuf,
    /// Config for perception and control (default: the one embedded in our recordings,
    /// else config/lab.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Compare every recomputed distance, repulsive vector and command with the recorded
    /// ones; exit 1 on the first mismatch.
    #[arg(long)]
    pub check: bool,
    /// Record the replayed session here.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write the summary as JSON to this path.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Depth image topic (default: found by type).
    #[arg(long)]
    pub depth_topic: Option<String>,
    /// Camera info topic (default: found by type).
    #[arg(long)]
    pub camera_info_topic: Option<String>,
    /// Joint state topic (default: /joint_states when present).
    #[arg(long)]
    pub joint_topic: Option<String>,
}

/// `ca-daemon report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Recording to draw.
    pub file: PathBuf,
    /// Output directory for the PNGs and summary.md.
    #[arg(long)]
    pub out: PathBuf,
}

/// `ca-daemon distance`.
#[derive(Debug, Args)]
pub struct DistanceArgs {
    /// Depth frame: 16-bit PNG, millimetres, 0 = invalid. Repeat for several cameras (one
    /// frame per camera, in the order of the query's `cameras`).
    #[arg(long, required = true)]
    pub depth: Vec<PathBuf>,
    /// Query JSON: camera, rho_m, alpha, v_max_m_s and the control points.
    #[arg(long)]
    pub query: PathBuf,
    /// Run the kernel N times and report the median time.
    #[arg(long, default_value_t = 1)]
    pub repeat: u32,
}

/// `ca-daemon fk`.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// Joint positions in radians, comma separated (7 values).
    #[arg(long, allow_hyphen_values = true)]
    pub q: String,
    /// URDF of the arm.
    #[arg(long, default_value = "models/lwr4.urdf")]
    pub urdf: PathBuf,
}

/// `ca-daemon render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Session config (TOML).
    pub config: PathBuf,
    /// Scene time in seconds.
    #[arg(long, default_value_t = 0.0)]
    pub time_s: f64,
    /// Output 16-bit PNG (millimetres).
    #[arg(long)]
    pub out: PathBuf,
    /// Turn all sensor noise off.
    #[arg(long)]
    pub no_noise: bool,
    /// Which camera: 0 = `[camera]`, N = `[[extra_cameras]]` entry N − 1.
    #[arg(long, default_value_t = 0)]
    pub camera: usize,
    /// Also write camera intrinsics and world_from_camera (4×4 row-major) as JSON.
    #[arg(long)]
    pub info_json: Option<PathBuf>,
}
