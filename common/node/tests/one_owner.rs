//! One planner and one executor per robot id, with starts raced on purpose: two
//! sessions in this process, connected over loopback, start an exclusive node of the
//! same kind behind a barrier; exactly one comes up, and the other's error names it.
//! And a node that came up first but joins the network late makes the later one stop.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_node::{PeerError, PeerWatch};
use convey_protocol::keys::{Keys, Node, RobotId};
use std::sync::Arc;
use std::time::Duration;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A peer session on loopback listening on `listen` (if any) and connecting to
/// `connect` (if any), retrying a failed connect only after `retry_ms`.
async fn session(listen: Option<u16>, connect: Option<u16>, retry_ms: u64) -> zenoh::Session {
    open(listen, connect, retry_ms).await.unwrap()
}

/// A listening session on a port found free: another socket's connect can take that
/// port before the session binds it (seen in CI), so another port is tried then.
async fn listening_session() -> (zenoh::Session, u16) {
    for _ in 0..10 {
        let port = free_port();
        if let Ok(s) = open(Some(port), None, 1000).await {
            return (s, port);
        }
    }
    panic!("no free port to listen on in ten tries");
}

async fn open(
    listen: Option<u16>,
    connect: Option<u16>,
    retry_ms: u64,
) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    let endpoints = |port: Option<u16>| {
        serde_json::to_string(
            &port
                .map(|p| format!("tcp/127.0.0.1:{p}"))
                .into_iter()
                .collect::<Vec<_>>(),
        )
        .unwrap()
    };
    for (key, value) in [
        ("mode", r#""peer""#.to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("listen/endpoints", endpoints(listen)),
        ("connect/endpoints", endpoints(connect)),
        // Open after waiting 1 ms for the connection, then try again every `retry_ms`
        // in the background (0 would mean: never again).
        ("connect/timeout_ms", "1".into()),
        (
            "connect/retry",
            format!(
                r#"{{"period_init_ms": {retry_ms}, "period_max_ms": {retry_ms}, "period_increase_factor": 1}}"#
            ),
        ),
        ("transport/link/tx/lease", "1000".into()),
    ] {
        c.insert_json5(key, &value).unwrap();
    }
    zenoh::open(c).await
}

/// One round: two sessions start an exclusive `node` on one robot id at once.
/// Returns the error of the one that did not come up, and the watch of the one that
/// did, with its session (its zid).
async fn race(round: usize, node: Node) -> (PeerError, PeerWatch, String) {
    let (a, port) = listening_session().await;
    let b = session(None, Some(port), 1000).await;
    let keys = Keys::new(&RobotId::new(format!("race-{}-{round}", std::process::id())).unwrap());
    let barrier = Arc::new(tokio::sync::Barrier::new(2));
    let start = |s: zenoh::Session| {
        let (keys, barrier) = (keys.clone(), barrier.clone());
        tokio::spawn(async move {
            barrier.wait().await;
            let watch = PeerWatch::start(&s, &keys, node, true).await;
            (watch, s.zid().to_string(), s)
        })
    };
    let (ta, tb) = (start(a), start(b));
    let (ra, rb) = (ta.await.unwrap(), tb.await.unwrap());
    let ((won, winner, _ws), (lost, _loser, _ls)) = match (ra.0, rb.0) {
        (Ok(w), Err(e)) => ((w, ra.1, ra.2), (e, rb.1, rb.2)),
        (Err(e), Ok(w)) => ((w, rb.1, rb.2), (e, ra.1, ra.2)),
        (Ok(_), Ok(_)) => panic!("round {round}: both {}s came up", node.name()),
        (Err(x), Err(y)) => panic!("round {round}: neither came up: {x}; {y}"),
    };
    // The one that came up is not told to stop afterwards.
    let stopped = tokio::time::timeout(Duration::from_millis(500), won.outranked()).await;
    assert!(
        stopped.is_err(),
        "round {round}: the winner was told to stop: {stopped:?}"
    );
    (lost, won, winner)
}

/// 50 rounds (ten at a time) of two planners, then of two executors, started
/// together: each time exactly one is up, and the other's error names it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn of_two_nodes_of_a_kind_started_together_exactly_one_comes_up() {
    for node in [Node::Planner, Node::Robot] {
        for batch in 0..5 {
            let rounds: Vec<_> = (0..10)
                .map(|i| tokio::spawn(race(batch * 10 + i, node)))
                .collect();
            for round in rounds {
                let (lost, _won, winner) = round.await.unwrap();
                let text = lost.to_string();
                assert!(
                    text.contains(&winner)
                        && text.contains(&format!("already has a {}", node.name())),
                    "the refusal does not name the {} that came up ({winner}): {text}",
                    node.name()
                );
            }
        }
    }
}

/// A planner that came up first on a network of its own, then joins the network of
/// one that came up after it: the later one is told to stop, naming the first; the
/// first is not.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_node_that_came_up_first_but_joins_late_makes_the_later_one_stop() {
    let port = free_port();
    let keys = Keys::new(&RobotId::new(format!("late-{}", std::process::id())).unwrap());
    // The first connects to a port nobody listens on yet, and tries again after 3 s.
    let first_session = session(None, Some(port), 3000).await;
    let first = PeerWatch::start(&first_session, &keys, Node::Planner, true)
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(50)).await;
    let later_session = session(Some(port), None, 1000).await;
    let later = PeerWatch::start(&later_session, &keys, Node::Planner, true)
        .await
        .expect("alone on its network, the later one comes up");
    let told = tokio::time::timeout(Duration::from_secs(10), later.outranked())
        .await
        .expect("the later one is told to stop once the first joins");
    let text = told.to_string();
    assert!(
        matches!(told, PeerError::Outranked { .. })
            && text.contains(&first_session.zid().to_string()),
        "{text}"
    );
    let first_told = tokio::time::timeout(Duration::from_millis(500), first.outranked()).await;
    assert!(
        first_told.is_err(),
        "the first was told to stop too: {first_told:?}"
    );
}
