//! A bounded fuzz pass over every parser that takes outside input: the three wire
//! decoders, the `planner/config` queryable's JSON (parsed and applied), the `solve`
//! scenario JSON, the scene TOML and the study TOML. Inputs are arbitrary bytes and
//! mutations (byte flips, insertions, truncations) of valid documents. Nothing may
//! panic; a refused config request must leave the planner exactly as it was.
//!
//! CI runs `CONVEY_FUZZ_CASES` (default 2000) cases per target. A long run:
//! `CONVEY_FUZZ_CASES=1000000 cargo test --release -p convey-planner --test fuzz_inputs`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::assistance::{AssistanceConfig, SharedAutonomy};
use convey_assist::live_config::{ConfigRequest, live_config};
use convey_assist::reveal::OptimizerSettings;
use convey_assist::scenario::Scenario;
use convey_assist::scene::Scene;
use convey_protocol::wire::{ExecutorCommand, Header, OperatorCommand, RobotState};
use convey_study::StudyConfig;
use proptest::prelude::*;
use proptest::test_runner::Config;

fn cases() -> u32 {
    std::env::var("CONVEY_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

fn config() -> Config {
    Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    }
}

/// A mutation of `seed`: overwrite, insert or delete a few bytes, or truncate.
fn mutated(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let len = seed.len().max(1);
    prop::collection::vec((0..4u8, 0..len, any::<u8>()), 1..6).prop_map(move |edits| {
        let mut bytes = seed.clone();
        for (kind, at, value) in edits {
            let at = at.min(bytes.len());
            match kind {
                0 if at < bytes.len() => bytes[at] = value,
                1 => bytes.insert(at, value),
                2 if at < bytes.len() => {
                    bytes.remove(at);
                }
                _ => bytes.truncate(at),
            }
        }
        bytes
    })
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn header() -> Header {
    Header {
        stream_id: 7,
        seq: 3,
        stamp_ns: 1_000,
    }
}

fn wire_seeds() -> Vec<Vec<u8>> {
    vec![
        OperatorCommand {
            header: header(),
            linear: [0.1, -0.2, 0.0],
            deadman: true,
            ..Default::default()
        }
        .encode()
        .to_vec(),
        ExecutorCommand {
            header: header(),
            linear: [0.1, 0.0, 0.05],
            operator_seq: 9,
            operator_stamp_ns: 900,
            engaged: true,
            ..Default::default()
        }
        .encode()
        .to_vec(),
        RobotState {
            header: header(),
            position: [0.5, 0.0, 0.4],
            orientation: [1.0, 0.0, 0.0, 0.0],
            joints: [0.1; 6],
            flags: convey_protocol::wire::StateFlags::empty(),
            last_command_seq: 2,
            gripper: convey_protocol::wire::GripperState::Absent,
            ..Default::default()
        }
        .encode()
        .to_vec(),
    ]
}

fn decode_all(bytes: &[u8]) {
    if let Ok(c) = OperatorCommand::decode(bytes) {
        assert!(c.linear.iter().chain(&c.angular).all(|v| v.is_finite()));
    }
    if let Ok(c) = ExecutorCommand::decode(bytes) {
        assert!(c.linear.iter().chain(&c.angular).all(|v| v.is_finite()));
    }
    if let Ok(s) = RobotState::decode(bytes) {
        assert!(
            s.position
                .iter()
                .chain(&s.orientation)
                .chain(&s.linear_velocity)
                .chain(&s.angular_velocity)
                .chain(&s.joints)
                .all(|v| v.is_finite())
        );
    }
}

const CONFIG_SEEDS: [&str; 5] = [
    r#"{"convention": {"kind": "cosine", "beta": 8}}"#,
    r#"{"epsilon": {"start": 0.02, "decay_distance": 0.1}, "human_share": 0.5}"#,
    r#"{"condition": "written", "weighting": "posterior"}"#,
    r#"{"tasks": [{"name": "a", "goal": [0.7, 0.2, 0.1]}, {"name": "b", "goal": [0.7, -0.2, 0.1]}]}"#,
    r#"{"convention": {"kind": "amplitude", "beta": 20, "axis": [0, 1, 0], "amplitudes": [0.04, 0.12], "window": 8}}"#,
];

fn planner() -> SharedAutonomy {
    let scene =
        Scene::parse(include_str!("../../deploy/scenes/paper.toml")).expect("shipped scene");
    SharedAutonomy::new(
        scene.layouts[0].tasks.clone(),
        AssistanceConfig::paper_defaults(),
        OptimizerSettings::REAL_TIME,
    )
    .expect("valid planner")
}

/// Parses and applies a config request the way the queryable does; a refusal must
/// change nothing.
fn apply_request(planner: &mut SharedAutonomy, text: &str) {
    let before = live_config(planner);
    let result = convey_assist::json_input::parse::<ConfigRequest>(text)
        .map_err(|e| e.to_string())
        .and_then(|request| request.apply(planner));
    if result.is_err() {
        assert_eq!(
            live_config(planner),
            before,
            "a refused request changed the planner"
        );
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn wire_decoders_never_panic_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        decode_all(&bytes);
    }

    #[test]
    fn wire_decoders_never_panic_on_mutated_messages(
        bytes in prop::sample::select(wire_seeds()).prop_flat_map(mutated)
    ) {
        decode_all(&bytes);
    }

    #[test]
    fn config_requests_never_panic_and_refusals_change_nothing(
        bytes in prop_oneof![
            prop::collection::vec(any::<u8>(), 0..128),
            prop::sample::select(CONFIG_SEEDS.to_vec())
                .prop_flat_map(|s| mutated(s.as_bytes().to_vec())),
        ]
    ) {
        let mut planner = planner();
        apply_request(&mut planner, &text(&bytes));
    }

    #[test]
    fn solve_scenarios_never_panic(
        bytes in prop::sample::select(vec![
            include_str!("../../planner/examples/paper-2d-discrete.json"),
            include_str!("../../planner/examples/paper-2d-ball.json"),
            include_str!("../../planner/examples/directional-3d.json"),
        ])
        .prop_flat_map(|s| mutated(s.as_bytes().to_vec()))
    ) {
        if let Ok(scenario) = convey_assist::json_input::parse::<Scenario>(&text(&bytes)) {
            let _ = scenario.solve();
        }
    }

    #[test]
    fn scene_files_never_panic(
        bytes in prop_oneof![
            prop::collection::vec(any::<u8>(), 0..128),
            mutated(include_str!("../../deploy/scenes/paper.toml").as_bytes().to_vec()),
        ]
    ) {
        let _ = Scene::parse(&text(&bytes));
    }

    #[test]
    fn study_configs_never_panic(
        bytes in mutated(toml::to_string(&StudyConfig::default()).expect("default config serialises").into_bytes())
    ) {
        if let Ok(config) = toml::from_str::<StudyConfig>(&text(&bytes)) {
            let _ = config.validate();
        }
    }
}
