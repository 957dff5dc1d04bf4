//! Being a ROS 2 participant on zenoh (rmw_zenoh's wire, from `convey-ros2`): the
//! `--ros2` switch and its domain and namespace, a node's liveliness token, and
//! publishers and subscriptions that carry the attachment and announce themselves.

use convey_ros2::attachment::{Attachment, gid_of};
use convey_ros2::keys::{self, Domain, EntityKind, Graph, Qos};
use convey_ros2::{Message, Ros2Error};
use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use zenoh::Wait;

/// `--ros2` and where it puts the node in the ROS graph.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct Ros2Args {
    /// Also speak ROS 2 (rmw_zenoh, Jazzy and later): publish this node's topics with
    /// rmw_zenoh's keys, attachment and graph tokens.
    #[arg(long)]
    pub ros2: bool,
    /// The ROS domain id (default: `ROS_DOMAIN_ID`, else 0).
    #[arg(long, value_name = "ID")]
    pub ros2_domain: Option<u32>,
    /// The ROS namespace of this node's topics (relative names go under it).
    #[arg(long, value_name = "NS", default_value = "/")]
    pub ros2_namespace: String,
}

/// What can go wrong joining the ROS graph.
#[derive(Debug, thiserror::Error)]
pub enum Ros2NodeError {
    /// A name, a domain or a type that ROS 2 refuses.
    #[error(transparent)]
    Wire(#[from] Ros2Error),
    /// `ROS_DOMAIN_ID` is not a number.
    #[error("ROS_DOMAIN_ID={0:?} is not a domain id (0–232)")]
    DomainVariable(String),
    /// zenoh refused a declaration.
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn zerr(e: zenoh::Error) -> Ros2NodeError {
    Ros2NodeError::Zenoh(e.to_string())
}

impl Ros2Args {
    /// The domain: `--ros2-domain`, else `ROS_DOMAIN_ID`, else 0.
    pub fn domain(&self) -> Result<Domain, Ros2NodeError> {
        if let Some(id) = self.ros2_domain {
            return Ok(Domain::new(id)?);
        }
        match std::env::var("ROS_DOMAIN_ID") {
            Ok(text) if !text.trim().is_empty() => {
                let id = text
                    .trim()
                    .parse()
                    .map_err(|_| Ros2NodeError::DomainVariable(text.clone()))?;
                Domain::new(id).map_err(|_| Ros2NodeError::DomainVariable(text))
            }
            _ => Ok(Domain(0)),
        }
    }
}

/// A ROS 2 node on a zenoh session: alive in the graph while this value lives.
pub struct Ros2Node {
    session: zenoh::Session,
    graph: Graph,
    next_entity: AtomicU32,
    _token: zenoh::liveliness::LivelinessToken,
}

impl Ros2Node {
    /// Declares the node `name` (a ROS node name, e.g. `convey_robot`).
    pub fn declare(
        session: &zenoh::Session,
        args: &Ros2Args,
        name: &str,
    ) -> Result<Ros2Node, Ros2NodeError> {
        let graph = Graph::new(
            args.domain()?,
            session.zid().to_string(),
            0,
            &args.ros2_namespace,
            name,
        )?;
        let token = session
            .liveliness()
            .declare_token(graph.node_token())
            .wait()
            .map_err(zerr)?;
        tracing::info!(
            "ROS 2: node {}{}{name} on domain {}",
            graph.namespace,
            if graph.namespace.ends_with('/') {
                ""
            } else {
                "/"
            },
            graph.domain.0
        );
        Ok(Ros2Node {
            session: session.clone(),
            graph,
            next_entity: AtomicU32::new(1),
            _token: token,
        })
    }

    /// The topic's fully qualified name in this node's namespace.
    pub fn qualified(&self, topic: &str) -> Result<String, Ros2NodeError> {
        Ok(keys::qualified(&self.graph.namespace, topic)?)
    }

    fn entity_id(&self) -> u32 {
        self.next_entity.fetch_add(1, Ordering::Relaxed)
    }

    /// A publisher of `M` on `topic`.
    pub fn publisher<M: Message>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<Ros2Publisher<M>, Ros2NodeError> {
        let topic = self.qualified(topic)?;
        let token_key =
            self.graph
                .entity_token::<M>(self.entity_id(), EntityKind::Publisher, &topic, qos);
        let mut builder = self
            .session
            .declare_publisher(keys::topic_key::<M>(self.graph.domain, &topic));
        if qos.best_effort {
            builder = builder.congestion_control(zenoh::qos::CongestionControl::Drop);
        }
        let publisher = builder.wait().map_err(zerr)?;
        let token = self
            .session
            .liveliness()
            .declare_token(&token_key)
            .wait()
            .map_err(zerr)?;
        Ok(Ros2Publisher {
            publisher,
            _token: token,
            gid: gid_of(&token_key),
            sequence: 0,
            buf: Vec::new(),
            topic,
            _message: PhantomData,
        })
    }

    /// A subscription to `topic` that hands `on_message` every sample of one of the
    /// `accepted` types (with its index in `accepted`), checked as rmw_zenoh sends it:
    /// samples of another type or hash, and samples without the attachment, are
    /// counted in [`Drops`] and never reach it.
    pub fn subscribe<F>(
        &self,
        topic: &str,
        accepted: &'static [Accepted],
        qos: Qos,
        on_message: F,
    ) -> Result<Ros2Subscription, Ros2NodeError>
    where
        F: Fn(Incoming<'_>) + Send + Sync + 'static,
    {
        let topic = self.qualified(topic)?;
        let drops = Arc::new(Drops::default());
        let mut tokens = Vec::new();
        for a in accepted {
            let key = (a.token)(&self.graph, self.entity_id(), &topic, qos);
            tokens.push(
                self.session
                    .liveliness()
                    .declare_token(key)
                    .wait()
                    .map_err(zerr)?,
            );
        }
        let counted = drops.clone();
        let name = topic.clone();
        let subscriber = self
            .session
            .declare_subscriber(keys::topic_key_any_type(self.graph.domain, &topic))
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let Some(index) = accepted.iter().position(|a| (a.matches)(key, &name)) else {
                    counted.wrong_type.fetch_add(1, Ordering::Relaxed);
                    WRONG_TYPE.warn(&format_args!(
                        "{key} (expected {})",
                        accepted
                            .iter()
                            .map(|a| a.name)
                            .collect::<Vec<_>>()
                            .join(" or ")
                    ));
                    return;
                };
                let attachment = sample
                    .attachment()
                    .ok_or_else(|| Ros2Error::Attachment("missing".into()))
                    .and_then(|a| Attachment::decode(&a.to_bytes()));
                let attachment = match attachment {
                    Ok(a) => a,
                    Err(e) => {
                        counted.no_attachment.fetch_add(1, Ordering::Relaxed);
                        NO_ATTACHMENT.warn(&format_args!("{name}: {e}"));
                        return;
                    }
                };
                let payload = sample.payload().to_bytes();
                on_message(Incoming {
                    type_index: index,
                    attachment,
                    payload: &payload,
                    drops: &counted,
                });
            })
            .wait()
            .map_err(zerr)?;
        Ok(Ros2Subscription {
            _subscriber: subscriber,
            _tokens: tokens,
            drops,
        })
    }
}

static WRONG_TYPE: crate::RateLimitedWarning = crate::RateLimitedWarning::new(
    "ROS 2 sample of another type ignored",
    std::time::Duration::from_secs(5),
);
static NO_ATTACHMENT: crate::RateLimitedWarning = crate::RateLimitedWarning::new(
    "ROS 2 sample without rmw_zenoh's attachment ignored",
    std::time::Duration::from_secs(5),
);
static MALFORMED: crate::RateLimitedWarning = crate::RateLimitedWarning::new(
    "malformed ROS 2 sample ignored",
    std::time::Duration::from_secs(5),
);

/// A type a subscription takes.
pub struct Accepted {
    /// Its ROS name.
    pub name: &'static str,
    matches: fn(&str, &str) -> bool,
    token: fn(&Graph, u32, &str, Qos) -> String,
}

impl Accepted {
    /// Accept `M`.
    pub const fn of<M: Message>() -> Accepted {
        Accepted {
            name: M::NAME,
            matches: |key, topic| keys::check_key_type::<M>(key, topic).is_ok(),
            token: |graph, id, topic, qos| {
                graph.entity_token::<M>(id, EntityKind::Subscription, topic, qos)
            },
        }
    }
}

/// One sample that passed the type and attachment checks.
pub struct Incoming<'a> {
    /// Which of the accepted types it is.
    pub type_index: usize,
    /// Its attachment.
    pub attachment: Attachment,
    payload: &'a [u8],
    drops: &'a Drops,
}

impl Incoming<'_> {
    /// The message, or `None` (counted and logged) if its CDR is malformed.
    pub fn decode<M: Message>(&self) -> Option<M> {
        match M::decode(self.payload) {
            Ok(m) => Some(m),
            Err(e) => {
                self.drops.malformed.fetch_add(1, Ordering::Relaxed);
                MALFORMED.warn(&format_args!("{}: {e}", M::NAME));
                None
            }
        }
    }

    /// Counts a sample the caller refuses (e.g. a stale stamp).
    pub fn refuse(&self) {
        self.drops.refused.fetch_add(1, Ordering::Relaxed);
    }
}

/// Samples a subscription dropped, by reason.
#[derive(Debug, Default)]
pub struct Drops {
    /// Another type or type hash on the topic.
    pub wrong_type: AtomicU64,
    /// No attachment, or not rmw_zenoh's.
    pub no_attachment: AtomicU64,
    /// CDR that does not decode.
    pub malformed: AtomicU64,
    /// Refused by the reader (stale stamp).
    pub refused: AtomicU64,
}

impl Drops {
    /// All dropped samples.
    pub fn total(&self) -> u64 {
        [
            &self.wrong_type,
            &self.no_attachment,
            &self.malformed,
            &self.refused,
        ]
        .iter()
        .map(|c| c.load(Ordering::Relaxed))
        .sum()
    }
}

/// A live subscription (undeclared on drop).
pub struct Ros2Subscription {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _tokens: Vec<zenoh::liveliness::LivelinessToken>,
    /// What it dropped.
    pub drops: Arc<Drops>,
}

/// A publisher of `M` (undeclared on drop).
pub struct Ros2Publisher<M> {
    publisher: zenoh::pubsub::Publisher<'static>,
    _token: zenoh::liveliness::LivelinessToken,
    gid: [u8; 16],
    sequence: i64,
    buf: Vec<u8>,
    topic: String,
    _message: PhantomData<fn(M)>,
}

impl<M: Message> Ros2Publisher<M> {
    /// Sends `message`, stamped at the source with `now_ns` (wall clock).
    pub fn publish(&mut self, message: &M, now_ns: u64) -> Result<(), Ros2NodeError> {
        message.encode_into(&mut self.buf);
        self.sequence += 1;
        let attachment = Attachment {
            sequence: self.sequence,
            source_timestamp: i64::try_from(now_ns).unwrap_or(i64::MAX),
            gid: self.gid,
        };
        self.publisher
            .put(self.buf.as_slice())
            .attachment(&attachment.encode()[..])
            .wait()
            .map_err(zerr)
    }

    /// The topic's fully qualified name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}
