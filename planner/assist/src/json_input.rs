//! Strict JSON input for files and network payloads: unknown keys are rejected by the
//! target types, and every error names the field it is about — including the
//! non-standard `NaN` / `Infinity` literals that some JSON writers (Python's `json`)
//! emit, which are reported as non-finite values of that field rather than as a
//! syntax error.

use serde::de::DeserializeOwned;
use serde_json::Value;
use thiserror::Error;

/// Why a JSON document is refused.
#[derive(Debug, Error)]
pub enum InputError {
    /// Not JSON.
    #[error("not valid JSON: {0}")]
    Syntax(serde_json::Error),
    #[allow(missing_docs)] // named in the message
    /// A NaN or infinite literal.
    #[error("{path}: must be a finite number, got {literal}")]
    NonFinite { path: String, literal: String },
    /// JSON of the wrong shape (a field missing, unknown or mistyped).
    #[error("{0}")]
    Shape(String),
}

const MARKER: &str = "\u{0}convey-nonfinite:";
/// [`MARKER`] as it is written inside a JSON string.
const ESCAPED_MARKER: &str = "\\u0000convey-nonfinite:";

/// Parses `text` as a `T`.
pub fn parse<T: DeserializeOwned>(text: &str) -> Result<T, InputError> {
    let value: Value =
        serde_json::from_str(&mark_non_finite_literals(text)).map_err(InputError::Syntax)?;
    if let Some((path, literal)) = find_marker(&value, &mut String::new()) {
        return Err(InputError::NonFinite { path, literal });
    }
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        if path == "." {
            InputError::Shape(e.into_inner().to_string())
        } else {
            InputError::Shape(format!("{path}: {}", e.into_inner()))
        }
    })
}

/// Replaces bare `NaN`, `Infinity`, `-Infinity` tokens (outside strings) by marker
/// strings so that the document parses and the offending field can be named.
fn mark_non_finite_literals(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut in_string = false;
    let mut escaped = false;
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if in_string {
            out.push(c);
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_string = false;
            }
            rest = &rest[c.len_utf8()..];
            continue;
        }
        if c == '"' {
            in_string = true;
            out.push(c);
            rest = &rest[1..];
            continue;
        }
        let literal = ["-Infinity", "+Infinity", "Infinity", "-NaN", "NaN"]
            .into_iter()
            .find(|lit| rest.starts_with(lit));
        if let Some(lit) = literal {
            out.push('"');
            out.push_str(ESCAPED_MARKER);
            out.push_str(lit);
            out.push('"');
            rest = &rest[lit.len()..];
        } else {
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

fn find_marker(value: &Value, path: &mut String) -> Option<(String, String)> {
    match value {
        Value::String(s) => s.strip_prefix(MARKER).map(|lit| {
            (
                if path.is_empty() {
                    ".".into()
                } else {
                    path.clone()
                },
                lit.to_string(),
            )
        }),
        Value::Array(items) => items.iter().enumerate().find_map(|(i, v)| {
            let len = path.len();
            path.push_str(&format!("[{i}]"));
            let found = find_marker(v, path);
            path.truncate(len);
            found
        }),
        Value::Object(map) => map.iter().find_map(|(k, v)| {
            let len = path.len();
            if !path.is_empty() {
                path.push('.');
            }
            path.push_str(k);
            let found = find_marker(v, path);
            path.truncate(len);
            found
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Probe {
        state: Vec<f64>,
        name: String,
    }

    #[test]
    fn names_the_field_of_a_non_finite_literal() {
        let err = parse::<Probe>(r#"{"state": [1, NaN], "name": "NaN"}"#).unwrap_err();
        assert_eq!(
            err.to_string(),
            "state[1]: must be a finite number, got NaN"
        );
        let err = parse::<Probe>(r#"{"state": [-Infinity], "name": "x"}"#).unwrap_err();
        assert!(err.to_string().starts_with("state[0]"), "{err}");
        // The same letters inside a string are data, not a number.
        assert!(parse::<Probe>(r#"{"state": [1], "name": "Infinity \"NaN\""}"#).is_ok());
    }

    #[test]
    fn names_unknown_and_mistyped_fields() {
        let err = parse::<Probe>(r#"{"state": [1], "name": "x", "extra": 1}"#).unwrap_err();
        assert!(err.to_string().contains("extra"), "{err}");
        let err = parse::<Probe>(r#"{"state": ["a"], "name": "x"}"#).unwrap_err();
        assert!(err.to_string().starts_with("state[0]"), "{err}");
        assert!(matches!(
            parse::<Probe>("{").unwrap_err(),
            InputError::Syntax(_)
        ));
    }
}
