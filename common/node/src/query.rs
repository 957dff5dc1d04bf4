//! Asking another node: wait until its liveliness token is up (discovery may still be
//! under way when a program starts), then a zenoh get whose first reply is the answer
//! — its text, or the node's refusal. One error per outcome, each a line a person
//! understands.

use convey_protocol::keys::{Keys, Node};
use std::time::{Duration, Instant};
use thiserror::Error;
use zenoh::Wait;

/// The program that runs a node of `kind` (`alive/<kind>`).
fn program_of(kind: &str) -> &'static str {
    match kind {
        "operator" => "convey-operator",
        "robot" => "convey-robot",
        _ => "convey-planner",
    }
}

/// Why an answer did not come.
#[allow(missing_docs)] // the fields are named in each variant's message
#[derive(Debug, Error)]
pub enum QueryError {
    /// The node never showed up.
    #[error(
        "no {node} node for robot {robot} is up (waited {waited:.1} s for its `alive/{node}` token): \
         start `{} run --robot-id {robot}`, or reach the one that runs (--connect, --mode). {seen}",
        program_of(node)
    )]
    NoPeer {
        node: &'static str,
        robot: String,
        waited: f64,
        /// Which robot ids this session sees nodes of, in words.
        seen: String,
    },
    /// The node answered with a refusal.
    #[error("{key}: refused: {reason}")]
    Refused { key: String, reason: String },
    #[error(
        "{key}: no reply within {waited:.1} s (is the node running, and may this identity ask it?)"
    )]
    /// The node is up but did not answer in time.
    NoReply { key: String, waited: f64 },
    /// Zenoh could not send the query.
    #[error("{key}: {reason}")]
    Zenoh { key: String, reason: String },
}

/// Which robot ids other than `asked` have nodes up where `session` can see, in words
/// (a tool pointed at the wrong robot id then says which ones are there).
pub fn robots_seen(session: &zenoh::Session, asked: &str) -> String {
    let up: Vec<String> = robots_up(session)
        .into_iter()
        .filter(|id| id != asked)
        .collect();
    if up.is_empty() {
        "No node of another robot id is up where this tool can see either.".to_string()
    } else {
        format!(
            "Robot ids with nodes up here: {} (--robot-id).",
            up.join(", ")
        )
    }
}

/// The robot ids whose nodes' liveliness tokens this session sees (within 0.5 s).
fn robots_up(session: &zenoh::Session) -> Vec<String> {
    let Ok(replies) = session
        .liveliness()
        .get("convey/*/alive/*/*")
        .timeout(Duration::from_millis(500))
        .wait()
    else {
        return Vec::new();
    };
    let mut ids = std::collections::BTreeSet::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result()
            && let Some(id) = convey_protocol::keys::robot_of_key(sample.key_expr().as_str())
        {
            ids.insert(id.to_string());
        }
    }
    ids.into_iter().collect()
}

/// Waits up to `timeout` for `node`'s liveliness token on `keys`' robot.
pub fn wait_for_peer(
    session: &zenoh::Session,
    keys: &Keys,
    node: Node,
    timeout: Duration,
) -> Result<(), QueryError> {
    let started = Instant::now();
    let token = keys.alive(node);
    loop {
        let left = timeout.saturating_sub(started.elapsed());
        let probe = left.clamp(Duration::from_millis(1), Duration::from_millis(500));
        let present = session
            .liveliness()
            .get(&token)
            .timeout(probe)
            .wait()
            .map(|replies| replies.recv().is_ok_and(|r| r.result().is_ok()))
            .unwrap_or(false);
        if present {
            return Ok(());
        }
        if started.elapsed() >= timeout {
            return Err(QueryError::NoPeer {
                node: node.name(),
                robot: keys.robot_id().to_string(),
                waited: started.elapsed().as_secs_f64(),
                seen: robots_seen(session, keys.robot_id().as_str()),
            });
        }
        std::thread::sleep(Duration::from_millis(50).min(left));
    }
}

/// A get on `key` (with `payload`): the first reply's text or the refusal, within
/// `timeout`. A get that ends at once without any reply found no queryable to ask —
/// the session may not have heard of it yet (zenoh propagates a node's liveliness token
/// before its queryables, and a session's route can be briefly empty while a router
/// updates it) — so it is asked again, every 50 ms, until `timeout`. Nothing reached a
/// node then, so asking again repeats nothing.
pub fn query_text(
    session: &zenoh::Session,
    key: &str,
    payload: Option<&str>,
    timeout: Duration,
) -> Result<String, QueryError> {
    let started = Instant::now();
    let text = |b: &zenoh::bytes::ZBytes| String::from_utf8_lossy(&b.to_bytes()).into_owned();
    loop {
        let left = timeout.saturating_sub(started.elapsed());
        let mut get = session.get(key).timeout(left.max(Duration::from_millis(1)));
        if let Some(p) = payload {
            get = get.payload(p.to_string());
        }
        let replies = get.wait().map_err(|e| QueryError::Zenoh {
            key: key.to_string(),
            reason: e.to_string(),
        })?;
        let asked = Instant::now();
        match replies.recv() {
            Ok(reply) => {
                return match reply.result() {
                    Ok(sample) => Ok(text(sample.payload())),
                    Err(e) => Err(QueryError::Refused {
                        key: key.to_string(),
                        reason: text(e.payload()),
                    }),
                };
            }
            Err(_) if asked.elapsed() + EMPTY_ROUTE_RETRY < left => {
                std::thread::sleep(EMPTY_ROUTE_RETRY);
            }
            Err(_) => {
                return Err(QueryError::NoReply {
                    key: key.to_string(),
                    waited: started.elapsed().as_secs_f64(),
                });
            }
        }
    }
}

/// How long to wait before asking again after a get found no queryable.
const EMPTY_ROUTE_RETRY: Duration = Duration::from_millis(50);

/// Asks `node`: waits for it to be up, then queries, all within `timeout`.
pub fn ask(
    session: &zenoh::Session,
    keys: &Keys,
    node: Node,
    key: &str,
    payload: Option<&str>,
    timeout: Duration,
) -> Result<String, QueryError> {
    let started = Instant::now();
    wait_for_peer(session, keys, node, timeout)?;
    let left = timeout
        .saturating_sub(started.elapsed())
        .max(Duration::from_millis(500));
    query_text(session, key, payload, left)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lone_session() -> zenoh::Session {
        let mut config = zenoh::Config::default();
        for (key, value) in [
            ("scouting/multicast/enabled", "false"),
            ("listen/endpoints", "[]"),
            ("connect/endpoints", "[]"),
        ] {
            config.insert_json5(key, value).unwrap();
        }
        zenoh::open(config).wait().unwrap()
    }

    /// A get that finds no queryable ends at once; the queryable declared 300 ms later
    /// is asked again and answers.
    #[test]
    fn a_queryable_that_appears_after_the_first_ask_is_asked_again() {
        let session = lone_session();
        let late = session.clone();
        let declarer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            let queryable = late
                .declare_queryable("convey/query-test/late")
                .callback(|q| {
                    let _ = q.reply(q.key_expr().clone(), "here").wait();
                })
                .wait()
                .unwrap();
            std::thread::sleep(Duration::from_secs(2));
            drop(queryable);
        });
        let started = Instant::now();
        let answer = query_text(
            &session,
            "convey/query-test/late",
            None,
            Duration::from_secs(3),
        );
        assert_eq!(answer.unwrap(), "here");
        assert!(started.elapsed() >= Duration::from_millis(300));
        declarer.join().unwrap();
        // With nobody to ask it gives up at the timeout, with a clear error.
        let started = Instant::now();
        let none = query_text(
            &session,
            "convey/query-test/none",
            None,
            Duration::from_millis(400),
        );
        assert!(matches!(none, Err(QueryError::NoReply { .. })), "{none:?}");
        assert!(started.elapsed() >= Duration::from_millis(350));
    }
}
