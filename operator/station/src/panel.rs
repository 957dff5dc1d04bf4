//! What the operator sees: belief bars, θ*, the convention, ε and the human share, the
//! arm's position and its distance to each goal, in the Written condition the
//! plain-language hint, and whatever is wrong — a stale status, a planner gone, a
//! conflict on the robot id, commands not followed, the robot's own reason for
//! refusing motion; during a study session, its prompt and the description shown. Drawn in place on an interactive terminal, as a log line once a
//! second otherwise.

use crate::station::{Followed, Health};
use convey_math::Vector;
use convey_protocol::prompt::StudyPrompt;
use convey_protocol::status::PlannerStatus;
use std::io::Write;
use std::time::Duration;

/// A planner status older than this is shown as stale (it is published at 25 Hz).
const STALE_AFTER: Duration = Duration::from_millis(500);

/// What the panel draws from.
pub struct PanelInput<'a> {
    pub status: Option<&'a PlannerStatus>,
    pub health: &'a Health,
    pub source: &'a str,
    pub deadman: bool,
    /// The operator's speed scale (0.1–1).
    pub speed_scale: f64,
    /// The arm's end-effector position, if a fresh state arrived.
    pub position: Option<Vector>,
    /// Each task's name and goal, if known.
    pub goals: &'a [(String, Vector)],
    /// The tasks that end with a grasp.
    pub grasp_tasks: &'a [String],
    /// Key help, for the keyboard.
    pub help: Option<&'a str>,
    /// The study session's prompt and its age, when a session runs.
    pub prompt: Option<(&'a StudyPrompt, Duration)>,
    /// How this station's input says "ready" ("Start on the pad", "Enter").
    pub ready_hint: &'a str,
}

use convey_protocol::prompt::SILENT_AFTER as PROMPT_SILENT_AFTER;

/// The study session's lines: what to do now, and the description shown.
fn prompt_lines(prompt: Option<(&StudyPrompt, Duration)>, ready_hint: &str) -> Vec<String> {
    let Some((p, age)) = prompt else {
        return Vec::new();
    };
    if p.done {
        return vec![format!("  study ({}): {}", p.participant, p.text)];
    }
    let mut lines = vec![format!(
        "  study ({}, {}): {}",
        p.participant, p.part, p.text
    )];
    if let Some(description) = &p.description {
        lines.push(format!("  description: {description}"));
    }
    if age > PROMPT_SILENT_AFTER {
        lines.push(format!(
            "  the study session is silent ({:.0} s since its last prompt)",
            age.as_secs_f64()
        ));
    } else if p.ready {
        lines.push(format!("  → press {ready_hint} when you are ready"));
    } else if p.task.is_none() {
        lines.push("  (the stick does nothing until the reach begins)".into());
    }
    lines
}

pub fn render(input: &PanelInput) -> Vec<String> {
    let health = input.health;
    let mut lines = Vec::new();
    let problems = problems(input);
    let Some(s) = input.status else {
        lines.push(format!(
            "convey operator [{}] — waiting for the planner's status…",
            input.source
        ));
        lines.extend(prompt_lines(input.prompt, input.ready_hint));
        lines.extend(problems);
        lines.extend(input.help.map(str::to_string));
        return lines;
    };
    let convention = s.convention.as_ref().map(|c| c.name()).unwrap_or("?");
    lines.push(format!(
        "convey operator [{}]  robot {}  condition {}  convention {}  ε {:.3} m/s  certainty {:.2}  human share {:.2}  speed {:.0} %  deadman {}",
        input.source,
        s.robot_id,
        s.condition,
        convention,
        s.epsilon,
        s.certainty,
        s.human_share,
        input.speed_scale * 100.0,
        if input.deadman { "held" } else { "released" }
    ));
    lines.extend(prompt_lines(input.prompt, input.ready_hint));
    let stale = health.status_age.is_some_and(|age| age > STALE_AFTER);
    for name in &s.tasks {
        let p = s.belief.get(name).copied().unwrap_or(0.0);
        let filled = (p.clamp(0.0, 1.0) * 30.0).round() as usize;
        let marker = if *name == s.theta_star { "◀ θ*" } else { "" };
        let distance = input
            .goals
            .iter()
            .find(|(n, _)| n == name)
            .zip(input.position)
            .map(|((_, goal), at)| format!("{:>6.1} cm", at.distance(goal) * 100.0))
            .unwrap_or_default();
        lines.push(format!(
            "  {name:<14} {:<30} {:>5.1}% {distance} {marker}",
            "█".repeat(filled),
            p * 100.0
        ));
    }
    match input.position {
        Some(p) => lines.push(format!(
            "  end effector  x {:+.3}  y {:+.3}  z {:+.3} m",
            p.get(0),
            p.get(1),
            p.get(2)
        )),
        None => lines.push("  end effector  — (no fresh robot state)".into()),
    }
    match &s.carrying {
        Some(task) => lines.push(format!(
            "  carrying out {task}: the gripper holds it; open the gripper to finish"
        )),
        None if s.arrived && input.grasp_tasks.contains(&s.theta_star) => lines.push(format!(
            "  at {}: held at its grasp point — close the gripper to grasp it (sticks centred, \
             then the gripper button), or push another way",
            s.theta_star
        )),
        None if s.arrived => lines.push(format!(
            "  at {}: held there (pushing on is not read; push another way, or start a new interaction)",
            s.theta_star
        )),
        None => {}
    }
    let a = &s.adaptation;
    if a.adaptive_epsilon {
        lines.push(format!(
            "  adaptive ε ×{:.2}  informativeness {}",
            a.epsilon_scale,
            a.informativeness
                .map_or("not measured yet".to_string(), |i| format!("{i:.2}"))
        ));
    }
    if a.fighting_detected {
        lines.push(if a.written_added {
            "  you push against the robot's guidance: here is what it shows you".to_string()
        } else {
            "  you push against the robot's guidance".to_string()
        });
    }
    if (s.condition == "written" || a.written_added) && !s.hint.is_empty() && !stale {
        lines.push(format!("  hint: {}", s.hint));
    }
    lines.extend(problems);
    lines.extend(input.help.map(str::to_string));
    lines
}

/// Each thing that is wrong, one line each, worst first.
fn problems(input: &PanelInput) -> Vec<String> {
    let health = input.health;
    let mut lines = Vec::new();
    if let Some(conflict) = &health.conflict {
        lines.push(format!("  CONFLICT: {conflict}"));
    }
    // The planner words a duplicated node as the station does: shown once.
    if let Some(conflict) = input
        .status
        .and_then(|s| s.conflict.as_ref())
        .filter(|c| health.conflict.as_ref() != Some(*c))
    {
        lines.push(format!("  CONFLICT (planner): {conflict}"));
    }
    match health.status_age {
        Some(age) if age > STALE_AFTER => {
            let gone = if health.peers.planner {
                "the planner is up but silent"
            } else if health.peers.standby > 0 {
                "PLANNER GONE, a standby is taking over"
            } else {
                "PLANNER GONE"
            };
            lines.push(format!(
                "  STALE: the last planner status is {:.1} s old — {gone}; the belief above is \
                 the last one seen, and this station's commands are not being answered",
                age.as_secs_f64()
            ));
        }
        None if !health.peers.planner && health.peers.standby > 0 => {
            lines.push(format!(
                "  no planner commands this robot yet; {} standing by (one takes over)",
                health.peers.standby
            ));
        }
        None if !health.peers.planner => {
            lines.push("  no planner is up on this robot id".into());
        }
        _ => match &health.followed {
            Some(Followed::Other(stream)) => lines.push(format!(
                "  the planner follows another station (stream {stream}): this station's \
                 commands are ignored"
            )),
            Some(Followed::NoStation) => lines.push(
                "  the planner receives no commands from this station (they are not being answered)"
                    .into(),
            ),
            _ => {}
        },
    }
    if !health.peers.robot {
        lines.push("  robot executor not seen".into());
    }
    if let Some(slider) = health.speed_slider.filter(|s| *s < 0.995) {
        lines.push(format!(
            "  the UR speed slider is at {:.0} %: the controller scales the arm's speed by it",
            slider * 100.0
        ));
    }
    if let Some(g) = &health.gripper {
        lines.extend(gripper_line(g));
    }
    let planner_wrong_version = input.status.map_or(0, |s| s.counters.wrong_version);
    if planner_wrong_version > 0 || health.executor_wrong_version > 0 {
        lines.push(format!(
            "  messages of another wire version refused: {planner_wrong_version} by the planner, \
             {} by the executor — a node of another release is on this robot id",
            health.executor_wrong_version
        ));
    }
    match (&health.motion_refused, input.status) {
        (Some(reason), _) => lines.push(format!("  the robot refuses motion: {reason}")),
        (None, Some(s)) if s.robot_motion_refused => {
            lines.push("  the robot refuses motion (reason not yet known)".into());
        }
        _ => {}
    }
    if let Some(why) = health
        .not_following
        .as_ref()
        .filter(|_| health.motion_refused.is_none())
    {
        lines.push(format!("  the arm does not follow: {why}"));
    }
    lines
}

/// The gripper's line: its state and what became of the requests; for an arm without
/// one, a line only once a request was refused.
fn gripper_line(g: &convey_protocol::status::GripperStatus) -> Option<String> {
    let refused = g.refused_moving + g.refused_stopped + g.refused_absent;
    if g.driver == "none" || g.driver.is_empty() {
        return (refused > 0).then(|| {
            format!("  this robot has no gripper configured: {refused} gripper requests refused")
        });
    }
    let mut line = format!(
        "  gripper {} ({}): {} requests carried out",
        g.state, g.driver, g.done
    );
    if refused > 0 {
        line.push_str(&format!(", {refused} refused"));
        if let Some(why) = &g.last_refusal {
            line.push_str(&format!(" (last: {why})"));
        }
    }
    Some(line)
}

/// Redraws the panel at the top of the terminal (raw mode safe: explicit `\r\n`).
pub fn draw(lines: &[String]) {
    use crossterm::{cursor, terminal};
    let mut out = std::io::stdout();
    let _ = crossterm::execute!(
        out,
        cursor::MoveTo(0, 0),
        terminal::Clear(terminal::ClearType::All)
    );
    for line in lines {
        let _ = write!(out, "{line}\r\n");
    }
    let _ = out.flush();
}

#[cfg(test)]
mod tests {
    use super::*;
    use convey_protocol::status::Peers;

    fn health(age_ms: u64, planner_up: bool) -> Health {
        Health {
            status_age: Some(Duration::from_millis(age_ms)),
            peers: Peers {
                operator: true,
                planner: planner_up,
                robot: true,
                standby: 0,
                duplicated: vec![],
            },
            conflict: None,
            followed: Some(Followed::This),
            motion_refused: None,
            not_following: None,
            speed_slider: None,
            gripper: None,
            executor_wrong_version: 0,
        }
    }

    fn status() -> PlannerStatus {
        PlannerStatus {
            robot_id: "ur10".into(),
            tasks: vec!["soup_can".into()],
            belief: [("soup_can".to_string(), 1.0)].into(),
            theta_star: "soup_can".into(),
            robot_motion_refused: true,
            ..Default::default()
        }
    }

    fn text(status: &PlannerStatus, health: &Health) -> String {
        render(&PanelInput {
            status: Some(status),
            health,
            source: "keyboard",
            deadman: true,
            speed_scale: 0.6,
            position: Some(Vector::new3(0.5, 0.0, 0.4)),
            goals: &[("soup_can".into(), Vector::new3(0.5, 0.1, 0.4))],
            grasp_tasks: &[],
            help: Some("keys: …"),
            prompt: None,
            ready_hint: "Start on the pad",
        })
        .join("\n")
    }

    /// A study session's prompt and description are shown, and so is its silence.
    #[test]
    fn the_study_prompt_is_shown_and_a_silent_session_said() {
        let s = status();
        let h = health(40, true);
        let mut prompt = StudyPrompt {
            participant: "P07".into(),
            step: 4,
            part: "part 1, far".into(),
            text: "Reach the soup can.".into(),
            description: Some("Push left for the soup can.".into()),
            ..StudyPrompt::default()
        };
        let with = |prompt: &StudyPrompt, age: u64| {
            render(&PanelInput {
                status: Some(&s),
                health: &h,
                source: "gamepad",
                deadman: false,
                speed_scale: 1.0,
                position: None,
                goals: &[],
                grasp_tasks: &[],
                help: None,
                prompt: Some((prompt, Duration::from_secs(age))),
                ready_hint: "Start on the pad",
            })
            .join("\n")
        };
        let t = with(&prompt, 0);
        assert!(
            t.contains("study (P07, part 1, far): Reach the soup can.")
                && t.contains("description: Push left for the soup can.")
                && !t.contains("silent"),
            "{t}"
        );
        let t = with(&prompt, 10);
        assert!(t.contains("the study session is silent (10 s"), "{t}");
        prompt.ready = true;
        let t = with(&prompt, 0);
        assert!(
            t.contains("press Start on the pad when you are ready"),
            "{t}"
        );
        assert!(!with(&prompt, 10).contains("when you are ready"));
        assert!(!text(&s, &h).contains("study"));
    }

    /// The hold at a goal and a carry are said on the panel, with what ends them.
    #[test]
    fn arrival_and_a_carry_are_shown() {
        let mut s = status();
        let h = health(40, true);
        assert!(!text(&s, &h).contains("held there"));
        s.arrived = true;
        s.certainty = 0.97;
        let t = text(&s, &h);
        assert!(
            t.contains("at soup_can: held there") && t.contains("certainty 0.97"),
            "{t}"
        );
        // At a grasp task's grasp point, the panel says how to grasp.
        let grasping = render(&PanelInput {
            status: Some(&s),
            health: &h,
            source: "gamepad",
            deadman: true,
            speed_scale: 1.0,
            position: None,
            goals: &[],
            grasp_tasks: &["soup_can".into()],
            help: None,
            prompt: None,
            ready_hint: "Start on the pad",
        })
        .join("\n");
        assert!(
            grasping.contains("close the gripper to grasp it"),
            "{grasping}"
        );
        s.carrying = Some("soup_can".into());
        let t = text(&s, &h);
        assert!(
            t.contains("carrying out soup_can") && !t.contains("held there"),
            "{t}"
        );
    }

    #[test]
    fn a_stale_status_and_a_gone_planner_are_shown() {
        let s = status();
        let fresh = text(&s, &health(40, true));
        assert!(!fresh.contains("STALE"), "{fresh}");
        assert!(fresh.contains("10.0 cm"), "{fresh}");
        assert!(fresh.contains("speed 60 %"), "{fresh}");
        let silent = text(&s, &health(3_000, true));
        assert!(
            silent.contains("STALE") && silent.contains("3.0 s old"),
            "{silent}"
        );
        assert!(silent.contains("up but silent"), "{silent}");
        let gone = text(&s, &health(3_000, false));
        assert!(gone.contains("PLANNER GONE"), "{gone}");
        assert!(!gone.contains("standby"), "{gone}");
        let mut slowed = health(40, true);
        slowed.speed_slider = Some(0.3);
        let text_slowed = text(&s, &slowed);
        assert!(
            text_slowed.contains("UR speed slider is at 30 %"),
            "{text_slowed}"
        );
        slowed.speed_slider = Some(1.0);
        assert!(!text(&s, &slowed).contains("slider"));
        let mut old = health(40, true);
        old.executor_wrong_version = 3;
        let mut s_old = s.clone();
        s_old.counters.wrong_version = 2;
        let t = text(&s_old, &old);
        assert!(
            t.contains("another wire version refused: 2 by the planner, 3 by the executor"),
            "{t}"
        );
        assert!(!text(&s, &health(40, true)).contains("wire version"));
        let mut failing_over = health(3_000, false);
        failing_over.peers.standby = 1;
        let taking = text(&s, &failing_over);
        assert!(taking.contains("a standby is taking over"), "{taking}");
    }

    #[test]
    fn the_robots_own_reason_and_conflicts_are_shown() {
        let s = status();
        let mut h = health(40, true);
        assert!(text(&s, &h).contains("reason not yet known"));
        h.motion_refused = Some("controller disconnected".into());
        let t = text(&s, &h);
        assert!(t.contains("refuses motion: controller disconnected"), "{t}");
        assert!(!t.contains("protective stop"), "{t}");
        h.gripper = Some(convey_protocol::status::GripperStatus {
            driver: "tool digital output 0".into(),
            state: "open".into(),
            done: 2,
            refused_moving: 1,
            last_refusal: Some("the arm was moving".into()),
            ..Default::default()
        });
        let t = text(&s, &h);
        assert!(
            t.contains("gripper open (tool digital output 0): 2 requests carried out, 1 refused (last: the arm was moving)"),
            "{t}"
        );
        h.gripper = Some(convey_protocol::status::GripperStatus {
            driver: "none".into(),
            refused_absent: 4,
            ..Default::default()
        });
        assert!(text(&s, &h).contains("no gripper configured: 4 gripper requests refused"));
        // Why the arm does not follow, unless it refuses motion altogether.
        h.not_following = Some("joint limit: wrist 2 is at its upper limit".into());
        assert!(!text(&s, &h).contains("does not follow"));
        h.motion_refused = None;
        let t = text(&s, &h);
        assert!(
            t.contains("the arm does not follow: joint limit: wrist 2 is at its upper limit"),
            "{t}"
        );
        h.motion_refused = Some("controller disconnected".into());
        h.followed = Some(Followed::Other("0badf00d".into()));
        h.conflict = Some("more than one planner on robot ur10".into());
        let t = text(&s, &h);
        assert!(
            t.contains("follows another station (stream 0badf00d)"),
            "{t}"
        );
        assert!(t.contains("CONFLICT: more than one planner"), "{t}");
    }

    #[test]
    fn a_conflict_both_the_station_and_the_planner_see_is_shown_once() {
        let mut s = status();
        let mut h = health(40, true);
        let both = "more than one station (convey-operator) on robot ur10".to_string();
        h.conflict = Some(both.clone());
        s.conflict = Some(both);
        let t = text(&s, &h);
        assert_eq!(t.matches("more than one station").count(), 1, "{t}");
        // What only the planner knows is still shown.
        s.conflict = Some("the arm follows another planner (stream 0000000b)".into());
        let t = text(&s, &h);
        assert!(
            t.contains("CONFLICT (planner): the arm follows another planner"),
            "{t}"
        );
        assert!(t.contains("CONFLICT: more than one station"), "{t}");
    }
}
