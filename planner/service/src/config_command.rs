//! `convey-planner config`: reads a running planner's configuration, or changes it
//! live, through its queryables (`planner/config` to read, `planner/config/change` to
//! change). Prints the reply — the full configuration — as JSON; a refusal is an
//! error with the planner's one-line reason.

use anyhow::{Context, Result, bail};
use clap::Args;
use convey_node::{self as node, ZenohArgs};
use convey_protocol::keys::{Keys, Node, RobotId};
use std::time::Duration;
use zenoh::Wait;

#[derive(Args)]
pub struct ConfigArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The robot whose planner to ask.
    #[arg(long, default_value = "ur10", value_parser = clap::value_parser!(RobotId))]
    pub robot_id: RobotId,
    /// A change request as JSON, e.g. '{"convention": {"kind": "cosine", "beta": 8}}',
    /// or @FILE to read it from a file. Without it, the running config is printed.
    #[arg(long, value_name = "JSON")]
    pub set: Option<String>,
    /// How long to wait for the planner's answer (seconds).
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
}

pub fn run(args: ConfigArgs) -> Result<()> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds");
    }
    let request = match args.set.as_deref() {
        Some(file) if file.starts_with('@') => Some(
            std::fs::read_to_string(&file[1..])
                .with_context(|| format!("reading the change request {}", &file[1..]))?,
        ),
        Some(json) => Some(json.to_string()),
        None => None,
    };
    if request.as_deref().is_some_and(|r| r.trim().is_empty()) {
        bail!(
            "--set needs a JSON change request, e.g. '{{\"epsilon\": 0.02}}' (without --set the config is read)"
        );
    }
    if let Some(request) = &request
        && let Err(e) = serde_json::from_str::<serde_json::Value>(request)
    {
        bail!(
            "--set takes a JSON change request, e.g. '{{\"convention\": {{\"kind\": \"cosine\", \
             \"beta\": 8}}}}' (keys as in the config file's [assistance] section, and tasks); \
             this one is not JSON ({e}). A whole TOML config file is loaded at start: \
             convey-planner run --config FILE"
        );
    }
    let keys = Keys::new(&args.robot_id);
    let key = match &request {
        Some(_) => keys.planner_config_change(),
        None => keys.planner_config(),
    };
    let session = zenoh::open(args.zenoh.to_tool_config()?)
        .wait()
        .map_err(convey_node::zenoh_error)
        .context("opening the zenoh session")?;
    let timeout = Duration::from_secs_f64(args.timeout);
    let answer = node::query::ask(
        &session,
        &keys,
        Node::Planner,
        &key,
        request.as_deref(),
        timeout,
    );
    // Closed, not dropped at exit: the planner then sees a session end, not a broken
    // transport (it logged "Error syncing transport" after every request).
    let _ = session.close().wait();
    match answer {
        Ok(text) => {
            convey_node::outln!("{text}")?;
            Ok(())
        }
        Err(node::query::QueryError::Refused { reason, .. }) => {
            bail!("the planner refused: {reason}")
        }
        Err(e) => Err(e.into()),
    }
}
