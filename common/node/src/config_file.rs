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

/// Prints the default config (`--show-default-config`): `annotated`, the default as
/// TOML with each key's meaning and unit in comments (tested to equal `T::default()`
/// key for key with [`check_annotated_default`]).
pub fn show_default_config(annotated: &str) -> Result<()> {
    print!("{annotated}");
    Ok(())
}

/// Why an annotated default is not the default.
#[derive(Debug, thiserror::Error)]
pub enum AnnotatedDefaultError {
    /// It does not parse as the config.
    #[error("the annotated default does not parse: {0}")]
    Parse(String),
    /// It parses, but to other values than `T::default()`.
    #[error("the annotated default differs from the default: {0}")]
    Differs(String),
}

/// Checks that `annotated` parses to exactly `T::default()`, with every key written
/// out (none left to its default silently).
pub fn check_annotated_default<T>(annotated: &str) -> Result<(), AnnotatedDefaultError>
where
    T: Serialize + DeserializeOwned + Default + PartialEq + std::fmt::Debug,
{
    let parsed: T =
        toml::from_str(annotated).map_err(|e| AnnotatedDefaultError::Parse(e.to_string()))?;
    if parsed != T::default() {
        return Err(AnnotatedDefaultError::Differs(format!(
            "{parsed:?} != {:?}",
            T::default()
        )));
    }
    let written: toml::Value =
        toml::from_str(annotated).map_err(|e| AnnotatedDefaultError::Parse(e.to_string()))?;
    let default = toml::Value::try_from(T::default())
        .map_err(|e| AnnotatedDefaultError::Parse(e.to_string()))?;
    if written != default {
        return Err(AnnotatedDefaultError::Differs(format!(
            "keys written {written} vs default {default}"
        )));
    }
    Ok(())
}
