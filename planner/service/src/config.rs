//! The planner's configuration file (`--config`, `--show-default-config`): the scene
//! and layout, the status rate, the staleness limit and the tick's settings.

use convey_assist::assistance::AssistanceConfig;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The default configuration with each key's meaning and unit (`--show-default-config`).
pub const ANNOTATED_DEFAULT: &str = include_str!("../../../deploy/config/planner.toml");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerServiceConfig {
    /// Scene file (TOML) and the layout to use.
    pub scene: PathBuf,
    pub layout: String,
    /// Status publish rate (Hz, at least 20).
    pub status_rate_hz: f64,
    /// Operator commands and robot states older than this are not acted on (ms).
    pub stale_after_ms: f64,
    pub assistance: AssistanceConfig,
}

impl Default for PlannerServiceConfig {
    fn default() -> Self {
        PlannerServiceConfig {
            scene: PathBuf::from("deploy/scenes/paper.toml"),
            layout: "far".into(),
            status_rate_hz: 25.0,
            stale_after_ms: 100.0,
            assistance: AssistanceConfig::paper_defaults(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_annotated_default_is_the_default() {
        convey_node::check_annotated_default::<PlannerServiceConfig>(ANNOTATED_DEFAULT).unwrap();
    }

    #[test]
    fn default_round_trips_through_toml_and_unknown_keys_are_rejected() {
        let text = toml::to_string_pretty(&PlannerServiceConfig::default()).unwrap();
        let back: PlannerServiceConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, PlannerServiceConfig::default());
        assert!(
            toml::from_str::<PlannerServiceConfig>("layout = \"far\"\nlayuot = \"near\"").is_err()
        );
        assert!(
            toml::from_str::<PlannerServiceConfig>(
                "[assistance]\ncondition = \"ours\"\nsparkle = 1"
            )
            .is_err()
        );
    }

    /// The default file's comment names every layout of the shipped scene (it once
    /// left out `grasp`).
    #[test]
    fn the_default_file_names_every_shipped_layout() {
        let scene: toml::Value =
            toml::from_str(include_str!("../../../deploy/scenes/paper.toml")).unwrap();
        let comment: String = ANNOTATED_DEFAULT
            .lines()
            .take_while(|l| !l.starts_with("layout"))
            .collect();
        for layout in scene["layouts"].as_array().unwrap() {
            let name = layout["name"].as_str().unwrap();
            assert!(comment.contains(name), "layout {name} not named: {comment}");
        }
    }

    /// ε's schedule may set one of its keys too.
    #[test]
    fn a_partial_epsilon_section_keeps_the_other_default() {
        let c: PlannerServiceConfig = toml::from_str(
            "[assistance.epsilon]
start = 0.05",
        )
        .unwrap();
        assert_eq!(c.assistance.epsilon.start, 0.05);
        assert_eq!(c.assistance.epsilon.decay_distance, 0.15);
        let c: PlannerServiceConfig = toml::from_str(
            "[assistance.epsilon]
decay_distance = 0.1",
        )
        .unwrap();
        assert_eq!(c.assistance.epsilon.decay_distance, 0.1);
        assert_eq!(
            c.assistance.epsilon.start,
            PlannerServiceConfig::default().assistance.epsilon.start
        );
    }

    /// A config file may set one key of a section: the rest keep their defaults (the
    /// file's header says so; `[assistance.arrival] gain = 1.5` was refused for a
    /// missing `condition`).
    #[test]
    fn a_partial_assistance_section_keeps_the_other_defaults() {
        let c: PlannerServiceConfig = toml::from_str("[assistance.arrival]\ngain = 1.5").unwrap();
        let mut want = PlannerServiceConfig::default();
        want.assistance.arrival.gain = 1.5;
        assert_eq!(c, want);
        let c: PlannerServiceConfig =
            toml::from_str("[assistance]\ncondition = \"teleop\"").unwrap();
        assert_eq!(
            c.assistance.condition,
            convey_assist::assistance::Condition::Teleop
        );
        assert_eq!(c.assistance.blend, want.assistance.blend);
        let c: PlannerServiceConfig =
            toml::from_str("[assistance.blend]\nkind = \"arbitrated\"\nlow_certainty = 0.1")
                .unwrap();
        assert_eq!(
            c.assistance.blend,
            convey_math::Blend::Arbitrated {
                low_certainty: 0.1,
                high_certainty: 0.8,
                min_human_share: 0.3
            }
        );
    }
}
