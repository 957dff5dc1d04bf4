//! Where a node sends its rerun recording:
//! `--rerun off|save:PATH|spawn|connect[:URL]|serve[:ADDR:PORT]`, and the
//! command-line options every recording node shares.

use convey_arm::ArmModel;
use convey_protocol::keys::RobotId;
use std::path::PathBuf;

/// `--rerun`: taken by every node that records.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct RerunArgs {
    /// rerun recording: off, save:PATH (an .rrd file), spawn (a viewer),
    /// connect[:URL] (a running viewer, default rerun+http://127.0.0.1:9876/proxy) or
    /// serve[:ADDR:PORT] (host a gRPC server any number of viewers connect to,
    /// default 127.0.0.1:9877; 9876 is a local viewer's own).
    #[arg(long, default_value = "off", value_name = "TARGET")]
    pub rerun: RerunTarget,
}

/// `--rerun-arm`: the arm drawn by a node that does not drive one (planner, station);
/// the executor draws the arm it drives.
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct DrawnArmArgs {
    /// The arm drawn in the rerun view.
    #[arg(long, value_enum, default_value = "ur10")]
    pub rerun_arm: ArmModel,
}

impl Default for DrawnArmArgs {
    fn default() -> Self {
        DrawnArmArgs {
            rerun_arm: ArmModel::Ur10,
        }
    }
}

/// The rerun recording id: the nodes of one robot streaming to one viewer share
/// `convey-<robot_id>`, so they land in one recording.
pub fn recording_id(robot_id: &RobotId) -> String {
    format!("convey-{robot_id}")
}

/// Where a node's recording goes.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum RerunTarget {
    /// No recording.
    #[default]
    Off,
    /// Write an `.rrd` file.
    Save(PathBuf),
    /// Start a viewer (`rerun` on PATH) and stream to it.
    Spawn,
    /// Stream to a running viewer; `None` is rerun's default gRPC URL.
    Connect(Option<String>),
    /// Host rerun's gRPC server at this address: viewers connect to
    /// `rerun+http://ADDR:PORT/proxy`, as many as like, late ones get what is buffered.
    Serve(std::net::SocketAddr),
}

/// Where `serve` binds unless told otherwise: this machine only (reach it from
/// another through an SSH tunnel).
pub const DEFAULT_SERVE: std::net::SocketAddr =
    std::net::SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 9877);

impl RerunTarget {
    /// The URL a viewer opens for a served recording.
    pub fn viewer_url(addr: std::net::SocketAddr) -> String {
        format!("rerun+http://{addr}/proxy")
    }
}

/// The command-line form: `"save:x.rrd".parse::<RerunTarget>()?.to_string()` is
/// `save:x.rrd` again, so messages quote what the user typed.
impl std::fmt::Display for RerunTarget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RerunTarget::Off => f.write_str("off"),
            RerunTarget::Save(path) => write!(f, "save:{}", path.display()),
            RerunTarget::Spawn => f.write_str("spawn"),
            RerunTarget::Connect(None) => f.write_str("connect"),
            RerunTarget::Connect(Some(url)) => write!(f, "connect:{url}"),
            RerunTarget::Serve(addr) => write!(f, "serve:{addr}"),
        }
    }
}

impl std::str::FromStr for RerunTarget {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "off" => Ok(RerunTarget::Off),
            "spawn" => Ok(RerunTarget::Spawn),
            "connect" => Ok(RerunTarget::Connect(None)),
            "serve" => Ok(RerunTarget::Serve(DEFAULT_SERVE)),
            _ => {
                if let Some(path) = s.strip_prefix("save:") {
                    if path.is_empty() {
                        return Err("save: needs a file path, e.g. save:runs/demo.rrd".into());
                    }
                    Ok(RerunTarget::Save(PathBuf::from(path)))
                } else if let Some(addr) = s.strip_prefix("serve:") {
                    addr.parse().map(RerunTarget::Serve).map_err(|_| {
                        format!("serve: expects ADDR:PORT, e.g. serve:127.0.0.1:9877, got {addr:?}")
                    })
                } else if let Some(url) = s.strip_prefix("connect:") {
                    if !url.starts_with("rerun+http://") && !url.starts_with("rerun+https://") {
                        return Err(format!(
                            "connect: expects a rerun URL like rerun+http://127.0.0.1:9876/proxy, got {url:?}"
                        ));
                    }
                    Ok(RerunTarget::Connect(Some(url.to_string())))
                } else {
                    Err(format!(
                        "expected off, save:PATH, spawn, connect[:URL] or serve[:ADDR:PORT], got {s:?}"
                    ))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_prints_as_it_is_typed() {
        for typed in [
            "off",
            "spawn",
            "connect",
            "connect:rerun+http://10.0.0.2:9876/proxy",
            "save:runs/a.rrd",
            "serve:0.0.0.0:9000",
        ] {
            let target: RerunTarget = typed.parse().unwrap();
            assert_eq!(target.to_string(), typed);
        }
    }

    #[test]
    fn targets_parse_and_bad_ones_are_refused() {
        assert_eq!("off".parse(), Ok(RerunTarget::Off));
        assert_eq!("spawn".parse(), Ok(RerunTarget::Spawn));
        assert_eq!("connect".parse(), Ok(RerunTarget::Connect(None)));
        assert_eq!(
            "save:runs/a.rrd".parse(),
            Ok(RerunTarget::Save(PathBuf::from("runs/a.rrd")))
        );
        assert_eq!(
            "connect:rerun+http://10.0.0.2:9876/proxy".parse(),
            Ok(RerunTarget::Connect(Some(
                "rerun+http://10.0.0.2:9876/proxy".into()
            )))
        );
        assert_eq!("serve".parse(), Ok(RerunTarget::Serve(DEFAULT_SERVE)));
        assert_eq!(
            "serve:0.0.0.0:9000".parse(),
            Ok(RerunTarget::Serve("0.0.0.0:9000".parse().unwrap()))
        );
        for bad in [
            "",
            "save:",
            "connect:http://x",
            "file.rrd",
            "Spawn",
            "serve:",
            "serve:host",
        ] {
            assert!(bad.parse::<RerunTarget>().is_err(), "{bad}");
        }
    }
}
