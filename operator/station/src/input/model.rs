//! The study's model operators as input sources (`--input model:KIND`, and
//! `episodes --model KIND`): [`convey_operator_models::at_station`] drives them, the
//! same code `convey-study session --in-process` runs; here they only turn into
//! [`Reading`]s.

use super::{InputSource, Reading, Request, View};
pub use convey_operator_models::at_station::{ModelOperator, PromptedModel, Stick};
use convey_protocol::prompt::StudyPrompt;
use convey_protocol::status::PlannerStatus;

impl From<Stick> for Reading {
    fn from(stick: Stick) -> Reading {
        match stick {
            Stick::Velocity { velocity, deadman } => Reading::Velocity { velocity, deadman },
            Stick::Done => Reading::Done,
        }
    }
}

/// `--input model:KIND` for one reach in `run`.
pub struct ModelInput {
    pub operator: ModelOperator,
    pub status: Option<PlannerStatus>,
}

impl InputSource for ModelInput {
    fn name(&self) -> &'static str {
        self.operator.kind().name()
    }

    fn observe_planner(&mut self, status: Option<&PlannerStatus>) {
        self.status = status.cloned();
    }

    fn read(&mut self, view: &View) -> Reading {
        self.operator
            .read_with(view.robot_position, self.status.as_ref())
            .into()
    }
}

/// `--input model:KIND` without `--goal`: a study participant driven by the study
/// session's prompts.
pub struct PromptedInput(pub PromptedModel);

impl InputSource for PromptedInput {
    fn name(&self) -> &'static str {
        self.0.kind().name()
    }

    fn observe_planner(&mut self, status: Option<&PlannerStatus>) {
        self.0.observe_planner(status);
    }

    fn observe_prompt(&mut self, prompt: Option<&StudyPrompt>) {
        self.0.observe_prompt(prompt);
    }

    fn read(&mut self, view: &View) -> Reading {
        self.0.read(view.robot_position).into()
    }

    fn take_request(&mut self) -> Option<Request> {
        self.0.take_ready().then_some(Request::Ready)
    }
}
