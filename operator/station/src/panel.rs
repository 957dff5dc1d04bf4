//! What the operator sees: belief bars, θ*, the convention, ε and the human share, and in the
//! Written condition the plain-language hint. Drawn in place on an interactive
//! terminal, as a log line once a second otherwise.

use convey_protocol::status::PlannerStatus;
use std::io::Write;

pub fn render(status: Option<&PlannerStatus>, source: &str, deadman: bool) -> Vec<String> {
    let mut lines = Vec::new();
    let Some(s) = status else {
        lines.push(format!(
            "convey operator [{source}] — waiting for the planner's status…"
        ));
        return lines;
    };
    let convention = s.convention.as_ref().map(|c| c.name()).unwrap_or("?");
    lines.push(format!(
        "convey operator [{source}]  robot {}  condition {}  convention {}  ε {:.3} m/s  human share {:.2}  deadman {}",
        s.robot_id,
        s.condition,
        convention,
        s.epsilon,
        s.human_share,
        if deadman { "held" } else { "released" }
    ));
    for name in &s.tasks {
        let p = s.belief.get(name).copied().unwrap_or(0.0);
        let filled = (p.clamp(0.0, 1.0) * 30.0).round() as usize;
        let marker = if *name == s.theta_star { "◀ θ*" } else { "" };
        lines.push(format!(
            "  {name:<14} {:<30} {:>5.1}% {marker}",
            "█".repeat(filled),
            p * 100.0
        ));
    }
    if s.condition == "written" && !s.hint.is_empty() {
        lines.push(format!("  hint: {}", s.hint));
    }
    if !s.peers.robot {
        lines.push("  robot executor not seen".into());
    }
    if s.robot_motion_refused {
        lines.push("  the robot refuses motion (protective stop / fault)".into());
    }
    lines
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
