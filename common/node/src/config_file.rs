//! TOML configuration files: defaults when no file is given, unknown keys rejected
//! (the types use `deny_unknown_fields`), errors that name the file.

use anyhow::{Context, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Reads a node's TOML config (the defaults without a file); unknown keys are errors.
pub fn load_config<T: DeserializeOwned + Default>(path: Option<&Path>) -> Result<T> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("invalid config {}", path.display()))
}

/// Prints the default config as TOML (`--show-default-config`).
pub fn show_default_config<T: Serialize + Default>() -> Result<()> {
    print!(
        "{}",
        toml::to_string_pretty(&T::default()).context("serialising the default config")?
    );
    Ok(())
}
