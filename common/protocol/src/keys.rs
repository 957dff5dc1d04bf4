//! Every zenoh key expression convey uses, built in one place and namespaced by robot
//! id: `convey/<robot_id>/...`. Robot ids are validated so that no id can split a key
//! (`/`) or act as a wildcard (`*`, `$`, `?`, `#`).

use serde::{Deserialize, Serialize};
use std::fmt;
use strum::{EnumIter, EnumString, IntoStaticStr};
use thiserror::Error;

/// A robot id that cannot namespace keys.
#[derive(Debug, Error, PartialEq)]
#[error("invalid robot id {id:?}: {reason}")]
pub struct RobotIdError {
    /// The id given.
    pub id: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

/// A robot id: 1–64 characters from `A–Z a–z 0–9 _ - .`, not starting with `.`.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct RobotId(String);

impl RobotId {
    /// Checks `id`: 1–64 characters of `A–Z a–z 0–9 _ - .`.
    pub fn new(id: impl Into<String>) -> Result<Self, RobotIdError> {
        let id = id.into();
        let reason = if id.is_empty() {
            Some("must not be empty")
        } else if id.len() > 64 {
            Some("at most 64 characters")
        } else if id.starts_with('.') {
            Some("must not start with '.'")
        } else if !id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        {
            Some("only letters, digits, '_', '-' and '.' are allowed (no '/', wildcards or spaces)")
        } else {
            None
        };
        match reason {
            Some(reason) => Err(RobotIdError { id, reason }),
            None => Ok(RobotId(id)),
        }
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for RobotId {
    type Error = RobotIdError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        RobotId::new(s)
    }
}

impl From<RobotId> for String {
    fn from(id: RobotId) -> String {
        id.0
    }
}

impl std::str::FromStr for RobotId {
    type Err = RobotIdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RobotId::new(s)
    }
}

impl fmt::Display for RobotId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The kinds of node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, IntoStaticStr, EnumString, EnumIter)]
#[strum(serialize_all = "lowercase")]
pub enum Node {
    /// The operator station.
    Operator,
    /// The planner service that commands the arm (one per robot id).
    Planner,
    /// The executor next to the arm.
    Robot,
    /// A planner waiting to take the robot over if its planner dies (`--failover`);
    /// it commands nothing until it holds the `planner` token itself.
    Standby,
}

impl Node {
    /// The name in keys (`alive/<name>`) and logs.
    pub fn name(&self) -> &'static str {
        self.into()
    }
}

/// One robot or all of them: what a watcher (the dashboard) subscribes to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Robots {
    /// One robot id.
    One(RobotId),
    /// Every robot id (`*`).
    All,
}

impl std::str::FromStr for Robots {
    type Err = RobotIdError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "*" {
            Ok(Robots::All)
        } else {
            RobotId::new(s).map(Robots::One)
        }
    }
}

impl Robots {
    fn root(&self) -> String {
        match self {
            Robots::One(id) => format!("convey/{}", id.as_str()),
            Robots::All => "convey/*".into(),
        }
    }

    /// The planner statuses of these robots.
    pub fn planner_status(&self) -> String {
        format!("{}/planner/status", self.root())
    }

    /// Their robot states.
    pub fn robot_state(&self) -> String {
        format!("{}/robot/state", self.root())
    }

    /// Their executor statuses.
    pub fn robot_status(&self) -> String {
        format!("{}/robot/status", self.root())
    }

    /// Their nodes' liveliness tokens.
    pub fn alive(&self) -> String {
        format!("{}/alive/*/*", self.root())
    }
}

/// The robot a convey key belongs to (`convey/<robot id>/...`).
pub fn robot_of_key(key: &str) -> Option<RobotId> {
    let rest = key.strip_prefix("convey/")?;
    let id = rest.split('/').next()?;
    RobotId::new(id).ok()
}

/// The key expressions of one robot.
#[derive(Clone, Debug)]
pub struct Keys {
    robot: RobotId,
    root: String,
}

impl Keys {
    /// The keys of `robot`.
    pub fn new(robot: &RobotId) -> Self {
        Keys {
            robot: robot.clone(),
            root: format!("convey/{}", robot.as_str()),
        }
    }

    /// The robot whose keys these are.
    pub fn robot_id(&self) -> &RobotId {
        &self.robot
    }

    /// Operator → planner: binary [`crate::wire::OperatorCommand`].
    pub fn operator_command(&self) -> String {
        format!("{}/operator/command", self.root)
    }

    /// Planner → executor: binary [`crate::wire::ExecutorCommand`].
    pub fn executor_command(&self) -> String {
        format!("{}/executor/command", self.root)
    }

    /// Executor → everyone: binary [`crate::wire::RobotState`].
    pub fn robot_state(&self) -> String {
        format!("{}/robot/state", self.root)
    }

    /// Executor → everyone: JSON counters (accepted / bad / stale commands), 5 Hz.
    pub fn robot_status(&self) -> String {
        format!("{}/robot/status", self.root)
    }

    /// Executor queryable: move the (simulated) arm back to its start pose.
    pub fn robot_home(&self) -> String {
        format!("{}/robot/home", self.root)
    }

    /// Planner → everyone: JSON [`crate::status::PlannerStatus`].
    pub fn planner_status(&self) -> String {
        format!("{}/planner/status", self.root)
    }

    /// Planner queryable: read the running configuration (JSON).
    pub fn planner_config(&self) -> String {
        format!("{}/planner/config", self.root)
    }

    /// Planner queryable: change the configuration live (a JSON request). A key of its
    /// own, so that access control can give changes their own identity.
    pub fn planner_config_change(&self) -> String {
        format!("{}/planner/config/change", self.root)
    }

    /// The commanding planner's live configuration (JSON, as `planner/config` replies
    /// it, with its generation), published at each change and every second: how a
    /// standby planner keeps it.
    pub fn planner_config_live(&self) -> String {
        format!("{}/planner/config/live", self.root)
    }

    /// Study session → station: JSON [`crate::prompt::StudyPrompt`], what the operator
    /// is asked to do now.
    pub fn study_prompt(&self) -> String {
        format!("{}/study/prompt", self.root)
    }

    /// Station → study session: JSON [`crate::prompt::StudyReady`], the participant
    /// pressed the ready button on a step that waits for it.
    pub fn study_ready(&self) -> String {
        format!("{}/study/ready", self.root)
    }

    /// Executor queryable: hold the arm at rest (`{"hold": true, "reason": …}`) or
    /// let it move again (`{"hold": false}`); see [`crate::hold::HoldRequest`].
    pub fn robot_hold(&self) -> String {
        format!("{}/robot/hold", self.root)
    }

    /// Planner queryable: start a new interaction (belief back to the prior).
    pub fn planner_reset(&self) -> String {
        format!("{}/planner/reset", self.root)
    }

    /// Liveliness tokens of one kind of node: `alive/<kind>/<instance>`, matched here
    /// whatever the instance.
    pub fn alive(&self, node: Node) -> String {
        format!("{}/alive/{}/*", self.root, node.name())
    }

    /// The liveliness token of one node: its kind and its instance (an
    /// [`Instance`]'s key chunk), so that two nodes of one kind on one robot id are
    /// told apart, and ranked.
    pub fn alive_instance(&self, node: Node, instance: &str) -> String {
        format!("{}/alive/{}/{instance}", self.root, node.name())
    }

    /// All liveliness tokens of this robot.
    pub fn alive_any(&self) -> String {
        format!("{}/alive/*/*", self.root)
    }

    /// Which node (kind and instance) a liveliness key belongs to.
    pub fn node_of_alive_key<'k>(&self, key: &'k str) -> Option<(Node, &'k str)> {
        let rest = key.strip_prefix(&self.root)?.strip_prefix("/alive/")?;
        let (kind, instance) = rest.split_once('/')?;
        (!instance.is_empty() && !instance.contains('/'))
            .then_some(())
            .and(kind.parse().ok())
            .map(|node| (node, instance))
    }
}

/// A node's instance in its liveliness key: when it declared itself (ns since the
/// Unix epoch, on its host's clock) and its zenoh session id, written
/// `<since as 16 hex digits>-<zid>`. Instances rank by `since`, then by zid, so every
/// node that sees two of a kind agrees which came first: one arm takes one planner
/// and one executor, and the later one gives way. A key chunk of another form (an
/// older release's bare zid) reads as `since` 0: it ranks first.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Instance {
    /// When the node declared itself (ns since the Unix epoch).
    pub since_ns: u64,
    /// Its zenoh session id.
    pub zid: String,
}

impl Instance {
    /// The instance of session `zid` declaring itself at `since_ns`.
    pub fn new(since_ns: u64, zid: impl Into<String>) -> Instance {
        Instance {
            since_ns,
            zid: zid.into(),
        }
    }

    /// Its chunk of the liveliness key.
    pub fn key_chunk(&self) -> String {
        format!("{:016x}-{}", self.since_ns, self.zid)
    }

    /// Reads a key chunk (never fails: see the type).
    pub fn parse(chunk: &str) -> Instance {
        chunk
            .split_once('-')
            .filter(|(since, _)| since.len() == 16)
            .and_then(|(since, zid)| Some(Instance::new(u64::from_str_radix(since, 16).ok()?, zid)))
            .unwrap_or_else(|| Instance::new(0, chunk))
    }
}

impl std::fmt::Display for Instance {
    /// The zid and, when known, the UTC time of day it declared itself.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.since_ns == 0 {
            return write!(f, "{}", self.zid);
        }
        let ms = self.since_ns / 1_000_000;
        let (h, m, s, ms) = (
            (ms / 3_600_000) % 24,
            (ms / 60_000) % 60,
            (ms / 1000) % 60,
            ms % 1000,
        );
        write!(
            f,
            "{} (up since {h:02}:{m:02}:{s:02}.{ms:03} UTC)",
            self.zid
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instances_rank_by_when_they_declared_themselves_then_by_zid() {
        let a = Instance::new(1_700_000_000_000_000_000, "f00d");
        let b = Instance::new(1_700_000_000_000_000_001, "0001");
        let c = Instance::new(1_700_000_000_000_000_001, "0002");
        assert!(a < b && b < c);
        for i in [&a, &b, &c] {
            assert_eq!(Instance::parse(&i.key_chunk()), *i);
        }
        // The chunks sort as the instances do.
        assert!(a.key_chunk() < b.key_chunk() && b.key_chunk() < c.key_chunk());
        // An older release's bare zid ranks first.
        let old = Instance::parse("a1b2c3");
        assert_eq!(old, Instance::new(0, "a1b2c3"));
        assert!(old < a);
        assert_eq!(Instance::parse("xyz-123").since_ns, 0);
        assert!(a.to_string().starts_with("f00d (up since "), "{a}");
        let keys = Keys::new(&RobotId::new("ur10").unwrap());
        let key = keys.alive_instance(Node::Planner, &a.key_chunk());
        assert_eq!(
            keys.node_of_alive_key(&key)
                .map(|(n, i)| (n, Instance::parse(i))),
            Some((Node::Planner, a))
        );
    }

    #[test]
    fn a_watcher_takes_one_robot_or_all_and_reads_the_robot_of_a_key() {
        assert_eq!("*".parse::<Robots>(), Ok(Robots::All));
        assert_eq!(Robots::All.planner_status(), "convey/*/planner/status");
        let one: Robots = "ur10-a".parse().unwrap();
        assert_eq!(one.robot_state(), "convey/ur10-a/robot/state");
        assert!("a/b".parse::<Robots>().is_err());
        assert_eq!(
            robot_of_key("convey/cell-3/planner/status").map(|r| r.as_str().to_string()),
            Some("cell-3".to_string())
        );
        assert_eq!(robot_of_key("other/cell-3/x"), None);
        assert_eq!(robot_of_key("convey/*/x"), None);
    }

    #[test]
    fn ids_cannot_split_or_widen_a_key() {
        for bad in [
            "",
            "a/b",
            "*",
            "ur10 left",
            "a$b",
            "x?",
            "#",
            ".hidden",
            &"x".repeat(65),
        ] {
            assert!(RobotId::new(bad).is_err(), "{bad:?} accepted");
        }
        let id = RobotId::new("ur10-left.1").unwrap();
        let keys = Keys::new(&id);
        assert_eq!(keys.planner_status(), "convey/ur10-left.1/planner/status");
        assert_eq!(
            keys.node_of_alive_key(&keys.alive_instance(Node::Robot, "a1b2")),
            Some((Node::Robot, "a1b2"))
        );
        assert_eq!(
            keys.node_of_alive_key("convey/other/alive/robot/a1b2"),
            None
        );
        assert_eq!(
            keys.node_of_alive_key("convey/ur10-left.1/alive/robot"),
            None
        );
        assert_eq!(
            keys.node_of_alive_key("convey/ur10-left.1/alive/arm/a1b2"),
            None
        );
        assert!(serde_json::from_str::<RobotId>(r#""a/b""#).is_err());
    }
}
