//! One planner process for many robots: `convey-planner run` serves one robot id, a
//! list (`--robots`), or every robot whose executor comes up (`--all-robots`, at most
//! `--max-robots`). Each robot has its own planner — belief, configuration, status,
//! recordings — and they share one zenoh session and one async runtime. With
//! `--failover` every robot's planner stands by until it can take command
//! (`crate::failover`).

use crate::failover::{self, Failover};
use crate::service::{self, PlannerServiceConfig, RobotPlanner, RobotSetup};
use anyhow::{Context, Result, bail};
use convey_node::{self as node, RateLimitedWarning};
use convey_protocol::keys::{Keys, Node, RobotId, robot_of_key};
use convey_viz::RerunTarget;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::sync::{mpsc, watch};
use zenoh::sample::SampleKind;

/// Where a path names the robot it is for (`--record`, `--rerun save:`).
pub const ROBOT_PLACEHOLDER: &str = "{robot}";

static OVER_LIMIT: RateLimitedWarning = RateLimitedWarning::new(
    "an executor came up beyond --max-robots; its robot is not served",
    Duration::from_secs(10),
);

/// Which robots the process serves.
#[derive(Clone, Debug, PartialEq)]
pub enum Robots {
    /// These ids.
    Listed(Vec<RobotId>),
    /// Every robot whose executor's liveliness token is seen, at most this many.
    Seen { max: usize },
}

impl Robots {
    /// Whether more than one robot may be served (so output paths must name it).
    fn several(&self) -> bool {
        !matches!(self, Robots::Listed(ids) if ids.len() == 1)
    }
}

/// What every robot's planner starts from; per-robot files override the base.
pub struct Setup {
    pub base: PlannerServiceConfig,
    pub per_robot: BTreeMap<RobotId, PlannerServiceConfig>,
    pub scene: Option<PathBuf>,
    pub layout: Option<String>,
    pub recording: convey_viz::RerunArgs,
    pub drawn_arm: convey_viz::DrawnArmArgs,
    pub ros2: node::ros2::Ros2Args,
    pub bag: Option<PathBuf>,
    pub failover: bool,
}

impl Setup {
    /// Refuses outputs that several robots cannot share, before anything starts.
    fn check(&self, robots: &Robots) -> Result<()> {
        if let Robots::Listed(ids) = robots {
            if ids.is_empty() {
                bail!("--robots needs at least one robot id");
            }
            let unique: BTreeSet<_> = ids.iter().collect();
            if unique.len() != ids.len() {
                bail!("--robots names a robot twice");
            }
            if let Some(extra) = self.per_robot.keys().find(|id| !unique.contains(id)) {
                bail!("--robot-config names robot {extra}, which is not served (not in --robots)");
            }
        }
        if !robots.several() {
            return Ok(());
        }
        match &self.recording.rerun {
            RerunTarget::Serve(_) => bail!(
                "--rerun serve hosts one robot's recording on one port; with several robots \
                 stream them to one viewer (--rerun connect), save them (--rerun \
                 save:runs/{ROBOT_PLACEHOLDER}.rrd), or watch the fleet with convey-dashboard"
            ),
            RerunTarget::Save(path) if !names_robot(path) => bail!(
                "with several robots --rerun save: needs {ROBOT_PLACEHOLDER} in its path, \
                 e.g. save:runs/{ROBOT_PLACEHOLDER}.rrd"
            ),
            _ => {}
        }
        if let Some(path) = &self.bag
            && !names_robot(path)
        {
            bail!(
                "with several robots --record needs {ROBOT_PLACEHOLDER} in its path, e.g. \
                 runs/{ROBOT_PLACEHOLDER}.mcap"
            );
        }
        Ok(())
    }

    /// One robot's setup: its config, its paths, its ROS namespace.
    fn for_robot(&self, robot_id: &RobotId, several: bool) -> RobotSetup {
        let mut ros2 = self.ros2.clone();
        if several {
            ros2.ros2_namespace =
                format!("{}/{}", ros2.ros2_namespace.trim_end_matches('/'), robot_id);
        }
        RobotSetup {
            robot_id: robot_id.clone(),
            config: self.per_robot.get(robot_id).unwrap_or(&self.base).clone(),
            scene: self.scene.clone(),
            layout: self.layout.clone(),
            ros2,
            bag: self.bag.as_deref().map(|p| for_robot(p, robot_id)),
            failover: self.failover,
        }
    }

    fn rerun_for(&self, robot_id: &RobotId) -> RerunTarget {
        match &self.recording.rerun {
            RerunTarget::Save(path) => RerunTarget::Save(for_robot(path, robot_id)),
            other => other.clone(),
        }
    }
}

fn names_robot(path: &Path) -> bool {
    path.to_string_lossy().contains(ROBOT_PLACEHOLDER)
}

/// `path` with the robot id in place of [`ROBOT_PLACEHOLDER`].
fn for_robot(path: &Path, robot_id: &RobotId) -> PathBuf {
    PathBuf::from(
        path.to_string_lossy()
            .replace(ROBOT_PLACEHOLDER, robot_id.as_str()),
    )
}

/// Runs the planners until SIGINT or SIGTERM.
pub async fn run(zenoh: &node::ZenohArgs, robots: Robots, setup: Setup) -> Result<()> {
    setup.check(&robots)?;
    let several = robots.several();
    let session = zenoh.open().await?;
    let result = serve(&session, &robots, &setup, several).await;
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the zenoh session: {e}"))?;
    if result.is_ok() {
        tracing::info!("planner stopped");
    }
    result
}

async fn serve(
    session: &zenoh::Session,
    robots: &Robots,
    setup: &Setup,
    several: bool,
) -> Result<()> {
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut failover = setup.failover.then(|| Failover::new(session));
    let mut tasks = tokio::task::JoinSet::new();
    // Robots whose planner was started (or failed to start: not tried again), and how
    // many are served.
    let mut tried = BTreeSet::new();
    let mut served = 0;
    // Starts a robot's planner, standing by with `--failover`.
    let start_one = async |robot_id: RobotId,
                           failover: &mut Option<Failover>|
           -> Result<RobotPlanner> {
        let rerun = setup.rerun_for(&robot_id);
        let arm = setup.drawn_arm.rerun_arm;
        let recording_id = convey_viz::recording_id(&robot_id);
        let planner = service::start(session, setup.for_robot(&robot_id, several), move || {
            let recorder = convey_viz::RerunRecorder::start(&rerun, "planner", &recording_id, arm)
                .context("starting the rerun recording")?;
            if let RerunTarget::Save(path) = &rerun {
                tracing::info!(
                    "rerun recording to {} (open it with: rerun {})",
                    path.display(),
                    path.display()
                );
            }
            Ok(recorder)
        })
        .await
        .with_context(|| format!("robot {robot_id}"))?;
        if let Some(f) = failover.as_mut() {
            f.add(planner.handle().clone(), planner.peers()).await?;
        }
        Ok(planner)
    };
    let mut seen_rx = None;
    let mut _executors = None;
    match robots {
        Robots::Listed(ids) => {
            for id in ids {
                let planner = start_one(id.clone(), &mut failover).await?;
                tried.insert(id.clone());
                served += 1;
                tasks.spawn(planner.run(stop_rx.clone()));
            }
        }
        Robots::Seen { max } => {
            let (tx, rx) = mpsc::unbounded_channel();
            _executors = Some(watch_executors(session, tx).await?);
            seen_rx = Some(rx);
            tracing::info!("serving every robot whose executor comes up, at most {max}");
        }
    }
    if several {
        tracing::info!("one planner process for {served} robots so far");
    }
    let mut step = tokio::time::interval(failover::STEP);
    step.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut last_share = None;
    let shutdown = node::shutdown_signal();
    tokio::pin!(shutdown);
    let mut failed = None;
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            Some(id) = async { seen_rx.as_mut()?.recv().await }, if seen_rx.is_some() => {
                let Robots::Seen { max } = robots else { continue };
                if tried.contains(&id) {
                    continue;
                }
                if served >= *max {
                    OVER_LIMIT.warn(&format_args!("robot {id}: {served} robots served already"));
                    continue;
                }
                tried.insert(id.clone());
                match start_one(id, &mut failover).await {
                    Ok(planner) => {
                        served += 1;
                        tracing::info!("serving {served} robots");
                        tasks.spawn(planner.run(stop_rx.clone()));
                    }
                    // One robot that cannot be served (another planner has it, a bad
                    // config) leaves the others served, and takes no place of theirs.
                    Err(e) => tracing::error!("{}", convey_node::error_chain(&e)),
                }
            }
            _ = step.tick(), if failover.is_some() => {
                if let Some(f) = failover.as_mut() {
                    f.step().await;
                    let share = f.commanding();
                    if last_share != Some(share) {
                        tracing::info!("commanding {} of the {} robots served", share.0, share.1);
                        last_share = Some(share);
                    }
                }
            }
            Some(done) = tasks.join_next(), if !tasks.is_empty() => {
                // A robot's planner ended on its own: an error worth stopping for —
                // unless it gave way to a planner of that robot that came up first
                // while this process serves others: they are served on.
                let error = match done {
                    Ok(Ok(())) => anyhow::anyhow!("a robot's planner stopped"),
                    Ok(Err(e)) => e,
                    Err(e) => anyhow::anyhow!("a robot's planner failed: {e}"),
                };
                let gave_way = matches!(
                    error.downcast_ref::<convey_node::PeerError>(),
                    Some(convey_node::PeerError::Outranked { .. })
                );
                if gave_way && !tasks.is_empty() {
                    served -= 1;
                    tracing::warn!("serving {served} robots: {error}");
                    continue;
                }
                failed = Some(error);
                break;
            }
        }
    }
    let _ = stop_tx.send(true);
    while let Some(done) = tasks.join_next().await {
        match done {
            Ok(Ok(())) => {}
            Ok(Err(e)) => tracing::warn!("{}", convey_node::error_chain(&e)),
            Err(e) => tracing::warn!("a robot's planner failed: {e}"),
        }
    }
    failed.map_or(Ok(()), Err)
}

/// Sends each robot id whose executor's liveliness token appears (at start, those up).
async fn watch_executors(
    session: &zenoh::Session,
    seen: mpsc::UnboundedSender<RobotId>,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    session
        .liveliness()
        .declare_subscriber(format!("convey/*/alive/{}/*", Node::Robot.name()))
        .history(true)
        .callback(move |sample| {
            if sample.kind() != SampleKind::Put {
                return;
            }
            let key = sample.key_expr().as_str();
            if let Some(robot) = robot_of_key(key)
                && Keys::new(&robot).node_of_alive_key(key).is_some()
            {
                let _ = seen.send(robot);
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("watching the executors' liveliness: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> Setup {
        Setup {
            base: PlannerServiceConfig::default(),
            per_robot: BTreeMap::new(),
            scene: None,
            layout: None,
            recording: convey_viz::RerunArgs::default(),
            drawn_arm: convey_viz::DrawnArmArgs::default(),
            ros2: node::ros2::Ros2Args::default(),
            bag: None,
            failover: false,
        }
    }

    fn ids(ids: &[&str]) -> Robots {
        Robots::Listed(ids.iter().map(|id| id.parse().unwrap()).collect())
    }

    #[test]
    fn several_robots_need_paths_that_name_them() {
        let mut s = setup();
        s.bag = Some("runs/run.mcap".into());
        assert!(s.check(&ids(&["a"])).is_ok());
        let e = s.check(&ids(&["a", "b"])).unwrap_err().to_string();
        assert!(e.contains("{robot}"), "{e}");
        assert!(s.check(&Robots::Seen { max: 4 }).is_err());
        s.bag = Some("runs/{robot}.mcap".into());
        assert!(s.check(&ids(&["a", "b"])).is_ok());
        let a: RobotId = "a".parse().unwrap();
        assert_eq!(
            s.for_robot(&a, true).bag,
            Some(PathBuf::from("runs/a.mcap"))
        );
        s.recording.rerun = RerunTarget::Serve(convey_viz::DEFAULT_SERVE);
        assert!(s.check(&ids(&["a"])).is_ok());
        assert!(s.check(&ids(&["a", "b"])).is_err());
        s.recording.rerun = RerunTarget::Save("x.rrd".into());
        assert!(s.check(&ids(&["a", "b"])).is_err());
    }

    #[test]
    fn a_list_is_checked_and_each_robot_gets_its_own_config_and_namespace() {
        let mut s = setup();
        assert!(s.check(&ids(&["a", "a"])).is_err());
        assert!(s.check(&Robots::Listed(vec![])).is_err());
        let b: RobotId = "b".parse().unwrap();
        let special = PlannerServiceConfig {
            layout: "near".into(),
            ..PlannerServiceConfig::default()
        };
        s.per_robot.insert(b.clone(), special);
        assert!(
            s.check(&ids(&["a"]))
                .unwrap_err()
                .to_string()
                .contains("robot b")
        );
        assert!(s.check(&ids(&["a", "b"])).is_ok());
        assert_eq!(s.for_robot(&b, true).config.layout, "near");
        let a: RobotId = "a".parse().unwrap();
        assert_eq!(s.for_robot(&a, true).config.layout, "far");
        s.ros2.ros2_namespace = "/".into();
        assert_eq!(s.for_robot(&a, true).ros2.ros2_namespace, "/a");
        assert_eq!(s.for_robot(&a, false).ros2.ros2_namespace, "/");
    }
}
