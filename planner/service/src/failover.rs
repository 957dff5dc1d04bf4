//! `--failover`: planner processes that share robots, each robot commanded by exactly
//! one of them at a time.
//!
//! The commanding planner of a robot is the one holding its `alive/planner` token (the
//! token every planner declares). A failover planner starts as a standby (an
//! `alive/standby` token) and claims a robot once no planner token has been seen for
//! it: it declares the planner token, waits [`SETTLE`] for a rival claim, and then
//! commands with a fresh belief ([`Service::take_command`]). Two simultaneous claims
//! are settled by rank — the lower zenoh session id keeps the robot, the other
//! yields — before either has commanded. A planner never pre-empts a live one: a
//! standby that arrives, or returns, waits for the robot to lose its planner.
//!
//! A planner that dies loses its token when its zenoh session does: at once when the
//! process exits or is killed (its connections close), after zenoh's lease (10 s by
//! default) when its host or network goes away. The executor stops following it as
//! soon as the token goes (see `convey-robot`), so the takeover is detection +
//! [`SETTLE`] + at most [`STEP`].

use crate::service::Service;
use anyhow::Result;
use convey_node::PeerView;
use convey_protocol::keys::{Keys, Node};
use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often claims are looked at.
pub const STEP: Duration = Duration::from_millis(20);
/// How long a claim waits for a rival's before commanding: far longer than a
/// liveliness token takes to travel through a router.
pub const SETTLE: Duration = Duration::from_millis(150);
/// How long after a robot is added its existing planner tokens have surely arrived
/// (its liveliness watch's history), before it is claimed.
const DISCOVERY: Duration = Duration::from_millis(500);

/// Where one robot's claim stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Claim {
    /// Another planner commands the robot (or none has been looked for yet).
    Standby,
    /// The planner token is declared since then; no command yet.
    Claiming(Instant),
    /// This planner commands the robot.
    Commanding,
}

/// What a claim does next, given the rivals' tokens.
#[derive(Debug, PartialEq, Eq)]
enum Action {
    Wait,
    Claim,
    Command,
    Yield,
}

/// One step of a claim: `seen` are the planner instances of the robot (this one's,
/// `own`, is not a rival); `settled` whether [`SETTLE`] has passed since the claim
/// (Claiming only), and `discovered` whether start-up discovery is over.
fn decide(
    claim: Claim,
    own: &str,
    seen: &BTreeSet<String>,
    settled: bool,
    discovered: bool,
) -> Action {
    let mut rivals = seen.iter().filter(|instance| *instance != own);
    let alone = rivals.clone().next().is_none();
    let outranked = rivals.any(|other| other.as_str() < own);
    match claim {
        Claim::Standby if alone && discovered => Action::Claim,
        Claim::Standby => Action::Wait,
        Claim::Claiming(_) | Claim::Commanding if outranked => Action::Yield,
        Claim::Claiming(_) if settled => Action::Command,
        Claim::Claiming(_) | Claim::Commanding => Action::Wait,
    }
}

struct Robot {
    service: Arc<Service>,
    keys: Keys,
    /// What the robot's planner's liveliness watch sees.
    peers: PeerView,
    /// When it was added (its watch's history arrives after).
    added: Instant,
    claim: Claim,
    /// This planner's token for the robot: `standby` while standing by, `planner`
    /// while claiming or commanding.
    token: Option<zenoh::liveliness::LivelinessToken>,
}

/// The claims of every robot this process serves with `--failover`.
pub struct Failover {
    session: zenoh::Session,
    own: String,
    robots: Vec<Robot>,
}

impl Failover {
    /// Claims made through `session`.
    pub fn new(session: &zenoh::Session) -> Failover {
        Failover {
            session: session.clone(),
            own: session.zid().to_string(),
            robots: Vec::new(),
        }
    }

    /// Adds a robot whose planner stands by, with the commanding planner's live
    /// configuration if one answers; `peers` is what its planner's liveliness watch
    /// sees.
    pub async fn add(&mut self, service: Arc<Service>, peers: PeerView) -> Result<()> {
        let keys = Keys::new(service.robot_id());
        let token = token(&self.session, &self.own, &keys, Node::Standby).await?;
        take_live_config(&self.session, &keys, &service).await;
        self.robots.push(Robot {
            keys,
            service,
            peers,
            added: Instant::now(),
            claim: Claim::Standby,
            token: Some(token),
        });
        Ok(())
    }

    /// How many robots this process commands, of how many it serves.
    pub fn commanding(&self) -> (usize, usize) {
        let n = self
            .robots
            .iter()
            .filter(|r| r.claim == Claim::Commanding)
            .count();
        (n, self.robots.len())
    }

    /// Moves every claim on (call every [`STEP`]).
    pub async fn step(&mut self) {
        let now = Instant::now();
        for robot in &mut self.robots {
            let settled =
                matches!(robot.claim, Claim::Claiming(at) if now.duration_since(at) >= SETTLE);
            let discovered = now.duration_since(robot.added) >= DISCOVERY;
            // Decided on the watch's set in place (no copy every step), not across the
            // awaits below.
            let (action, outranking) = robot.peers.with_instances(Node::Planner, |instances| {
                let action = decide(robot.claim, &self.own, instances, settled, discovered);
                let outranking = (action == Action::Yield)
                    .then(|| instances.iter().next().cloned())
                    .flatten();
                (action, outranking)
            });
            match action {
                Action::Wait => {}
                Action::Claim => {
                    match token(&self.session, &self.own, &robot.keys, Node::Planner).await {
                        Ok(token) => {
                            tracing::info!(
                                "robot {} has no planner: claiming it",
                                robot.service.robot_id()
                            );
                            robot.token = Some(token);
                            robot.claim = Claim::Claiming(now);
                        }
                        Err(e) => tracing::warn!("{e:#}"),
                    }
                }
                Action::Command => {
                    robot.service.take_command();
                    robot.claim = Claim::Commanding;
                }
                Action::Yield => {
                    robot.service.yield_command();
                    robot.token = token(&self.session, &self.own, &robot.keys, Node::Standby)
                        .await
                        .inspect_err(|e| tracing::warn!("{e:#}"))
                        .ok();
                    take_live_config(&self.session, &robot.keys, &robot.service).await;
                    tracing::warn!(
                        "robot {}: planner {} outranks this one ({}); standing by",
                        robot.service.robot_id(),
                        outranking.as_deref().unwrap_or("?"),
                        self.own
                    );
                    robot.claim = Claim::Standby;
                }
            }
        }
    }
}

/// How long a standby waits for the commanding planner's configuration.
const CONFIG_WAIT: Duration = Duration::from_secs(1);

/// Asks the robot's commanding planner for its live configuration and takes it (no
/// commanding planner, no reply: the standby keeps its own). Live changes after this
/// reach the standby directly.
async fn take_live_config(session: &zenoh::Session, keys: &Keys, service: &Service) {
    let Ok(replies) = session
        .get(keys.planner_config())
        .timeout(CONFIG_WAIT)
        .await
    else {
        return;
    };
    // The standby's own queryable drops the query unanswered; only a commander replies.
    while let Ok(reply) = replies.recv_async().await {
        let Ok(sample) = reply.result() else { continue };
        let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
        match service.adopt_config(&text) {
            Ok(()) => tracing::info!(
                "robot {}: took the commanding planner's live configuration",
                keys.robot_id()
            ),
            Err(e) => tracing::warn!(
                "robot {}: the commanding planner's configuration was not taken: {e}",
                keys.robot_id()
            ),
        }
        return;
    }
}

/// Declares `own`'s token of kind `node` for the robot of `keys`.
async fn token(
    session: &zenoh::Session,
    own: &str,
    keys: &Keys,
    node: Node,
) -> Result<zenoh::liveliness::LivelinessToken> {
    session
        .liveliness()
        .declare_token(keys.alive_instance(node, own))
        .await
        .map_err(|e| {
            anyhow::anyhow!(
                "robot {}: declaring its {} token: {e}",
                keys.robot_id(),
                node.name()
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(instances: &[&str]) -> BTreeSet<String> {
        instances.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_standby_claims_only_a_robot_without_a_planner_once_discovery_is_over() {
        let claiming = Claim::Claiming(Instant::now());
        assert_eq!(
            decide(Claim::Standby, "b", &set(&[]), false, false),
            Action::Wait
        );
        assert_eq!(
            decide(Claim::Standby, "b", &set(&[]), false, true),
            Action::Claim
        );
        // Whoever holds the robot, higher rank or lower, is never pre-empted.
        assert_eq!(
            decide(Claim::Standby, "b", &set(&["c"]), false, true),
            Action::Wait
        );
        assert_eq!(
            decide(Claim::Standby, "b", &set(&["a"]), false, true),
            Action::Wait
        );
        assert_eq!(decide(claiming, "b", &set(&[]), false, true), Action::Wait);
        assert_eq!(
            decide(claiming, "b", &set(&[]), true, true),
            Action::Command
        );
    }

    #[test]
    fn of_two_claims_the_lower_session_keeps_the_robot() {
        let claiming = Claim::Claiming(Instant::now());
        assert_eq!(
            decide(claiming, "b", &set(&["a"]), false, true),
            Action::Yield
        );
        assert_eq!(
            decide(claiming, "b", &set(&["a"]), true, true),
            Action::Yield
        );
        assert_eq!(
            decide(claiming, "a", &set(&["b"]), true, true),
            Action::Command
        );
        assert_eq!(
            decide(Claim::Commanding, "b", &set(&["a"]), true, true),
            Action::Yield
        );
        assert_eq!(
            decide(Claim::Commanding, "a", &set(&["b"]), true, true),
            Action::Wait
        );
    }
}
