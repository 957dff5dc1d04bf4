//! What convey's programs share beyond the math: one set of zenoh options for
//! every binary, TOML configuration files that reject unknown keys, logging, signals,
//! liveliness of the peers, rate-limited reporting of bad payloads, and zenoh's thread
//! count.

mod args;
mod clock;
mod config_file;
mod error_chain;
mod pacing;
mod peers;
pub mod query;
mod report;
pub mod ros2;
pub mod status_watch;
mod zenoh_runtime;

pub use args::{Mode, NodeArgs, ZenohArgs};
pub use clock::Now;
pub use config_file::{
    AnnotatedDefaultError, check_annotated_default, load_config, show_default_config,
};
pub use error_chain::{ErrorChain, error_chain};
pub use pacing::Pacer;
pub use peers::{PeerError, PeerView, PeerWatch};
pub use report::RateLimitedWarning;
pub use zenoh_runtime::{BadRuntimeVariable, prefer_lean_runtime};

/// What a node logs unless `RUST_LOG` says otherwise: `info`, zenoh's own warnings,
/// and not zenoh's "scouting delay elapsed", which is routine for a peer that starts
/// first.
pub const DEFAULT_LOG_FILTER: &str = "info,zenoh=warn,zenoh::net::runtime::orchestrator=error";

/// Initialises `tracing` to stderr, filtered by `RUST_LOG` (default
/// [`DEFAULT_LOG_FILTER`]).
pub fn init_logging() {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(DEFAULT_LOG_FILTER));
    // Colour only on a terminal (and not with NO_COLOR): redirected logs stay plain text.
    let colour = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(colour)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

/// A zenoh error as a user reads it: zenoh ends its messages with where in its own
/// source they arose (` at /…/.cargo/registry/…/zenoh-config-1.10.2/src/lib.rs:1507.`),
/// which tells a user nothing; that part is dropped, line by line.
pub fn zenoh_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{}", without_source_location(&e.to_string()))
}

fn without_source_location(text: &str) -> String {
    text.lines()
        .map(|line| match line.rsplit_once(" at ") {
            Some((message, place))
                if place
                    .trim_end_matches('.')
                    .rsplit_once(".rs:")
                    .is_some_and(|(_, n)| {
                        !n.is_empty() && n.chars().all(|c| c.is_ascii_digit())
                    }) =>
            {
                message
            }
            _ => line,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Writes `text` and a newline to standard output; a reader that has gone
/// (`| head -2`) is not an error — the output is simply no longer wanted — where
/// `println!` would panic.
pub fn print_line(text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

/// `println!` through [`print_line`]: `outln!("{x}")?` — a closed pipe is no error and
/// no panic.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::print_line(&format!($($arg)*))
    };
}

/// The process exit for a binary's result: errors as one line, `program: cause: …`.
pub fn exit_with(
    program: &str,
    result: anyhow::Result<std::process::ExitCode>,
) -> std::process::ExitCode {
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("{program}: {}", error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The async runtime of a node's own tasks (status, queries, shutdown): `workers`
/// threads, timers and I/O on. Zenoh's own work runs on its runtime
/// ([`prefer_lean_runtime`]).
pub fn async_runtime(workers: usize) -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(workers)
        .enable_all()
        .build()
}

/// A publisher for control traffic (operator and executor commands, robot state):
/// real-time priority, dropped rather than queued on congestion. Finish it with
/// `.await` or `.wait()`.
///
/// Not express: zenoh then batches messages only when a link backs up. An express
/// message takes a whole batch of the link's real-time queue (two batches by
/// default), so under a fleet's load — one planner session taking 32 robots' states
/// and commands — the queue filled and 35–40 % of the commands were dropped
/// (`convey-scale`, the same run), while one cell's latency was the same either way
/// (`convey-latency`).
pub fn control_publisher<'a>(
    session: &'a zenoh::Session,
    key: String,
) -> zenoh::pubsub::PublisherBuilder<'a, 'static> {
    session
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .priority(zenoh::qos::Priority::RealTime)
}

/// Resolves when SIGINT or SIGTERM arrives.
pub async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = match signal(SignalKind::terminate()) {
        Ok(s) => s,
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
            return;
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
}

/// A flag that SIGINT or SIGTERM sets, for programs whose loop is not async (a
/// thread of its own waits for the signal).
pub fn stop_flag() -> std::io::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let set = flag.clone();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            runtime.block_on(shutdown_signal());
            set.store(true, std::sync::atomic::Ordering::Relaxed);
        })?;
    Ok(flag)
}

/// A random stream id for one of this process's message streams (the wire header's
/// `stream_id`).
pub fn new_stream_id() -> u32 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(convey_protocol::clock::now_ns());
    h.write_u32(std::process::id());
    h.finish() as u32
}

#[cfg(test)]
mod zenoh_error_tests {
    use super::*;

    #[test]
    fn zenoh_s_source_locations_are_dropped() {
        let e = zenoh_error(
            "No such file or directory (os error 2) at /root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/zenoh-config-1.10.2/src/lib.rs:1507.",
        );
        assert_eq!(e.to_string(), "No such file or directory (os error 2)");
        let e = zenoh_error("a plain message at noon");
        assert_eq!(e.to_string(), "a plain message at noon");
    }
}
