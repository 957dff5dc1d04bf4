//! Liveliness of the other nodes: declares this node's token and watches the others',
//! logging when one comes or goes.

use convey_protocol::keys::{Keys, Node};
use convey_protocol::status::Peers;
use std::sync::{Arc, Mutex};
use zenoh::sample::SampleKind;

/// This node's liveliness token and what it sees of the others'.
pub struct PeerWatch {
    peers: Arc<Mutex<Peers>>,
    _token: zenoh::liveliness::LivelinessToken,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl PeerWatch {
    /// Declares this node (`me`) alive and starts watching the others.
    pub async fn start(session: &zenoh::Session, keys: &Keys, me: Node) -> anyhow::Result<Self> {
        let token = session
            .liveliness()
            .declare_token(keys.alive(me))
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let peers = Arc::new(Mutex::new(Peers::default()));
        let shared = peers.clone();
        let keys_for_callback = keys.clone();
        let subscriber = session
            .liveliness()
            .declare_subscriber(keys.alive_any())
            .history(true)
            .callback(move |sample| {
                let Some(node) = keys_for_callback.node_of_alive_key(sample.key_expr().as_str())
                else {
                    return;
                };
                let alive = sample.kind() == SampleKind::Put;
                if let Ok(mut p) = shared.lock() {
                    let slot = match node {
                        Node::Operator => &mut p.operator,
                        Node::Planner => &mut p.planner,
                        Node::Robot => &mut p.robot,
                    };
                    if *slot != alive && node != me {
                        if alive {
                            tracing::info!("{} is up", node.name());
                        } else {
                            tracing::warn!("{} is gone", node.name());
                        }
                    }
                    *slot = alive;
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(PeerWatch {
            peers,
            _token: token,
            _subscriber: subscriber,
        })
    }

    /// Which nodes' tokens are present now.
    pub fn peers(&self) -> Peers {
        self.peers.lock().map(|p| *p).unwrap_or_default()
    }
}
