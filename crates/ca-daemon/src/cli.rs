//! Command-line interface definition (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Real-time collision avoidance for a KUKA LWR IV in depth space.
#[derive(Debug, Parser)]
#[command(name = "ca-daemon", version, args_conflicts_with_subcommands = true)]
pub struct Cli {
    /// Session config (TOML), e.g. config/lab.toml.
    pub config: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Option<Command>,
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
}

/// `ca-daemon distance`.
#[derive(Debug, Args)]
pub struct DistanceArgs {
    /// Depth frame: 16-bit PNG, millimetres, 0 = invalid.
    #[arg(long)]
    pub depth: PathBuf,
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
    /// Also write camera intrinsics and world_from_camera (4×4 row-major) as JSON.
    #[arg(long)]
    pub info_json: Option<PathBuf>,
}
