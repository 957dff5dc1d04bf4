//! Where ROS 2 data lives on Zenoh under rmw_zenoh: a topic's key expression, and
//! the liveliness tokens of the ROS graph (`@ros2_lv/...`) through which
//! `ros2 node list` and `ros2 topic list` see a participant.

use crate::Ros2Error;
use crate::msg::Message;

/// The admin space of graph tokens.
pub const GRAPH_PREFIX: &str = "@ros2_lv";

/// A ROS domain id (`ROS_DOMAIN_ID`, 0 by default; DDS allows 0–232).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Domain(pub u32);

impl Domain {
    /// Checks the range ROS 2 allows.
    pub fn new(id: u32) -> Result<Domain, Ros2Error> {
        if id > 232 {
            return Err(Ros2Error::Name {
                name: id.to_string(),
                why: "a ROS domain id is 0–232",
            });
        }
        Ok(Domain(id))
    }
}

/// `package/msg/Name` → `package::msg::dds_::Name_`, the type as rmw_zenoh keys it.
pub fn dds_type_name(name: &str) -> String {
    match name.rsplit_once('/') {
        Some((package, last)) => format!("{}::dds_::{last}_", package.replace('/', "::")),
        None => name.to_string(),
    }
}

/// The fully qualified name of `topic` in `namespace` (`/` for none): a relative name
/// is placed in the namespace, an absolute one (leading `/`) is kept.
pub fn qualified(namespace: &str, topic: &str) -> Result<String, Ros2Error> {
    let full = if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("{}/{topic}", namespace.trim_end_matches('/'))
    };
    check_name(&full)?;
    Ok(full)
}

/// A ROS 2 name: `/`-separated tokens of letters, digits and `_`, not starting with a
/// digit, no empty token.
fn check_name(name: &str) -> Result<(), Ros2Error> {
    let bad = |why| {
        Err(Ros2Error::Name {
            name: name.to_string(),
            why,
        })
    };
    let Some(rest) = name.strip_prefix('/') else {
        return bad("must be absolute");
    };
    if rest.is_empty() {
        return bad("is empty");
    }
    for token in rest.split('/') {
        if token.is_empty() {
            return bad("has an empty token (`//` or a trailing `/`)");
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return bad("a token may not start with a digit");
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return bad("only letters, digits, `_` and `/` are allowed");
        }
    }
    Ok(())
}

/// The key of a topic's samples: `<domain>/<name without its leading slash>/<type>/<hash>`.
pub fn topic_key<M: Message>(domain: Domain, qualified_topic: &str) -> String {
    format!(
        "{}/{}/{}/{}",
        domain.0,
        qualified_topic.trim_matches('/'),
        dds_type_name(M::NAME),
        M::HASH
    )
}

/// Every type and hash on a topic, to catch publishers of the wrong type.
pub fn topic_key_any_type(domain: Domain, qualified_topic: &str) -> String {
    format!("{}/{}/*/*", domain.0, qualified_topic.trim_matches('/'))
}

/// Checks that a received key carries `M`'s type and hash (a publisher of another
/// type, or of a ROS distribution with another hash, is refused with both named).
pub fn check_key_type<M: Message>(key: &str, topic: &str) -> Result<(), Ros2Error> {
    let mut chunks = key.rsplitn(3, '/');
    let hash = chunks.next().unwrap_or_default();
    let type_name = chunks.next().unwrap_or_default();
    let expected_type = dds_type_name(M::NAME);
    if type_name == expected_type && hash == M::HASH {
        return Ok(());
    }
    Err(Ros2Error::WrongType {
        topic: topic.to_string(),
        got: format!("{type_name} {hash}"),
        expected: format!("{expected_type} {}", M::HASH),
    })
}

/// `/` → `%`, as rmw_zenoh writes names inside a token.
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// A graph entity's kind, as its token spells it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A message publisher (`MP`).
    Publisher,
    /// A message subscription (`MS`).
    Subscription,
}

impl EntityKind {
    fn code(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
        }
    }
}

/// The QoS a publisher or subscription announces. rmw_zenoh writes each policy only
/// where it differs from its default (reliable, volatile, keep-last 42, infinite
/// deadline, lifespan and lease, automatic liveliness).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Best effort instead of reliable.
    pub best_effort: bool,
    /// Keep-last depth.
    pub depth: u32,
}

impl Default for Qos {
    fn default() -> Self {
        Qos {
            best_effort: false,
            depth: 42,
        }
    }
}

impl Qos {
    /// `ros2 topic` sensor-data QoS: best effort, depth 5 (`joy_node`, joint states).
    pub fn sensor_data() -> Qos {
        Qos {
            best_effort: true,
            depth: 5,
        }
    }

    /// The token's QoS field:
    /// `reliability:durability:history,depth:deadline_s,ns:lifespan_s,ns:liveliness,lease_s,ns`.
    pub fn token(&self) -> String {
        let reliability = if self.best_effort { "2" } else { "" };
        let depth = if self.depth == 42 {
            String::new()
        } else {
            self.depth.to_string()
        };
        format!("{reliability}::,{depth}:,:,:,,")
    }
}

/// One participant's place in the ROS graph: what its tokens are made of.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Graph {
    /// The domain.
    pub domain: Domain,
    /// The zenoh session id, as zenoh prints it.
    pub session_id: String,
    /// The node's id within the session.
    pub node_id: u32,
    /// The node's namespace (`/` for none).
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
}

impl Graph {
    /// A node named `node_name` in `namespace`, checked as ROS 2 names.
    pub fn new(
        domain: Domain,
        session_id: String,
        node_id: u32,
        namespace: &str,
        node_name: &str,
    ) -> Result<Graph, Ros2Error> {
        if namespace != "/" {
            check_name(namespace)?;
        }
        check_name(&format!("/{node_name}"))?;
        if node_name.contains('/') {
            return Err(Ros2Error::Name {
                name: node_name.into(),
                why: "a node name has no `/`",
            });
        }
        Ok(Graph {
            domain,
            session_id,
            node_id,
            namespace: namespace.to_string(),
            node_name: node_name.to_string(),
        })
    }

    fn node_part(&self, entity_id: u32, kind: EntityKind) -> String {
        // The enclave is empty ("/" in rcl): mangled to "%".
        format!(
            "{GRAPH_PREFIX}/{}/{}/{}/{entity_id}/{}/%/{}/{}",
            self.domain.0,
            self.session_id,
            self.node_id,
            kind.code(),
            mangle(&self.namespace),
            mangle(&self.node_name)
        )
    }

    /// The node's own token (its entity id is the node id).
    pub fn node_token(&self) -> String {
        self.node_part(self.node_id, EntityKind::Node)
    }

    /// A publisher's or subscription's token for a topic of type `M`.
    pub fn entity_token<M: Message>(
        &self,
        entity_id: u32,
        kind: EntityKind,
        qualified_topic: &str,
        qos: Qos,
    ) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            self.node_part(entity_id, kind),
            mangle(qualified_topic),
            dds_type_name(M::NAME),
            M::HASH,
            qos.token()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::JointState;

    #[test]
    fn keys_and_tokens_as_rmw_zenoh_writes_them() {
        let topic = qualified("/", "joint_states").unwrap();
        assert_eq!(topic, "/joint_states");
        assert_eq!(
            topic_key::<JointState>(Domain(0), &topic),
            "0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        );
        assert_eq!(
            qualified("/ur10", "convey/belief").unwrap(),
            "/ur10/convey/belief"
        );
        assert_eq!(qualified("/ur10", "/joy").unwrap(), "/joy");
        let graph = Graph::new(Domain(3), "a1b2".into(), 0, "/ur10", "convey_robot").unwrap();
        assert_eq!(
            graph.node_token(),
            "@ros2_lv/3/a1b2/0/0/NN/%/%ur10/convey_robot"
        );
        assert_eq!(
            graph.entity_token::<JointState>(
                1,
                EntityKind::Publisher,
                "/ur10/joint_states",
                Qos::default()
            ),
            "@ros2_lv/3/a1b2/0/1/MP/%/%ur10/convey_robot/%ur10%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e/::,:,:,:,,"
        );
        let root = Graph::new(Domain(0), "ff".into(), 0, "/", "n").unwrap();
        assert_eq!(root.node_token(), "@ros2_lv/0/ff/0/0/NN/%/%/n");
        assert_eq!(Qos::sensor_data().token(), "2::,5:,:,:,,");
    }

    #[test]
    fn bad_names_and_wrong_types_are_refused() {
        for bad in ["joint states", "a//b", "9lives", "x/"] {
            assert!(qualified("/", bad).is_err(), "{bad}");
        }
        assert!(Domain::new(233).is_err());
        assert!(Graph::new(Domain(0), "ff".into(), 0, "/", "a/b").is_err());
        let topic = "/joint_states";
        let key = topic_key::<JointState>(Domain(0), topic);
        check_key_type::<JointState>(&key, topic).unwrap();
        let other = key.replace("a13e", "0000");
        let e = check_key_type::<JointState>(&other, topic).unwrap_err();
        assert!(
            e.to_string()
                .contains("expected sensor_msgs::msg::dds_::JointState_"),
            "{e}"
        );
    }
}
