//! Simulated operators: how a person picks joystick inputs for a task and changes them
//! from one interaction to the next. Used by the study simulator (`convey-study`) and
//! as an input source of `convey-operator`.
//!
//! Following the paper's bandit framing, an operator holds one *input style* (the
//! bandit's arm: a way of pushing the stick, [`StyleSpace`]) for a whole interaction
//! and learns between interactions
//! from what they perceived ([`Feedback`]). Each model keeps its state per task, since
//! the operator knows which task they are asking for. The per-input motion (noise,
//! letting go of the stick while the robot carries them) belongs to the caller.

mod adapter;
pub mod at_station;
mod canceller;
pub mod description;
mod direct;
mod explorer;
mod mimic;
mod perception;
mod population;
mod reader;
pub mod styles;

pub use adapter::{Adapter, AdapterParameters};
pub use canceller::Canceller;
pub use description::WordSense;
pub use direct::Direct;
pub use explorer::{Explorer, ExplorerStrategy};
pub use mimic::Mimic;
pub use perception::{Perception, RobotView};
pub use population::{ModelKind, ParameterScales, ParticipantDraw, Population, PopulationError};
pub use reader::{ReadHint, read_hint, understood_style};
pub use styles::{HeldStyle, StyleSpace};

/// The random number generator of every simulated operator: seeded, portable, fast.
pub type SimRng = rand_chacha::ChaCha8Rng;

/// What an operator perceived of one interaction, once it ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedback {
    /// The style nearest to the motion the robot showed while it moved toward the
    /// operator's goal, weighted by how much of the motion was the robot's; `None`
    /// when the robot showed nothing (teleoperation, or it never took part).
    pub demonstrated: Option<usize>,
    /// How much of the way the robot carried the operator toward their goal, in
    /// [0, 1].
    pub reward: f64,
    /// The stick inputs the interaction cost (ticks pushed): what an operator who
    /// learns from outcomes tries to make small.
    pub inputs: u32,
}

/// A simulated operator.
pub trait OperatorModel: Send {
    /// Which model this is.
    fn kind(&self) -> ModelKind;
    /// The style to hold for the next interaction on `task`.
    fn choose(&mut self, task: usize, rng: &mut SimRng) -> usize;
    /// Learns from the interaction on `task` in which `style` was held.
    fn learn(&mut self, task: usize, style: usize, feedback: &Feedback);
    /// Takes in a written hint: the style the operator understood for each task.
    fn read(&mut self, understood: &[usize]);
    /// Told whether the robot takes part in the coming reaches, as a participant is
    /// (the paper's part 2: "participants teleoperated the robot without any
    /// assistance"). Only the canceller acts on it.
    fn assisted(&mut self, _assisted: bool) {}
}

/// Builds the model of one participant draw for `tasks` tasks over `styles`.
pub fn build_model(
    draw: &ParticipantDraw,
    tasks: usize,
    styles: &StyleSpace,
) -> Box<dyn OperatorModel> {
    let own = styles.own_style();
    let n = styles.len();
    match draw.kind {
        ModelKind::Adapter => Box::new(Adapter::new(
            tasks,
            n,
            own,
            AdapterParameters {
                spread: draw.initial_spread,
                exploration_scale: draw.exploration_scale,
                adoption_rate: draw.adoption_rate,
                trust: draw.trust,
            },
        )),
        ModelKind::Direct => Box::new(Direct::new(own)),
        ModelKind::ExplorerEpsilonGreedy => Box::new(Explorer::new(
            ExplorerStrategy::EpsilonGreedy {
                epsilon: draw.exploration,
            },
            tasks,
            n,
            own,
        )),
        ModelKind::ExplorerUcb => Box::new(Explorer::new(
            ExplorerStrategy::Ucb {
                c: draw.exploration,
            },
            tasks,
            n,
            own,
        )),
        ModelKind::ExplorerThompson => {
            Box::new(Explorer::new(ExplorerStrategy::Thompson, tasks, n, own))
        }
        ModelKind::Mimic => Box::new(Mimic::new(
            tasks,
            n,
            own,
            draw.learning_rate,
            draw.initial_spread,
            draw.trust,
        )),
        ModelKind::Reader => Box::new(reader::Reader::new(tasks, own)),
        ModelKind::Canceller => Box::new(Canceller::new(tasks, styles.clone())),
    }
}

/// Moves a probability vector toward one style: `p ← (1 − rate)·p + rate·onehot(style)`.
fn mix_toward(probabilities: &mut [f64], style: usize, rate: f64) {
    for (k, p) in probabilities.iter_mut().enumerate() {
        *p = (1.0 - rate) * *p + if k == style { rate } else { 0.0 };
    }
}

/// Samples an index from unnormalised non-negative weights.
fn sample_index(weights: &[f64], rng: &mut SimRng) -> usize {
    use rand::Rng;
    let total: f64 = weights.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return 0;
    }
    let mut pick = rng.random::<f64>() * total;
    for (k, w) in weights.iter().enumerate() {
        if pick < *w {
            return k;
        }
        pick -= w;
    }
    weights.len() - 1
}
