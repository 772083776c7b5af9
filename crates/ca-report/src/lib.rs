//! `ca-daemon report FILE.mcap --out DIR`: pictures and numbers of a recorded session
//! (issue 8): `distance.png`, `repulsion.png`, `joints.png`, `closest.png` and `summary.md`.
//!
//! One streaming pass over the file (`data.rs`); the session's config comes from the
//! recording's `ca_config` metadata (`setup.rs`), with defaults (and a note) when absent.
//! Bad input (missing, not MCAP, no depth frames) is an `Err` (exit 2); a truncated file is
//! reported as far as it is readable, with a warning in `summary.md` and on stderr.

mod data;
mod image;
mod joints;
mod overlay;
mod plots;
mod safety;
mod series;
mod setup;
mod summary;

use std::path::Path;

use anyhow::{Context, Result};

pub use crate::setup::{ConfigReader, SessionConfig};

/// Draws the report of the recording `file` into the directory `out` (created if needed);
/// `config` reads the session's config from the recording's metadata.
pub fn run(file: &Path, out: &Path, config: &ConfigReader<'_>) -> Result<()> {
    let args = Args { file, out };
    let setup = setup::load(args.file, config);
    let data = data::read(args.file, &setup.joint_names())?;
    for w in &data.warnings {
        tracing::warn!("{w}");
    }
    std::fs::create_dir_all(args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let out = |name: &str| args.out.join(name);
    let limits = setup.kinematics.as_ref().ok().map(|k| joints::Limits {
        min_rad: k.chain.position_min_rad(),
        max_rad: k.chain.position_max_rad(),
        max_velocity_rad_s: k.chain.max_velocity_rad_s(),
    });
    eprintln!("report: drawing pictures");
    plots::register_font()?;
    let mut pictures = vec![
        plots::distance(&out("distance.png"), &data, setup.rho_m)?,
        plots::repulsion(&out("repulsion.png"), &data)?,
        joints::draw(&out("joints.png"), &data, limits.as_ref())?,
        image::draw(&out("closest.png"), &data, &setup)?,
    ];
    pictures.extend(safety::draw(&out("safety.png"), &data)?);
    let name = args.file.display().to_string();
    let text = summary::markdown(&name, &data, &setup, &pictures);
    let summary_path = out("summary.md");
    std::fs::write(&summary_path, text)
        .with_context(|| format!("cannot write {}", summary_path.display()))?;
    eprintln!("report: wrote {}", args.out.display());
    Ok(())
}

/// The two paths of a report.
struct Args<'a> {
    file: &'a Path,
    out: &'a Path,
}
