//! `--ros2`: what the planner decides, on ROS 2 topics — the blended command as
//! `geometry_msgs/TwistStamped` on `convey/command` (base frame, m/s; zero while the
//! deadman is released), and the belief on `convey/belief` as a
//! `sensor_msgs/JointState` used as a stamped, named vector: `name` the task names,
//! `position` each task's probability. JointState because it is the one standard
//! message that is stamped and names every entry, so `ros2 topic echo`, PlotJuggler
//! and Foxglove show each task's belief by name; `Float64MultiArray` has no stamp and
//! no names, and a convey message package would have to be built on every ROS machine.

use anyhow::{Context, Result};
use convey_assist::assistance::SharedAutonomy;
use convey_math::Vector;
use convey_node::RateLimitedWarning;
use convey_node::ros2::{Ros2Args, Ros2Node, Ros2Publisher};
use convey_ros2::Qos;
use convey_ros2::msg::{Header, JointState, Time, TwistStamped, Vector3};
use std::time::Duration;

static UNSENT: RateLimitedWarning =
    RateLimitedWarning::new("ROS 2 message not sent", Duration::from_secs(5));

/// The tick's decision as ROS 2 messages, refilled in place each tick (no allocation
/// once the task names are in place); published by [`Ros2Out`] and recorded in the
/// bag.
#[derive(Default)]
pub struct Decided {
    pub command: TwistStamped,
    pub belief: JointState,
}

impl Decided {
    pub fn new() -> Decided {
        Decided {
            command: TwistStamped {
                header: Header {
                    frame_id: "base".into(),
                    ..Header::default()
                },
                ..TwistStamped::default()
            },
            belief: JointState::default(),
        }
    }

    /// This tick's command (what was sent to the executor: linear and angular
    /// velocity, base frame) and the belief after it.
    pub fn update(
        &mut self,
        linear: &Vector,
        angular: &[f64; 3],
        planner: &SharedAutonomy,
        now_ns: u64,
    ) {
        let stamp = Time::from_nanos(now_ns);
        self.command.header.stamp = stamp;
        self.command.twist.linear = Vector3::from_array(linear.to_array3());
        self.command.twist.angular = Vector3::from_array(*angular);
        let belief = &mut self.belief;
        belief.header.stamp = stamp;
        let tasks = planner.tasks();
        let same_tasks = belief.name.len() == tasks.len()
            && belief.name.iter().zip(tasks).all(|(n, t)| *n == t.name);
        if !same_tasks {
            belief.name = tasks.iter().map(|t| t.name.clone()).collect();
        }
        belief.position.clear();
        belief.position.extend(planner.belief().probabilities());
    }
}

pub struct Ros2Out {
    _node: Ros2Node,
    command: Ros2Publisher<TwistStamped>,
    belief: Ros2Publisher<JointState>,
}

impl Ros2Out {
    pub fn declare(session: &zenoh::Session, args: &Ros2Args) -> Result<Ros2Out> {
        let node = Ros2Node::declare(session, args, "convey_planner")
            .context("joining the ROS 2 graph")?;
        let command = node.publisher::<TwistStamped>("convey/command", Qos::default())?;
        let belief = node.publisher::<JointState>("convey/belief", Qos::default())?;
        tracing::info!(
            "ROS 2: publishing {} and {}",
            command.topic(),
            belief.topic()
        );
        Ok(Ros2Out {
            _node: node,
            command,
            belief,
        })
    }

    /// Publishes one tick's decision, stamped `now_ns`.
    pub fn publish(&mut self, decided: &Decided, now_ns: u64) {
        if let Err(e) = self.command.publish(&decided.command, now_ns) {
            UNSENT.warn(&e);
        }
        if let Err(e) = self.belief.publish(&decided.belief, now_ns) {
            UNSENT.warn(&e);
        }
    }
}
