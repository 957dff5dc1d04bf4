//! The live configuration behind the `planner/config` (read) and
//! `planner/config/change` queryables.
//!
//! A request is a JSON object with any of `convention`, `epsilon` (a number: the start
//! rate in m/s, or a schedule object), `human_share` (a constant human share of the blend), `blend`,
//! `condition`, `weighting`, `tasks`, `arrival` (an object; keys left out take their
//! defaults), `adaptive_epsilon` and `fighting` (each `true` for
//! the defaults, `false` to turn it off, or an object of parameters). It is applied atomically: validated as a
//! whole against the running configuration, and on any error nothing changes.

use crate::adaptation::{AdaptiveEpsilon, FightingDetector};
use crate::assistance::{Arrival, AssistanceConfig, Condition, SharedAutonomy};
use crate::reveal::Weighting;
use convey_math::{Blend, ConventionSpec, EpsilonSchedule, Task};
use serde::{Deserialize, Serialize};

/// A live change request (`planner/config/change`): any subset of the fields.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigRequest {
    /// A new convention (the belief is re-scored under it).
    pub convention: Option<ConventionSpec>,
    /// A new ε: a start rate or a whole schedule.
    pub epsilon: Option<EpsilonRequest>,
    /// A constant human share of the blend.
    pub human_share: Option<f64>,
    /// A new blend.
    pub blend: Option<Blend>,
    /// A new condition.
    pub condition: Option<Condition>,
    /// A new weighting of eq. (opt).
    pub weighting: Option<Weighting>,
    /// A new task set (the belief starts again).
    pub tasks: Option<Vec<Task>>,
    /// How the robot arrives and holds (keys left out take their defaults).
    pub arrival: Option<Arrival>,
    /// Adaptive ε on (`true` or parameters) or off (`false`).
    pub adaptive_epsilon: Option<Toggle<AdaptiveEpsilon>>,
    /// The fighting detector on (`true` or parameters) or off (`false`).
    pub fighting: Option<Toggle<FightingDetector>>,
}

/// An option switched on with its defaults (`true`), on with parameters, or off
/// (`false`).
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Toggle<T> {
    /// `true`: on with the defaults; `false`: off.
    Switch(bool),
    /// On with these parameters.
    With(T),
}

impl<T: Default> Toggle<T> {
    fn into_option(self) -> Option<T> {
        match self {
            Toggle::Switch(true) => Some(T::default()),
            Toggle::Switch(false) => None,
            Toggle::With(t) => Some(t),
        }
    }
}

/// ε as a request gives it.
#[derive(Clone, Debug)]
pub enum EpsilonRequest {
    /// The start rate (m/s); the decay stays.
    Rate(f64),
    /// A whole schedule.
    Schedule(EpsilonSchedule),
}

/// A number or a schedule object; anything else is refused in words (serde's untagged
/// enums only say "did not match any variant").
impl<'de> Deserialize<'de> for EpsilonRequest {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match serde_json::Value::deserialize(deserializer)? {
            serde_json::Value::Number(n) => n
                .as_f64()
                .map(EpsilonRequest::Rate)
                .ok_or_else(|| D::Error::custom("epsilon: not a finite number")),
            object @ serde_json::Value::Object(_) => serde_json::from_value(object)
                .map(EpsilonRequest::Schedule)
                .map_err(|e| D::Error::custom(format!("epsilon schedule: {e}"))),
            other => Err(D::Error::custom(format!(
                "epsilon: expected a number (the start rate, m/s) or a schedule \
                 {{\"start\": m/s, \"decay_distance\": m}}, got {other}"
            ))),
        }
    }
}

/// What a get returns: the full running configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiveConfig {
    /// The tick's configuration.
    #[serde(flatten)]
    pub assistance: AssistanceConfig,
    /// The task set.
    pub tasks: Vec<Task>,
    /// The objects on the table of the layout the planner runs (for dashboards; not
    /// changed live, not taken over by a standby, which reads its own scene).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objects: Vec<convey_arm::collision::Obstacle>,
    /// The stream id (8 hex digits) of the planner whose configuration this is, and how
    /// many live changes it has been through (a standby takes a configuration only if
    /// it comes from another planner, or is a later generation of the same one's).
    #[serde(default)]
    pub stream_id: String,
    /// See `stream_id`.
    #[serde(default)]
    pub generation: u64,
}

impl ConfigRequest {
    /// Whether the request asks for nothing (it then reads the config).
    pub fn is_empty(&self) -> bool {
        self.convention.is_none()
            && self.epsilon.is_none()
            && self.human_share.is_none()
            && self.blend.is_none()
            && self.condition.is_none()
            && self.weighting.is_none()
            && self.tasks.is_none()
            && self.arrival.is_none()
            && self.adaptive_epsilon.is_none()
            && self.fighting.is_none()
    }

    /// Applies the request to the planner, or changes nothing and says why.
    pub fn apply(self, planner: &mut SharedAutonomy) -> Result<(), String> {
        if self.human_share.is_some() && self.blend.is_some() {
            return Err("give either `human_share` or `blend`, not both".into());
        }
        let mut config = planner.config().clone();
        if let Some(convention) = self.convention {
            config.convention = convention;
        }
        match self.epsilon {
            Some(EpsilonRequest::Rate(rate)) => config.epsilon.start = rate,
            Some(EpsilonRequest::Schedule(schedule)) => config.epsilon = schedule,
            None => {}
        }
        if let Some(human_share) = self.human_share {
            config.blend = Blend::constant(human_share);
        }
        if let Some(blend) = self.blend {
            config.blend = blend;
        }
        if let Some(condition) = self.condition {
            config.condition = condition;
        }
        if let Some(weighting) = self.weighting {
            config.weighting = weighting;
        }
        if let Some(arrival) = self.arrival {
            config.arrival = arrival;
        }
        if let Some(adaptive) = self.adaptive_epsilon {
            config.adaptive_epsilon = adaptive.into_option();
        }
        if let Some(fighting) = self.fighting {
            config.fighting = fighting.into_option();
        }
        let result = match self.tasks {
            Some(tasks) => planner.set_tasks(tasks, config),
            None => planner.set_config(config),
        };
        result.map_err(|e| e.to_string())
    }
}

impl LiveConfig {
    /// Reads a configuration as `planner/config` replies it.
    pub fn parse(text: &str) -> Result<LiveConfig, String> {
        serde_json::from_str(text).map_err(|e| e.to_string())
    }

    /// Makes this the planner's whole configuration (a standby taking the
    /// commanding planner's), or changes nothing and says why.
    pub fn adopt(self, planner: &mut SharedAutonomy) -> Result<(), String> {
        planner
            .set_tasks(self.tasks, self.assistance)
            .map_err(|e| e.to_string())
    }
}

/// The running configuration of `planner`.
pub fn live_config(planner: &SharedAutonomy) -> LiveConfig {
    LiveConfig {
        assistance: planner.config().clone(),
        tasks: planner.tasks().to_vec(),
        objects: Vec::new(),
        stream_id: String::new(),
        generation: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reveal::OptimizerSettings;
    use convey_math::Vector;

    fn planner() -> SharedAutonomy {
        let tasks = vec![
            Task::reach("soup_can", Vector::new3(0.75, 0.2, 0.1)),
            Task::reach("notepad", Vector::new3(0.75, -0.2, 0.1)),
        ];
        SharedAutonomy::new(
            tasks,
            AssistanceConfig::paper_defaults(),
            OptimizerSettings::REAL_TIME,
        )
        .unwrap()
    }

    fn request(json: &str) -> Result<ConfigRequest, crate::json_input::InputError> {
        crate::json_input::parse(json)
    }

    #[test]
    fn the_remedies_switch_on_and_off_live_and_bad_parameters_change_nothing() {
        let mut p = planner();
        request(r#"{"adaptive_epsilon": true, "fighting": {"threshold": 0.3}}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap();
        assert_eq!(
            p.config().adaptive_epsilon,
            Some(AdaptiveEpsilon::default())
        );
        assert_eq!(p.config().fighting.map(|f| f.threshold), Some(0.3));
        assert_eq!(p.config().fighting.map(|f| f.min_inputs), Some(5));
        let err = request(r#"{"adaptive_epsilon": {"least": 5, "most": 2}, "fighting": false}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap_err();
        assert!(err.contains("adaptive"), "{err}");
        assert!(
            p.config().fighting.is_some(),
            "a refused request changes nothing"
        );
        request(r#"{"adaptive_epsilon": false, "fighting": false}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap();
        assert!(p.config().adaptive_epsilon.is_none() && p.config().fighting.is_none());
        assert!(request(r#"{"fighting": {"treshold": 0.3}}"#).is_err());
    }

    #[test]
    fn applies_valid_requests_and_refuses_invalid_ones_whole() {
        let mut p = planner();
        request(r#"{"convention": {"kind": "cosine", "beta": 8}, "epsilon": 0.02}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap();
        assert_eq!(p.config().convention, ConventionSpec::Cosine { beta: 8.0 });
        assert_eq!(p.config().epsilon.start, 0.02);
        let before = live_config(&p);
        // One bad field spoils the whole request.
        let err = request(r#"{"convention": {"kind": "boltzmann", "beta": 5}, "epsilon": -1}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap_err();
        assert!(err.contains("epsilon"), "{err}");
        let err = request(
            r#"{"convention": {"kind": "directional", "beta": 1, "directions": [[0,0,1]]}}"#,
        )
        .unwrap()
        .apply(&mut p)
        .unwrap_err();
        assert!(err.contains("directions"), "{err}");
        assert_eq!(live_config(&p), before);
        assert!(request(r#"{"colour": 1}"#).is_err());
        let err = request(r#"{"epsilon": "fast"}"#).unwrap_err().to_string();
        assert!(
            err.contains("expected a number (the start rate, m/s) or a schedule"),
            "{err}"
        );
        assert!(!err.contains("untagged"), "{err}");
        let err = request(r#"{"epsilon": {"start": 0.02, "decay": 1}}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("unknown field `decay`"), "{err}");
        request(r#"{"epsilon": {"start": 0.03, "decay_distance": 0.1}}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap();
        assert_eq!(p.config().epsilon.decay_distance, 0.1);
        request(r#"{"arrival": {"hold": false}}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap();
        assert!(!p.config().arrival.hold);
        assert_eq!(p.config().arrival.gain, Arrival::default().gain);
        let err = request(r#"{"arrival": {"gain": -1}}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap_err();
        assert!(err.contains("arrival.gain"), "{err}");
        assert!(
            !p.config().arrival.hold,
            "a refused change changed something"
        );
        assert!(request(r#"{"human_share": NaN}"#).is_err());
        // The key before 0.2 is refused, naming the one to use.
        let err = request(r#"{"beta": 0.5}"#).unwrap_err().to_string();
        assert!(err.contains("human_share"), "{err}");
        request(r#"{"human_share": 0.5}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap();
        assert_eq!(p.config().blend, Blend::constant(0.5));
        request(r#"{"tasks": [{"name": "a", "goal": [0.5, 0, 0.1]}, {"name": "b", "goal": [0.5, 0.3, 0.1]}, {"name": "c", "goal": [0.6, 0.3, 0.1]}]}"#)
            .unwrap()
            .apply(&mut p)
            .unwrap();
        assert_eq!(p.tasks().len(), 3);
        assert!(
            request(r#"{"tasks": [{"name": "a", "goal": [0.5, 0]}]}"#)
                .unwrap()
                .apply(&mut p)
                .is_err()
        );
    }

    #[test]
    fn a_planner_adopts_another_ones_live_config() {
        let mut first = planner();
        ConfigRequest {
            epsilon: Some(EpsilonRequest::Rate(0.031)),
            condition: Some(Condition::Written),
            ..ConfigRequest::default()
        }
        .apply(&mut first)
        .unwrap();
        let text = serde_json::to_string(&live_config(&first)).unwrap();
        let mut second = planner();
        assert_ne!(live_config(&second), live_config(&first));
        LiveConfig::parse(&text)
            .unwrap()
            .adopt(&mut second)
            .unwrap();
        assert_eq!(live_config(&second), live_config(&first));
        assert!(LiveConfig::parse("{\"condition\": \"ours\"}").is_err());
    }
}
