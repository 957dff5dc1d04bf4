//! `PlannerStatus` → rerun: belief per task (one coloured series each), confidence,
//! ε and β, θ* / convention / hint as text when they change, and the human, robot and
//! blended actions as arrows at the end effector.

use crate::entities;
use crate::scope::Scope;
use convey_protocol::status::PlannerStatus;

/// One colour per task index, the same in every plot and in the 3-D view.
pub fn task_color(index: usize) -> rerun::Color {
    const PALETTE: [(u8, u8, u8); 8] = [
        (228, 26, 28),
        (55, 126, 184),
        (77, 175, 74),
        (152, 78, 163),
        (255, 127, 0),
        (166, 86, 40),
        (247, 129, 191),
        (120, 120, 120),
    ];
    let (r, g, b) = PALETTE[index % PALETTE.len()];
    rerun::Color::from_rgb(r, g, b)
}

/// Arrows are drawn as the velocity times this (s): 0.25 m/s → 0.25 m.
const ARROW_SECONDS: f64 = 1.0;

#[derive(Default)]
pub struct StatusLog {
    styled: Vec<String>,
    theta_star: Option<String>,
    convention: Option<String>,
    hint: Option<String>,
    refused: bool,
    fighting_detected: bool,
}

impl StatusLog {
    pub fn log(
        &mut self,
        scope: &Scope<'_>,
        s: &PlannerStatus,
    ) -> Result<(), rerun::RecordingStreamError> {
        for (i, task) in s.tasks.iter().enumerate() {
            let path = entities::belief(task);
            if !self.styled.contains(task) {
                scope.log_static(
                    path.as_str(),
                    &rerun::SeriesLines::new()
                        .with_colors([task_color(i)])
                        .with_names([task.clone()]),
                )?;
                self.styled.push(task.clone());
            }
            if let Some(b) = s.belief.get(task) {
                scope.log(path.as_str(), &rerun::Scalars::single(*b))?;
            }
        }
        scope.log(entities::CONFIDENCE, &rerun::Scalars::single(s.confidence))?;
        scope.log(entities::EPSILON, &rerun::Scalars::single(s.epsilon))?;
        let a = &s.adaptation;
        if a.adaptive_epsilon {
            scope.log(
                entities::EPSILON_SCALE,
                &rerun::Scalars::single(a.epsilon_scale),
            )?;
            if let Some(i) = a.informativeness {
                scope.log(entities::INFORMATIVENESS, &rerun::Scalars::single(i))?;
            }
        }
        if a.detector {
            scope.log(entities::FIGHTING, &rerun::Scalars::single(a.fighting))?;
        }
        if a.fighting_detected && !self.fighting_detected {
            let text = if a.written_added {
                "the operator pushes against the guidance: switched to Written + Ours"
            } else {
                "the operator pushes against the guidance"
            };
            scope.log(entities::LOG, &rerun::TextLog::new(text))?;
        }
        self.fighting_detected = a.fighting_detected;
        scope.log(
            entities::HUMAN_SHARE,
            &rerun::Scalars::single(s.human_share),
        )?;
        if self.theta_star.as_deref() != Some(s.theta_star.as_str()) {
            scope.log(
                entities::THETA_STAR,
                &rerun::TextLog::new(format!("θ* = {}", s.theta_star)),
            )?;
            self.theta_star = Some(s.theta_star.clone());
        }
        let convention = match &s.convention {
            Some(c) => format!("{c} (condition {})", s.condition),
            None => format!("none (condition {})", s.condition),
        };
        if self.convention.as_ref() != Some(&convention) {
            scope.log(
                entities::CONVENTION,
                &rerun::TextLog::new(convention.clone()),
            )?;
            if self.convention.is_some() {
                scope.log(
                    entities::LOG,
                    &rerun::TextLog::new(format!("planner swapped to {convention}")),
                )?;
            }
            self.convention = Some(convention);
        }
        if !s.hint.is_empty() && self.hint.as_deref() != Some(s.hint.as_str()) {
            scope.log(
                entities::LOG,
                &rerun::TextLog::new(format!("written hint: {}", s.hint)),
            )?;
            self.hint = Some(s.hint.clone());
        }
        if s.robot_motion_refused != self.refused {
            let text = if s.robot_motion_refused {
                "the arm refuses motion"
            } else {
                "the arm accepts motion again"
            };
            let level = if s.robot_motion_refused {
                rerun::TextLogLevel::WARN
            } else {
                rerun::TextLogLevel::INFO
            };
            scope.log(entities::LOG, &rerun::TextLog::new(text).with_level(level))?;
            self.refused = s.robot_motion_refused;
        }
        if let Some(p) = s.robot_position {
            let origin = p.map(|c| c as f32);
            for (path, v, color) in [
                (
                    entities::ARROW_HUMAN,
                    s.human_action,
                    rerun::Color::from_rgb(30, 144, 255),
                ),
                (
                    entities::ARROW_ROBOT,
                    s.robot_action,
                    rerun::Color::from_rgb(255, 140, 0),
                ),
                (
                    entities::ARROW_BLENDED,
                    s.blended,
                    rerun::Color::from_rgb(50, 205, 50),
                ),
            ] {
                let v = v.map(|c| (c * ARROW_SECONDS) as f32);
                scope.log(
                    path,
                    &rerun::Arrows3D::from_vectors([v])
                        .with_origins([origin])
                        .with_colors([color]),
                )?;
            }
        }
        Ok(())
    }
}
