//! convey's rerun dashboards. A [`RerunRecorder`] owns a rerun recording on its own
//! thread; nodes hand it what they publish or receive ([`Event`]s) without ever
//! blocking — when the queue is full the event is dropped and counted. Each payload
//! type owns its conversion to rerun (`status_log`, `robot_log`, `scene_log`), and
//! every entity path is built in [`entities`].

mod arm_log;
pub mod entities;
mod event;
mod fleet;
mod layout;
mod recorder;
mod rerun_target;
mod robot_log;
mod scene_log;
mod scope;
mod status_log;

pub use event::{Event, GoalMarker};
pub use fleet::{DASHBOARD_DROPPED, DASHBOARD_LOG, FleetLog};
pub use recorder::{
    FINISH_DEADLINE, Finished, RerunHandle, RerunRecorder, VizError, open_stream, serve,
};
pub use rerun_target::{DEFAULT_SERVE, DrawnArmArgs, RerunArgs, RerunTarget, recording_id};
pub use scope::{ROBOTS, Scope, robot_prefix};
