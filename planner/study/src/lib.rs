//! The study simulator (`convey-study`): the paper's user study re-run with
//! simulated operators, in-process and in lockstep with the service's tick (no
//! network), deterministically from a seed; and [`session`], the same protocol with a
//! participant on the live stack.
//!
//! Between subjects, as the paper's study: every condition has its own participants
//! (model and parameters drawn from the seed and the condition), each with their own
//! random stream, so results do not depend on how many threads simulate them.

pub mod annotated;
pub mod calibration;
pub mod command;
pub mod config;
pub mod discriminability;
mod interaction;
mod metrics;
mod outputs;
mod plots;
mod protocol;
pub mod report;
pub mod sensitivity;
pub mod session;
mod stats;

pub use config::StudyConfig;
pub use protocol::{ParticipantRecord, StudyCondition};

use anyhow::{Context, Result};
use convey_operator_models::{ParticipantDraw, SimRng};
use rand::SeedableRng;
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// What `study` was asked for.
#[derive(Clone, Debug)]
pub struct StudyRequest {
    /// The set-up.
    pub config: StudyConfig,
    /// Participants per condition (different people in every condition).
    pub participants: usize,
    /// K: interactions of the REG(k) run.
    pub interactions: usize,
    /// The seed of everything random.
    pub seed: u64,
    /// Worker threads (≥ 1).
    pub threads: usize,
}

/// Most participants per condition and interactions of the REG run.
pub const MAX_PARTICIPANTS: usize = 10_000;
/// Most interactions of the REG run.
pub const MAX_INTERACTIONS: usize = 100_000;

/// What a study produced.
pub struct StudyRun {
    /// What was asked for.
    pub request: StudyRequest,
    /// Each participant's model and parameters, per condition (in
    /// [`StudyCondition::ALL`] order).
    pub draws: Vec<Vec<ParticipantDraw>>,
    /// Per layout (part 1's, part 2's, part 3's): inputs to confidence per style.
    pub discriminability: Vec<discriminability::LayoutCosts>,
    /// Per condition (in [`StudyCondition::ALL`] order), per participant.
    pub records: Vec<(StudyCondition, Vec<ParticipantRecord>)>,
    /// Planner ticks simulated in all.
    pub ticks: u64,
    /// Wall time of the simulation.
    pub elapsed: Duration,
}

/// The random stream of participant `participant` of condition `condition`.
fn participant_rng(seed: u64, condition: usize, participant: usize) -> SimRng {
    let mut rng = SimRng::seed_from_u64(seed);
    rng.set_stream(1 + (condition * MAX_PARTICIPANTS + participant) as u64);
    rng
}

/// The participants of condition `condition`: drawn from their own stream, so that the
/// conditions have different people and adding a condition changes no one else.
/// Scaled by `scales` after the draw, so a sensitivity run has the same people.
fn condition_draws(
    population: &convey_operator_models::Population,
    scales: &convey_operator_models::ParameterScales,
    seed: u64,
    condition: usize,
    participants: usize,
) -> Vec<ParticipantDraw> {
    let mut rng = SimRng::seed_from_u64(seed);
    rng.set_stream(u64::MAX - condition as u64);
    population
        .draw(participants, &mut rng)
        .iter()
        .map(|d| d.scaled(scales))
        .collect()
}

/// Runs every condition for every participant. `progress` is called once per
/// finished (condition, participant), from the worker threads.
pub fn run(request: StudyRequest, progress: &(dyn Fn() + Sync)) -> Result<StudyRun> {
    request
        .config
        .validate()
        .context("invalid study configuration")?;
    anyhow::ensure!(
        (1..=MAX_PARTICIPANTS).contains(&request.participants),
        "participants: 1 to {MAX_PARTICIPANTS}"
    );
    anyhow::ensure!(
        (1..=MAX_INTERACTIONS).contains(&request.interactions),
        "interactions: 1 to {MAX_INTERACTIONS}"
    );
    let population = request.config.population()?;
    let stages = protocol::Stages::new(&request.config)?;
    let draws: Vec<Vec<ParticipantDraw>> = (0..StudyCondition::ALL.len())
        .map(|c| {
            condition_draws(
                &population,
                &request.config.operator_scales,
                request.seed,
                c,
                request.participants,
            )
        })
        .collect();
    let jobs: Vec<(usize, usize)> = (0..StudyCondition::ALL.len())
        .flat_map(|c| (0..request.participants).map(move |p| (c, p)))
        .collect();
    let started = Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(request.threads.clamp(1, jobs.len()))
        .build()
        .context("starting the simulation threads")?;
    // An indexed parallel iterator collects in job order, whatever thread ran a job.
    let results: Vec<Result<ParticipantRecord>> = pool.install(|| {
        jobs.par_iter()
            .map(|&(c, participant)| {
                let condition = StudyCondition::ALL[c];
                let mut rng = participant_rng(request.seed, c, participant);
                let record = protocol::run_participant(
                    &request.config,
                    &stages,
                    condition,
                    &draws[c][participant],
                    request.interactions,
                    &mut rng,
                )
                .with_context(|| format!("participant {participant} under {}", condition.label()));
                progress();
                record
            })
            .collect()
    });
    let elapsed = started.elapsed();
    let mut records: Vec<(StudyCondition, Vec<ParticipantRecord>)> = StudyCondition::ALL
        .iter()
        .map(|c| (*c, Vec::with_capacity(request.participants)))
        .collect();
    let mut ticks = 0;
    for (job, record) in jobs.iter().zip(results) {
        let record = record?;
        ticks += record.ticks;
        records[job.0].1.push(record);
    }
    let discriminability = stages.discriminability();
    Ok(StudyRun {
        request,
        draws,
        discriminability,
        records,
        ticks,
        elapsed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(threads: usize) -> StudyRequest {
        StudyRequest {
            config: StudyConfig::default(),
            participants: 4,
            interactions: 6,
            seed: 11,
            threads,
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_study_on_any_number_of_threads() {
        let one = run(small(1), &|| {}).unwrap();
        let two = run(small(2), &|| {}).unwrap();
        assert_eq!(one.records, two.records);
        assert_eq!(one.draws, two.draws);
        let mut other = small(2);
        other.seed = 12;
        assert_ne!(run(other, &|| {}).unwrap().records, one.records);
    }
}
