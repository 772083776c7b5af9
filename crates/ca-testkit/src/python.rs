//! The tests' own Python: a virtual environment under `target/`, made on first need from the
//! exact versions pinned in `tests/python/requirements.txt`, and reused afterwards.
//!
//! The interop tests use third-party Python packages as independent oracles (real MCAP and
//! ROS 2 bag readers). `cargo test --workspace` is the whole set-up, so the tests provision
//! these packages themselves instead of expecting them in the system interpreter:
//!
//! - the environment lives in `target/python/venv` (or under `CARGO_TARGET_DIR` when that was
//!   set at build time), away from the system's site-packages;
//! - it is made under an exclusive file lock (`target/python/lock`), so test binaries and
//!   test threads running in parallel wait for one another instead of racing;
//! - a marker file holds the requirements text it was made from; when the text changes, the
//!   environment is made anew;
//! - when `python3`, its `venv` module or the package index is missing, the call panics with
//!   one message that says what to install. It never skips.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The pinned requirements, relative to the workspace root.
const REQUIREMENTS: &str = "tests/python/requirements.txt";

/// The workspace root (this crate is `crates/ca-testkit`).
pub fn workspace_root() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .ancestors()
        .nth(2)
        .map_or_else(|| manifest.join("../.."), Path::to_path_buf)
}

/// The Python interpreter of the tests' environment, made first if needed (see the module
/// docs). Panics with one message naming what to install when it cannot be made: this is
/// test support, and a test that cannot reach its oracle must fail, not skip.
#[allow(clippy::panic)]
pub fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| match provision() {
        Ok(path) => path,
        Err(message) => panic!("{message}"),
    })
}

/// Where the environment lives: `target/python` of the build that compiled this crate.
fn env_dir() -> PathBuf {
    let target = option_env!("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"));
    target.join("python")
}

fn provision() -> Result<PathBuf, String> {
    let dir = env_dir();
    fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let lock_path = dir.join("lock");
    let lock = File::create(&lock_path)
        .map_err(|e| format!("cannot create {}: {e}", lock_path.display()))?;
    lock.lock()
        .map_err(|e| format!("cannot lock {}: {e}", lock_path.display()))?;
    let result = provision_locked(&dir);
    // Unlocked when `lock` is closed, too; explicit for the reader.
    let _ = lock.unlock();
    result
}

fn provision_locked(dir: &Path) -> Result<PathBuf, String> {
    let req_path = workspace_root().join(REQUIREMENTS);
    let requirements = fs::read_to_string(&req_path)
        .map_err(|e| format!("cannot read {}: {e}", req_path.display()))?;
    let venv = dir.join("venv");
    let python = venv.join("bin").join("python");
    let marker = dir.join("installed-requirements.txt");
    if python.exists() && fs::read_to_string(&marker).ok().as_deref() == Some(&requirements) {
        return Ok(python);
    }
    eprintln!(
        "ca-testkit: making the tests' Python environment in {} from {REQUIREMENTS} \
         (once; reused afterwards)",
        venv.display()
    );
    let _ = fs::remove_file(&marker);
    if venv.exists() {
        fs::remove_dir_all(&venv).map_err(|e| format!("cannot remove {}: {e}", venv.display()))?;
    }
    make_venv(&venv)?;
    install(&python, &req_path)?;
    fs::write(&marker, &requirements)
        .map_err(|e| format!("cannot write {}: {e}", marker.display()))?;
    Ok(python)
}

fn make_venv(venv: &Path) -> Result<(), String> {
    const INSTALL: &str = "the interop tests need python3 with its venv module \
                           (Debian/Ubuntu: apt-get install python3 python3-venv)";
    let output = Command::new("python3")
        .args(["-m", "venv"])
        .arg(venv)
        .output()
        .map_err(|e| format!("cannot run python3 ({e}): {INSTALL}"))?;
    if !output.status.success() {
        let _ = fs::remove_dir_all(venv);
        return Err(format!(
            "`python3 -m venv` failed ({}): {INSTALL}; it said: {}",
            output.status,
            last_lines(&output)
        ));
    }
    Ok(())
}

fn install(python: &Path, requirements: &Path) -> Result<(), String> {
    let output = Command::new(python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "--no-input",
            "-r",
        ])
        .arg(requirements)
        .output()
        .map_err(|e| format!("cannot run {} ({e})", python.display()))?;
    if !output.status.success() {
        return Err(format!(
            "cannot install {} into the tests' environment ({}): the package index (PyPI) \
             must be reachable by pip on the first test run; pip said: {}",
            requirements.display(),
            output.status,
            last_lines(&output)
        ));
    }
    Ok(())
}

/// The last few lines of what a command printed, on one line.
fn last_lines(output: &Output) -> String {
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(4)..].join(" | ")
}
