//! `convey-study`: runs the simulated study with a progress bar, writes the
//! outputs and prints the checks of the paper's claims.

use super::{StudyConfig, StudyRequest};
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// The study's command line.
#[derive(Args, Debug)]
pub struct StudyArgs {
    /// Participants per condition (every condition sees the same participants).
    #[arg(long, default_value_t = 27)]
    pub participants: usize,
    /// K: interactions of the long run behind REG(k).
    #[arg(long, default_value_t = 100)]
    pub interactions: usize,
    /// Seed of everything random; the same seed gives the same files.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory for results.json, details.json, summary.md, regret.svg, success.svg.
    #[arg(long, required_unless_present = "show_default_config")]
    pub out: Option<PathBuf>,
    /// Study set-up (TOML); see --show-default-config.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Overrides the config's population, e.g. "mimic=0.6,explorer-ucb=0.3,canceller=0.1".
    #[arg(long)]
    pub population: Option<String>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print the default study set-up as TOML and exit.
    #[arg(long)]
    pub show_default_config: bool,
}

/// Runs the study with a progress bar, writes its outputs and prints the checks.
pub fn run(args: StudyArgs) -> Result<()> {
    if args.show_default_config {
        print!("{}", toml::to_string(&StudyConfig::default())?);
        return Ok(());
    }
    let out = args.out.context("--out DIR is required")?;
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<StudyConfig>(&text)
                .with_context(|| format!("invalid study config {}", path.display()))?
        }
        None => StudyConfig::default(),
    };
    if let Some(population) = args.population {
        config.population = population;
    }
    config.validate().context("invalid study configuration")?;
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    anyhow::ensure!(threads >= 1, "--threads: at least 1");
    let jobs = (args.participants * super::StudyCondition::ALL.len()) as u64;
    let bar = ProgressBar::new(jobs).with_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} participant-conditions, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message("simulating");
    let run = super::run(
        StudyRequest {
            config,
            participants: args.participants,
            interactions: args.interactions,
            seed: args.seed,
            threads,
        },
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    let summary = crate::outputs::write_all(&run, &out)?;
    let rate = run.ticks as f64 / run.elapsed.as_secs_f64().max(1e-9);
    println!(
        "{} planner ticks in {:.1} s on {} threads ({:.0} ticks/s, {:.0} per thread)",
        run.ticks,
        run.elapsed.as_secs_f64(),
        threads,
        rate,
        rate / threads as f64
    );
    for check in summary.checks() {
        println!(
            "{} {}: {}",
            if check.holds { "✓" } else { "✗" },
            check.claim,
            check.evidence
        );
    }
    println!(
        "wrote {}/{{results.json,details.json,summary.md,regret.svg,success.svg}}",
        out.display()
    );
    Ok(())
}
