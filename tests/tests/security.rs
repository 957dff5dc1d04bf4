//! The secure deployment profile (`deploy/zenoh/tls/`, certificates from
//! `deploy/tls/make-certs.sh`) on loopback: the stack runs through a TLS router with
//! access control, and strangers get nowhere — no certificate, a certificate from
//! another authority, plain TCP, or a real identity asking for rights it was not given.
//! Every refusal is checked where it matters: the arm does not move and the
//! configuration does not change.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_protocol::wire::{ExecutorCommand, Header, OperatorCommand};
use convey_tests::observer::Observer;
use convey_tests::{NodeProcess, free_port, poll_until, wait_for_listener, workspace_root};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Certificates made by the deploy script into a directory of their own.
struct Certificates {
    dir: PathBuf,
}

impl Certificates {
    fn make(name: &str) -> Certificates {
        let dir = std::env::temp_dir().join(format!("convey-tls-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let status = std::process::Command::new("bash")
            .arg(workspace_root().join("deploy/tls/make-certs.sh"))
            .args(["--out".as_ref(), dir.as_os_str(), "127.0.0.1".as_ref()])
            .stdout(std::process::Stdio::null())
            .status()
            .expect("running make-certs.sh");
        assert!(status.success(), "make-certs.sh failed");
        Certificates { dir }
    }

    fn path(&self, file: &str) -> String {
        self.dir.join(file).display().to_string()
    }
}

impl Drop for Certificates {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn profile(file: &str) -> PathBuf {
    workspace_root().join("deploy/zenoh/tls").join(file)
}

/// `--cfg` overrides pointing a profile at this test's certificates and router.
fn overrides(ca: &Certificates, own: Option<(&Certificates, &str)>, router: u16) -> Vec<String> {
    let mut a = vec![
        "--connect".to_string(),
        format!("tls/127.0.0.1:{router}"),
        "--cfg".into(),
        format!(
            "transport/link/tls/root_ca_certificate:\"{}\"",
            ca.path("ca.pem")
        ),
        "--cfg".into(),
        "transport/link/tx/lease:1000".into(),
    ];
    if let Some((certs, id)) = own {
        a.extend([
            "--cfg".into(),
            format!(
                "transport/link/tls/connect_private_key:\"{}\"",
                certs.path(&format!("{id}-key.pem"))
            ),
            "--cfg".into(),
            format!(
                "transport/link/tls/connect_certificate:\"{}\"",
                certs.path(&format!("{id}.pem"))
            ),
        ]);
    }
    a
}

/// A TLS client of `router` that trusts our CA and presents no certificate.
fn no_certificate(ca: &Certificates, router: u16) -> Vec<String> {
    let mut a = overrides(ca, None, router);
    a.extend(args(&[
        "--cfg",
        "transport/link/tls/enable_mtls:false",
        "--cfg",
        "transport/link/tls/connect_private_key:null",
        "--cfg",
        "transport/link/tls/connect_certificate:null",
    ]));
    a
}

/// An in-process zenoh config from a profile file with the same overrides, read by the
/// nodes' own options (`ZenohArgs`), so it means exactly what it means to them.
fn session_config(file: &Path, overrides: &[String]) -> zenoh::Config {
    #[derive(clap::Parser)]
    struct Flags {
        #[command(flatten)]
        zenoh: convey_node::ZenohArgs,
    }
    let mut argv = vec![
        "session".to_string(),
        "--zenoh-config".into(),
        file.display().to_string(),
    ];
    argv.extend_from_slice(overrides);
    let flags = <Flags as clap::Parser>::try_parse_from(argv).expect("overrides parse");
    flags
        .zenoh
        .to_config()
        .expect("profile and overrides apply")
}

fn script(robot_id: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!("{robot_id}.script"));
    let mut text = String::new();
    for i in 0..100 {
        let x = if i % 2 == 0 { 0.8 } else { -0.8 };
        text.push_str(&format!("{:.1} {x} 0 0 1\n", i as f64 * 1.5));
    }
    std::fs::write(&path, text).expect("script");
    path
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

fn moving(o: &Observer, after_ns: u64) -> bool {
    convey_tests::observer::lock(&o.states).iter().any(|s| {
        s.header.stamp_ns > after_ns && s.linear_velocity.iter().map(|v| v * v).sum::<f64>() > 4e-4
    })
}

/// Fresh, well-formed executor commands (and operator commands, if `as_operator`) at
/// 100 Hz for `run`, from `session`; every put may be refused, none may fail the test.
fn flood(session: &zenoh::Session, observer: &Observer, run: Duration, as_operator: bool) {
    let keys = &observer.keys;
    let start = Instant::now();
    let mut seq = 0;
    while start.elapsed() < run {
        seq += 1;
        let header = Header {
            stream_id: 0x5eed,
            seq,
            stamp_ns: convey_protocol::clock::now_ns(),
        };
        let exec = ExecutorCommand {
            header,
            linear: [0.3, 0.0, 0.0],
            operator_seq: seq,
            operator_stamp_ns: header.stamp_ns,
            engaged: true,
            ..Default::default()
        };
        let op = OperatorCommand {
            header,
            linear: [0.25, 0.0, 0.0],
            deadman: true,
            ..Default::default()
        };
        let _ = session
            .put(keys.executor_command(), exec.encode().to_vec())
            .wait();
        if as_operator {
            let _ = session
                .put(keys.operator_command(), op.encode().to_vec())
                .wait();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The secure stack: a TLS router with access control, and a planner and an executor
/// under their own identities.
struct SecureStack {
    port: u16,
    robot_id: String,
    router_args: Vec<String>,
    _router: NodeProcess,
    _planner: NodeProcess,
    _robot: NodeProcess,
}

fn profile_arg(file: &str) -> String {
    profile(file).display().to_string()
}

impl SecureStack {
    fn start(certs: &Certificates, name: &str) -> SecureStack {
        let port = free_port().unwrap();
        let robot_id = format!("{name}-{}", std::process::id());
        let mut router_args = args(&[
            "--zenoh-config",
            &profile_arg("router.json5"),
            "--listen",
            &format!("tls/127.0.0.1:{port}"),
            "--cfg",
            "transport/link/tx/lease:1000",
        ]);
        for (key, file) in [
            ("root_ca_certificate", "ca.pem"),
            ("listen_private_key", "convey-router-key.pem"),
            ("listen_certificate", "convey-router.pem"),
        ] {
            router_args.extend([
                "--cfg".into(),
                format!("transport/link/tls/{key}:\"{}\"", certs.path(file)),
            ]);
        }
        let router = NodeProcess::spawn("router", "convey-router", &router_args, false).unwrap();
        assert!(
            wait_for_listener(port, Duration::from_secs(20)),
            "router not listening"
        );
        let scene = workspace_root().join("deploy/scenes/paper.toml");
        let scene = scene.display().to_string();
        let planner = secure_node(
            certs,
            port,
            &robot_id,
            "convey-planner",
            "planner",
            &["--scene", &scene],
        );
        let robot = secure_node(certs, port, &robot_id, "convey-robot", "robot", &[]);
        SecureStack {
            port,
            robot_id,
            router_args,
            _router: router,
            _planner: planner,
            _robot: robot,
        }
    }

    /// `binary run` as identity `convey-<id>` with its profile.
    fn node(&self, certs: &Certificates, binary: &str, id: &str, extra: &[&str]) -> NodeProcess {
        secure_node(certs, self.port, &self.robot_id, binary, id, extra)
    }
}

/// `binary run` for `robot_id` through the router at `port`, as identity
/// `convey-<id>` with its profile.
fn secure_node(
    certs: &Certificates,
    port: u16,
    robot_id: &str,
    binary: &str,
    id: &str,
    extra: &[&str],
) -> NodeProcess {
    let mut a = vec!["run".to_string(), "--robot-id".into(), robot_id.to_string()];
    a.extend(args(&[
        "--zenoh-config",
        &profile_arg(&format!("{id}.json5")),
    ]));
    a.extend(overrides(
        certs,
        Some((certs, &format!("convey-{id}"))),
        port,
    ));
    a.extend(args(extra));
    NodeProcess::spawn(id, binary, &a, false).unwrap()
}

#[test]
fn the_secure_profile_runs_the_stack_and_strangers_cannot_move_the_arm_or_change_config() {
    let certs = Certificates::make("ours");
    let foreign = Certificates::make("foreign");
    let stack = SecureStack::start(&certs, "secure");
    let (port, robot_id, router_args) = (stack.port, stack.robot_id.clone(), &stack.router_args);
    let node = |binary: &str, id: &str, extra: &[&str]| stack.node(&certs, binary, id, extra);
    let script = script(&robot_id);
    let mut operator = node(
        "convey-operator",
        "operator",
        &["--input", &format!("script:{}", script.display())],
    );

    // A dashboard: the observer identity watches everything it may.
    let observer_overrides = overrides(&certs, Some((&certs, "convey-observer")), port);
    let observer = Observer::new(
        session_config(&profile("observer.json5"), &observer_overrides),
        &robot_id,
    )
    .unwrap();
    observer.wait_for(
        "the arm moving through the TLS router",
        Duration::from_secs(30),
        |o| moving(o, 0).then_some(()),
    );

    // The config identity changes the configuration, through the planner's command.
    let mut change = vec![
        "config".to_string(),
        "--robot-id".into(),
        robot_id.clone(),
        "--zenoh-config".into(),
        profile_arg("config.json5"),
    ];
    change.extend(overrides(&certs, Some((&certs, "convey-config")), port));
    change.extend(args(&["--set", r#"{"epsilon": 0.03}"#]));
    let out = std::process::Command::new(convey_tests::binary("convey-planner").unwrap())
        .args(&change)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the config identity was refused: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains(r#""start":0.03"#));
    let read = observer
        .query(&observer.keys.planner_config(), None)
        .expect("the observer may read the config");
    assert!(read.contains(r#""start":0.03"#), "{read}");

    // From here on nobody legitimate drives: the arm rests.
    operator.kill();
    let _ = std::fs::remove_file(&script);
    let stopped_ns = convey_protocol::clock::now_ns();
    let rest = observer.wait_for("the arm at rest", Duration::from_secs(10), |o| {
        convey_tests::observer::lock(&o.states)
            .iter()
            .find(|s| s.header.stamp_ns > stopped_ns + 300_000_000 && s.linear_velocity == [0.0; 3])
            .copied()
    });
    let accepted = || {
        observer.wait_for("a robot status", Duration::from_secs(5), |o| {
            o.robot_status().map(|s| s.counters.accepted)
        })
    };
    let accepted_at_rest = accepted();
    let operator_commands_at_rest = observer.last_status().unwrap().counters.operator_commands;

    // Strangers without a valid certificate cannot even open a session. The client
    // without a certificate is a working TLS client: the control below shows it opens
    // a session with a TLS router that does not ask for client certificates.
    let no_cert = no_certificate(&certs, port);
    let control_port = free_port().unwrap();
    let mut control_args = router_args.clone();
    let listen = control_args.iter().position(|a| a == "--listen").unwrap();
    control_args[listen + 1] = format!("tls/127.0.0.1:{control_port}");
    control_args.extend(args(&[
        "--cfg",
        "transport/link/tls/enable_mtls:false",
        "--cfg",
        "access_control/enabled:false",
    ]));
    let mut control_router =
        NodeProcess::spawn("control router", "convey-router", &control_args, false).unwrap();
    assert!(
        wait_for_listener(control_port, Duration::from_secs(20)),
        "control router not listening"
    );
    let control = zenoh::open(session_config(
        &profile("observer.json5"),
        &no_certificate(&certs, control_port),
    ))
    .wait();
    assert!(
        control.is_ok(),
        "the client without a certificate cannot reach even a router without client authentication: {:?}",
        control.err()
    );
    drop(control);
    control_router.terminate(Duration::from_secs(5));
    eprintln!("no client certificate: accepted by a TLS router without client authentication");
    let strangers = [
        (
            "no client certificate",
            session_config(&profile("observer.json5"), &no_cert),
        ),
        (
            "a certificate from another authority",
            session_config(
                &profile("planner.json5"),
                &overrides(&certs, Some((&foreign, "convey-planner")), port),
            ),
        ),
        (
            "plain TCP to the TLS port",
            convey_tests::client_config_for(&format!("tcp/127.0.0.1:{port}")).unwrap(),
        ),
    ];
    for (who, config) in strangers {
        let opened = zenoh::open(config).wait();
        assert!(opened.is_err(), "{who}: the router let it in");
        eprintln!("{who}: refused");
    }

    // Real identities asking for what they were not given: the observer (a leaked
    // dashboard certificate) publishes fresh, valid operator and executor commands;
    // the operator tries to go around the planner with executor commands. Both ask to
    // change the config.
    for (id, as_operator) in [("convey-observer", true), ("convey-operator", false)] {
        let file = format!("{}.json5", id.trim_start_matches("convey-"));
        let session = zenoh::open(session_config(
            &profile(&file),
            &overrides(&certs, Some((&certs, id)), port),
        ))
        .wait()
        .unwrap();
        flood(&session, &observer, Duration::from_secs(1), as_operator);
        let refused = convey_tests::observer::query(
            &session,
            &observer.keys.planner_config_change(),
            Some(r#"{"epsilon": 0.5}"#),
            Duration::from_secs(2),
        );
        assert!(refused.is_err(), "{id} changed the config: {:?}", refused);
        // Nor may it answer in the planner's place.
        let _impostor = session
            .declare_queryable(observer.keys.planner_config())
            .callback(|query| {
                let _ = query
                    .reply(query.key_expr().clone(), r#"{"impostor":true}"#)
                    .wait();
            })
            .wait()
            .unwrap();
        std::thread::sleep(Duration::from_millis(200));
        // Every reply of a read is kept (the impostor's would be a second one). A read
        // that ends at once with none found no queryable: twice in CI (never here) the
        // observer's route was briefly empty right after another session came or went
        // (zenoh sends the final reply at once for an empty route), so it is read
        // again, as `convey_node::query` does.
        let replies = poll_until(Duration::from_secs(5), || {
            let replies: Vec<String> = observer
                .session
                .get(observer.keys.planner_config())
                .timeout(Duration::from_secs(2))
                .wait()
                .unwrap()
                .iter()
                .filter_map(|r| r.result().ok().map(|s| s.payload().to_bytes().to_vec()))
                .map(|b| String::from_utf8_lossy(&b).into_owned())
                .collect();
            (!replies.is_empty()).then_some(replies)
        })
        .expect("the planner answers the observer's read");
        assert_eq!(replies.len(), 1, "{replies:?}");
        assert!(
            !replies[0].contains("impostor"),
            "{id} answered for the planner"
        );
        eprintln!("{id}: commands dropped, config change refused, impostor queryable unheard");
        drop(session);
    }
    std::thread::sleep(Duration::from_millis(300));
    let now = observer.last_state().unwrap();
    assert_eq!(now.position, rest.position, "the arm moved");
    assert_eq!(now.linear_velocity, [0.0; 3]);
    let moved = convey_tests::observer::lock(&observer.states)
        .iter()
        .any(|s| s.header.stamp_ns > rest.header.stamp_ns && s.linear_velocity != [0.0; 3]);
    assert!(!moved, "the arm moved on a stranger's command");
    // The executor never even saw them: nothing was accepted, nothing refused as bad.
    let later = poll_until(Duration::from_secs(2), || {
        observer
            .robot_status()
            .filter(|v| v.stamp_ns > convey_protocol::clock::now_ns() - 100_000_000)
    })
    .expect("a fresh robot status");
    assert_eq!(later.counters.accepted, accepted_at_rest);
    // `query` reads again when a read finds no queryable (see above).
    let config = observer
        .query(&observer.keys.planner_config(), None)
        .expect("the observer reads the config");
    assert!(
        config.contains(r#""start":0.03"#),
        "config changed: {config}"
    );
    let status = observer.last_status().unwrap();
    assert_eq!(status.counters.config_changes, 1, "{:?}", status.counters);
    assert_eq!(
        status.counters.operator_commands, operator_commands_at_rest,
        "the planner heard a stranger's operator commands"
    );
}

/// A study session under its own identity (`convey-study`): it prompts the station,
/// hears the participant's ready, sets each reach up and may hold the arm; no other
/// identity may hold it, and the study identity's own commands move nothing.
#[test]
fn a_study_session_runs_under_its_own_identity_and_no_other_may_hold_the_arm() {
    let certs = Certificates::make("study");
    let stack = SecureStack::start(&certs, "secure-study");
    let mut station = stack.node(
        &certs,
        "convey-operator",
        "operator",
        &["--input", "model:adapter"],
    );
    let study_dir = std::env::temp_dir().join(convey_tests::unique("secure-study-dir"));
    let study = |extra: &[&str]| {
        let mut a = args(&[
            "session",
            "--robot-id",
            &stack.robot_id,
            "--zenoh-config",
            &profile_arg("study.json5"),
        ]);
        a.extend(overrides(
            &certs,
            Some((&certs, "convey-study")),
            stack.port,
        ));
        a.extend(args(&["--study-dir", &study_dir.display().to_string()]));
        a.extend(args(extra));
        std::process::Command::new(convey_tests::binary("convey-study").unwrap())
            .args(a)
            .output()
            .unwrap()
    };
    let out = study(&[
        "--participant",
        "P01",
        "--reaches",
        "1",
        "--reach-timeout",
        "40",
        "--ready-wait",
        "30",
    ]);
    assert!(
        out.status.success(),
        "the session under the study identity failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(study_dir.join("P01/session.json")).unwrap())
            .unwrap();
    let reaches = record["reaches"].as_array().unwrap();
    assert_eq!(reaches.len(), 6, "{record:#}");
    assert!(reaches.iter().all(|r| r["completed"] == true), "{record:#}");
    let _ = std::fs::remove_dir_all(&study_dir);
    // The session's end ended the model's station: nobody drives from here on.
    assert!(station.wait(Duration::from_secs(10)).is_some());

    let observer = Observer::new(
        session_config(
            &profile("observer.json5"),
            &overrides(&certs, Some((&certs, "convey-observer")), stack.port),
        ),
        &stack.robot_id,
    )
    .unwrap();
    let rest = observer.wait_for("the arm at rest", Duration::from_secs(10), |o| {
        o.last_state().filter(|s| s.linear_velocity == [0.0; 3])
    });
    let hold = r#"{"hold": true, "reason": "not yours"}"#;
    for id in ["convey-operator", "convey-observer", "convey-config"] {
        let file = format!("{}.json5", id.trim_start_matches("convey-"));
        let session = zenoh::open(session_config(
            &profile(&file),
            &overrides(&certs, Some((&certs, id)), stack.port),
        ))
        .wait()
        .unwrap();
        let refused = convey_tests::observer::query(
            &session,
            &observer.keys.robot_hold(),
            Some(hold),
            Duration::from_secs(2),
        );
        assert!(refused.is_err(), "{id} held the arm: {refused:?}");
        eprintln!("{id}: robot/hold refused");
    }
    let status = observer.wait_for("a fresh robot status", Duration::from_secs(5), |o| {
        o.robot_status()
            .filter(|s| s.stamp_ns > convey_protocol::clock::now_ns() - 100_000_000)
    });
    assert_eq!(status.held, None, "held by a stranger: {status:?}");
    // The study identity may hold the arm, and its own commands move nothing.
    let study_session = zenoh::open(session_config(
        &profile("study.json5"),
        &overrides(&certs, Some((&certs, "convey-study")), stack.port),
    ))
    .wait()
    .unwrap();
    let held = convey_tests::observer::query(
        &study_session,
        &observer.keys.robot_hold(),
        Some(r#"{"hold": true, "reason": "the experimenter"}"#),
        Duration::from_secs(5),
    );
    assert!(held.is_ok(), "the study identity could not hold: {held:?}");
    let held = observer.wait_for("the hold in the status", Duration::from_secs(5), |o| {
        o.robot_status().and_then(|s| s.held)
    });
    assert_eq!(held, "the experimenter");
    let released = convey_tests::observer::query(
        &study_session,
        &observer.keys.robot_hold(),
        Some(r#"{"hold": false}"#),
        Duration::from_secs(5),
    );
    assert!(released.is_ok(), "{released:?}");
    flood(&study_session, &observer, Duration::from_secs(1), true);
    std::thread::sleep(Duration::from_millis(300));
    let now = observer.last_state().unwrap();
    assert_eq!(
        now.position, rest.position,
        "the study identity moved the arm"
    );
}
