//! Python virtual environments for the independent test clients (PyPI ur-rtde, the
//! rerun CLI).

use convey_launch::workspace_root;
use std::path::PathBuf;
use std::process::Command;

/// Why a Python virtual environment for a test client could not be made.
#[derive(Debug)]
pub enum VenvError {
    /// `python3 -m venv` failed: python3-venv is missing (`.ci/run` installs it).
    NoVenv,
    /// pip could not install the requirement (offline, no wheel).
    Pip(String),
}

/// A virtual environment under `target/venv-NAME` with `requirements` installed
/// (e.g. `rerun-sdk==0.36.3`), made once; returns its directory.
pub fn python_venv(name: &str, requirements: &[&str]) -> std::result::Result<PathBuf, VenvError> {
    let venv = workspace_root().join(format!("target/venv-{name}"));
    let ready = venv.join(format!(".{}", requirements.join("+")));
    if ready.exists() {
        return Ok(venv);
    }
    let made = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status();
    if !matches!(made, Ok(s) if s.success()) {
        return Err(VenvError::NoVenv);
    }
    let pip = Command::new(venv.join("bin/pip"))
        .args(["install", "--quiet", "--disable-pip-version-check"])
        .args(requirements)
        .status();
    match pip {
        Ok(s) if s.success() => {
            std::fs::write(&ready, "").map_err(|e| VenvError::Pip(e.to_string()))?;
            Ok(venv)
        }
        other => Err(VenvError::Pip(format!(
            "pip could not install {} ({other:?})",
            requirements.join(" ")
        ))),
    }
}

/// [`python_venv`] for a test: a missing `python3-venv` fails it; pip unable to install
/// fails it under CI and skips it elsewhere, saying so ([`crate::cannot_run`]).
pub fn venv_or_skip(name: &str, requirements: &[&str]) -> Option<PathBuf> {
    match python_venv(name, requirements) {
        Ok(venv) => Some(venv),
        Err(VenvError::NoVenv) => {
            panic!("python3 -m venv failed: install python3-venv (.ci/run does)")
        }
        Err(VenvError::Pip(why)) => {
            crate::cannot_run(&format!("the check with {}", requirements.join(" ")), &why);
            None
        }
    }
}
