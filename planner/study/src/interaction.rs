//! One simulated interaction, in lockstep with the service's own tick
//! ([`SharedAutonomy::tick`]): the operator pushes their style ([`HeldStyle`], with
//! motor noise) until
//! the task is done, letting go while the robot carries them toward their goal; the
//! planner infers, reveals and blends; the robot moves by the blended command.

use convey_assist::assistance::SharedAutonomy;
use convey_math::{MathError, Task, Vector};
use convey_operator_models::styles::rotate;
use convey_operator_models::{
    Feedback, HeldStyle, ParticipantDraw, Perception, RobotView, SimRng, StyleSpace,
};
use rand::Rng;
use rand_distr::StandardNormal;

/// Where and how an interaction runs.
pub struct Setup<'a> {
    pub tasks: &'a [Task],
    pub start: Vector,
    pub dt: f64,
    pub v_max: f64,
    pub goal_tolerance: f64,
    pub max_ticks: u32,
    /// The operator's left-right stick axis in the plane.
    pub lateral: Vector,
    pub styles: &'a StyleSpace,
    /// The robot's largest share of the motion ([`convey_math::Blend::max_robot_share`]):
    /// a reward of 1.
    pub max_robot_share: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub completed: bool,
    /// Ticks on which the stick was pushed.
    pub inputs: u32,
    pub ticks: u32,
    /// Mean over the ticks of the belief in the operator's task.
    pub mean_belief: f64,
    pub feedback: Feedback,
    /// (inputs, ticks) of this interaction up to the input on which the planner's
    /// fighting detector fired, if it did.
    pub fighting_detected_at: Option<(u32, u32)>,
}

/// The unit direction that makes progress on `task` from `s` (toward the goal, or
/// along the rail), if any.
pub fn toward(task: &Task, s: &Vector) -> Option<Vector> {
    (task.cost_shape(s).gradient(s) * -1.0).normalized()
}

/// Runs one interaction in which the operator wants `task` and holds `style`.
pub fn run_interaction(
    planner: &mut SharedAutonomy,
    setup: &Setup,
    task: usize,
    style: usize,
    draw: &ParticipantDraw,
    rng: &mut SimRng,
) -> Result<Outcome, MathError> {
    planner.reset();
    let goal = &setup.tasks[task];
    let motor_noise = draw.motor_noise_deg.max(0.0).to_radians();
    let stick = draw.speed * setup.v_max;
    let mut s = setup.start;
    let mut completed = false;
    let mut carried = false;
    let (mut inputs, mut ticks) = (0u32, 0u32);
    let mut belief_sum = 0.0;
    let mut fighting_detected_at = None;
    let mut perception = Perception::new(setup.max_robot_share, draw.release_share);
    let mut held = HeldStyle::new(style);
    while ticks < setup.max_ticks {
        if goal.cost_to_go(&s) <= setup.goal_tolerance {
            completed = true;
            break;
        }
        let Some(direction) = toward(goal, &s) else {
            completed = true;
            break;
        };
        let human = if carried {
            Vector::zeros(2)
        } else {
            let intended = held.next(setup.styles, direction, setup.lateral);
            inputs += 1;
            let z: f64 = rng.sample(StandardNormal);
            rotate(intended, z * motor_noise) * stick
        };
        let out = planner.tick(s, human, setup.dt)?;
        s += out.blended * setup.dt;
        ticks += 1;
        if out.fighting_detected_now {
            fighting_detected_at = Some((inputs, ticks));
        }
        belief_sum += planner.belief().probability(task);
        let robot = RobotView {
            robot_share: 1.0 - out.human_share,
            helping_me: out.theta_star == task,
            robot_action: &out.robot_action,
        };
        // The operator reads the robot's own motion, as fast as they push.
        carried = perception.observe(setup.styles, Some(robot), &direction, &setup.lateral, stick);
    }
    // The reach ends here, at the operator's goal or where the time ran out.
    if planner.end_reach(&s) {
        fighting_detected_at = Some((inputs, ticks));
    }
    let per_tick = |sum: f64| {
        if ticks > 0 {
            sum / f64::from(ticks)
        } else {
            0.0
        }
    };
    Ok(Outcome {
        completed,
        inputs,
        ticks,
        mean_belief: per_tick(belief_sum),
        feedback: perception.feedback(setup.styles),
        fighting_detected_at,
    })
}
