//! Builds our bridge to the upstream Ruckig core (`cpp/ruckig7.cpp`, `src/bridge.rs`) with
//! `cxx-build`, against the headers that the `ruckig` crate ships. The core's compiled
//! sources come from that crate's own build (its static library, linked after ours).

use std::path::PathBuf;
use std::process::Command;

fn main() {
    let include = match ruckig_include_dir() {
        Ok(dir) => dir,
        Err(e) => {
            println!("cargo::error=cannot find the ruckig crate's headers: {e}");
            return;
        }
    };
    cxx_build::bridge("src/bridge.rs")
        .file("cpp/ruckig7.cpp")
        .include(&include)
        .std("c++20")
        .compile("ca_traj_ruckig7");
    println!("cargo:rerun-if-changed=src/bridge.rs");
    println!("cargo:rerun-if-changed=cpp/ruckig7.cpp");
    println!("cargo:rerun-if-changed=cpp/ruckig7.hpp");
}

/// `include/` of the `ruckig` package this build resolved (from `cargo metadata`, so a
/// registry, vendored or patched copy is found the same way).
fn ruckig_include_dir() -> Result<PathBuf, String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?)
        .join("Cargo.toml");
    // Only this target's packages: the others (Windows crates) need not be downloaded.
    let target = std::env::var("TARGET").map_err(|e| e.to_string())?;
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--offline"])
        .args(["--filter-platform", &target, "--manifest-path"])
        .arg(&manifest)
        .output()
        .map_err(|e| format!("cannot run cargo metadata: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "cargo metadata failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("cargo metadata: {e}"))?;
    let packages = meta["packages"]
        .as_array()
        .ok_or("cargo metadata: no packages")?;
    let ruckig = packages
        .iter()
        .find(|p| p["name"] == "ruckig")
        .ok_or("no package `ruckig` in the build")?;
    let path = ruckig["manifest_path"]
        .as_str()
        .ok_or("ruckig has no manifest_path")?;
    let dir = PathBuf::from(path)
        .parent()
        .ok_or("ruckig's manifest has no directory")?
        .join("include");
    if !dir.join("ruckig/ruckig.hpp").exists() {
        return Err(format!("{} has no ruckig/ruckig.hpp", dir.display()));
    }
    Ok(dir)
}
