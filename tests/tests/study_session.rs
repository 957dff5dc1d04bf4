//! `convey-study session` through the real processes (issue 33): a planner, a
//! simulated arm and a station whose operator is a study model reaching for what the
//! session prompts. Participants get the conditions in turn, every reach of the
//! (shortened) protocol is recorded, an ID used twice is refused with nothing
//! overwritten, a session killed mid-way goes on with `--resume` from the first
//! reach it did not finish, and `convey-study analyze` reads the paper's measures from
//! the reaches' bags, refusing one of another session.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::{NodeProcess, Topology, binary, unique};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

struct Stack {
    topology: Topology,
    study: PathBuf,
    // None: a session refused before it looks for a stack.
    _robot: Option<NodeProcess>,
    _planner: Option<NodeProcess>,
}

impl Stack {
    fn start() -> Stack {
        let topology = Topology::new(&unique("session")).unwrap();
        let planner = topology.start_planner(&[]).unwrap();
        let robot = topology.start_robot(&[]).unwrap();
        let study = std::env::temp_dir().join(unique("convey-study-dir"));
        Stack {
            topology,
            study,
            _robot: Some(robot),
            _planner: Some(planner),
        }
    }

    /// A station whose operator is the study model `kind`, following the prompts.
    fn station(&self, kind: &str) -> NodeProcess {
        let input = format!("model:{kind}");
        NodeProcess::spawn(
            "operator",
            "convey-operator",
            &self.topology.operator_args("run", &["--input", &input]),
            true,
        )
        .unwrap()
    }

    fn session_args(&self, participant: &str, extra: &[&str]) -> Vec<String> {
        let study = self.study.display().to_string();
        let mut args = vec!["--study-dir", &study, "--participant", participant];
        // Shortened, unless the caller says how long.
        if !extra.contains(&"--reaches") {
            args.extend(["--reaches", "1"]);
        }
        if !extra.contains(&"--reach-timeout") {
            args.extend(["--reach-timeout", "40"]);
        }
        // A station that cannot answer fails the test, not hangs it.
        args.extend(["--ready-wait", "60"]);
        args.extend(extra);
        self.topology.client_args("session", &args)
    }

    fn session(&self, participant: &str, extra: &[&str]) -> Output {
        Command::new(binary("convey-study").unwrap())
            .args(self.session_args(participant, extra))
            .output()
            .unwrap()
    }

    fn record(&self, participant: &str) -> Value {
        read(&self.study.join(participant).join("session.json"))
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.study);
    }
}

fn read(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every planned reach done, reached, with inputs counted.
fn assert_complete(record: &Value) {
    let plan = record["plan"].as_array().unwrap();
    let reaches = record["reaches"].as_array().unwrap();
    // --reaches 1: one per block — part 2 before, part 1's three layouts, part 2
    // after, part 3.
    assert_eq!(plan.len(), 6, "{record:#}");
    assert_eq!(reaches.len(), plan.len(), "{record:#}");
    for (i, r) in reaches.iter().enumerate() {
        assert_eq!(r["index"].as_u64(), Some(i as u64));
        assert_eq!(r["completed"], true, "reach {i} not completed: {r}");
        assert!(
            r["inputs"].as_u64().unwrap() > 0,
            "reach {i} without inputs: {r}"
        );
    }
    assert!(record["finished_unix_s"].as_f64().is_some());
    assert_eq!(record["aborted"], false);
}

#[test]
fn participants_run_the_protocol_in_turn_and_a_killed_session_resumes() {
    let stack = Stack::start();

    // No station: the session stops before recording anything (a reach prompted to
    // nobody would count as failed).
    let alone = stack.session("P00", &["--station-wait", "2"]);
    let said = stderr(&alone);
    assert!(
        said.contains("no operator station") && said.contains("nothing was recorded"),
        "{said}"
    );
    assert!(!stack.study.join("P00").exists());

    // The first participant: the first condition, no description.
    let mut station = stack.station("adapter");
    let first = stack.session("P01", &[]);
    assert!(first.status.success(), "{}", stderr(&first));
    let p01 = stack.record("P01");
    assert_complete(&p01);
    assert_eq!(p01["condition"], "no_assist");
    assert_eq!(p01["descriptions"], Value::Null);
    assert_eq!(p01["kind"], "convey-study session");
    assert_eq!(p01["study_config_sha256"].as_str().unwrap().len(), 64);
    // The session's end told the station: its model let go and it ended.
    let exit = station
        .wait(Duration::from_secs(10))
        .expect("the station ends");
    assert!(exit.success(), "{exit:?}");

    // The same ID again: refused, and its record is left as it was.
    let before = std::fs::read(stack.study.join("P01/session.json")).unwrap();
    let again = stack.session("P01", &[]);
    assert!(!again.status.success());
    assert!(
        stderr(&again).contains("participant P01 already has a session"),
        "{}",
        stderr(&again)
    );
    assert_eq!(
        std::fs::read(stack.study.join("P01/session.json")).unwrap(),
        before
    );

    // The second: the next condition, handed a description from the pool.
    let mut station = stack.station("reader");
    let second = stack.session("P02", &[]);
    assert!(second.status.success(), "{}", stderr(&second));
    let p02 = stack.record("P02");
    assert_complete(&p02);
    assert_eq!(p02["condition"], "written");
    station
        .wait(Duration::from_secs(10))
        .expect("the station ends");
    assert!(
        p02["descriptions"]["part1_text"]
            .as_str()
            .is_some_and(|t| !t.is_empty()),
        "{p02:#}"
    );

    // The third, killed once its second reach is under way, then resumed; the
    // station stays up through the crash, as a person at it would.
    let _station = stack.station("adapter");
    let mut killed = NodeProcess::spawn(
        "session",
        "convey-study",
        &stack.session_args("P03", &[]),
        true,
    )
    .unwrap();
    let path = stack.study.join("P03/session.json");
    let deadline = Instant::now() + Duration::from_secs(90);
    loop {
        assert!(Instant::now() < deadline, "P03's first reach never ended");
        if path.exists() {
            let r = read(&path);
            // Under way: marked in session.json and its bag begun (the session marks
            // the reach first, so a kill between the two leaves no bag to keep).
            if r["reaches"].as_array().unwrap().len() == 1
                && r["in_progress"] == 1
                && stack.study.join("P03/reach-002.mcap").exists()
            {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    killed.kill();
    let stopped = read(&path);
    assert_eq!(stopped["condition"], "ours");
    let resumed = stack.session("P03", &["--resume"]);
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    let p03 = stack.record("P03");
    assert_complete(&p03);
    assert_eq!(
        p03["plan"], stopped["plan"],
        "the resumed session walked another plan"
    );
    assert_eq!(
        p03["reaches"][0], stopped["reaches"][0],
        "a reach done was redone"
    );
    assert_eq!(p03["interrupted"], 1, "{p03:#}");
    assert_eq!(p03["started_unix_s"].as_array().unwrap().len(), 2);
    // Nothing to resume in a finished session.
    let done = stack.session("P03", &["--resume"]);
    assert!(
        stderr(&done).contains("complete: nothing to resume"),
        "{}",
        stderr(&done)
    );

    // The analysis, from the sessions alone: every participant, per condition.
    let analysis = analyze(&stack.study);
    assert!(analysis.status.success(), "{}", stderr(&analysis));
    let json = read(&stack.study.join("analysis.json"));
    let participants = json["participants"].as_array().unwrap();
    let conditions: Vec<&str> = participants
        .iter()
        .map(|p| p["condition"].as_str().unwrap())
        .collect();
    assert_eq!(conditions, ["no_assist", "written", "ours"], "{json:#}");
    for p in participants {
        // Part 2 ran under the planner's statuses: a belief on both sides.
        assert!(p["belief_change"].as_f64().is_some(), "{p}");
        assert_eq!(p["completed"], serde_json::json!([6, 6]), "{p}");
    }
    let bars = json["part1_thresholds"].as_array().unwrap();
    assert!(bars.iter().all(|t| t.as_f64().unwrap() > 0.0), "{json:#}");
    let markdown = std::fs::read_to_string(stack.study.join("analysis.md")).unwrap();
    assert!(markdown.contains("## Part 1: Success Rate") && markdown.contains("| P02 | Written |"));
    assert!(stack.study.join("success.svg").exists());

    // A session of another study set-up in the directory: refused, naming it.
    let mut other = p01.clone();
    other["participant"] = "P99".into();
    other["study_config_sha256"] = "0".repeat(64).into();
    std::fs::create_dir_all(stack.study.join("P99")).unwrap();
    std::fs::write(stack.study.join("P99/session.json"), other.to_string()).unwrap();
    let mixed = analyze(&stack.study);
    assert!(
        stderr(&mixed).contains("P99's session ran another study set-up"),
        "{}",
        stderr(&mixed)
    );
    std::fs::remove_dir_all(stack.study.join("P99")).unwrap();

    // A bag per reach; the killed attempt's kept beside the one run again; the
    // analysis counted from the bags what the session counted live.
    for i in 1..=6 {
        assert!(stack.study.join(format!("P01/reach-{i:03}.mcap")).exists());
    }
    assert!(
        stack
            .study
            .join("P03/reach-002.interrupted-1.mcap")
            .exists()
    );
    let bags = &json["bags"];
    assert_eq!(bags["reaches"], 18, "{bags}");
    // (Without the status a bag starts with, its first pushes went uncounted: 3 off.)
    assert!(bags["largest_difference"].as_u64().unwrap() <= 1, "{bags}");
    // Another participant's bag in P02's folder: refused, naming it.
    std::fs::copy(
        stack.study.join("P01/reach-001.mcap"),
        stack.study.join("P02/reach-001.mcap"),
    )
    .unwrap();
    let swapped = analyze(&stack.study);
    assert!(
        stderr(&swapped).contains("a bag from another session or study"),
        "{}",
        stderr(&swapped)
    );
}

fn analyze(study: &Path) -> Output {
    Command::new(binary("convey-study").unwrap())
        .arg("analyze")
        .arg(study)
        .output()
        .unwrap()
}

/// What a session refuses before it moves anything.
#[test]
fn bad_ids_and_foreign_files_are_refused() {
    let stack = Stack {
        topology: Topology::new(&unique("session-refusals")).unwrap(),
        study: std::env::temp_dir().join(unique("convey-study-refusals")),
        _robot: None,
        _planner: None,
    };
    let bad = stack.session("../elsewhere", &[]);
    assert!(stderr(&bad).contains("not a name"), "{}", stderr(&bad));
    // A session.json that is no session (another tool's file) is not taken up.
    std::fs::create_dir_all(stack.study.join("P09")).unwrap();
    std::fs::write(stack.study.join("P09/session.json"), r#"{"kind": "bag"}"#).unwrap();
    let foreign = stack.session("P09", &["--resume"]);
    assert!(
        stderr(&foreign).contains("is not a convey-study session"),
        "{}",
        stderr(&foreign)
    );
    let resume_nothing = stack.session("P10", &["--resume"]);
    assert!(
        stderr(&resume_nothing).contains("has no session"),
        "{}",
        stderr(&resume_nothing)
    );
}

/// Issue 33's proof that the live pipeline measures what the simulation measures:
/// 27 participants, 9 per condition (the paper's), each a study model at a real
/// station (seeded) through the planner and the simulated arm, recorded into bags —
/// and each again in-process (`session --in-process`) with the same model, seed, ID,
/// condition and planner configuration. `convey-study compare` then measures both
/// from their bags: every reach completed alike, inputs within the stated tolerance,
/// the same successes except near the bar. The three conditions run on three stacks
/// at once; sessions are shortened to one reach per block (`--reaches 1`) unless
/// `CONVEY_EQUIVALENCE_REACHES` says more (the README's full run).
#[test]
fn live_sessions_measure_what_the_in_process_stack_measures() {
    const CONDITIONS: [&str; 3] = ["no_assist", "written", "ours"];
    const MODELS: [&str; 3] = ["adapter", "mimic", "explorer-ucb"];
    const PER_CONDITION: usize = 9;
    // A reach takes a few seconds; one that cannot end ends here, alike on both sides
    // (one did before the planner told a hand's noise from a wiggle).
    const REACH_TIMEOUT: &str = "15";
    let reaches = std::env::var("CONVEY_EQUIVALENCE_REACHES").unwrap_or_else(|_| "1".into());
    let participant = |c: usize, i: usize| format!("P{c}{i}");
    let seed = |c: usize, i: usize| (7000 + 10 * c + i).to_string();
    let live_all = std::env::temp_dir().join(unique("convey-equivalence-live"));
    let reference_all = std::env::temp_dir().join(unique("convey-equivalence-reference"));

    // Live: one stack per condition, its participants one after the other.
    let started = Instant::now();
    let live_dirs: Vec<PathBuf> = std::thread::scope(|scope| {
        let runs: Vec<_> = (0..CONDITIONS.len())
            .map(|c| {
                let reaches = reaches.clone();
                scope.spawn(move || {
                    let stack = Stack::start();
                    for i in 0..PER_CONDITION {
                        let input = format!("model:{}", MODELS[i % MODELS.len()]);
                        let seed = seed(c, i);
                        let mut station = NodeProcess::spawn(
                            "operator",
                            "convey-operator",
                            &stack
                                .topology
                                .operator_args("run", &["--input", &input, "--seed", &seed]),
                            true,
                        )
                        .unwrap();
                        let id = participant(c, i);
                        let args = stack.session_args(
                            &id,
                            &[
                                "--condition",
                                CONDITIONS[c],
                                "--reaches",
                                &reaches,
                                "--reach-timeout",
                                REACH_TIMEOUT,
                            ],
                        );
                        let out = Command::new(binary("convey-study").unwrap())
                            .args(args)
                            .output()
                            .unwrap();
                        assert!(out.status.success(), "{id}: {}", stderr(&out));
                        station
                            .wait(Duration::from_secs(10))
                            .expect("the station ends with the session");
                    }
                    // Keep the study past the stack (its Drop removes it).
                    let kept = std::env::temp_dir().join(unique("convey-equivalence-part"));
                    std::fs::rename(&stack.study, &kept).unwrap();
                    kept
                })
            })
            .collect();
        runs.into_iter().map(|r| r.join().unwrap()).collect()
    });
    eprintln!(
        "27 live sessions on 3 stacks in {:.0} s",
        started.elapsed().as_secs_f64()
    );

    // In-process: the same participants, in the same order per condition (the
    // descriptions go in turn), from the planner configuration each live one ran.
    let started = Instant::now();
    let mut reference_dirs = Vec::new();
    for (c, live) in live_dirs.iter().enumerate() {
        let reference = std::env::temp_dir().join(unique("convey-equivalence-part"));
        for i in 0..PER_CONDITION {
            let id = participant(c, i);
            let planner = live.join(&id).join("session.json");
            let out = Command::new(binary("convey-study").unwrap())
                .args([
                    "session",
                    "--in-process",
                    MODELS[i % MODELS.len()],
                    "--seed",
                    &seed(c, i),
                    "--planner-config",
                    &planner.display().to_string(),
                    "--study-dir",
                    &reference.display().to_string(),
                    "--participant",
                    &id,
                    "--condition",
                    CONDITIONS[c],
                    "--reaches",
                    &reaches,
                    "--reach-timeout",
                    REACH_TIMEOUT,
                ])
                .output()
                .unwrap();
            assert!(out.status.success(), "{id} in-process: {}", stderr(&out));
        }
        reference_dirs.push(reference);
    }
    eprintln!(
        "27 in-process sessions in {:.1} s",
        started.elapsed().as_secs_f64()
    );

    // One study directory each, as a lab would keep them.
    for (parts, all) in [(&live_dirs, &live_all), (&reference_dirs, &reference_all)] {
        std::fs::create_dir_all(all).unwrap();
        for part in parts.iter() {
            for entry in std::fs::read_dir(part).unwrap() {
                let entry = entry.unwrap();
                std::fs::rename(entry.path(), all.join(entry.file_name())).unwrap();
            }
            std::fs::remove_dir_all(part).unwrap();
        }
    }
    let reference_record = read(&reference_all.join("P20/session.json"));
    assert!(
        reference_record["stack"]
            .as_str()
            .is_some_and(|s| s.starts_with("in-process")),
        "{reference_record:#}"
    );
    assert_eq!(read(&live_all.join("P20/session.json"))["stack"], "live");

    let compared = Command::new(binary("convey-study").unwrap())
        .arg("compare")
        .arg(&live_all)
        .arg(&reference_all)
        .output()
        .unwrap();
    let report = std::fs::read_to_string(live_all.join("comparison.md")).unwrap_or_default();
    // The summary table, for the record (the docs quote it).
    eprintln!("{}", report.lines().take(12).collect::<Vec<_>>().join("\n"));
    assert!(compared.status.success(), "{}\n{report}", stderr(&compared));
    let json = read(&live_all.join("comparison.json"));
    assert_eq!(json["participants"], 27, "{report}");
    let n = json["reaches"].as_array().unwrap().len();
    assert!(n >= 27 * 6, "{report}");
    assert_eq!(json["same_completion"].as_u64(), Some(n as u64), "{report}");
    assert_eq!(json["inputs_agree"].as_u64(), Some(n as u64), "{report}");
    assert_eq!(json["agree"], true, "{report}");
    let _ = std::fs::remove_dir_all(&live_all);
    let _ = std::fs::remove_dir_all(&reference_all);
}

/// A station as a person works one, built here so that it can keep pushing after the
/// session stops: it holds the deadman and pushes forward whenever the session's step
/// is a reach (as the real station, the stick moves nothing between reaches), and
/// answers a step that waits for the participant with the ready button.
struct PushingStation {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl PushingStation {
    fn start(topology: &Topology) -> PushingStation {
        use convey_protocol::keys::{Instance, Keys, Node, RobotId};
        use convey_protocol::prompt::{StudyPrompt, StudyReady};
        use convey_protocol::wire::{Header, OperatorCommand, TwistFrames};
        use std::sync::atomic::{AtomicBool, Ordering};
        use std::sync::{Arc, Mutex};
        use zenoh::Wait;
        // A client, as the session is: the peers it connects to route for it.
        let mut config = topology.client_config().unwrap();
        config.insert_json5("mode", r#""client""#).unwrap();
        let session = zenoh::open(config).wait().unwrap();
        let keys = Keys::new(&RobotId::new(topology.robot_id.clone()).unwrap());
        let stop = Arc::new(AtomicBool::new(false));
        let (running, prompt) = (stop.clone(), Arc::new(Mutex::new(None::<StudyPrompt>)));
        let slot = prompt.clone();
        let thread = std::thread::spawn(move || {
            let instance =
                Instance::new(convey_protocol::clock::now_ns(), session.zid().to_string());
            let _token = session
                .liveliness()
                .declare_token(keys.alive_instance(Node::Operator, &instance.key_chunk()))
                .wait()
                .unwrap();
            let _prompts = session
                .declare_subscriber(keys.study_prompt())
                .callback(move |sample| {
                    if let Ok(p) = StudyPrompt::decode(&sample.payload().to_bytes()) {
                        *slot.lock().unwrap() = Some(p);
                    }
                })
                .wait()
                .unwrap();
            let mut answered = 0;
            for seq in 1.. {
                if running.load(Ordering::Relaxed) {
                    break;
                }
                let current = prompt.lock().unwrap().clone();
                // Asked again (a session resumed), answered again.
                if current.as_ref().is_some_and(|p| !p.ready) {
                    answered = 0;
                }
                if let Some(p) = current.as_ref().filter(|p| p.ready && p.step != answered) {
                    answered = p.step;
                    let ready = StudyReady {
                        participant: p.participant.clone(),
                        step: p.step,
                        stream_id: "0c0ffee0".into(),
                        input: "a test's pushing station".into(),
                    };
                    session
                        .put(keys.study_ready(), ready.encode())
                        .wait()
                        .unwrap();
                }
                // After the session's end too: a person who does not let go.
                let reaching = current.as_ref().is_some_and(|p| p.task.is_some() || p.done);
                let command = OperatorCommand {
                    header: Header {
                        stream_id: 0x0c0f_fee0,
                        seq,
                        stamp_ns: convey_protocol::clock::now_ns(),
                    },
                    linear: if reaching { [0.1, 0.0, 0.0] } else { [0.0; 3] },
                    angular: [0.0; 3],
                    speed_scale: 1.0,
                    frames: TwistFrames::BASE,
                    deadman: reaching,
                    gripper: Default::default(),
                };
                session
                    .put(keys.operator_command(), command.encode())
                    .wait()
                    .unwrap();
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = session.close().wait();
        });
        PushingStation {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for PushingStation {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The experimenter's abort (Ctrl-C at the session) stops the arm itself: a station
/// that keeps pushing moves nothing once the session has stopped — the executor holds
/// it (`robot/hold`), and says so — what was recorded is kept, and the next session
/// (here the resume) lets it move again.
#[test]
fn an_abort_holds_the_arm_under_a_station_that_keeps_pushing_until_the_next_session() {
    let stack = Stack::start();
    let observer = convey_tests::observer::Observer::new(
        stack.topology.client_config().unwrap(),
        &stack.topology.robot_id,
    )
    .unwrap();
    let _station = PushingStation::start(&stack.topology);
    let mut session = NodeProcess::spawn(
        "session",
        "convey-study",
        &stack.session_args("P01", &["--reach-timeout", "600"]),
        false,
    )
    .unwrap();
    // The first reach under way, the arm pushed along by the station.
    let path = stack.study.join("P01/session.json");
    let moving = convey_tests::poll_until(Duration::from_secs(60), || {
        let under_way = path.exists() && read(&path)["in_progress"] == 0;
        let state = observer.last_state()?;
        (under_way && state.linear_velocity[0] > 0.05).then_some(state)
    });
    assert!(moving.is_some(), "the first reach never moved the arm");
    let interrupted = Instant::now();
    session.signal(2); // SIGINT: Ctrl-C
    let exit = session
        .wait(Duration::from_secs(20))
        .expect("the session stops on Ctrl-C");
    assert!(!exit.success());
    let stopped = read(&path);
    assert_eq!(stopped["aborted"], true, "{stopped:#}");
    assert_eq!(stopped["in_progress"], 0, "{stopped:#}");
    assert!(stack.study.join("P01/reach-001.mcap").exists());
    // The station still pushes (the done prompt is a "reach" to it); the arm rests
    // within half a second and stays where it stopped.
    let rest = observer.wait_for("the arm at rest", Duration::from_secs(5), |o| {
        o.last_state().filter(|s| s.linear_velocity == [0.0; 3])
    });
    let to_rest = interrupted.elapsed();
    std::thread::sleep(Duration::from_secs(2));
    let later = observer.last_state().unwrap();
    assert!(
        later.linear_velocity == [0.0; 3] && later.position == rest.position,
        "the arm moved on after the abort: {:?} → {:?}",
        rest.position,
        later.position
    );
    let held = observer.wait_for("a robot status", Duration::from_secs(5), |o| {
        o.robot_status().and_then(|s| s.held)
    });
    assert!(held.contains("study session P01 stopped"), "{held}");
    let status = observer.last_status().unwrap();
    assert!(
        status.following_operator.as_deref() == Some("0c0ffee0"),
        "the planner did not follow the pushing station: {status:?}"
    );
    eprintln!(
        "at rest {:.2} s after Ctrl-C at the session, held: {held}",
        to_rest.as_secs_f64()
    );
    // The next session lets it move: resumed, the reach runs again.
    let mut resumed = NodeProcess::spawn(
        "resumed",
        "convey-study",
        &stack.session_args("P01", &["--resume", "--reach-timeout", "600"]),
        true,
    )
    .unwrap();
    let released = convey_tests::poll_until(Duration::from_secs(60), || {
        let status = observer.robot_status()?;
        let state = observer.last_state()?;
        (status.held.is_none() && state.linear_velocity[0] > 0.05).then_some(())
    });
    assert!(
        released.is_some(),
        "the resumed session's reach never moved the arm"
    );
    resumed.kill();
}
