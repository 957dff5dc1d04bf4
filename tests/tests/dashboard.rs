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
        &[
            "--robot-id",
            "*",
            "--no-multicast",
            "--connect",
            &endpoint(topology.planner_port),
            "--connect",
            &endpoint(topology.robot_port),
            "--rerun",
            &format!("save:{}", rrd.display()),
            "--seconds",
            "14",
        ]
        .map(String::from),
        false,
    )
    .unwrap();
    // The simulated operator drives the real cell.
    let mut operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("episodes", &[]),
        false,
    )
    .unwrap();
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
        let stamp_ns = convey_protocol::wire::now_ns();
        let state = RobotState {
            header: Header {
                session: 7,
                seq,
                stamp_ns,
            },
            position: [0.5 + 0.001 * seq as f64, 0.0, 0.4],
            velocity: [0.0; 3],
            joints: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
            flags: 0,
            last_command_seq: 0,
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
