//! The recording thread. Nodes `send` events from any thread, including a control
//! loop: a bounded queue and `try_send`, so a slow viewer or disk never blocks the
//! caller — a full queue drops the event and counts it.

use crate::RerunTarget;
use crate::arm_log::ArmViz;
use crate::event::Event;
use crate::robot_log::RobotLog;
use crate::scope::Scope;
use crate::status_log::StatusLog;
use crate::{entities, scene_log};
use convey_arm::ArmModel;
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why a recording could not start.
#[derive(Debug, Error)]
pub enum VizError {
    /// rerun refused the target (the cause follows in the error's chain, once).
    #[error("rerun refused the recording target")]
    Rerun(#[from] rerun::RecordingStreamError),
    /// The arm's URDF did not load.
    #[error("the arm's URDF: {0}")]
    Arm(String),
    /// The recording thread did not start.
    #[error("starting the recording thread")]
    Thread(#[from] std::io::Error),
    /// `--rerun serve`'s address cannot be bound (another node serves there).
    #[error(
        "rerun serve: cannot listen on {addr} (another node's viewer server?); give this one its own, e.g. --rerun serve:127.0.0.1:9878"
    )]
    ServeAddress {
        /// The address asked for.
        addr: std::net::SocketAddr,
        /// Why it cannot be bound.
        source: std::io::Error,
    },
}

const QUEUE: usize = 4096;

/// How long [`RerunRecorder::finish`] waits for the recording to be written out. A sink
/// that cannot take it (a viewer that is not there) must not keep a node from exiting.
pub const FINISH_DEADLINE: Duration = Duration::from_secs(2);

enum Message {
    Event(Event),
    /// Write out what is queued and close the recording.
    Finish,
}

/// The recording: its thread, and the handles nodes send events through.
pub struct RerunRecorder {
    handle: RerunHandle,
    thread: Option<std::thread::JoinHandle<()>>,
    done: Receiver<()>,
}

/// Where events go: cloneable, shareable across threads, never blocks.
#[derive(Clone)]
pub struct RerunHandle {
    tx: SyncSender<Message>,
    dropped: Arc<AtomicU64>,
}

/// How [`RerunRecorder::finish`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finished {
    /// Everything queued was handed to the sink.
    Complete,
    /// The sink did not take it within [`FINISH_DEADLINE`]; the recording thread is
    /// left behind (it ends with the process).
    TimedOut,
}

impl RerunRecorder {
    /// Opens the recording `target` (`None` for `off`). `recording_id` lets several
    /// nodes streaming to one viewer land in one recording.
    pub fn start(
        target: &RerunTarget,
        node: &str,
        recording_id: &str,
        arm: ArmModel,
    ) -> Result<Option<RerunRecorder>, VizError> {
        let builder = RecordingStreamBuilder::new("convey").recording_id(recording_id);
        let Some(stream) = open_stream(builder, target)? else {
            return Ok(None);
        };
        Self::with_stream(stream, node, arm).map(Some)
    }

    /// A recorder on an existing stream (e.g. a memory sink in benchmarks).
    pub fn with_stream(
        stream: RecordingStream,
        node: &str,
        arm: ArmModel,
    ) -> Result<RerunRecorder, VizError> {
        let arm = ArmViz::new(arm).map_err(VizError::Arm)?;
        let (tx, rx) = sync_channel(QUEUE);
        let (done_tx, done) = sync_channel(1);
        let node = node.to_string();
        let thread = std::thread::Builder::new()
            .name("rerun".into())
            .spawn(move || {
                record(stream, &node, arm, rx);
                let _ = done_tx.send(());
            })?;
        Ok(RerunRecorder {
            handle: RerunHandle {
                tx,
                dropped: Arc::new(AtomicU64::new(0)),
            },
            thread: Some(thread),
            done,
        })
    }

    /// A handle to send events through, from any thread.
    pub fn handle(&self) -> RerunHandle {
        self.handle.clone()
    }

    /// Queues an event; never blocks.
    pub fn send(&self, event: Event) {
        self.handle.send(event);
    }

    /// Events dropped because the recording thread fell behind.
    pub fn dropped(&self) -> u64 {
        self.handle.dropped()
    }

    /// Writes out what is queued and closes the recording, within
    /// [`FINISH_DEADLINE`] whatever the sink does.
    pub fn finish(&mut self) -> Finished {
        let Some(thread) = self.thread.take() else {
            return Finished::Complete;
        };
        let deadline = Instant::now() + FINISH_DEADLINE;
        // The queue may be full behind a stuck sink: keep offering until the deadline.
        let mut asked = false;
        while !asked && Instant::now() < deadline {
            match self.handle.tx.try_send(Message::Finish) {
                Ok(()) | Err(TrySendError::Disconnected(_)) => asked = true,
                Err(TrySendError::Full(_)) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
        let left = deadline.saturating_duration_since(Instant::now());
        match self.done.recv_timeout(left) {
            Ok(()) | Err(RecvTimeoutError::Disconnected) => {
                if thread.join().is_err() {
                    tracing::warn!(
                        "the rerun recording thread panicked; the recording may be incomplete"
                    );
                }
                Finished::Complete
            }
            Err(RecvTimeoutError::Timeout) => {
                tracing::warn!(
                    "the rerun recording was not written out within {} s (is the viewer gone?); leaving it",
                    FINISH_DEADLINE.as_secs()
                );
                Finished::TimedOut
            }
        }
    }
}

impl Drop for RerunRecorder {
    fn drop(&mut self) {
        self.finish();
    }
}

impl RerunHandle {
    /// Queues an event; never blocks.
    pub fn send(&self, event: Event) {
        // After `finish` the channel is closed: a late event is not one the recording
        // fell behind on, so only a full queue counts as dropped.
        if let Err(TrySendError::Full(_)) = self.tx.try_send(Message::Event(event)) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Events dropped because the recording thread fell behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The stream `builder` makes for `target` (`None` for `off`), as every node and the
/// dashboard open theirs.
pub fn open_stream(
    builder: RecordingStreamBuilder,
    target: &RerunTarget,
) -> Result<Option<RecordingStream>, VizError> {
    Ok(Some(match target {
        RerunTarget::Off => return Ok(None),
        RerunTarget::Save(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)?;
            }
            builder.save(path)?
        }
        RerunTarget::Spawn => builder.spawn()?,
        RerunTarget::Connect(url) => {
            let url = url
                .clone()
                .unwrap_or_else(|| DEFAULT_VIEWER_URL.to_string());
            if !viewer_listening(&url) {
                tracing::warn!(
                    "no rerun viewer is listening at {url}: the recording waits in memory until one does (start one with `rerun`, or use --rerun save:FILE)"
                );
            }
            builder.connect_grpc_opts(url)?
        }
        RerunTarget::Serve(addr) => serve(builder, *addr, Vec::new())?,
    }))
}

/// Hosts rerun's gRPC server at `addr`, keeping at most 1 GiB for late viewers (the
/// oldest data goes first; static data — the scene, the arm — stays). Web viewers
/// loaded from localhost reach it; `web_origins` (wildcard patterns such as
/// `http://*:9090`) admits pages served from elsewhere.
pub fn serve(
    builder: RecordingStreamBuilder,
    addr: std::net::SocketAddr,
    web_origins: Vec<String>,
) -> Result<RecordingStream, VizError> {
    // rerun binds in a thread of its own and only logs a failure, leaving a node that
    // serves nothing: try the address first, so a taken one is an error at start.
    std::net::TcpListener::bind(addr).map_err(|source| VizError::ServeAddress { addr, source })?;
    let options = rerun::ServerOptions {
        memory_limit: rerun::MemoryLimit::from_bytes(1 << 30),
        cors_allowed_origins: web_origins,
        ..Default::default()
    };
    let stream = builder.serve_grpc_opts(addr.ip().to_string(), addr.port(), options)?;
    tracing::info!(
        "rerun: serving viewers at {} (e.g. `rerun {}`)",
        RerunTarget::viewer_url(addr),
        RerunTarget::viewer_url(addr)
    );
    Ok(stream)
}

#[cfg(test)]
mod serve_tests {
    use super::*;

    /// A taken address is an error at once, naming the address and a way out.
    #[test]
    fn serving_on_a_taken_port_is_an_error_at_start() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = taken.local_addr().unwrap();
        let Err(e) = serve(RecordingStreamBuilder::new("convey-test"), addr, Vec::new()) else {
            panic!("serving on a taken port succeeded");
        };
        let text = e.to_string();
        assert!(matches!(e, VizError::ServeAddress { .. }), "{text}");
        assert!(
            text.contains(&addr.to_string()) && text.contains("--rerun serve:"),
            "{text}"
        );
    }
}

/// rerun's default gRPC address of a local viewer.
const DEFAULT_VIEWER_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Whether something accepts TCP connections at the URL's host and port.
fn viewer_listening(url: &str) -> bool {
    let authority = url
        .split_once("://")
        .map_or(url, |(_, rest)| rest)
        .split('/')
        .next()
        .unwrap_or_default();
    let Ok(mut addrs) = std::net::ToSocketAddrs::to_socket_addrs(authority) else {
        return false;
    };
    addrs.any(|a| std::net::TcpStream::connect_timeout(&a, Duration::from_millis(300)).is_ok())
}

fn record(rec: RecordingStream, node: &str, arm: ArmViz, rx: Receiver<Message>) {
    let result = (|| -> Result<(), rerun::RecordingStreamError> {
        crate::layout::send(&rec)?;
        let scope = Scope::root(&rec);
        scene_log::log_table(&scope)?;
        arm.log_geometry(&scope)?;
        rec.log(
            entities::LOG,
            &rerun::TextLog::new(format!("{node} recording started")),
        )?;
        let mut status = StatusLog::default();
        let mut robot = RobotLog::new(arm);
        let mut clock = Clock::default();
        while let Ok(Message::Event(event)) = rx.recv() {
            match event {
                Event::Status(s) => {
                    clock.set(&rec, s.stamp_ns, Some(s.counters.ticks));
                    status.log(&scope, &s)?;
                }
                Event::Robot(state) => {
                    clock.set(&rec, state.header.stamp_ns, None);
                    robot.log(&scope, &state)?;
                }
                Event::Goals(goals) => scene_log::log_goals(&scope, &goals)?,
                Event::Objects(objects) => robot.set_objects(&scope, objects)?,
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
        robot.finish(&scope)?;
        Ok(())
    })();
    if let Err(e) = result {
        tracing::warn!("rerun recording stopped: {e}");
    }
    if let Err(e) = rec.flush_with_timeout(FINISH_DEADLINE) {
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
