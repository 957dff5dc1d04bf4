//! `convey-dashboard` across processes: with `--robot-id '*'` it shows a real cell
//! (planner, executor, a simulated operator) and a second robot that appears later,
//! each under `robots/<id>/` with a tab of its own, and counts and shows payloads it
//! cannot read instead of failing on them.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::{Header, RobotState};
use convey_tests::{NodeProcess, Topology, endpoint, workspace_root};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn rows_per_entity(path: &Path) -> BTreeMap<String, usize> {
    let mut file = std::fs::File::open(path).unwrap();
    let stores =
        rerun::ChunkStore::from_rrd_reader(&rerun::ChunkStoreConfig::DEFAULT, &mut file).unwrap();
    let mut rows = BTreeMap::new();
    for (id, store) in stores.iter() {
        if id.kind() != rerun::StoreKind::Recording {
            continue;
        }
        for chunk in store.iter_physical_chunks() {
            let entity = chunk.entity_path().to_string();
            *rows
                .entry(entity.trim_start_matches('/').to_string())
                .or_insert(0) += chunk.num_rows();
        }
    }
    rows
}

#[test]
fn a_fleet_dashboard_shows_every_robot_and_counts_what_it_cannot_read() {
    let dir = workspace_root().join(format!("target/dashboard-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("fleet.rrd");
    let topology = Topology::new(&format!("dash-{}", std::process::id())).unwrap();
    let _planner = topology.start_planner(&[]).unwrap();
    let _robot = topology.start_robot(&[]).unwrap();
    let mut dashboard = NodeProcess::spawn(
        "dashboard",
        "convey-dashboard",
        &dashboard_args(
            &topology,
            "*",
            &[
                "--rerun",
                &format!("save:{}", rrd.display()),
                "--seconds",
                "14",
            ],
        ),
        false,
    )
    .unwrap();
    // The simulated operator drives the real cell.
    let mut operator = simulated_operator(&topology);
    // A second robot appears a little later (published by this test), and a third
    // id sends only garbage.
    let session = zenoh::open(topology.client_config().unwrap())
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let started = Instant::now();
    let mut seq = 0;
    while started.elapsed() < Duration::from_secs(3) {
        seq += 1;
        let stamp_ns = convey_protocol::clock::now_ns();
        let state = RobotState {
            header: Header::new(7, seq, stamp_ns),
            position: [0.5 + 0.001 * seq as f64, 0.0, 0.4],
            orientation: [1.0, 0.0, 0.0, 0.0],
            joints: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
            flags: convey_protocol::wire::StateFlags::empty(),
            gripper: convey_protocol::wire::GripperState::Absent,
            ..Default::default()
        };
        session
            .put("convey/cell-b/robot/state", state.encode().to_vec())
            .wait()
            .unwrap();
        let status = PlannerStatus {
            robot_id: "cell-b".into(),
            seq,
            stamp_ns,
            tasks: vec!["cup".into()],
            belief: [("cup".to_string(), 1.0)].into(),
            theta_star: "cup".into(),
            ..PlannerStatus::default()
        };
        session
            .put("convey/cell-b/planner/status", status.encode())
            .wait()
            .unwrap();
        if seq % 10 == 0 {
            session
                .put("convey/cell-c/planner/status", "{not json")
                .wait()
                .unwrap();
            session
                .put("convey/cell-c/robot/state", vec![1u8, 2, 3])
                .wait()
                .unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(operator.wait(Duration::from_secs(120)).unwrap().success());
    let exit = dashboard
        .wait(Duration::from_secs(30))
        .expect("the dashboard stops");
    assert!(exit.success(), "dashboard exit {exit:?}");
    let rows = rows_per_entity(&rrd);
    let count = |entity: &str| rows.get(entity).copied().unwrap_or(0);
    let cell = format!("robots/{}", topology.robot_id);
    for entity in [
        format!("{cell}/belief/soup_can"),
        format!("{cell}/belief/notepad"),
        format!("{cell}/world/arm/tool0"),
        format!("{cell}/world/arrows/robot"),
        "robots/cell-b/belief/cup".to_string(),
        "robots/cell-b/world/arm/tool0".to_string(),
    ] {
        assert!(
            count(&entity) >= 10,
            "{entity}: {} rows in {rows:#?}",
            count(&entity)
        );
    }
    assert!(count(&format!("{cell}/world/goals")) >= 1, "{rows:#?}");
    // The layout's objects, from the planner's config reply.
    for object in ["soup_can", "notepad"] {
        assert!(
            count(&format!("{cell}/world/objects/{object}")) >= 1,
            "{object}: {rows:#?}"
        );
    }
    assert!(count(&format!("{cell}/world/table")) >= 1);
    // Garbage: counted and shown, never a robot of its own.
    assert!(count("dashboard/log") >= 1, "{rows:#?}");
    assert!(count("dashboard/dropped") >= 1, "{rows:#?}");
    assert!(
        !rows.keys().any(|k| k.starts_with("robots/cell-c")),
        "{rows:#?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The dashboard's own web viewer (`--web`) in a real browser — headless Chromium with
/// software rendering, driven by selenium: the printed page loads, the viewer's canvas
/// shows, the console reports the stream from the dashboard's gRPC endpoint, and the
/// viewer keeps up with the cell a simulated operator drives (at the dashboard's
/// default rate). The screenshot stays under target/dashboard-browser/.
#[test]
fn a_browser_shows_the_served_dashboard_live() {
    let tool = |var: &str, default: &str| {
        let path = std::env::var(var).unwrap_or_else(|_| default.to_string());
        assert!(
            Path::new(&path).exists(),
            "{path} is missing: install chromium and chromium-driver (tools/system-packages.sh test, which .ci/run runs, does) or set {var}"
        );
        path
    };
    let (chromium, chromedriver) = (
        tool("CHROMIUM", "/usr/bin/chromium"),
        tool("CHROMEDRIVER", "/usr/bin/chromedriver"),
    );
    let Some(venv) = convey_tests::venv_or_skip("selenium", &["selenium==4.51.0"]) else {
        return;
    };
    let dir = workspace_root().join("target/dashboard-browser");
    std::fs::create_dir_all(&dir).unwrap();
    let screenshot = dir.join("dashboard.png");
    let _ = std::fs::remove_file(&screenshot);
    let topology = Topology::new(&format!("web-{}", std::process::id())).unwrap();
    let _planner = topology.start_planner(&[]).unwrap();
    let _robot = topology.start_robot(&[]).unwrap();
    let (grpc, web) = (
        convey_tests::free_port().unwrap(),
        convey_tests::free_port().unwrap(),
    );
    let log = dir.join("dashboard.log");
    // The dashboard's timeline starts at the first frame it draws, after this.
    let dashboard_started = Instant::now();
    let _dashboard = NodeProcess::spawn_logged(
        "dashboard",
        "convey-dashboard",
        &dashboard_args(
            &topology,
            &topology.robot_id,
            &[
                "--rerun",
                &format!("serve:127.0.0.1:{grpc}"),
                "--web",
                &format!("127.0.0.1:{web}"),
            ],
        ),
        &log,
    )
    .unwrap();
    // The page to open is printed, and it opens straight onto the served stream.
    let page = convey_tests::poll_until(Duration::from_secs(30), || {
        std::fs::read_to_string(&log).ok().and_then(|text| {
            text.lines()
                .find_map(|l| l.strip_prefix("web viewer: open "))
                .map(str::to_string)
        })
    })
    .unwrap_or_else(|| panic!("no page address printed:\n{}", read(&log)));
    assert_eq!(
        page,
        format!(
            "http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127%2E0%2E0%2E1%3A{grpc}%2Fproxy"
        )
    );
    let mut browser = std::process::Command::new(venv.join("bin/python"));
    browser
        .arg(workspace_root().join("tests/python/browser_dashboard.py"))
        .arg(&page)
        .arg(grpc.to_string())
        .arg(&screenshot)
        .env("CHROMIUM", chromium)
        .env("CHROMEDRIVER", chromedriver)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::fs::File::create(dir.join("browser.log")).unwrap());
    let mut browser = ProcessGroup::spawn(browser);
    let browser = &mut browser.0;
    let lines = {
        let stdout = std::io::BufReader::new(browser.stdout.take().unwrap());
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufRead::lines(stdout).map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        rx
    };
    let browser_failed = |what: &str| -> ! {
        panic!(
            "{what}; the browser said:\n{}\nthe dashboard said:\n{}",
            read(&dir.join("browser.log")),
            read(&log)
        )
    };
    match lines.recv_timeout(Duration::from_secs(300)) {
        Ok(line) if line == "streaming" => {}
        Ok(other) => browser_failed(&format!("unexpected {other:?}")),
        Err(_) => browser_failed("the viewer never streamed"),
    }
    // The cell runs while the browser watches; the screenshot waits until the viewer
    // shows four seconds of the run (or more: the timeline starts a little after
    // `dashboard_started`).
    let mut operator = simulated_operator(&topology);
    let shown = Instant::now() + Duration::from_secs(4) - dashboard_started;
    std::io::Write::write_all(
        browser.stdin.as_mut().unwrap(),
        format!("{}\n", shown.as_nanos()).as_bytes(),
    )
    .unwrap();
    let report = match lines.recv_timeout(Duration::from_secs(300)) {
        Ok(line) => line,
        Err(_) => browser_failed("no report after the screenshot"),
    };
    let status = browser.wait().unwrap();
    if !status.success() {
        browser_failed(&format!("the browser check failed ({status})"));
    }
    let report: serde_json::Value = serde_json::from_str(&report).unwrap();
    eprintln!("browser: {report}");
    assert_eq!(report["first"]["timeline"], "robot_time", "{report}");
    assert!(report["second"]["max"].as_f64() > report["first"]["max"].as_f64());
    let png = std::fs::read(&screenshot).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(png[20..24].try_into().unwrap());
    assert!(width >= 800 && height >= 600, "{width}x{height}");
    assert!(operator.wait(Duration::from_secs(120)).unwrap().success());
}

/// A child in a process group of its own, killed whole when dropped (a failing test
/// leaves no headless browser behind).
struct ProcessGroup(std::process::Child);

impl ProcessGroup {
    fn spawn(mut command: std::process::Command) -> ProcessGroup {
        use std::os::unix::process::CommandExt;
        ProcessGroup(command.process_group(0).spawn().unwrap())
    }
}

impl Drop for ProcessGroup {
    fn drop(&mut self) {
        let group = format!("-{}", self.0.id());
        let _ = std::process::Command::new("kill")
            .args(["-KILL", "--", &group])
            .status();
        let _ = self.0.wait();
    }
}

/// `convey-dashboard` arguments: `robots` of `topology`'s cell, then `extra`.
fn dashboard_args(topology: &Topology, robots: &str, extra: &[&str]) -> Vec<String> {
    let mut args = vec![
        "--robot-id".to_string(),
        robots.to_string(),
        "--no-multicast".into(),
        "--connect".into(),
        endpoint(topology.planner_port),
        "--connect".into(),
        endpoint(topology.robot_port),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

/// The simulated operator's episodes (one reach per goal) on `topology`'s cell.
fn simulated_operator(topology: &Topology) -> NodeProcess {
    NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("episodes", &[]),
        false,
    )
    .unwrap()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}
