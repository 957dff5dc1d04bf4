//! How many threads zenoh runs in a convey process. Zenoh's default is five tokio
//! runtimes (six threads: rx ×2, tx, app, acceptor, net), sized for a busy router; a
//! convey node moves a few hundred small messages a second, and every hop between
//! those threads is a kernel context switch. In `convey-scale`, handing them all to one
//! runtime cut the planner's CPU by about a quarter and the router's by 30–40 %, and
//! 16 cells' p99 latency from 9–17 ms to 1.6–3.3 ms (the README's scale section).
//! `ZENOH_RUNTIME`, when set, still wins.

use zenoh_runtime::ZENOH_RUNTIME_ENV;

/// Every zenoh runtime handed over to `app`, with `workers` threads.
fn lean_runtime(workers: usize) -> String {
    format!(
        "(rx: (handover: app), acc: (handover: app), net: (handover: app), \
         tx: (handover: app), app: (worker_threads: {workers}))"
    )
}

/// `ZENOH_RUNTIME` holds something zenoh cannot parse.
#[derive(Debug, thiserror::Error)]
#[error(
    "{ZENOH_RUNTIME_ENV} is not a zenoh runtime configuration ({reason}); unset it, or give \
     one such as {example}",
    example = lean_runtime(1)
)]
pub struct BadRuntimeVariable {
    /// What zenoh's parser said.
    pub reason: String,
}

/// Sets `ZENOH_RUNTIME` to [`lean_runtime`] unless the user set it (an empty value
/// counts as unset: zenoh would fail on it), then has zenoh parse it now, so that a bad
/// value is an error here rather than a panic at the first zenoh call. Call it first
/// thing in `main`, before any thread starts: the environment is process-wide and not
/// synchronised.
#[allow(unsafe_code)] // set_var: see the SAFETY note
pub fn prefer_lean_runtime(workers: usize) -> Result<(), BadRuntimeVariable> {
    let user_set = std::env::var_os(ZENOH_RUNTIME_ENV).is_some_and(|v| !v.is_empty());
    if !user_set {
        // SAFETY: called at the top of `main`, while the process has one thread, so no
        // other thread can be reading the environment.
        unsafe { std::env::set_var(ZENOH_RUNTIME_ENV, lean_runtime(workers)) };
    }
    // zenoh-runtime parses the variable lazily and unwraps the result; force that here,
    // with the panic caught and its report silenced.
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let parsed = std::panic::catch_unwind(|| {
        let _ = &*zenoh_runtime::ZRUNTIME_PARAM;
    });
    std::panic::set_hook(report);
    parsed.map_err(|payload| {
        let message = if let Some(text) = payload.downcast_ref::<String>() {
            text.as_str()
        } else if let Some(text) = payload.downcast_ref::<&str>() {
            text
        } else {
            "unparseable"
        };
        // zenoh's message is "called `Result::…` on an `Err` value: <the parse error>".
        let reason = message.split_once("value: ").map_or(message, |(_, e)| e);
        BadRuntimeVariable {
            reason: readable_parse_error(reason),
        }
    })
}

/// RON's `SpannedError { code: ExpectedStructLike, position: Position { line: 1, col:
/// 1 } }` as `expected struct like at line 1, column 1`; anything else unchanged.
fn readable_parse_error(debug: &str) -> String {
    let field = |name: &str| {
        let rest = debug.split_once(name)?.1;
        let end = rest.find([',', ' ', '}', '(']).unwrap_or(rest.len());
        Some(rest[..end].to_string())
    };
    match (field("code: "), field("line: "), field("col: ")) {
        (Some(code), Some(line), Some(col)) => {
            let mut words = String::new();
            for c in code.chars() {
                if c.is_uppercase() && !words.is_empty() {
                    words.push(' ');
                }
                words.extend(c.to_lowercase());
            }
            format!("{words} at line {line}, column {col}")
        }
        _ => debug.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_every_runtime_and_the_worker_count() {
        let text = lean_runtime(2);
        for name in ["rx", "acc", "net", "tx"] {
            assert!(text.contains(&format!("{name}: (handover: app)")), "{text}");
        }
        assert!(text.contains("app: (worker_threads: 2)"), "{text}");
    }

    #[test]
    fn rons_error_reads_as_words() {
        let debug =
            "SpannedError { code: ExpectedStructLike, position: Position { line: 1, col: 3 } }";
        assert_eq!(
            readable_parse_error(debug),
            "expected struct like at line 1, column 3"
        );
        assert_eq!(readable_parse_error("something else"), "something else");
    }
}
