//! convey's rerun dashboards. A [`Recorder`] owns a rerun recording on its own
//! thread; nodes hand it what they publish or receive ([`Event`]s) without ever
//! blocking — when the queue is full the event is dropped and counted. Each payload
//! type owns its conversion to rerun (`status_log`, `robot_log`, `scene_log`), and
//! every entity path is built in [`entities`].

mod arm_log;
pub mod entities;
mod layout;
mod recorder;
mod robot_log;
mod scene_log;
mod status_log;

pub use recorder::{Event, Goal, Recorder, VizError};
