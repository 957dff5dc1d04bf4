//! Stopping nodes. SIGINT or SIGTERM to any node: it exits cleanly, the arm is at
//! rest, its rerun recording is complete (readable to the end, every status in it) and
//! its log ends with its last words. SIGKILL to the planner: its recording loses no
//! more than the last second before the kill. A planner streaming to a viewer that is
//! not there warns at start and still exits promptly.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::observer::{Observer, lock};
use convey_tests::{NodeProcess, Topology, wait_for_listener};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What a recording holds, read message by message the way a viewer replays it.
struct Recording {
    /// Every message decoded, up to the end of the file (a killed writer leaves a
    /// cut-off last message behind, which is where reading stops).
    complete: bool,
    messages: usize,
    /// The highest planner tick any row is logged at.
    max_tick: Option<i64>,
}

fn read_recording(path: &Path) -> Recording {
    use rerun::external::re_log_encoding::Decoder;
    use rerun::external::re_log_types::{LogMsg, StoreKind};
    let file =
        std::fs::File::open(path).unwrap_or_else(|e| panic!("opening {}: {e}", path.display()));
    let mut recording = Recording {
        complete: true,
        messages: 0,
        max_tick: None,
    };
    let decoder = match Decoder::<LogMsg>::decode_eager(std::io::BufReader::new(file)) {
        Ok(d) => d,
        Err(_) => {
            recording.complete = false;
            return recording;
        }
    };
    for message in decoder {
        let Ok(message) = message else {
            recording.complete = false;
            break;
        };
        recording.messages += 1;
        if let LogMsg::ArrowMsg(store, arrow) = message
            && store.kind() == StoreKind::Recording
            && let Ok(chunk) = rerun::log::Chunk::from_arrow_msg(&arrow)
        {
            for (name, column) in chunk.timelines() {
                if name.as_str() == "tick" {
                    let max = column.time_range().max().as_i64();
                    recording.max_tick = Some(recording.max_tick.map_or(max, |m| m.max(max)));
                }
            }
        }
    }
    recording
}

/// The operator's input: back and forth along x with the deadman held, for a minute.
fn script(dir: &Path) -> PathBuf {
    let path = dir.join("operator.script");
    let mut text = String::new();
    for i in 0..40 {
        let x = if i % 2 == 0 { 0.8 } else { -0.8 };
        text.push_str(&format!("{:.1} {x} 0 0 1\n", i as f64 * 1.5));
    }
    std::fs::write(&path, text).unwrap();
    path
}

struct Stack {
    dir: PathBuf,
    planner: NodeProcess,
    robot: NodeProcess,
    operator: NodeProcess,
    observer: Observer,
}

impl Stack {
    fn start(name: &str) -> Stack {
        Self::start_with(name, None)
    }

    /// A stack whose planner records to `planner_rerun` instead of a file.
    fn start_with(name: &str, planner_rerun: Option<&str>) -> Stack {
        let topology = Topology::new(&format!("{name}-{}", std::process::id())).unwrap();
        let dir = std::env::temp_dir().join(&topology.robot_id);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let save = |node: &str| format!("save:{}", dir.join(format!("{node}.rrd")).display());
        let planner = NodeProcess::spawn_logged(
            "planner",
            "convey-planner",
            &topology.planner_args(&[
                "--layout",
                "middle",
                "--rerun",
                planner_rerun.unwrap_or(&save("planner")),
            ]),
            &dir.join("planner.log"),
        )
        .unwrap();
        assert!(wait_for_listener(
            topology.planner_port,
            Duration::from_secs(20)
        ));
        let robot = NodeProcess::spawn_logged(
            "robot",
            "convey-robot",
            &topology.robot_args(&["--rerun", &save("robot")]),
            &dir.join("robot.log"),
        )
        .unwrap();
        assert!(wait_for_listener(
            topology.robot_port,
            Duration::from_secs(20)
        ));
        let observer =
            Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
        let script = script(&dir);
        let operator = NodeProcess::spawn_logged(
            "operator",
            "convey-operator",
            &topology.operator_args(
                "run",
                &[
                    "--input",
                    &format!("script:{}", script.display()),
                    "--rerun",
                    &save("operator"),
                ],
            ),
            &dir.join("operator.log"),
        )
        .unwrap();
        observer.wait_for("the arm moving", Duration::from_secs(30), |o| {
            o.last_state()
                .filter(|s| s.linear_velocity.iter().map(|v| v * v).sum::<f64>() > 4e-4)
        });
        // A few seconds of driving, so there is a recording worth losing.
        std::thread::sleep(Duration::from_secs(3));
        Stack {
            dir,
            planner,
            robot,
            operator,
            observer,
        }
    }

    fn log(&self, node: &str) -> String {
        std::fs::read_to_string(self.dir.join(format!("{node}.log"))).unwrap_or_default()
    }

    fn recording(&self, node: &str) -> Recording {
        read_recording(&self.dir.join(format!("{node}.rrd")))
    }

    /// After a clean exit: the node's log ends with `last_words` and its recording
    /// reads to the end.
    fn assert_wrote_everything(&self, node: &str, last_words: &str) {
        let log = self.log(node);
        assert!(log.contains(last_words), "{node} log: {log}");
        let recording = self.recording(node);
        assert!(
            recording.complete && recording.messages > 10,
            "{node} recording cut short ({} messages)",
            recording.messages
        );
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Signals `process`, expects a clean exit; how long it took.
fn assert_clean_exit(process: &mut NodeProcess, signal: i32) -> Duration {
    let started = std::time::Instant::now();
    process.signal(signal);
    let status = process
        .wait(Duration::from_secs(10))
        .unwrap_or_else(|| panic!("{} did not exit within 10 s", process.name));
    let took = started.elapsed();
    assert!(status.success(), "{} exited with {status}", process.name);
    eprintln!("{} exited {took:?} after the signal", process.name);
    took
}

/// How long a node that served a session may take to exit on a signal. Nodes once
/// took 1.7–2.2 s (zenoh's close waited on links the peers had already dropped) and
/// now 30–80 ms; the bound is the target, 0.5 s, tripled for a loaded machine, so it
/// catches that regression without timing the machine.
const PROMPT_EXIT: Duration = Duration::from_millis(1500);

fn assert_prompt_exit(process: &mut NodeProcess, signal: i32) {
    let name = process.name.clone();
    let took = assert_clean_exit(process, signal);
    assert!(took < PROMPT_EXIT, "{name} took {took:?} to exit");
}

/// The arm is at rest now and stays so: the last states all have zero velocity.
fn assert_arm_at_rest(observer: &Observer, after_ns: u64) {
    let rest = observer.wait_for("the arm at rest", Duration::from_secs(5), |o| {
        lock(&o.states)
            .iter()
            .find(|s| s.header.stamp_ns > after_ns && s.linear_velocity == [0.0; 3])
            .copied()
    });
    std::thread::sleep(Duration::from_millis(300));
    let moved = lock(&observer.states)
        .iter()
        .any(|s| s.header.stamp_ns > rest.header.stamp_ns && s.linear_velocity != [0.0; 3]);
    assert!(!moved, "the arm moved after coming to rest");
}

#[test]
fn sigint_or_sigterm_to_any_node_leaves_the_arm_at_rest_and_everything_written() {
    let _serial = convey_tests::serial();
    let mut stack = Stack::start("shutdown");

    // The planner first, by SIGTERM (systemd stop), while the operator still drives:
    // it tells the executor to rest, and its recording holds every status it
    // published, up to the last tick.
    let t = convey_protocol::clock::now_ns();
    assert_prompt_exit(&mut stack.planner, libc::SIGTERM);
    let last_published = stack.observer.last_status().expect("planner status");
    assert_arm_at_rest(&stack.observer, t);
    stack.assert_wrote_everything("planner", "planner stopped");
    let planner = stack.recording("planner");
    assert!(
        planner.max_tick >= Some(last_published.counters.ticks as i64),
        "the recording stops at tick {:?}, the planner published tick {}",
        planner.max_tick,
        last_published.counters.ticks
    );

    // The operator, by SIGINT (Ctrl-C at the station): it releases the deadman.
    assert_prompt_exit(&mut stack.operator, libc::SIGINT);
    stack.assert_wrote_everything("operator", "operator stopped");

    // The executor, by SIGTERM: it brings the arm to rest before it exits and says so.
    assert_prompt_exit(&mut stack.robot, libc::SIGTERM);
    let last = stack.observer.last_state().expect("robot state");
    assert_eq!(
        last.linear_velocity, [0.0; 3],
        "the executor left the arm moving"
    );
    stack.assert_wrote_everything("robot", "arm at rest");
}

#[test]
fn a_killed_planner_loses_at_most_the_last_second_of_its_recording() {
    let _serial = convey_tests::serial();
    let mut stack = Stack::start("crash");
    stack.planner.kill();
    let statuses = lock(&stack.observer.statuses).clone();
    let last = statuses.last().expect("planner statuses").clone();
    let planner = stack.recording("planner");
    let recorded = planner.max_tick.expect("ticks in the recording");
    // The first status that had reached the recorded tick: everything the planner
    // published after it is what the crash lost.
    let kept = statuses
        .iter()
        .find(|s| s.counters.ticks as i64 >= recorded)
        .unwrap_or(&last);
    let lost = (last.stamp_ns.saturating_sub(kept.stamp_ns)) as f64 * 1e-9;
    eprintln!(
        "killed planner: recording ends at tick {recorded} ({} messages, cut off: {}); \
         last published tick {}; lost {:.0} ms",
        planner.messages,
        !planner.complete,
        last.counters.ticks,
        lost * 1e3
    );
    assert!(lost <= 1.0, "the crash lost {lost:.2} s of the recording");
    assert!(planner.messages > 10);
}

#[test]
fn a_planner_streaming_to_an_absent_viewer_warns_and_still_exits_promptly() {
    let _serial = convey_tests::serial();
    // Nothing listens on this port: the recording can never be delivered.
    let port = convey_tests::free_port().unwrap();
    let url = format!("connect:rerun+http://127.0.0.1:{port}/proxy");
    let mut stack = Stack::start_with("absent-viewer", Some(&url));
    let log = stack.log("planner");
    assert!(
        log.contains("no rerun viewer is listening"),
        "no warning at start: {log}"
    );
    let t = convey_protocol::clock::now_ns();
    // A bounded shutdown (the recorder gives up after 2 s); before, the planner never
    // exited.
    assert_clean_exit(&mut stack.planner, libc::SIGTERM);
    assert_arm_at_rest(&stack.observer, t);
    let log = stack.log("planner");
    assert!(log.contains("planner stopped"), "{log}");
}
