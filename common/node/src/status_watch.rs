//! What `convey-planner status` and `convey-robot status` share — the `ros2 topic echo`
//! of this stack: a node's status as it publishes it, one readable line each or its
//! JSON — and what `reset` and `home` share: asking a node's queryable once.

use crate::ZenohArgs;
use anyhow::{Context, Result, bail};
use convey_protocol::keys::{Keys, Node, RobotId};
use std::io::Write;
use std::sync::mpsc;
use std::time::Duration;
use zenoh::Wait;

/// `status`: which robot, once or following, lines or JSON.
#[derive(clap::Args, Debug)]
pub struct WatchArgs {
    /// The zenoh options (the same set as every node's).
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The robot whose status to show.
    #[arg(long, default_value = "ur10", value_parser = clap::value_parser!(RobotId))]
    pub robot_id: RobotId,
    /// Print every status as it comes until interrupted (Ctrl-C); without it, print
    /// the next one and exit.
    #[arg(long, short = 'f')]
    pub follow: bool,
    /// Print each status as its JSON, one per line (for scripts and `jq`).
    #[arg(long)]
    pub json: bool,
    /// How long to wait for a status (s); with --follow, a silence this long is
    /// reported on stderr (and waited out).
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub timeout: f64,
}

/// `reset`, `home`: which robot, and how long to wait for the answer.
#[derive(clap::Args, Debug)]
pub struct AskArgs {
    /// The zenoh options (the same set as every node's).
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The robot whose node to ask.
    #[arg(long, default_value = "ur10", value_parser = clap::value_parser!(RobotId))]
    pub robot_id: RobotId,
    /// How long to wait for the node and its answer (s; default 5 for `reset`, 35
    /// for `home`, which answers once the arm is home).
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
}

fn timeout_of(seconds: f64) -> Result<Duration> {
    if !(seconds.is_finite() && seconds > 0.0) {
        bail!("--timeout must be a positive number of seconds, got {seconds}");
    }
    Ok(Duration::from_secs_f64(seconds))
}

fn open(zenoh: &ZenohArgs) -> Result<zenoh::Session> {
    zenoh::open(zenoh.to_tool_config()?)
        .wait()
        .map_err(crate::zenoh_error)
        .context("opening the zenoh session")
}

/// Prints the statuses on `key` (`what`, e.g. "planner status") — `line` turns a
/// payload into its readable line, or says why it does not decode. A closed stdout
/// (`| head -2`) ends it quietly; no status within the timeout is an error naming
/// what to check.
pub fn watch(
    args: &WatchArgs,
    key: &str,
    what: &str,
    line: impl Fn(&[u8]) -> Result<String, String>,
) -> Result<()> {
    let timeout = timeout_of(args.timeout)?;
    let session = open(&args.zenoh)?;
    let (tx, rx) = mpsc::sync_channel::<Vec<u8>>(64);
    let subscriber = session
        .declare_subscriber(key)
        .callback(move |sample| {
            let _ = tx.try_send(sample.payload().to_bytes().into_owned());
        })
        .wait()
        .map_err(crate::zenoh_error)
        .with_context(|| format!("subscribing to {key}"))?;
    let result = print_statuses(args, &rx, timeout, key, what, line)
        .map_err(|e| with_robots_up(e, &session, &args.robot_id));
    drop(subscriber);
    let _ = session.close().wait();
    result
}

/// `error`, and which robot ids have nodes up where this session can see.
fn with_robots_up(
    error: anyhow::Error,
    session: &zenoh::Session,
    asked: &RobotId,
) -> anyhow::Error {
    let message = crate::error_chain(&error).to_string();
    let stop = if message.ends_with(['?', '.']) {
        ""
    } else {
        "."
    };
    anyhow::anyhow!(
        "{message}{stop} {}",
        crate::query::robots_seen(session, asked.as_str())
    )
}

/// The loop of [`watch`]: each status from `rx` printed, until one has been (or the
/// reader leaves, with `--follow`).
fn print_statuses(
    args: &WatchArgs,
    rx: &mpsc::Receiver<Vec<u8>>,
    timeout: Duration,
    key: &str,
    what: &str,
    line: impl Fn(&[u8]) -> Result<String, String>,
) -> Result<()> {
    let mut stdout = std::io::stdout().lock();
    let mut seen = 0u64;
    let mut silent = false;
    loop {
        let payload = match rx.recv_timeout(timeout) {
            Ok(payload) => payload,
            Err(mpsc::RecvTimeoutError::Timeout) if seen == 0 && !args.follow => bail!(
                "no {what} on {key} within {:.1} s: is the node running for robot {}, on \
                 the same zenoh network (--connect, --mode, --zenoh-config)?",
                args.timeout,
                args.robot_id
            ),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if !silent {
                    eprintln!("(no {what} for {:.1} s; still waiting)", args.timeout);
                    silent = true;
                }
                continue;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => bail!("the subscription to {key} ended"),
        };
        silent = false;
        let text = match line(&payload) {
            Ok(_) if args.json => String::from_utf8_lossy(&payload).into_owned(),
            Ok(text) => text,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        if let Err(e) = writeln!(stdout, "{text}").and_then(|()| stdout.flush()) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                return Ok(());
            }
            return Err(e).context("writing to standard output");
        }
        seen += 1;
        if !args.follow {
            return Ok(());
        }
    }
}

/// Asks `node`'s queryable `key` once (`doing`, e.g. "resetting the belief") and
/// returns its answer; waits for the node to be up first, all within the timeout
/// (`default_timeout` unless one is given).
pub fn ask(
    args: &AskArgs,
    default_timeout: Duration,
    node: Node,
    key: impl Fn(&Keys) -> String,
    doing: &str,
) -> Result<String> {
    ask_with(args, default_timeout, node, key, None, doing)
}

/// [`ask`] with a payload.
pub fn ask_with(
    args: &AskArgs,
    default_timeout: Duration,
    node: Node,
    key: impl Fn(&Keys) -> String,
    payload: Option<&str>,
    doing: &str,
) -> Result<String> {
    let timeout = match args.timeout {
        Some(seconds) => timeout_of(seconds)?,
        None => default_timeout,
    };
    let session = open(&args.zenoh)?;
    let keys = Keys::new(&args.robot_id);
    let answer = crate::query::ask(&session, &keys, node, &key(&keys), payload, timeout)
        .with_context(|| format!("{doing} of robot {}", args.robot_id));
    let _ = session.close().wait();
    answer
}
