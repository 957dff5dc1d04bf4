//! An error and its causes on one line, as a user reads them. Many libraries (rerun,
//! mcap, std's I/O wrappers) already end their message with their cause's, so
//! anyhow's `{:#}` prints the same cause two or three times; here a cause whose text
//! the line already holds is left out.

use std::fmt;

/// Displays `error: cause: cause…`, each cause once. `{}` of it is what
/// [`exit_with`](crate::exit_with) prints and what logs of errors use.
pub struct ErrorChain<'a>(pub &'a (dyn std::error::Error + 'static));

impl fmt::Display for ErrorChain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&chain_text(self.0))
    }
}

/// `error` through [`ErrorChain`], for an `anyhow::Error`.
pub fn error_chain(error: &anyhow::Error) -> ErrorChain<'_> {
    ErrorChain(error.as_ref())
}

fn chain_text(error: &(dyn std::error::Error + 'static)) -> String {
    let mut line = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !text.is_empty() && !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        cause = c.source();
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[derive(Debug, thiserror::Error)]
    #[error("failed to create file: {0}")]
    struct Quoting(#[source] std::io::Error);

    #[test]
    fn a_cause_the_message_already_quotes_is_printed_once() {
        let io = std::io::Error::from(std::io::ErrorKind::NotFound);
        let io_text = io.to_string();
        let e = anyhow::Error::new(Quoting(io)).context("starting the recording");
        let anyhow_text = format!("{e:#}");
        assert_eq!(anyhow_text.matches(&io_text).count(), 2, "{anyhow_text}");
        let line = error_chain(&e).to_string();
        assert_eq!(line.matches(&io_text).count(), 1, "{line}");
        assert!(line.starts_with("starting the recording: failed to create file: "));
    }

    #[test]
    fn causes_of_their_own_are_all_kept() {
        let e = Err::<(), _>(std::io::Error::other("disk full"))
            .context("writing runs/a.mcap")
            .context("recording")
            .unwrap_err();
        assert_eq!(
            error_chain(&e).to_string(),
            "recording: writing runs/a.mcap: disk full"
        );
    }
}
