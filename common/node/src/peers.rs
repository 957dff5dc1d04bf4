//! Liveliness of the nodes of one robot id: declares this node's token (kind and
//! ranked instance, [`Instance`]) and watches everyone's, logging when one comes or
//! goes and, loudly, when a kind has two instances — one arm has one planner and one
//! executor. A planner or executor (`exclusive`) that finds its kind already up
//! refuses to start; two that start together both declare, wait [`SETTLE`], and the
//! later one by rank gives way. Afterwards the watch goes on: if a node of its kind
//! that ranks before it shows up later (a network that joined late), the later one is
//! told to stop ([`PeerWatch::outranked`]). Standby planners (`--failover`) may be
//! many: they command nothing.

use convey_protocol::keys::{Instance, Keys, Node};
use convey_protocol::status::Peers;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use strum::IntoEnumIterator;
use thiserror::Error;
use tokio::sync::watch;
use zenoh::sample::SampleKind;

/// How long a starting node asks for a token of its kind before it declares its own.
const TAKEN_CHECK: Duration = Duration::from_millis(300);

/// How long an exclusive node waits after declaring its token for a rival's that was
/// declared at the same time: far longer than a liveliness token takes to travel
/// through a router. Nothing is declared or driven before it has passed.
pub const SETTLE: Duration = Duration::from_millis(300);

/// Why a node did not come up, or must stop.
#[allow(missing_docs)] // the fields are named in each variant's message
#[derive(Clone, Debug, Error)]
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
    /// Another node of the same kind serves this robot id and ranks before this one
    /// (it declared itself earlier): this one stops.
    #[error(
        "robot id {robot} already has a {node}, {other}, which came up before this one \
         ({mine}); one arm takes one {node}: this one stops"
    )]
    Outranked {
        robot: String,
        node: &'static str,
        other: String,
        mine: String,
    },
    /// Zenoh refused a declaration.
    #[error("liveliness: {0}")]
    Zenoh(String),
}

/// Instances seen per kind of node (this node's own included).
struct Seen {
    instances: BTreeMap<&'static str, BTreeSet<String>>,
    /// This node's kind and instance key chunk, once declared, if it is exclusive.
    exclusive: Option<(Node, String)>,
    /// Set once a node of this one's kind that ranks before it is seen.
    outranked: watch::Sender<Option<PeerError>>,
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

    /// The earliest instance of `node`'s kind other than this node's, if it ranks
    /// before this one (exclusive nodes only).
    fn outranking(&self) -> Option<(Instance, Instance)> {
        let (node, own) = self.exclusive.as_ref()?;
        let mine = Instance::parse(own);
        self.instances
            .get(node.name())?
            .iter()
            .filter(|i| *i != own)
            .map(|i| Instance::parse(i))
            .filter(|other| *other < mine)
            .min()
            .map(|other| (other, mine))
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
    outranked: watch::Receiver<Option<PeerError>>,
    _token: Option<zenoh::liveliness::LivelinessToken>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl PeerWatch {
    /// Declares this node (`me`) alive and starts watching. With `exclusive`, first
    /// refuses to come up if another node of the same kind is already up, and after
    /// declaring, gives way to one that declared itself at the same time and ranks
    /// before it.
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
        let exclusive = me.filter(|_| exclusive);
        if let Some(me) = exclusive {
            // A node of this kind that is up and reachable now: refuse before even
            // declaring (a get that finds no route ends at once; the settle below
            // covers a node that is not reachable yet).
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
                        instance: Instance::parse(instance).to_string(),
                    });
                }
            }
        }
        let own =
            Instance::new(convey_protocol::clock::now_ns(), session.zid().to_string()).key_chunk();
        let (outranked_tx, outranked) = watch::channel(None);
        let seen = Arc::new(Mutex::new(Seen {
            instances: BTreeMap::new(),
            exclusive: exclusive.map(|me| (me, own.clone())),
            outranked: outranked_tx,
        }));
        let shared = seen.clone();
        let callback_keys = keys.clone();
        let own_chunk = own.clone();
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
                    let gone = note(
                        &mut seen,
                        &callback_keys,
                        node,
                        instance,
                        alive,
                        instance == own_chunk,
                    );
                    if alive && let Some((other, mine)) = seen.outranking() {
                        let robot = callback_keys.robot_id().to_string();
                        seen.outranked.send_if_modified(|slot| {
                            let fresh = slot.is_none();
                            if fresh {
                                *slot = Some(PeerError::Outranked {
                                    robot,
                                    node: node.name(),
                                    other: other.to_string(),
                                    mine: mine.to_string(),
                                });
                            }
                            fresh
                        });
                    }
                    gone
                });
                if last_gone {
                    on_last_gone(node);
                }
            })
            .await
            .map_err(err)?;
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
        if exclusive.is_some() {
            tokio::time::sleep(SETTLE).await;
            if let Some(outranked) = outranked.borrow().clone() {
                return Err(outranked);
            }
        }
        Ok(PeerWatch {
            seen,
            robot: keys.robot_id().to_string(),
            outranked,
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
        self.peers().conflict(&self.robot.to_string())
    }

    /// Resolves once a node of this exclusive node's kind that ranks before it is
    /// seen (it was not reachable when this one started): this one must stop. Never
    /// resolves for a node that is not exclusive.
    pub async fn outranked(&self) -> PeerError {
        let mut rx = self.outranked.clone();
        loop {
            if let Some(e) = rx.borrow_and_update().clone() {
                return e;
            }
            if rx.changed().await.is_err() {
                std::future::pending::<()>().await;
            }
        }
    }
}

/// Records one token change and logs it: arrivals and departures at INFO (a
/// shutdown's departures are expected), a second instance of a kind as an error
/// naming the later one, which gives way. Returns whether the last instance of the
/// kind has just gone.
fn note(seen: &mut Seen, keys: &Keys, node: Node, instance: &str, alive: bool, own: bool) -> bool {
    let before = seen.count(node);
    let set = seen.instances.entry(node.name()).or_default();
    let changed = if alive {
        set.insert(instance.to_string())
    } else {
        set.remove(instance)
    };
    let latest = set.iter().map(|i| Instance::parse(i)).max();
    let after = seen.count(node);
    if !changed || own {
        return false;
    }
    let shown = Instance::parse(instance);
    match (before, after) {
        (0, 1) => tracing::info!("{} is up on robot {}", node.name(), keys.robot_id()),
        (1, 0) => tracing::info!("{} is gone from robot {}", node.name(), keys.robot_id()),
        (_, _) if node == Node::Standby => tracing::info!(
            "standby planner {shown} {}; {after} standing by on robot {}",
            if alive { "is up" } else { "is gone" },
            keys.robot_id()
        ),
        (_, n) if n > 1 && alive && node == Node::Operator => tracing::warn!(
            "CONFLICT: {n} stations (convey-operator) are up on robot {}: the planner \
             follows the one it heard first and ignores the others' commands (stop one)",
            keys.robot_id()
        ),
        (_, n) if n > 1 && alive => tracing::error!(
            "CONFLICT: {n} {}s are up on robot {}; one arm takes one planner and one \
             executor: the one that came up last (zenoh id {}) gives way",
            node.name(),
            keys.robot_id(),
            latest.map_or_else(|| shown.to_string(), |l| l.to_string())
        ),
        _ => tracing::info!(
            "{} {shown} is gone; {after} left on robot {}",
            node.name(),
            keys.robot_id()
        ),
    }
    before > 0 && after == 0
}
