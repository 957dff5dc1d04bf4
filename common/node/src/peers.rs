//! Liveliness of the nodes of one robot id: declares this node's token (kind and
//! instance) and watches everyone's, logging when one comes or goes and, loudly, when
//! a kind has two instances — one arm has one planner and one executor. A planner or
//! executor that finds its kind already up refuses to start. Standby planners
//! (`--failover`) may be many: they command nothing.

use convey_protocol::keys::{Keys, Node};
use convey_protocol::status::Peers;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use strum::IntoEnumIterator;
use thiserror::Error;
use zenoh::sample::SampleKind;

/// How long a starting node listens for another of its kind before it declares itself.
const TAKEN_CHECK: Duration = Duration::from_millis(1500);

/// Why a node did not come up.
#[allow(missing_docs)] // the fields are named in each variant's message
#[derive(Debug, Error)]
pub enum PeerError {
    /// Another node of the same kind already serves this robot id.
    #[error(
        "robot id {robot} already has a {node} (instance {instance}); one arm takes one \
         {node}: stop the other, or give this one another --robot-id (a {node} that has just \
         died stays listed until its zenoh session times out)"
    )]
    Taken {
        robot: String,
        node: &'static str,
        instance: String,
    },
    /// Zenoh refused a declaration.
    #[error("liveliness: {0}")]
    Zenoh(String),
}

/// Instances seen per kind of node (this node's own included).
#[derive(Default)]
struct Seen {
    instances: BTreeMap<&'static str, BTreeSet<String>>,
}

impl Seen {
    fn count(&self, node: Node) -> usize {
        self.instances.get(node.name()).map_or(0, BTreeSet::len)
    }

    fn peers(&self) -> Peers {
        Peers {
            operator: self.count(Node::Operator) > 0,
            planner: self.count(Node::Planner) > 0,
            robot: self.count(Node::Robot) > 0,
            standby: self.count(Node::Standby),
            duplicated: Node::iter()
                .filter(|n| *n != Node::Standby && self.count(*n) > 1)
                .map(|n| n.name().to_string())
                .collect(),
        }
    }
}

/// A shared view of the instances a [`PeerWatch`] sees (its own included), for a
/// part of the node that decides from them (a failover planner's claims).
#[derive(Clone)]
pub struct PeerView(Arc<Mutex<Seen>>);

impl PeerView {
    /// `f` of the instances of `node` up now (an empty set if none, or if a panic
    /// poisoned the view).
    pub fn with_instances<R>(&self, node: Node, f: impl FnOnce(&BTreeSet<String>) -> R) -> R {
        let none = BTreeSet::new();
        let seen = self.0.lock().ok();
        f(seen
            .as_ref()
            .and_then(|s| s.instances.get(node.name()))
            .unwrap_or(&none))
    }
}

/// This node's liveliness token and what it sees of everyone's.
pub struct PeerWatch {
    seen: Arc<Mutex<Seen>>,
    robot: String,
    _token: Option<zenoh::liveliness::LivelinessToken>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl PeerWatch {
    /// Declares this node (`me`) alive and starts watching. With `exclusive`, first
    /// refuses to come up if another node of the same kind is already up.
    pub async fn start(
        session: &zenoh::Session,
        keys: &Keys,
        me: Node,
        exclusive: bool,
    ) -> Result<Self, PeerError> {
        Self::start_notifying(session, keys, me, exclusive, |_| {}).await
    }

    /// Watches without declaring a token: for a node whose token changes with its
    /// role (a failover planner: standby, then planner), declared by its owner.
    pub async fn watch(session: &zenoh::Session, keys: &Keys) -> Result<Self, PeerError> {
        Self::begin(session, keys, None, false, |_| {}).await
    }

    /// As [`PeerWatch::start`], and calls `on_last_gone` (in zenoh's callback: it must
    /// not block) with a kind of node whose last instance has just gone.
    pub async fn start_notifying(
        session: &zenoh::Session,
        keys: &Keys,
        me: Node,
        exclusive: bool,
        on_last_gone: impl Fn(Node) + Send + Sync + 'static,
    ) -> Result<Self, PeerError> {
        Self::begin(session, keys, Some(me), exclusive, on_last_gone).await
    }

    async fn begin(
        session: &zenoh::Session,
        keys: &Keys,
        me: Option<Node>,
        exclusive: bool,
        on_last_gone: impl Fn(Node) + Send + Sync + 'static,
    ) -> Result<Self, PeerError> {
        let err = |e: zenoh::Error| PeerError::Zenoh(e.to_string());
        if let Some(me) = me.filter(|_| exclusive) {
            let replies = session
                .liveliness()
                .get(keys.alive(me))
                .timeout(TAKEN_CHECK)
                .await
                .map_err(err)?;
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result()
                    && let Some((_, instance)) = keys.node_of_alive_key(sample.key_expr().as_str())
                {
                    return Err(PeerError::Taken {
                        robot: keys.robot_id().to_string(),
                        node: me.name(),
                        instance: instance.to_string(),
                    });
                }
            }
        }
        let own = session.zid().to_string();
        let token = match me {
            Some(me) => Some(
                session
                    .liveliness()
                    .declare_token(keys.alive_instance(me, &own))
                    .await
                    .map_err(err)?,
            ),
            None => None,
        };
        let seen = Arc::new(Mutex::new(Seen::default()));
        let shared = seen.clone();
        let callback_keys = keys.clone();
        let subscriber = session
            .liveliness()
            .declare_subscriber(keys.alive_any())
            .history(true)
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let Some((node, instance)) = callback_keys.node_of_alive_key(key) else {
                    return;
                };
                let alive = sample.kind() == SampleKind::Put;
                let last_gone = shared.lock().is_ok_and(|mut seen| {
                    note(
                        &mut seen,
                        &callback_keys,
                        node,
                        instance,
                        alive,
                        instance == own,
                    )
                });
                if last_gone {
                    on_last_gone(node);
                }
            })
            .await
            .map_err(err)?;
        Ok(PeerWatch {
            seen,
            robot: keys.robot_id().to_string(),
            _token: token,
            _subscriber: subscriber,
        })
    }

    /// A view of the instances seen, shared with the watch.
    pub fn view(&self) -> PeerView {
        PeerView(self.seen.clone())
    }

    /// Which nodes' tokens are present now.
    pub fn peers(&self) -> Peers {
        self.seen.lock().map(|s| s.peers()).unwrap_or_default()
    }

    /// The conflict on this robot id in words, if a kind of node is up twice.
    pub fn conflict(&self) -> Option<String> {
        let peers = self.peers();
        (!peers.duplicated.is_empty()).then(|| {
            format!(
                "more than one {} on robot {}",
                peers.duplicated.join(" and more than one "),
                self.robot
            )
        })
    }
}

/// Records one token change and logs it: arrivals and departures at INFO (a
/// shutdown's departures are expected), a second instance of a kind as an error.
/// Returns whether the last instance of the kind has just gone.
fn note(seen: &mut Seen, keys: &Keys, node: Node, instance: &str, alive: bool, own: bool) -> bool {
    let before = seen.count(node);
    let set = seen.instances.entry(node.name()).or_default();
    let changed = if alive {
        set.insert(instance.to_string())
    } else {
        set.remove(instance)
    };
    let after = seen.count(node);
    if !changed || own {
        return false;
    }
    match (before, after) {
        (0, 1) => tracing::info!("{} is up on robot {}", node.name(), keys.robot_id()),
        (1, 0) => tracing::info!("{} is gone from robot {}", node.name(), keys.robot_id()),
        (_, _) if node == Node::Standby => tracing::info!(
            "standby planner {instance} {}; {after} standing by on robot {}",
            if alive { "is up" } else { "is gone" },
            keys.robot_id()
        ),
        (_, n) if n > 1 && alive => tracing::error!(
            "CONFLICT: {n} {}s are up on robot {} (the new one: {instance}); one arm takes \
             one planner and one executor — stop one of them",
            node.name(),
            keys.robot_id()
        ),
        _ => tracing::info!(
            "{} {instance} is gone; {after} left on robot {}",
            node.name(),
            keys.robot_id()
        ),
    }
    before > 0 && after == 0
}
