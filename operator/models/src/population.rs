//! A population of simulated participants: a mix of models by weight, with each
//! participant's parameters drawn from documented ranges. Composition is allocated in
//! proportion to the weights (largest remainder), so 9 participants at
//! `adapter=8,canceller=1` give 8 adapters and 1 canceller, not a random number of
//! them; the order is shuffled from the seed.

use super::SimRng;
use rand::Rng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use strum::{IntoStaticStr, VariantArray};

#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    IntoStaticStr,
    VariantArray,
)]
/// The operator models.
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum ModelKind {
    /// Starts direct, explores by decaying ε-greedy on the inputs a reach cost,
    /// follows what the robot demonstrates (the paper's Proposition 1).
    Adapter,
    /// Holds the straight push.
    Direct,
    /// A bandit explorer, ε-greedy.
    ExplorerEpsilonGreedy,
    /// A bandit explorer, UCB1.
    ExplorerUcb,
    /// A bandit explorer, Thompson sampling.
    ExplorerThompson,
    /// Copies what the robot demonstrated.
    Mimic,
    /// Holds what the written hint said.
    Reader,
    /// Pushes the mirror of any guidance it did not expect.
    Canceller,
}

impl ModelKind {
    /// Every model, in declaration order.
    pub const ALL: &'static [ModelKind] = <ModelKind as VariantArray>::VARIANTS;

    /// The name on the command line and in configs (serde's).
    pub fn name(&self) -> &'static str {
        self.into()
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ModelKind {
    type Err = PopulationError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ModelKind::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| PopulationError::UnknownModel {
                name: s.to_string(),
                known: ModelKind::ALL
                    .iter()
                    .map(ModelKind::name)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

/// Why a population text is refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PopulationError {
    #[allow(missing_docs)] // named in the message
    /// A name that is no model.
    #[error("unknown operator model {name:?} (known: {known})")]
    UnknownModel { name: String, known: String },
    /// An entry that is not `MODEL=WEIGHT`.
    #[error("population entry {0:?} is not MODEL=WEIGHT")]
    Malformed(String),
    /// A weight that is negative or not a number.
    #[error("population weight of {0} must be a finite number ≥ 0")]
    BadWeight(String),
    /// A model listed twice.
    #[error("population: {0} is listed twice")]
    Duplicate(String),
    /// Nothing to draw from.
    #[error("population: the weights must not all be zero")]
    Empty,
}

/// Models with weights, e.g. `mimic=0.45,explorer-ucb=0.1,canceller=0.1`.
#[derive(Clone, Debug, PartialEq)]
pub struct Population {
    /// Each model and its (relative) weight.
    pub members: Vec<(ModelKind, f64)>,
}

impl Default for Population {
    /// The paper's own numbers, fixed before any comparison: of the 9 participants
    /// who used Ours, 8 adapted within one or two interactions and 1 never did, pushing
    /// against the guidance instead. So 8 adapters (Proposition 1's operator) to 1
    /// canceller; 9 participants get exactly that. The other models are for
    /// robustness runs (`--population`).
    fn default() -> Self {
        Population {
            members: vec![(ModelKind::Adapter, 8.0), (ModelKind::Canceller, 1.0)],
        }
    }
}

impl fmt::Display for Population {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts: Vec<String> = self
            .members
            .iter()
            .map(|(k, w)| format!("{k}={w}"))
            .collect();
        f.write_str(&parts.join(","))
    }
}

impl FromStr for Population {
    type Err = PopulationError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut members: Vec<(ModelKind, f64)> = Vec::new();
        for entry in s.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let (name, weight) = entry
                .split_once('=')
                .ok_or_else(|| PopulationError::Malformed(entry.to_string()))?;
            let kind: ModelKind = name.trim().parse()?;
            let weight: f64 = weight
                .trim()
                .parse()
                .map_err(|_| PopulationError::BadWeight(kind.to_string()))?;
            if !weight.is_finite() || weight < 0.0 {
                return Err(PopulationError::BadWeight(kind.to_string()));
            }
            if members.iter().any(|(k, _)| *k == kind) {
                return Err(PopulationError::Duplicate(kind.to_string()));
            }
            members.push((kind, weight));
        }
        let population = Population { members };
        population.validate()?;
        Ok(population)
    }
}

/// One participant: their model and parameters. Every parameter is drawn for every
/// participant (models ignore the ones they do not use), so that changing the mix
/// does not shift the other participants' draws.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParticipantDraw {
    /// The participant's model.
    pub kind: ModelKind,
    /// Stick deflection while pushing, as a fraction of full tilt: U(0.7, 1.0).
    pub speed: f64,
    /// Motor noise: the pushed direction wanders by N(0, σ) per input, σ ~ U(3°, 10°).
    pub motor_noise_deg: f64,
    /// Lets go of the stick while the robot's share of the motion toward their goal is
    /// at least this: U(0.5, 0.65).
    pub release_share: f64,
    /// Mimic: learning rate α ~ U(0.3, 0.7).
    pub learning_rate: f64,
    /// Mimic: initial probability mass off the own convention; adapter: the largest
    /// exploration rate, that of the first reaches ~ U(0.05, 0.2).
    pub initial_spread: f64,
    /// Mimic: how far a written hint moves them ~ U(0.4, 0.9).
    pub trust: f64,
    /// Explorer: ε for ε-greedy ~ U(0.05, 0.2); `c` for UCB ~ U(0.2, 0.6).
    pub exploration: f64,
    /// Reading noise: the direction read from a hint is off by N(0, σ), σ ~ U(10°, 25°);
    /// an amplitude by a factor exp(N(0, σ/60°)).
    pub reading_noise_deg: f64,
    /// Adapter: λ, how far one demonstration moves them ~ U(0.5, 0.9) — from the
    /// paper: adapters "only needed one or two interactions" (after one, p ≥ 0.5 on
    /// the demonstrated style; after two, p ≥ 0.75).
    pub adoption_rate: f64,
    /// Adapter: c of the decaying exploration rate `min(spread, c·K/t)` ~ U(0.1, 0.3) —
    /// not from the paper (it reports no trial-and-error rate); fixed before any
    /// comparison.
    pub exploration_scale: f64,
    /// What the words of a written description mean to them
    /// ([`crate::description::WordSense`]).
    pub words: crate::WordSense,
}

/// Factors on the drawn participant parameters that no sentence of the paper fixes,
/// for sensitivity runs (`convey-study --sensitivity`): 1 leaves a parameter as drawn.
/// Each participant keeps their draws; only the scaled value changes, clamped to the
/// parameter's range (a probability at most 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParameterScales {
    /// λ, how far one demonstration moves an adapter (and a mimic's rate).
    pub adoption_rate: f64,
    /// The largest exploration rate (the probability off the own style at first).
    pub spread: f64,
    /// c of the adapter's decaying exploration, and the explorers' ε or UCB weight.
    pub exploration: f64,
    /// How far a description moves them.
    pub trust: f64,
    /// σ of the reading noise.
    pub reading_noise: f64,
    /// Every meaning of a description's words (angles and wiggle sizes).
    pub word_sense: f64,
    /// σ of the motor noise.
    pub motor_noise: f64,
    /// The robot share from which they let go of the stick.
    pub release_share: f64,
}

impl Default for ParameterScales {
    fn default() -> Self {
        ParameterScales {
            adoption_rate: 1.0,
            spread: 1.0,
            exploration: 1.0,
            trust: 1.0,
            reading_noise: 1.0,
            word_sense: 1.0,
            motor_noise: 1.0,
            release_share: 1.0,
        }
    }
}

impl ParameterScales {
    /// The parameters' names, as in the config.
    pub const NAMES: [&'static str; 8] = [
        "adoption_rate",
        "spread",
        "exploration",
        "trust",
        "reading_noise",
        "word_sense",
        "motor_noise",
        "release_share",
    ];

    /// These scales with `name`'s factor multiplied by `factor` (a sensitivity run's
    /// ½× of a calibrated factor is half of it); `None` for an unknown name.
    pub fn with(mut self, name: &str, factor: f64) -> Option<Self> {
        *self.slot(name)? *= factor;
        Some(self)
    }

    /// Every factor finite and in (0, 10].
    pub fn validate(&self) -> Result<(), String> {
        let mut scales = *self;
        for name in Self::NAMES {
            let value = scales.slot(name).map_or(f64::NAN, |v| *v);
            if !(value.is_finite() && value > 0.0 && value <= 10.0) {
                return Err(format!(
                    "operator_scales.{name}: must be in (0, 10], got {value}"
                ));
            }
        }
        Ok(())
    }

    fn slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "adoption_rate" => &mut self.adoption_rate,
            "spread" => &mut self.spread,
            "exploration" => &mut self.exploration,
            "trust" => &mut self.trust,
            "reading_noise" => &mut self.reading_noise,
            "word_sense" => &mut self.word_sense,
            "motor_noise" => &mut self.motor_noise,
            "release_share" => &mut self.release_share,
            _ => return None,
        })
    }
}

impl ParticipantDraw {
    /// This participant with `scales` applied.
    pub fn scaled(&self, scales: &ParameterScales) -> ParticipantDraw {
        let probability = |v: f64, f: f64| (v * f).clamp(0.0, 1.0);
        let w = &self.words;
        let f = scales.word_sense;
        ParticipantDraw {
            adoption_rate: probability(self.adoption_rate, scales.adoption_rate),
            learning_rate: probability(self.learning_rate, scales.adoption_rate),
            initial_spread: probability(self.initial_spread, scales.spread),
            exploration: self.exploration * scales.exploration,
            exploration_scale: self.exploration_scale * scales.exploration,
            trust: probability(self.trust, scales.trust),
            reading_noise_deg: self.reading_noise_deg * scales.reading_noise,
            motor_noise_deg: self.motor_noise_deg * scales.motor_noise,
            release_share: probability(self.release_share, scales.release_share),
            words: crate::WordSense {
                slight_deg: (w.slight_deg * f).min(180.0),
                plain_deg: (w.plain_deg * f).min(180.0),
                far_deg: (w.far_deg * f).min(180.0),
                small_wiggle: probability(w.small_wiggle, f),
                plain_wiggle: probability(w.plain_wiggle, f),
                wide_wiggle: probability(w.wide_wiggle, f),
            },
            ..self.clone()
        }
    }
}

impl Population {
    /// Checks the weights: finite, not negative, not all zero, no model twice.
    pub fn validate(&self) -> Result<(), PopulationError> {
        if self.members.iter().map(|(_, w)| w).sum::<f64>() <= 0.0 {
            return Err(PopulationError::Empty);
        }
        Ok(())
    }

    /// How many of `n` participants each model gets (largest remainder).
    pub fn allocate(&self, n: usize) -> Vec<(ModelKind, usize)> {
        let total: f64 = self.members.iter().map(|(_, w)| w).sum();
        let quotas: Vec<f64> = self
            .members
            .iter()
            .map(|(_, w)| w / total * n as f64)
            .collect();
        let mut counts: Vec<usize> = quotas.iter().map(|q| q.floor() as usize).collect();
        let mut order: Vec<usize> = (0..quotas.len()).collect();
        order.sort_by(|&a, &b| {
            let ra = quotas[a] - quotas[a].floor();
            let rb = quotas[b] - quotas[b].floor();
            rb.total_cmp(&ra).then(a.cmp(&b))
        });
        let mut left = n - counts.iter().sum::<usize>();
        for k in order {
            if left == 0 {
                break;
            }
            counts[k] += 1;
            left -= 1;
        }
        self.members
            .iter()
            .zip(counts)
            .map(|((kind, _), c)| (*kind, c))
            .collect()
    }

    /// `n` participants, deterministically from `rng`.
    pub fn draw(&self, n: usize, rng: &mut SimRng) -> Vec<ParticipantDraw> {
        let mut kinds: Vec<ModelKind> = self
            .allocate(n)
            .into_iter()
            .flat_map(|(kind, count)| std::iter::repeat_n(kind, count))
            .collect();
        kinds.shuffle(rng);
        kinds
            .into_iter()
            .map(|kind| {
                let speed = rng.random_range(0.7..1.0);
                let motor_noise_deg = rng.random_range(3.0..10.0);
                let release_share = rng.random_range(0.5..0.65);
                let learning_rate = rng.random_range(0.3..0.7);
                let initial_spread = rng.random_range(0.05..0.2);
                let trust = rng.random_range(0.4..0.9);
                let epsilon = rng.random_range(0.05..0.2);
                let ucb_c = rng.random_range(0.2..0.6);
                let reading_noise_deg = rng.random_range(10.0..25.0);
                let adoption_rate = rng.random_range(0.5..0.9);
                let exploration_scale = rng.random_range(0.1..0.3);
                let words = crate::WordSense::draw(rng);
                ParticipantDraw {
                    kind,
                    speed,
                    motor_noise_deg,
                    release_share,
                    learning_rate,
                    initial_spread,
                    trust,
                    exploration: if kind == ModelKind::ExplorerUcb {
                        ucb_c
                    } else {
                        epsilon
                    },
                    reading_noise_deg,
                    adoption_rate,
                    exploration_scale,
                    words,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn parses_allocates_and_draws_deterministically() {
        let p: Population = "mimic=0.45, canceller=0.1,explorer-ucb=0.45"
            .parse()
            .unwrap();
        let counts = p.allocate(27);
        assert_eq!(counts.iter().map(|c| c.1).sum::<usize>(), 27);
        assert_eq!(counts[0], (ModelKind::Mimic, 12));
        assert_eq!(counts[1], (ModelKind::Canceller, 3));
        let a = p.draw(27, &mut SimRng::seed_from_u64(3));
        let b = p.draw(27, &mut SimRng::seed_from_u64(3));
        assert_eq!(a, b);
        assert_eq!(a.iter().filter(|d| d.kind == ModelKind::Mimic).count(), 12);
        assert_eq!(
            Population::default()
                .allocate(9)
                .iter()
                .map(|c| c.1)
                .sum::<usize>(),
            9
        );
        assert_eq!(p.to_string().parse::<Population>().unwrap(), p);
    }

    #[test]
    fn scales_change_only_their_parameter_and_keep_probabilities_in_range() {
        let draw = Population::default().draw(1, &mut SimRng::seed_from_u64(5))[0].clone();
        assert_eq!(draw.scaled(&ParameterScales::default()), draw);
        let scales = ParameterScales::default()
            .with("adoption_rate", 5.0)
            .unwrap();
        let scaled = draw.scaled(&scales);
        assert_eq!(scaled.adoption_rate, 1.0);
        assert_eq!(scaled.trust, draw.trust);
        let half = draw.scaled(&ParameterScales::default().with("word_sense", 0.5).unwrap());
        assert!((half.words.plain_deg - draw.words.plain_deg / 2.0).abs() < 1e-12);
        assert!(ParameterScales::default().with("beta", 2.0).is_none());
        // A factor on a factor multiplies (½× of a calibrated ×0.7 is ×0.35).
        let twice = scales.with("adoption_rate", 0.5).unwrap();
        assert_eq!(twice.adoption_rate, 2.5);
        assert!(scales.validate().is_ok());
        assert!(
            ParameterScales::default()
                .with("spread", 0.0)
                .unwrap()
                .validate()
                .is_err()
        );
        for name in ParameterScales::NAMES {
            assert!(
                ParameterScales::default().with(name, 2.0).is_some(),
                "{name}"
            );
        }
    }

    #[test]
    fn bad_populations_are_refused() {
        for (text, error) in [
            (
                "wizard=1",
                PopulationError::UnknownModel {
                    name: "wizard".into(),
                    known: "adapter, direct, explorer-epsilon-greedy, explorer-ucb, explorer-thompson, mimic, reader, canceller".into(),
                },
            ),
            ("mimic", PopulationError::Malformed("mimic".into())),
            ("mimic=-1", PopulationError::BadWeight("mimic".into())),
            ("mimic=NaN", PopulationError::BadWeight("mimic".into())),
            (
                "mimic=1,mimic=2",
                PopulationError::Duplicate("mimic".into()),
            ),
            ("mimic=0", PopulationError::Empty),
            ("", PopulationError::Empty),
        ] {
            assert_eq!(text.parse::<Population>().unwrap_err(), error, "{text}");
        }
    }
}
