//! Where a node sends its rerun recording: `--rerun off|save:PATH|spawn|connect[:URL]`,
//! and the command-line options every recording node shares.

use convey_arm::ArmModel;
use convey_protocol::keys::RobotId;
use std::path::PathBuf;

/// `--rerun`: taken by every node that records.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct RecordingArgs {
    /// rerun recording: off, save:PATH (an .rrd file), spawn (a viewer) or
    /// connect[:URL] (a running viewer, default rerun+http://127.0.0.1:9876/proxy).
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
}

impl std::str::FromStr for RerunTarget {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "off" => Ok(RerunTarget::Off),
            "spawn" => Ok(RerunTarget::Spawn),
            "connect" => Ok(RerunTarget::Connect(None)),
            _ => {
                if let Some(path) = s.strip_prefix("save:") {
                    if path.is_empty() {
                        return Err("save: needs a file path, e.g. save:runs/demo.rrd".into());
                    }
                    Ok(RerunTarget::Save(PathBuf::from(path)))
                } else if let Some(url) = s.strip_prefix("connect:") {
                    if !url.starts_with("rerun+http://") && !url.starts_with("rerun+https://") {
                        return Err(format!(
                            "connect: expects a rerun URL like rerun+http://127.0.0.1:9876/proxy, got {url:?}"
                        ));
                    }
                    Ok(RerunTarget::Connect(Some(url.to_string())))
                } else {
                    Err(format!(
                        "expected off, save:PATH, spawn or connect[:URL], got {s:?}"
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
        for bad in ["", "save:", "connect:http://x", "file.rrd", "Spawn"] {
            assert!(bad.parse::<RerunTarget>().is_err(), "{bad}");
        }
    }
}
