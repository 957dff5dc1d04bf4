//! `--failover`: planner processes that share robots, each robot commanded by exactly
//! one of them at a time.
//!
//! The commanding planner of a robot is the one holding its `alive/planner` token (the
//! token every planner declares). A failover planner starts as a standby (an
//! `alive/standby` token) and claims a robot once no planner token has been seen for
//! it: it declares the planner token, waits [`SETTLE`] for a rival claim, and then
//! commands with a fresh belief ([`PlannerHandle::take_command`]). Two simultaneous claims
//! are settled by rank — the planner token declared first (then the lower zenoh
//! session id, [`Instance`]) keeps the robot, the other yields — before either has
//! commanded; the rank is the one every exclusive planner uses, so a claim and a
//! planner started by hand settle the same way. A planner never pre-empts a live
//! one: a standby that arrives, or returns, waits for the robot to lose its planner.
//!
//! A planner that dies loses its token when its zenoh session does: at once when the
//! process exits or is killed (its connections close), after zenoh's lease (10 s by
//! default) when its host or network goes away. The executor stops following it as
//! soon as the token goes (see `convey-robot`), so the takeover is detection +
//! [`SETTLE`] + at most [`STEP`].

use crate::service::PlannerHandle;
use anyhow::Result;
use convey_node::PeerView;
use convey_protocol::keys::{Instance, Keys, Node};
use std::collections::BTreeSet;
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

/// One step of a claim: `seen` are the planner instances of the robot (key chunks;
/// this one's claim, `own`, is not a rival); `settled` whether [`SETTLE`] has passed
/// since the claim (Claiming only), and `discovered` whether start-up discovery is
/// over.
fn decide(
    claim: Claim,
    own: Option<&str>,
    seen: &BTreeSet<String>,
    settled: bool,
    discovered: bool,
) -> Action {
    let mut rivals = seen
        .iter()
        .filter(|instance| Some(instance.as_str()) != own);
    let alone = rivals.clone().next().is_none();
    let mine = own.map(Instance::parse);
    let outranked = rivals.any(|other| mine.as_ref().is_some_and(|m| Instance::parse(other) < *m));
    match claim {
        Claim::Standby if alone && discovered => Action::Claim,
        Claim::Standby => Action::Wait,
        Claim::Claiming(_) | Claim::Commanding if outranked => Action::Yield,
        Claim::Claiming(_) if settled => Action::Command,
        Claim::Claiming(_) | Claim::Commanding => Action::Wait,
    }
}

struct Robot {
    service: PlannerHandle,
    keys: Keys,
    /// What the robot's planner's liveliness watch sees.
    peers: PeerView,
    /// When it was added (its watch's history arrives after).
    added: Instant,
    claim: Claim,
    /// The instance (key chunk) of this planner's planner token while it claims or
    /// commands the robot.
    claimed_as: Option<String>,
    /// This planner's token for the robot: `standby` while standing by, `planner`
    /// while claiming or commanding.
    token: Option<zenoh::liveliness::LivelinessToken>,
}

/// The claims of every robot this process serves with `--failover`.
pub struct Failover {
    session: zenoh::Session,
    /// This process's zenoh session id.
    zid: String,
    robots: Vec<Robot>,
}

impl Failover {
    /// Claims made through `session`.
    pub fn new(session: &zenoh::Session) -> Failover {
        Failover {
            session: session.clone(),
            zid: session.zid().to_string(),
            robots: Vec::new(),
        }
    }

    /// Adds a robot whose planner stands by: it takes the commanding planner's live
    /// configuration (if the robot has one), then declares its standby token. The
    /// planner follows `planner/config/live` from before it asks (see
    /// `crate::service`), so a change made at any time after the token is up is one it
    /// has. `peers` is what its planner's liveliness watch sees.
    pub async fn add(&mut self, service: PlannerHandle, peers: PeerView) -> Result<()> {
        let keys = Keys::new(service.robot_id());
        let added = Instant::now();
        take_live_config(&self.session, &keys, &service, &peers).await;
        let token = token(&self.session, &self.instance(), &keys, Node::Standby).await?;
        self.robots.push(Robot {
            keys,
            service,
            peers,
            added,
            claim: Claim::Standby,
            claimed_as: None,
            token: Some(token),
        });
        Ok(())
    }

    /// A fresh instance of this process's planner: the key chunk of a token declared
    /// now (see [`Instance`]).
    fn instance(&self) -> String {
        instance_now(&self.zid)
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
            let own = robot.claimed_as.as_deref();
            let (action, outranking) = robot.peers.with_instances(Node::Planner, |instances| {
                let action = decide(robot.claim, own, instances, settled, discovered);
                let outranking = (action == Action::Yield)
                    .then(|| instances.iter().next().cloned())
                    .flatten();
                (action, outranking)
            });
            match action {
                Action::Wait => {}
                Action::Claim => {
                    let instance = instance_now(&self.zid);
                    match token(&self.session, &instance, &robot.keys, Node::Planner).await {
                        Ok(token) => {
                            tracing::info!(
                                "robot {} has no planner: claiming it",
                                robot.service.robot_id()
                            );
                            robot.token = Some(token);
                            robot.claimed_as = Some(instance);
                            robot.claim = Claim::Claiming(now);
                        }
                        Err(e) => tracing::warn!("{}", convey_node::error_chain(&e)),
                    }
                }
                Action::Command => {
                    if let Err(e) = robot.service.take_command() {
                        tracing::error!("{e}");
                        continue;
                    }
                    robot.claim = Claim::Commanding;
                }
                Action::Yield => {
                    if let Err(e) = robot.service.yield_command() {
                        tracing::error!("{e}");
                    }
                    let mine = robot.claimed_as.take().map(|i| Instance::parse(&i));
                    take_live_config(&self.session, &robot.keys, &robot.service, &robot.peers)
                        .await;
                    let standby = instance_now(&self.zid);
                    robot.token = token(&self.session, &standby, &robot.keys, Node::Standby)
                        .await
                        .inspect_err(|e| tracing::warn!("{}", convey_node::error_chain(e)))
                        .ok();
                    tracing::warn!(
                        "robot {}: planner {} came up before this one ({}); standing by",
                        robot.service.robot_id(),
                        outranking
                            .as_deref()
                            .map_or_else(|| "?".to_string(), |i| Instance::parse(i).to_string()),
                        mine.map_or_else(|| self.zid.clone(), |m| m.to_string())
                    );
                    robot.claim = Claim::Standby;
                }
            }
        }
    }
}

/// The key chunk of a token of session `zid` declared now (see [`Instance`]).
fn instance_now(zid: &str) -> String {
    Instance::new(convey_protocol::clock::now_ns(), zid).key_chunk()
}

/// How long a standby asks the commanding planner for its configuration.
const CONFIG_WAIT: Duration = Duration::from_secs(2);

/// How long to wait before asking again when nobody answered.
const CONFIG_RETRY: Duration = Duration::from_millis(50);

/// Asks the robot's commanding planner for its live configuration and takes it. While
/// the robot has a planner (its token is seen) the standby asks again until it
/// answers — its queryable may reach this session after its token — for up to
/// [`CONFIG_WAIT`]; with no planner seen once [`DISCOVERY`] is over, it keeps its
/// own. Live changes after this reach it on `planner/config/live`.
async fn take_live_config(
    session: &zenoh::Session,
    keys: &Keys,
    service: &PlannerHandle,
    peers: &PeerView,
) {
    let started = Instant::now();
    while started.elapsed() < CONFIG_WAIT {
        let left = CONFIG_WAIT.saturating_sub(started.elapsed());
        // Asked of other sessions only: this standby's own queryable, on the same
        // session, would drop the query unanswered — and its late final message was
        // logged as "Received ResponseFinal for unknown Request".
        let get = session
            .get(keys.planner_config())
            .allowed_destination(zenoh::sample::Locality::Remote)
            .timeout(left);
        if let Ok(replies) = get.await {
            // Only a commanding planner replies.
            while let Ok(reply) = replies.recv_async().await {
                let Ok(sample) = reply.result() else { continue };
                let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
                match service.adopt_config(&text).await {
                    Ok(_) => tracing::info!(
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
        let planner_seen = peers.with_instances(Node::Planner, |i| !i.is_empty());
        if !planner_seen && started.elapsed() >= DISCOVERY {
            return;
        }
        tokio::time::sleep(CONFIG_RETRY).await;
    }
    tracing::warn!(
        "robot {}: its planner did not send its configuration within {} s; standing by with \
         this one's own",
        keys.robot_id(),
        CONFIG_WAIT.as_secs()
    );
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
            decide(Claim::Standby, Some("b"), &set(&[]), false, false),
            Action::Wait
        );
        assert_eq!(
            decide(Claim::Standby, Some("b"), &set(&[]), false, true),
            Action::Claim
        );
        // Whoever holds the robot, higher rank or lower, is never pre-empted.
        assert_eq!(
            decide(Claim::Standby, Some("b"), &set(&["c"]), false, true),
            Action::Wait
        );
        assert_eq!(
            decide(Claim::Standby, Some("b"), &set(&["a"]), false, true),
            Action::Wait
        );
        assert_eq!(
            decide(claiming, Some("b"), &set(&[]), false, true),
            Action::Wait
        );
        assert_eq!(
            decide(claiming, Some("b"), &set(&[]), true, true),
            Action::Command
        );
    }

    /// Claims rank by when their tokens were declared, then by session id: the
    /// rank every exclusive planner uses.
    #[test]
    fn of_two_claims_the_one_declared_first_keeps_the_robot() {
        let early = Instance::new(1_000, "ffff").key_chunk();
        let late = Instance::new(2_000, "0000").key_chunk();
        let claiming = Claim::Claiming(Instant::now());
        assert_eq!(
            decide(claiming, Some(&late), &set(&[&early, &late]), true, true),
            Action::Yield
        );
        assert_eq!(
            decide(claiming, Some(&early), &set(&[&early, &late]), true, true),
            Action::Command
        );
        assert_eq!(
            decide(
                Claim::Commanding,
                Some(&early),
                &set(&[&early, &late]),
                true,
                true
            ),
            Action::Wait
        );
    }

    #[test]
    fn of_two_claims_declared_together_the_lower_session_keeps_the_robot() {
        let claiming = Claim::Claiming(Instant::now());
        assert_eq!(
            decide(claiming, Some("b"), &set(&["a"]), false, true),
            Action::Yield
        );
        assert_eq!(
            decide(claiming, Some("b"), &set(&["a"]), true, true),
            Action::Yield
        );
        assert_eq!(
            decide(claiming, Some("a"), &set(&["b"]), true, true),
            Action::Command
        );
        assert_eq!(
            decide(Claim::Commanding, Some("b"), &set(&["a"]), true, true),
            Action::Yield
        );
        assert_eq!(
            decide(Claim::Commanding, Some("a"), &set(&["b"]), true, true),
            Action::Wait
        );
    }
}
