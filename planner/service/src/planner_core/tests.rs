//! The core's rules, input by input, on a made-up clock.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use super::*;
use convey_assist::assistance::{AssistanceConfig, Condition};
use convey_math::Task;

const STATION: u32 = 0x5747;
const EXECUTOR: u32 = 0xe7ec;
const NOTEPAD: [f64; 3] = [0.7, -0.2, 0.1];

/// A made-up clock: milliseconds since the test began.
struct Clock {
    start: Instant,
    wall_start: u64,
}

impl Clock {
    fn new() -> Clock {
        Clock {
            start: Instant::now(),
            wall_start: 1_800_000_000_000_000_000,
        }
    }

    fn at(&self, ms: u64) -> Now {
        Now {
            instant: self.start + Duration::from_millis(ms),
            wall_ns: self.wall_start + ms * 1_000_000,
        }
    }
}

fn tasks() -> Vec<Task> {
    vec![
        Task::reach("soup_can", Vector::new3(0.7, 0.2, 0.1)),
        Task::reach("notepad", Vector::from(NOTEPAD)),
        Task::reach("marker", Vector::new3(0.6, -0.25, 0.1)),
    ]
}

fn core_with(config: AssistanceConfig, standby: bool) -> PlannerCore {
    let planner = SharedAutonomy::new(
        tasks(),
        config,
        convey_assist::reveal::OptimizerSettings::REAL_TIME,
    )
    .unwrap();
    PlannerCore::new(
        planner,
        CoreSetup {
            stream_id: 0x91a4,
            stale: Duration::from_millis(100),
            start: Vector::new3(0.3, 0.0, 0.4),
            frame: OperatorFrame::default(),
            objects: Vec::new(),
            change_key: "convey/ur10/planner/config/change".into(),
            keep_decided: true,
            standby,
        },
    )
}

fn core() -> PlannerCore {
    core_with(AssistanceConfig::paper_defaults(), false)
}

fn state(seq: u64, at: Now, position: [f64; 3]) -> RobotState {
    RobotState {
        header: Header::new(EXECUTOR, seq, at.wall_ns),
        position,
        ..Default::default()
    }
}

/// An operator command of `station`, pushing toward the notepad from the start.
fn command(station: u32, seq: u64, at: Now) -> OperatorCommand {
    OperatorCommand {
        header: Header::new(station, seq, at.wall_ns),
        linear: [0.16, -0.08, -0.12],
        deadman: true,
        ..Default::default()
    }
}

fn send(core: &mut PlannerCore, c: &OperatorCommand, at: Now) -> Option<ExecutorCommand> {
    core.on_operator_command(&c.encode(), at, &mut Outputs::default())
}

fn give_state(core: &mut PlannerCore, s: &RobotState, at: Now) {
    core.on_robot_state(&s.encode(), at, &mut Outputs::default());
}

/// The arm at the start, as the executor reports it at `ms`.
fn at_rest(core: &mut PlannerCore, clock: &Clock, seq: u64, ms: u64) {
    give_state(
        core,
        &state(seq, clock.at(ms), [0.3, 0.0, 0.4]),
        clock.at(ms),
    );
}

/// The station's push, stamped when it arrives at `ms`.
fn push(
    core: &mut PlannerCore,
    clock: &Clock,
    station: u32,
    seq: u64,
    ms: u64,
) -> Option<ExecutorCommand> {
    send(core, &command(station, seq, clock.at(ms)), clock.at(ms))
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[test]
fn without_a_robot_state_the_arm_is_told_to_rest() {
    let clock = Clock::new();
    let mut core = core();
    let sent = push(&mut core, &clock, STATION, 1, 0).unwrap();
    assert!(!sent.engaged);
    assert_eq!(sent.linear, [0.0; 3]);
    assert_eq!(sent.operator_seq, 1);
    assert_eq!(core.counters().ticks, 0);
}

#[test]
fn a_fresh_state_and_the_deadman_move_the_arm_scaled_by_the_speed() {
    let clock = Clock::new();
    let mut moved = Vec::new();
    for scale in [1.0, 0.5] {
        let mut core = core();
        at_rest(&mut core, &clock, 1, 0);
        let mut c = command(STATION, 1, clock.at(5));
        c.speed_scale = scale;
        let sent = send(&mut core, &c, clock.at(5)).unwrap();
        assert!(sent.engaged);
        assert_eq!(sent.speed_scale, scale);
        moved.push(norm(sent.linear));
    }
    assert!(moved[0] > 0.05, "{moved:?}");
    assert!((moved[1] / moved[0] - 0.5).abs() < 1e-9, "{moved:?}");
    // The deadman released: rest, whatever the stick says.
    let mut core = core();
    at_rest(&mut core, &clock, 1, 0);
    let mut c = command(STATION, 1, clock.at(5));
    c.deadman = false;
    let sent = send(&mut core, &c, clock.at(5)).unwrap();
    assert!(!sent.engaged);
    assert_eq!(sent.linear, [0.0; 3]);
}

#[test]
fn a_robot_state_older_than_the_limit_or_refusing_motion_rests_the_arm() {
    let clock = Clock::new();
    let mut core = core();
    at_rest(&mut core, &clock, 1, 0);
    let sent = push(&mut core, &clock, STATION, 1, 101).unwrap();
    assert!(!sent.engaged, "a state 101 ms old must not be acted on");
    at_rest(&mut core, &clock, 2, 110);
    let sent = push(&mut core, &clock, STATION, 2, 120).unwrap();
    assert!(sent.engaged);
    let mut refused = state(3, clock.at(130), [0.3, 0.0, 0.4]);
    refused.flags = StateFlags::MOTION_REFUSED;
    give_state(&mut core, &refused, clock.at(130));
    let sent = push(&mut core, &clock, STATION, 3, 140).unwrap();
    assert!(!sent.engaged);
    assert_eq!(sent.linear, [0.0; 3]);
}

#[test]
fn stale_replayed_and_second_station_commands_are_not_acted_on() {
    let clock = Clock::new();
    let mut core = core();
    at_rest(&mut core, &clock, 1, 0);
    // Stamped 150 ms before it arrived.
    assert!(send(&mut core, &command(STATION, 1, clock.at(0)), clock.at(150)).is_none());
    assert_eq!(core.counters().dropped_stale, 1);
    at_rest(&mut core, &clock, 2, 150);
    assert!(push(&mut core, &clock, STATION, 5, 155).is_some());
    assert!(push(&mut core, &clock, STATION, 5, 156).is_none());
    assert!(push(&mut core, &clock, STATION, 4, 157).is_none());
    assert_eq!(core.counters().dropped_out_of_order, 2);
    // A second station is ignored while the first one is heard...
    let mut out = Outputs::default();
    let second = command(STATION + 1, 1, clock.at(160));
    assert!(
        core.on_operator_command(&second.encode(), clock.at(160), &mut out)
            .is_none()
    );
    assert_eq!(core.counters().foreign_operator_commands, 1);
    assert!(out.contains(&Output::ForeignStation {
        sender: STATION + 1,
        following: STATION
    }));
    // ... and taken up once the first one has been silent for the release time.
    let later = 155 + SENDER_RELEASE.as_millis() as u64 + 10;
    at_rest(&mut core, &clock, 3, later);
    let sent = push(&mut core, &clock, STATION + 1, 2, later);
    assert!(sent.is_some_and(|s| s.engaged));
    assert_eq!(core.counters().operator_commands, 2);
}

#[test]
fn malformed_and_foreign_payloads_are_counted_and_change_nothing() {
    let clock = Clock::new();
    let mut core = core();
    let belief = |core: &PlannerCore| core.planner().belief().probabilities().collect::<Vec<_>>();
    let before = belief(&core);
    let mut out = Outputs::default();
    assert!(
        core.on_operator_command(b"garbage", clock.at(0), &mut out)
            .is_none()
    );
    let mut old = command(STATION, 1, clock.at(0)).encode();
    old[2] = 2; // an older wire version (after the two magic bytes)
    assert!(
        core.on_operator_command(&old, clock.at(0), &mut out)
            .is_none()
    );
    let mut nan = state(1, clock.at(0), [f64::NAN, 0.0, 0.4]).encode();
    core.on_robot_state(&nan, clock.at(0), &mut out);
    nan[2] = 9;
    core.on_robot_state(&nan, clock.at(0), &mut out);
    core.on_robot_status(b"{not json", clock.at(0), &mut out);
    assert_eq!(core.counters().bad_payloads, 2);
    assert_eq!(core.counters().wrong_version, 2);
    assert_eq!(core.counters().robot_states, 0);
    assert_eq!(belief(&core), before);
    assert!(matches!(
        out.iter().next(),
        Some(Output::OperatorRefused(_))
    ));
    // A second executor's states are not followed.
    at_rest(&mut core, &clock, 1, 0);
    let mut other = state(7, clock.at(1), [0.9, 0.9, 0.9]);
    other.header.stream_id = EXECUTOR + 1;
    give_state(&mut core, &other, clock.at(1));
    assert_eq!(core.counters().foreign_robot_states, 1);
    let status = core
        .on_status_timer("ur10", Peers::default(), None, clock.at(2))
        .unwrap();
    assert_eq!(status.robot_position, Some([0.3, 0.0, 0.4]));
}

#[test]
fn a_standby_answers_nothing_until_it_is_given_command_and_after_it_yields() {
    let clock = Clock::new();
    let mut core = core_with(AssistanceConfig::paper_defaults(), true);
    let mut out = Outputs::default();
    at_rest(&mut core, &clock, 1, 0);
    assert_eq!(
        core.counters().robot_states,
        1,
        "a standby follows the states"
    );
    assert!(push(&mut core, &clock, STATION, 1, 1).is_none());
    assert!(
        core.on_status_timer("ur10", Peers::default(), None, clock.at(1))
            .is_none()
    );
    assert!(core.on_config_read(false).is_none());
    assert!(core.on_config_change(Ok(None), &mut out).is_none());
    assert!(!core.on_reset(&mut out));
    assert!(core.on_live_config_timer().is_none());
    assert!(core.on_stop(clock.at(1)).is_none());
    core.take_command(&mut out);
    assert!(out.contains(&Output::BeliefReset(ResetCause::TookCommand)));
    assert_eq!(core.counters().takeovers, 1);
    let sent = push(&mut core, &clock, STATION, 2, 2).unwrap();
    assert!(sent.engaged);
    assert!(core.on_live_config_timer().is_some());
    core.yield_command();
    assert!(push(&mut core, &clock, STATION, 3, 3).is_none());
    assert!(
        core.on_stop(clock.at(3)).is_none(),
        "a planner that gave way sends nothing"
    );
}

#[test]
fn a_standby_takes_each_live_configuration_once_and_a_commander_takes_none() {
    let mut commander = core();
    let mut out = Outputs::default();
    let change = ChangeRequest::parse(br#"{"condition": "teleop"}"#).unwrap();
    commander
        .on_config_change(Ok(change), &mut out)
        .unwrap()
        .unwrap();
    let published = commander.on_live_config_timer().unwrap();
    let live = || LiveConfig::parse(&published).unwrap();
    assert_eq!(live().generation, 1);
    let mut standby = core_with(AssistanceConfig::paper_defaults(), true);
    assert_eq!(standby.on_live_config(live(), &mut out), Ok(true));
    assert_eq!(standby.planner().config().condition, Condition::Teleop);
    assert_eq!(standby.on_live_config(live(), &mut out), Ok(false));
    let mut later = live();
    later.generation = 2;
    later.assistance.condition = Condition::Ours;
    assert_eq!(standby.on_live_config(later, &mut out), Ok(true));
    assert_eq!(standby.planner().config().condition, Condition::Ours);
    assert_eq!(commander.on_live_config(live(), &mut out), Ok(false));
    // It takes command with the configuration it took, and its generation.
    standby.take_command(&mut out);
    let own = LiveConfig::parse(&standby.on_config_read(false).unwrap().unwrap()).unwrap();
    assert_eq!(own.generation, 2);
    assert_eq!(own.assistance.condition, Condition::Ours);
}

#[test]
fn a_change_is_applied_between_ticks_and_a_bad_one_changes_nothing() {
    let clock = Clock::new();
    let mut core = core();
    let mut out = Outputs::default();
    for bad in [
        ChangeRequest::parse(br#"{"sparkle": 1}"#).map(|_| ()),
        ChangeRequest::parse(b"\xff\xfe").map(|_| ()),
        ChangeRequest::parse(&vec![b'{'; MAX_REQUEST + 1]).map(|_| ()),
    ] {
        let reason = bad.unwrap_err();
        let reply = core.on_config_change(Err(reason), &mut out).unwrap();
        assert!(reply.is_err());
    }
    let refused = ChangeRequest::parse(
        br#"{"human_share": 0.5, "blend": {"kind": "constant", "human_share": 0.4}}"#,
    )
    .unwrap();
    assert!(
        core.on_config_change(Ok(refused), &mut out)
            .unwrap()
            .is_err()
    );
    assert!(core.on_config_read(true).unwrap().is_err());
    assert_eq!(core.counters().config_rejections, 5);
    assert_eq!(core.counters().config_changes, 0);
    assert!(!out.contains(&Output::Configured));
    assert_eq!(core.planner().config(), &AssistanceConfig::paper_defaults());
    // Ours adds its own motion to the operator's once it is fairly sure...
    let mut ours = None;
    for seq in 1..=30 {
        let at = clock.at(seq * 10);
        give_state(&mut core, &state(seq, at, [0.3, 0.0, 0.4]), at);
        ours = send(&mut core, &command(STATION, seq, at), at);
    }
    let ours = ours.unwrap();
    let teleop = ChangeRequest::parse(br#"{"condition": "teleop"}"#).unwrap();
    let reply = core
        .on_config_change(Ok(teleop), &mut out)
        .unwrap()
        .unwrap();
    assert_eq!(LiveConfig::parse(&reply).unwrap().generation, 1);
    assert!(out.contains(&Output::Configured));
    assert_eq!(core.counters().config_changes, 1);
    // ... and after the change the next tick sends the operator's input as it is.
    at_rest(&mut core, &clock, 31, 310);
    let c = command(STATION, 31, clock.at(310));
    let sent = send(&mut core, &c, clock.at(310)).unwrap();
    assert_eq!(sent.linear, c.linear);
    assert_ne!(ours.linear, c.linear);
}

#[test]
fn a_reset_makes_the_belief_uniform_again() {
    let clock = Clock::new();
    let mut core = core();
    let mut at = 0;
    for seq in 1..=30 {
        at_rest(&mut core, &clock, seq, at);
        push(&mut core, &clock, STATION, seq, at).unwrap();
        at += 10;
    }
    let status = core
        .on_status_timer("ur10", Peers::default(), None, clock.at(at))
        .unwrap();
    assert_eq!(status.theta_star, "notepad");
    assert!(status.belief["soup_can"] < 0.2, "{:?}", status.belief);
    let mut out = Outputs::default();
    assert!(core.on_reset(&mut out));
    assert!(out.contains(&Output::BeliefReset(ResetCause::Requested)));
    let status = core
        .on_status_timer("ur10", Peers::default(), None, clock.at(at))
        .unwrap();
    for p in status.belief.values() {
        assert!((p - 1.0 / 3.0).abs() < 1e-9, "{:?}", status.belief);
    }
    assert_eq!(status.seq, 2);
    // Nothing has been sent since the reset: the status does not pair the tie with
    // the command sent before it (the monkey test read that as motion at a tie).
    assert_eq!(status.blended, [0.0; 3], "{status:?}");
    assert_eq!(status.human_action, [0.0; 3]);
}

#[test]
fn the_tick_dt_comes_from_the_injected_clock() {
    let clock = Clock::new();
    let mut core = core();
    let dts = |core: &mut PlannerCore, seq: u64, ms: u64| {
        let mut out = Outputs::default();
        give_state(
            core,
            &state(seq, clock.at(ms), [0.3, 0.0, 0.4]),
            clock.at(ms),
        );
        core.on_operator_command(
            &command(STATION, seq, clock.at(ms)).encode(),
            clock.at(ms),
            &mut out,
        )
        .unwrap();
        out.iter()
            .find_map(|o| match o {
                Output::TickInput { input, .. } => Some(input.dt),
                _ => None,
            })
            .unwrap()
    };
    assert!((dts(&mut core, 1, 0) - 0.01).abs() < 1e-9);
    assert!((dts(&mut core, 2, 20) - 0.02).abs() < 1e-9);
    // After a two-second pause the command counts one usual period, not two seconds.
    assert!(dts(&mut core, 3, 2020) < 0.03);
}

#[test]
fn gripper_requests_are_relayed_once_each_under_the_planners_numbering() {
    let clock = Clock::new();
    let mut core = core();
    at_rest(&mut core, &clock, 1, 0);
    let mut c = command(STATION, 1, clock.at(1));
    c.gripper = GripperRequest { id: 4, close: true };
    let first = send(&mut core, &c, clock.at(1)).unwrap().gripper;
    assert_eq!(first, GripperRequest { id: 1, close: true });
    c.header.seq = 2;
    assert_eq!(send(&mut core, &c, clock.at(2)).unwrap().gripper, first);
    // Even a command that rests the arm carries the relayed request.
    c.header.seq = 3;
    c.deadman = false;
    assert_eq!(send(&mut core, &c, clock.at(3)).unwrap().gripper, first);
}

#[test]
fn the_status_says_when_the_arm_follows_another_planner() {
    let clock = Clock::new();
    let mut core = core();
    let status = RobotStatus {
        following_planner: Some("deadbeef".into()),
        ..RobotStatus::default()
    };
    let mut out = Outputs::default();
    core.on_robot_status(status.encode().as_bytes(), clock.at(0), &mut out);
    let said = core
        .on_status_timer("ur10", Peers::default(), None, clock.at(500))
        .unwrap();
    assert!(said.conflict.is_some_and(|c| c.contains("deadbeef")));
    let said = core
        .on_status_timer("ur10", Peers::default(), None, clock.at(1500))
        .unwrap();
    assert_eq!(
        said.conflict, None,
        "the executor's word counts for a second"
    );
    let own = RobotStatus {
        following_planner: Some(status_msg::stream_id_text(0x91a4)),
        ..RobotStatus::default()
    };
    core.on_robot_status(own.encode().as_bytes(), clock.at(1600), &mut out);
    let said = core
        .on_status_timer("ur10", Peers::default(), None, clock.at(1700))
        .unwrap();
    assert_eq!(said.conflict, None);
}

#[test]
fn stopping_rests_the_arm_on_the_planners_own_stream() {
    let clock = Clock::new();
    let mut core = core();
    at_rest(&mut core, &clock, 1, 0);
    let last = push(&mut core, &clock, STATION, 1, 1).unwrap();
    let rest = core.on_stop(clock.at(2)).unwrap();
    assert!(!rest.engaged);
    assert_eq!(rest.header.stream_id, last.header.stream_id);
    assert_eq!(rest.header.seq, last.header.seq + 1);
    assert_eq!(rest.header.stamp_ns, clock.at(2).wall_ns);
}

/// The command path through the core — decode, gates, tick, the decision kept as
/// ROS 2 messages, the outputs — does not touch the heap in steady state. Under
/// Teleop (no eq. (opt)) nothing may allocate; under Ours clarabel may, once per
/// solve (see planner/assist/tests/no_allocation.rs) — that bound alone would hide
/// one allocation of ours per tick, hence both.
#[test]
fn steady_state_commands_do_not_allocate() {
    for condition in [Condition::Teleop, Condition::Ours] {
        let clock = Clock::new();
        let config = AssistanceConfig {
            condition,
            ..AssistanceConfig::paper_defaults()
        };
        let mut core = core_with(config, false);
        let mut out = Outputs::default();
        let mut position = Vector::new3(0.3, 0.0, 0.4);
        let mut run = |core: &mut PlannerCore, from: u64, ticks: u64| {
            for seq in from..from + ticks {
                let at = clock.at(seq * 10);
                let s = state(seq, at, position.to_array3()).encode();
                let c = command(STATION, seq, at).encode();
                core.on_robot_state(&s, at, &mut out);
                let sent = core.on_operator_command(&c, at, &mut out).unwrap();
                position += Vector::from(sent.linear) * 0.01;
                out.clear();
            }
        };
        run(&mut core, 1, 50);
        let (solves_before, _) = core.planner().solver_counters();
        let during = allocation_counter::measure(|| run(&mut core, 51, 100)).count_total;
        let (solves_after, _) = core.planner().solver_counters();
        let solves = solves_after - solves_before;
        assert_eq!(core.counters().ticks, 150);
        assert_eq!(solves == 0, condition == Condition::Teleop);
        assert!(
            during <= solves,
            "{condition:?}: {during} allocations in 100 commands with {solves} clarabel solves"
        );
    }
}
