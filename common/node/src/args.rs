//! Command-line options shared by every convey binary (as in zenoh's own examples):
//! a zenoh config file, `--cfg KEY:VALUE` overrides, mode, connect and listen
//! endpoints, multicast scouting; plus the robot id and the node's TOML config file.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use convey_protocol::keys::RobotId;
use std::path::PathBuf;

/// Zenoh's session mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Talks to its peers directly (one machine, scouting).
    Peer,
    /// Talks through a router.
    Client,
    /// Routes for others.
    Router,
}

/// The zenoh options of every convey program.
#[derive(Clone, Debug, Default, Args)]
pub struct ZenohArgs {
    /// A zenoh configuration file (JSON5), e.g. deploy/zenoh/*.json5.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Override one zenoh configuration key, e.g. `--cfg transport/link/tx/lease:2000`.
    #[arg(long = "cfg", value_name = "KEY:VALUE")]
    pub cfg: Vec<String>,
    /// Zenoh mode (default: peer, or what the config file says).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Endpoints to connect to, e.g. tcp/192.168.1.10:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. tcp/0.0.0.0:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Disable multicast scouting (peers then need --connect or --listen).
    #[arg(long)]
    pub no_multicast: bool,
}

impl ZenohArgs {
    /// The zenoh configuration: the file (or zenoh's defaults), then each option on top.
    pub fn to_config(&self) -> Result<zenoh::Config> {
        let mut config = match &self.zenoh_config {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(crate::zenoh_error)
                .with_context(|| format!("reading zenoh config {}", path.display()))?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| -> Result<()> {
            config.insert_json5(key, &value).map_err(|e| {
                // zenoh's own error is a parser dump; say what is wrong instead.
                let json = serde_json::from_str::<serde_json::Value>(&value).is_ok();
                if json {
                    anyhow::anyhow!(
                        "zenoh refuses {value} for the key {key:?}: {}",
                        parser_message(&e.to_string())
                    )
                } else {
                    anyhow::anyhow!(
                        "zenoh config {key:?}: {value:?} is not a JSON5 value (a string needs \
                         quotes: --cfg '{key}:\"{value}\"')"
                    )
                }
            })
        };
        if let Some(mode) = self.mode.and_then(|m| m.to_possible_value()) {
            set("mode", format!("\"{}\"", mode.get_name()))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", serde_json::to_string(&self.connect)?)?;
        }
        if !self.listen.is_empty() {
            set("listen/endpoints", serde_json::to_string(&self.listen)?)?;
        }
        if self.no_multicast {
            set("scouting/multicast/enabled", "false".into())?;
        }
        for kv in &self.cfg {
            let Some((key, value)) = kv.split_once(':') else {
                bail!("--cfg expects KEY:VALUE, got {kv:?}");
            };
            set(key, value.to_string())?;
        }
        Ok(config)
    }

    /// The configuration of a short-lived tool (`status`, `config`, `reset`, `home`):
    /// [`ZenohArgs::to_config`], listening nowhere unless `--listen` (or the file, or
    /// `--cfg`) says otherwise. The tool then connects to the nodes it scouts and they
    /// do not connect back at the same moment — the race after which a planner logged
    /// "Error syncing transport" for every `convey-planner config`.
    pub fn to_tool_config(&self) -> Result<zenoh::Config> {
        let mut config = self.to_config()?;
        let listens = self.zenoh_config.is_some()
            || !self.listen.is_empty()
            || self.cfg.iter().any(|kv| kv.starts_with("listen"));
        if !listens {
            config
                .insert_json5("listen/endpoints", "[]")
                .map_err(crate::zenoh_error)?;
        }
        Ok(config)
    }

    /// Opens a zenoh session with [`ZenohArgs::to_config`].
    pub async fn open(&self) -> Result<zenoh::Session> {
        let config = self.to_config()?;
        zenoh::open(config)
            .await
            .map_err(crate::zenoh_error)
            .context("opening the zenoh session")
    }
}

/// The message inside zenoh's `Json5Err(Message { msg: "…", location: … }) at <source
/// path>`, or the text's first line without the source location.
fn parser_message(text: &str) -> String {
    if let Some(rest) = text.split_once("msg: \"").map(|(_, r)| r)
        && let Some((msg, _)) = rest.split_once("\", location")
    {
        return msg.replace("\\`", "`");
    }
    let first = text.lines().next().unwrap_or("");
    let first = first.split(" at /").next().unwrap_or(first).trim();
    // A bare serde value, e.g. `Str("unknown key")`: its words.
    first
        .strip_prefix("Str(\"")
        .and_then(|r| r.strip_suffix("\")"))
        .unwrap_or(first)
        .to_string()
}

/// The options of every node program: zenoh, the robot id, the config file.
#[derive(Clone, Debug, Args)]
pub struct NodeArgs {
    /// Where and how to talk.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Robot id: namespaces every key (`convey/<robot_id>/...`).
    #[arg(long, default_value = "ur10", value_parser = clap::value_parser!(RobotId))]
    pub robot_id: RobotId,
    /// The node's TOML configuration file (unknown keys are rejected).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the default configuration as TOML and exit.
    #[arg(long)]
    pub show_default_config: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_cfg(kv: &str) -> String {
        let args = ZenohArgs {
            cfg: vec![kv.into()],
            ..ZenohArgs::default()
        };
        format!("{:#}", args.to_config().unwrap_err())
    }

    #[test]
    fn a_bad_cfg_value_is_one_line_that_says_how_to_write_it() {
        let e = with_cfg("mode:peer");
        assert_eq!(
            e,
            r#"zenoh config "mode": "peer" is not a JSON5 value (a string needs quotes: --cfg 'mode:"peer"')"#
        );
        let e = with_cfg(r#"mode:"sideways""#);
        assert_eq!(
            e,
            r#"zenoh refuses "sideways" for the key "mode": unknown variant `sideways`, expected one of `router`, `peer`, `client`"#
        );
        assert!(!e.contains('\n') && !e.contains(".cargo"), "{e}");
        // A key zenoh does not have: its words, not a serde dump (`Str("unknown key")`).
        let e = with_cfg("nosuch/key:1");
        assert_eq!(
            e,
            r#"zenoh refuses 1 for the key "nosuch/key": unknown key"#
        );
        // A config file that is missing: the cause, not zenoh's source location.
        let e = format!(
            "{:#}",
            ZenohArgs {
                zenoh_config: Some("/nonexistent/zenoh.json5".into()),
                ..ZenohArgs::default()
            }
            .to_config()
            .unwrap_err()
        );
        assert!(e.contains("No such file") && !e.contains(".cargo"), "{e}");
        assert!(
            ZenohArgs {
                cfg: vec![r#"mode:"peer""#.into()],
                ..ZenohArgs::default()
            }
            .to_config()
            .is_ok()
        );
    }
}
