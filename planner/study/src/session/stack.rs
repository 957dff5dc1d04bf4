//! What a session needs of the stack it runs on — the live one over zenoh
//! ([`super::live::Live`]) or one inside this process on a simulated clock
//! ([`super::in_process::InProcess`]) — so that both run the same session code, write
//! the same records and bags, and are analysed alike.

use super::bag::ReachBag;
use anyhow::Result;
use convey_math::Vector;
use convey_protocol::prompt::StudyPrompt;
use std::sync::Arc;
use std::time::Duration;

/// The stack a session runs on (see the module).
pub trait Stack {
    /// The planner's configuration as `planner/config` replies it.
    fn planner_config(&self, timeout: Duration) -> Result<serde_json::Value>;
    /// Waits up to `timeout` for an operator station to be up.
    fn station_up(&self, timeout: Duration) -> Result<()>;
    /// Sends the arm home; returns where it is once there (within 1 cm of `home` if
    /// given).
    fn home(&self, home: Option<&Vector>) -> Result<Vector>;
    /// Shows `prompt` at the station (and records it into the reach's bag).
    fn prompt(&self, prompt: StudyPrompt) -> Result<()>;
    /// Changes the planner's configuration live (a `planner/config/change` request).
    fn change(&self, request: &serde_json::Value) -> Result<()>;
    /// Starts a new interaction: the planner's belief back to its prior.
    fn reset(&self) -> Result<()>;
    /// Whether the participant answered `step` (a prompt that waits for it) ready;
    /// if so, what their station drives with ("gamepad", "model:adapter seed 7").
    fn ready(&self, step: u32) -> Option<String>;
    /// Holds the arm at rest, whatever is commanded, for `reason` (`robot/hold`), or
    /// with `None` lets it move again.
    fn hold(&self, reason: Option<&str>) -> Result<()>;
    /// Records what is heard into `bag` from now on (`None`: into none), starting with
    /// the planner's latest status; returns the bag recorded into until now.
    fn record(&self, bag: Option<Arc<ReachBag>>) -> Option<Arc<ReachBag>>;
    /// Pushed commands heard so far of the station the planner follows.
    fn pushes(&self) -> u64;
    /// The planner's latest status: its number and its belief in `task`.
    fn belief(&self, task: &str) -> Option<(u64, f64)>;
    /// Where the arm is, from a fresh state.
    fn position(&self) -> Option<Vector>;
    /// Whether the planner's fighting detector has handed this operator the written
    /// description (from its latest status).
    fn written_added(&self) -> bool;
    /// What the planner believes the task is (from its latest status).
    fn theta_star(&self) -> String;
    /// The time on the stack's clock since it started.
    fn now(&self) -> Duration;
    /// Lets `d` pass on the stack's clock.
    fn wait(&self, d: Duration) -> Result<()>;
    /// Ends the link (the live one's zenoh session).
    fn close(self: Box<Self>) {}
}
