//! `ca-daemon fk`: forward kinematics and tool Jacobian at one configuration, as JSON.
//!
//! Output (one JSON object): `tip_link`, `tip_position_m` (world = base frame),
//! `tip_rotation` (3×3, row-major, world_from_tip), `jacobian` (6 rows vx vy vz wx wy wz of
//! 7 numbers, base frame) and `link_origins_m` (every link of the chain, base to tip).

use std::process::ExitCode;

use anyhow::Context;
use ca_kin::{Chain, KinError, LinkPoses, DOF};
use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::cli;

/// Runs the subcommand.
pub fn run(args: &cli::FkArgs) -> anyhow::Result<ExitCode> {
    let q = parse_q(&args.q)?;
    let chain = Chain::from_urdf_path(&args.urdf).map_err(|err| match err {
        // The read error already names the file.
        KinError::Read { .. } => anyhow::Error::new(err),
        other => anyhow::anyhow!("{}: {other}", args.urdf.display()),
    })?;
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&q, &mut poses);
    let tool = poses.world_from_tool();
    let rotation = tool.rotation.to_rotation_matrix();
    let jac = chain.tool_jacobian(&poses);
    let output = FkOutput {
        tip_link: chain.tip_link(),
        tip_position_m: tool.translation.vector.into(),
        tip_rotation: std::array::from_fn(|r| std::array::from_fn(|c| rotation[(r, c)])),
        jacobian: std::array::from_fn(|r| std::array::from_fn(|c| jac[(r, c)])),
        link_origins_m: LinkOrigins {
            chain: &chain,
            poses: &poses,
        },
    };
    println!("{}", serde_json::to_string(&output)?);
    Ok(ExitCode::SUCCESS)
}

/// Parses `q1,...,q7` (radians).
fn parse_q(text: &str) -> anyhow::Result<[f64; DOF]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != DOF {
        anyhow::bail!(
            "--q needs {DOF} comma-separated joint angles in rad, got {}",
            parts.len()
        );
    }
    let mut q = [0.0; DOF];
    for (j, part) in parts.iter().enumerate() {
        let value: f64 = part
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .with_context(|| format!("--q value {} ({part:?}) is not a finite number", j + 1))?;
        q[j] = value;
    }
    Ok(q)
}

#[derive(serde::Serialize)]
struct FkOutput<'a> {
    tip_link: &'a str,
    tip_position_m: [f64; 3],
    tip_rotation: [[f64; 3]; 3],
    jacobian: [[f64; DOF]; 6],
    link_origins_m: LinkOrigins<'a>,
}

/// Link origins as a JSON object in chain order (base to tip).
struct LinkOrigins<'a> {
    chain: &'a Chain,
    poses: &'a LinkPoses,
}

impl Serialize for LinkOrigins<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let names = self.chain.link_names();
        let mut map = serializer.serialize_map(Some(names.len()))?;
        for (i, name) in names.iter().enumerate() {
            let origin: [f64; 3] = self.poses.world_from_link(i).translation.vector.into();
            map.serialize_entry(name, &origin)?;
        }
        map.end()
    }
}
