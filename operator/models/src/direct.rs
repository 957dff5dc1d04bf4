//! The direct operator: always points at their goal (their own convention) and never
//! changes, whatever the robot does or the hint says.

use super::{Feedback, ModelKind, OperatorModel, SimRng};

/// Always holds its own style (the straight push); never learns.
pub struct Direct {
    own: usize,
}

impl Direct {
    /// A direct operator holding style `own`.
    pub fn new(own: usize) -> Self {
        Direct { own }
    }
}

impl OperatorModel for Direct {
    fn kind(&self) -> ModelKind {
        ModelKind::Direct
    }

    fn choose(&mut self, _task: usize, _rng: &mut SimRng) -> usize {
        self.own
    }

    fn learn(&mut self, _task: usize, _style: usize, _feedback: &Feedback) {}

    fn read(&mut self, _understood: &[usize]) {}
}
