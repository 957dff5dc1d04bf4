//! A ROS 2 teleop topic as the input (`--input ros2:joy[:TOPIC]`,
//! `ros2:twist[:TOPIC]`), over rmw_zenoh's wire: `sensor_msgs/Joy` from `joy_node`
//! goes through the same deadband, scale and deadman as the gamepad;
//! `geometry_msgs/Twist` or `TwistStamped` from `teleop_twist_joy` (or any teleop
//! node) is a twist in the mapping's frames (`mapping.linear_frame`,
//! `angular_frame`), clamped to the station's speeds. Silence, or
//! a stamp older than `ros2.stale_after`, is zero command. A Joy button
//! (`ros2.joy_gripper_button`) works the gripper like the gamepad's.

use super::{InputSource, Reading, Request, View};
use crate::config::{AxisMap, DEVICE_AXES, Ros2InputConfig};
use crate::gripper::GripperInput;
use anyhow::Result;
use convey_node::ros2::{Accepted, Incoming, Ros2Node, Ros2Subscription};
use convey_ros2::Qos;
use convey_ros2::msg::{Joy, Time, Twist, TwistStamped};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Which message the topic carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ros2Kind {
    /// `sensor_msgs/msg/Joy` (default topic `joy`).
    Joy,
    /// `geometry_msgs/msg/Twist` or `TwistStamped` (default topic `cmd_vel`).
    Twist,
}

impl Ros2Kind {
    pub fn default_topic(self) -> &'static str {
        match self {
            Ros2Kind::Joy => "joy",
            Ros2Kind::Twist => "cmd_vel",
        }
    }
}

static JOY: [Accepted; 1] = [Accepted::of::<Joy>()];
static TWISTS: [Accepted; 2] = [Accepted::of::<Twist>(), Accepted::of::<TwistStamped>()];

/// The latest reading, whether its gripper and ready buttons are held (Joy only), and
/// when it came.
type Slot = Arc<Mutex<Option<(Reading, Option<JoyButtons>, Instant)>>>;

/// The Joy buttons with a job besides the deadman, as held in one message.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct JoyButtons {
    gripper: bool,
    ready: bool,
}

pub struct Ros2Input {
    kind: Ros2Kind,
    topic: String,
    latest: Slot,
    stale_after: Duration,
    subscription: Ros2Subscription,
    started: Instant,
    last_notice: Option<Instant>,
    /// The gripper and ready buttons as last read, and a request not taken yet.
    held: JoyButtons,
    request: Option<Request>,
}

static STALE: convey_node::RateLimitedWarning = convey_node::RateLimitedWarning::new(
    "stale ROS 2 teleop message ignored",
    Duration::from_secs(5),
);
static NOT_FINITE: convey_node::RateLimitedWarning = convey_node::RateLimitedWarning::new(
    "ROS 2 twist with a non-finite value ignored",
    Duration::from_secs(5),
);
static MISSING: convey_node::RateLimitedWarning = convey_node::RateLimitedWarning::new(
    "Joy message lacks a configured axis or button (read as zero / released)",
    Duration::from_secs(10),
);

impl Ros2Input {
    /// Subscribes through the station's ROS 2 node (which must outlive the input).
    pub fn open(
        node: &Ros2Node,
        kind: Ros2Kind,
        topic: Option<&str>,
        config: &Ros2InputConfig,
    ) -> Result<Self> {
        let topic = node.qualified(topic.unwrap_or(kind.default_topic()))?;
        let latest: Slot = Arc::default();
        let slot = latest.clone();
        let stale_after = Duration::from_secs_f64(config.stale_after);
        let config = config.clone();
        let subscription = match kind {
            Ros2Kind::Joy => node.subscribe(&topic, &JOY, Qos::sensor_data(), move |m| {
                if let Some(joy) = m.decode::<Joy>()
                    && fresh(&m, joy.header.stamp, stale_after)
                {
                    let (reading, buttons) = joy_reading(&joy, &config);
                    put(&slot, reading, Some(buttons));
                }
            })?,
            Ros2Kind::Twist => node.subscribe(&topic, &TWISTS, Qos::default(), move |m| {
                let twist = match m.type_index {
                    0 => m.decode::<Twist>(),
                    _ => m
                        .decode::<TwistStamped>()
                        .filter(|t| fresh(&m, t.header.stamp, stale_after))
                        .map(|t| t.twist),
                };
                let Some(twist) = twist else { return };
                let (linear, angular) = (twist.linear.to_array(), twist.angular.to_array());
                if !linear.iter().chain(&angular).all(|v| v.is_finite()) {
                    m.refuse();
                    NOT_FINITE.warn(&format_args!("{linear:?} {angular:?}"));
                    return;
                }
                put(
                    &slot,
                    Reading::Twist {
                        linear,
                        angular,
                        deadman: true,
                    },
                    None,
                );
            })?,
        };
        tracing::info!(
            "reading {} on ROS 2 topic {topic} (zero command after {} ms of silence)",
            match kind {
                Ros2Kind::Joy => "sensor_msgs/msg/Joy",
                Ros2Kind::Twist => "geometry_msgs/msg/Twist or TwistStamped",
            },
            stale_after.as_millis()
        );
        Ok(Ros2Input {
            kind,
            topic,
            latest,
            stale_after,
            subscription,
            started: Instant::now(),
            last_notice: None,
            held: JoyButtons::default(),
            request: None,
        })
    }
}

fn put(slot: &Slot, reading: Reading, buttons: Option<JoyButtons>) {
    if let Ok(mut s) = slot.lock() {
        *s = Some((reading, buttons, Instant::now()));
    }
}

/// Whether a stamp is within `stale_after` of the station's clock (either way).
fn fresh(m: &Incoming<'_>, stamp: Time, stale_after: Duration) -> bool {
    let now = convey_protocol::clock::now_ns() as f64;
    let age = stamp.to_nanos().map(|ns| (now - ns as f64) / 1e9);
    match age {
        Some(age) if age.abs() <= stale_after.as_secs_f64() => true,
        _ => {
            m.refuse();
            STALE.warn(&match age {
                Some(age) if age > 0.0 => {
                    format!("stamped {age:.3} s ago (are the clocks in sync?)")
                }
                Some(age) => format!("stamped {:.3} s ahead (are the clocks in sync?)", -age),
                None => "invalid stamp".into(),
            });
            false
        }
    }
}

/// Joy → the gamepad's six device axes and deadman, and whether the gripper and ready
/// buttons are held (a missing button is released).
fn joy_reading(joy: &Joy, config: &Ros2InputConfig) -> (Reading, JoyButtons) {
    let axis = |m: AxisMap| match joy.axes.get(m.axis) {
        Some(&v) => {
            let v = f64::from(v);
            if m.invert { -v } else { v }
        }
        None => {
            MISSING.warn(&format_args!("axis {} of {}", m.axis, joy.axes.len()));
            0.0
        }
    };
    let axes = config.joy_axes.map(axis);
    let deadman = match joy.buttons.get(config.joy_deadman_button) {
        Some(&b) => b != 0,
        None => {
            MISSING.warn(&format_args!(
                "button {} of {}",
                config.joy_deadman_button,
                joy.buttons.len()
            ));
            false
        }
    };
    let held = |button: usize| joy.buttons.get(button).is_some_and(|b| *b != 0);
    (
        Reading::Axes { axes, deadman },
        JoyButtons {
            gripper: held(config.joy_gripper_button),
            ready: held(config.joy_ready_button),
        },
    )
}

impl InputSource for Ros2Input {
    fn name(&self) -> &'static str {
        match self.kind {
            Ros2Kind::Joy => "ros2:joy",
            Ros2Kind::Twist => "ros2:twist",
        }
    }

    fn dropped(&self) -> u64 {
        self.subscription.drops.total()
    }

    fn take_request(&mut self) -> Option<Request> {
        self.request.take()
    }

    fn read(&mut self, _: &View) -> Reading {
        let latest = self.latest.lock().ok().and_then(|s| *s);
        match latest {
            Some((reading, buttons, at)) if at.elapsed() <= self.stale_after => {
                // A press or a release of the gripper button, a press of the ready
                // button; a silent stream makes none (the gripper is not opened
                // because the topic went quiet).
                // One request a read: a ready press that comes with a gripper change
                // is taken on the next message.
                if let Some(now) = buttons {
                    if now.gripper != self.held.gripper {
                        self.request = Some(Request::Gripper(if now.gripper {
                            GripperInput::Pressed
                        } else {
                            GripperInput::Released
                        }));
                        self.held.gripper = now.gripper;
                    } else if now.ready != self.held.ready {
                        if now.ready {
                            self.request = Some(Request::Ready);
                        }
                        self.held.ready = now.ready;
                    }
                }
                reading
            }
            _ => {
                let quiet_since = latest.map_or(self.started, |(_, _, at)| at);
                let due = self
                    .last_notice
                    .is_none_or(|t| t.elapsed() > Duration::from_secs(10));
                if due && quiet_since.elapsed() > Duration::from_secs(2) {
                    tracing::warn!(
                        "nothing fresh on {} for {:.0} s: commanding nothing",
                        self.topic,
                        quiet_since.elapsed().as_secs_f64()
                    );
                    self.last_notice = Some(Instant::now());
                }
                Reading::Axes {
                    axes: [0.0; DEVICE_AXES],
                    deadman: false,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joy_maps_like_a_gamepad_and_a_short_message_is_zero_and_released() {
        let config = Ros2InputConfig::default();
        let mut joy = Joy {
            axes: vec![0.5, -0.25, 0.0, 0.75, 1.0, 0.0, 1.0, -1.0],
            buttons: vec![0, 0, 0, 0, 1, 0],
            ..Joy::default()
        };
        // Right stick left (+0.75 from joy_node) is −0.75; D-pad left (+1) is −1 on the
        // right/left axis, D-pad down (−1) is −1 on the up/down axis.
        assert_eq!(
            joy_reading(&joy, &config),
            (
                Reading::Axes {
                    axes: [-0.5, -0.25, 1.0, -0.75, -1.0, -1.0],
                    deadman: true
                },
                JoyButtons::default()
            )
        );
        joy.buttons[0] = 1;
        assert!(joy_reading(&joy, &config).1.gripper);
        joy.buttons.extend([0, 1]);
        assert_eq!(
            joy_reading(&joy, &config).1,
            JoyButtons {
                gripper: true,
                ready: true
            }
        );
        joy.axes.truncate(2);
        joy.buttons.truncate(3);
        joy.buttons[0] = 0;
        assert_eq!(
            joy_reading(&joy, &config),
            (
                Reading::Axes {
                    axes: [-0.5, -0.25, 0.0, 0.0, 0.0, 0.0],
                    deadman: false
                },
                JoyButtons::default()
            )
        );
    }
}
