//! The recording thread. Nodes `send` events from any thread, including a control
//! loop: a bounded queue and `try_send`, so a slow viewer or disk never blocks the
//! caller — a full queue drops the event and counts it.

use crate::arm_log::ArmViz;
use crate::robot_log::RobotLog;
use crate::status_log::StatusLog;
use crate::{entities, scene_log};
use convey_common::arm::ArmModel;
use convey_common::node::RerunTarget;
use convey_common::status::PlannerStatus;
use convey_common::wire::RobotState;
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum VizError {
    #[error("rerun: {0}")]
    Rerun(#[from] rerun::RecordingStreamError),
    #[error("the arm's URDF: {0}")]
    Arm(String),
    #[error("starting the recording thread: {0}")]
    Thread(#[from] std::io::Error),
}

/// A goal of the current task set, drawn as a labelled point.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    pub name: String,
    pub position: [f64; 3],
}

#[derive(Clone, Debug)]
pub enum Event {
    Status(Box<PlannerStatus>),
    Robot(RobotState),
    Goals(Vec<Goal>),
    /// A swap, warning or other notable event for the text log.
    Message {
        warning: bool,
        text: String,
    },
}

const QUEUE: usize = 4096;

pub struct Recorder {
    tx: Option<SyncSender<Event>>,
    thread: Option<std::thread::JoinHandle<()>>,
    dropped: Arc<AtomicU64>,
}

impl Recorder {
    /// Opens the recording `target` (`None` for `off`). `recording_id` lets several
    /// nodes streaming to one viewer land in one recording.
    pub fn start(
        target: &RerunTarget,
        node: &str,
        recording_id: &str,
        arm: ArmModel,
    ) -> Result<Option<Recorder>, VizError> {
        let builder = RecordingStreamBuilder::new("convey").recording_id(recording_id);
        let stream = match target {
            RerunTarget::Off => return Ok(None),
            RerunTarget::Save(path) => {
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir)?;
                }
                builder.save(path)?
            }
            RerunTarget::Spawn => builder.spawn()?,
            RerunTarget::Connect(None) => builder.connect_grpc()?,
            RerunTarget::Connect(Some(url)) => builder.connect_grpc_opts(url.clone())?,
        };
        Self::with_stream(stream, node, arm).map(Some)
    }

    /// A recorder on an existing stream (e.g. a memory sink in benchmarks).
    pub fn with_stream(
        stream: RecordingStream,
        node: &str,
        arm: ArmModel,
    ) -> Result<Recorder, VizError> {
        let arm = ArmViz::new(arm).map_err(VizError::Arm)?;
        let (tx, rx) = sync_channel(QUEUE);
        let node = node.to_string();
        let thread = std::thread::Builder::new()
            .name("rerun".into())
            .spawn(move || record(stream, &node, arm, rx))?;
        Ok(Recorder {
            tx: Some(tx),
            thread: Some(thread),
            dropped: Arc::new(AtomicU64::new(0)),
        })
    }

    /// Queues an event; never blocks.
    pub fn send(&self, event: Event) {
        if let Some(tx) = &self.tx
            && let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = tx.try_send(event)
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Events dropped because the recording thread fell behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Writes out what is queued and closes the recording.
    pub fn finish(&mut self) {
        self.tx = None;
        if let Some(thread) = self.thread.take()
            && thread.join().is_err()
        {
            tracing::warn!("the rerun recording thread panicked; the recording may be incomplete");
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.finish();
    }
}

fn record(rec: RecordingStream, node: &str, arm: ArmViz, rx: Receiver<Event>) {
    let result = (|| -> Result<(), rerun::RecordingStreamError> {
        crate::layout::send(&rec)?;
        scene_log::log_table(&rec)?;
        arm.log_geometry(&rec)?;
        rec.log(
            entities::LOG,
            &rerun::TextLog::new(format!("{node} recording started")),
        )?;
        let mut status = StatusLog::default();
        let mut robot = RobotLog::new(arm);
        let mut clock = Clock::default();
        while let Ok(event) = rx.recv() {
            match event {
                Event::Status(s) => {
                    clock.set(&rec, s.stamp_ns, Some(s.counters.ticks));
                    status.log(&rec, &s)?;
                }
                Event::Robot(state) => {
                    clock.set(&rec, state.header.stamp_ns, None);
                    robot.log(&rec, &state)?;
                }
                Event::Goals(goals) => scene_log::log_goals(&rec, &goals)?,
                Event::Message { warning, text } => {
                    let level = if warning {
                        rerun::TextLogLevel::WARN
                    } else {
                        rerun::TextLogLevel::INFO
                    };
                    rec.log(entities::LOG, &rerun::TextLog::new(text).with_level(level))?;
                }
            }
        }
        robot.finish(&rec)?;
        Ok(())
    })();
    if let Err(e) = result {
        tracing::warn!("rerun recording stopped: {e}");
    }
    if let Err(e) = rec.flush_blocking() {
        tracing::warn!("rerun recording not flushed: {e}");
    }
}

/// Sets the timelines of each event: time since the first event (sender stamps)
/// and the latest planner tick.
#[derive(Default)]
struct Clock {
    origin_ns: Option<u64>,
    tick: Option<u64>,
}

impl Clock {
    fn set(&mut self, rec: &RecordingStream, stamp_ns: u64, tick: Option<u64>) {
        let origin = *self.origin_ns.get_or_insert(stamp_ns);
        rec.set_duration_secs(
            entities::TIME_TIMELINE,
            stamp_ns.saturating_sub(origin) as f64 * 1e-9,
        );
        if tick.is_some() {
            self.tick = tick;
        }
        if let Some(t) = self.tick {
            rec.set_time_sequence(entities::TICK_TIMELINE, t as i64);
        }
    }
}
