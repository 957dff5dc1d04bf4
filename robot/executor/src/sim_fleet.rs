//! `convey-robot run --robots A,B,...`: several simulated arms in one process, each
//! with its own robot id, command gate, watchdog, state stream, status and home
//! query, as that many executors would have — but one zenoh session, one control
//! thread ticking every arm and one thread publishing their states. A stand-in for a
//! fleet of arm PCs (the scale benchmark), not a way to drive real arms: each real arm
//! has its own executor next to it.

use crate::{STATE_QUEUE, UNSENT_STATES, answer_home, offer_command, publish_status, watch_peers};
use anyhow::{Context, Result};
use convey_node::{self as node, PeerWatch};
use convey_protocol::keys::{Keys, RobotId};
use convey_protocol::wire;
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, PooledArm, Requests};
use convey_robot::sim::SimArm;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;
use zenoh::Wait;

/// What the network side keeps of one arm.
struct Arm {
    robot_id: RobotId,
    keys: Keys,
    gate: Arc<CommandGate>,
    peers: PeerWatch,
    requests: Arc<Requests>,
    report: Arc<LoopReport>,
    _commands: zenoh::pubsub::Subscriber<()>,
    _home: zenoh::query::Queryable<()>,
}

/// Runs the arms until SIGINT or SIGTERM, then brings each to rest.
pub async fn serve(zenoh: &node::ZenohArgs, ids: Vec<RobotId>, config: RobotConfig) -> Result<()> {
    let session = zenoh.open().await?;
    let chain = config.chain()?;
    let home = config.home_joints(&chain)?;
    let gripper_driver = config.gripper.describe();
    let timeout = Duration::from_secs_f64(config.watchdog_timeout_ms / 1000.0);
    let mut arms = Vec::new();
    let mut loops = Vec::new();
    let mut state_publishers = Vec::new();
    let runtime = tokio::runtime::Handle::current();
    // Every arm's liveliness at once: each waits out its settle time, side by side.
    let mut watches = tokio::task::JoinSet::new();
    for (index, robot_id) in ids.into_iter().enumerate() {
        let keys = Keys::new(&robot_id);
        let (gate, watchdog) = CommandGate::new(timeout);
        let gate = Arc::new(gate);
        let session = session.clone();
        watches.spawn(async move {
            let peers = watch_peers(&session, &keys, &gate)
                .await
                .with_context(|| format!("robot {robot_id}"));
            (index, robot_id, keys, gate, watchdog, peers)
        });
    }
    let mut watched = Vec::new();
    while let Some(done) = watches.join_next().await {
        watched.push(done.context("an arm's liveliness watch")?);
    }
    watched.sort_by_key(|w| w.0);
    for (_, robot_id, keys, gate, watchdog, peers) in watched {
        let peers = peers?;
        let offered = gate.clone();
        let commands = session
            .declare_subscriber(keys.executor_command())
            .callback(move |sample| {
                offer_command(&offered, &sample.payload().to_bytes());
            })
            .await
            .map_err(convey_node::zenoh_error)?;
        state_publishers.push(
            node::control_publisher(&session, keys.robot_state())
                .await
                .map_err(convey_node::zenoh_error)?,
        );
        let requests = Arc::new(Requests::default());
        let asked = requests.clone();
        let home_key = keys.robot_home();
        let handle = runtime.clone();
        let home_queryable = session
            .declare_queryable(keys.robot_home())
            .callback(move |query| {
                asked.home.store(true, Ordering::Relaxed);
                handle.spawn(answer_home(query, asked.clone(), home_key.clone()));
            })
            .await
            .map_err(convey_node::zenoh_error)?;
        let report = Arc::new(LoopReport::default());
        loops.push(PooledArm {
            executor: Executor {
                priority: None,
                ..Executor::from_config(
                    Box::new(SimArm::new(&chain, home).with_gripper(config.gripper.tool_output())),
                    &config,
                    chain.clone(),
                    home,
                    node::new_stream_id(),
                )
            },
            watchdog,
            requests: requests.clone(),
            report: report.clone(),
        });
        arms.push(Arm {
            robot_id,
            keys,
            gate,
            peers,
            requests,
            report,
            _commands: commands,
            _home: home_queryable,
        });
    }
    tracing::info!(
        "{} simulated arms up in one process: {} Hz control, {} Hz state, watchdog {} ms",
        arms.len(),
        config.rate_hz,
        config.state_rate_hz,
        config.watchdog_timeout_ms
    );
    let (states_tx, states_rx) =
        std::sync::mpsc::sync_channel::<(usize, wire::RobotState)>(STATE_QUEUE * arms.len());
    let publisher = std::thread::Builder::new()
        .name("state-publisher".into())
        .spawn(move || {
            while let Ok((i, state)) = states_rx.recv() {
                if let Err(e) = state_publishers[i].put(state.encode()).wait() {
                    UNSENT_STATES.warn(&e);
                }
            }
        })
        .context("starting the state publisher")?;
    let reports: Vec<Arc<LoopReport>> = arms.iter().map(|a| a.report.clone()).collect();
    let control = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || {
            Executor::run_many(&mut loops, |i, state| {
                if states_tx.try_send((i, *state)).is_err() {
                    reports[i].states_dropped.fetch_add(1, Ordering::Relaxed);
                }
            });
        })
        .context("starting the control thread")?;
    let object_names: Vec<String> = config.obstacles.iter().map(|o| o.name.clone()).collect();
    let holdback_ticks = (config.rate_hz * 0.5).round() as u64;
    let mut status_timer = tokio::time::interval(Duration::from_millis(200));
    let shutdown = node::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = status_timer.tick() => {
                for arm in &arms {
                    publish_status(&session, &arm.keys.robot_status(), &arm.robot_id, &arm.gate, &arm.peers, &arm.report, crate::ArmNames { backend: "sim", gripper: &gripper_driver, objects: &object_names, holdback_ticks, held: None }).await;
                }
            }
        }
    }
    tracing::info!("stopping the arms");
    for arm in &arms {
        arm.requests.shutdown.store(true, Ordering::Relaxed);
    }
    let joined = tokio::task::spawn_blocking(move || (control.join(), publisher.join())).await;
    if !matches!(joined, Ok((Ok(()), Ok(())))) {
        tracing::error!("the control thread ended abnormally");
    }
    drop(arms);
    session.close().await.map_err(convey_node::zenoh_error)?;
    Ok(())
}
