//! `convey-study`: runs the simulated study with a progress bar, writes the
//! outputs and prints the checks of the paper's claims.

use super::report::{Check, DetectionFact, Summary};
use super::{StudyConfig, StudyRequest};
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// The study's command line.
#[derive(Args, Debug)]
pub struct StudyArgs {
    /// Participants per condition, different people in every condition (the paper: 27
    /// in all, 9 per condition).
    #[arg(long, default_value_t = 9)]
    pub participants: usize,
    /// K: interactions of the long run behind REG(k).
    #[arg(long, default_value_t = 100)]
    pub interactions: usize,
    /// Seed of everything random; the same seed gives the same files.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run this many studies, seeds SEED, SEED+1, …, and report per claim of the paper
    /// the fraction of seeds in which it holds, its pooled effect and interval
    /// (claims.json, summary.md); the other files are the first seed's. 30 by default:
    /// a claim's verdict from one seed is a coin toss of its power (`--seeds 1` for a
    /// quick look, about 20 s).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub seeds: u32,
    /// Directory for results.json, details.json, summary.md, claims.json, regret.svg,
    /// success.svg (with --sensitivity: sensitivity.md and .json; with --calibrate:
    /// calibration.md and .json).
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
    /// What decides the result: run the seeds again with each operator parameter the
    /// paper does not fix at ½× and 1.5× (the same people otherwise), then each of the
    /// set-up's own choices (β, ε, the objects' spread, the operator's least share),
    /// and write sensitivity.md and sensitivity.json (25 runs of --seeds each; try
    /// --seeds 5 --interactions 30).
    #[arg(long, conflicts_with = "calibrate")]
    pub sensitivity: bool,
    /// Fit the operator models to what the paper reports of its people (8 of 9 Ours
    /// users adapted within one or two interactions) over λ's scale, on seeds 9001–9005
    /// that the claims never use, and write calibration.md and calibration.json
    /// (35 studies; --seed and --seeds are not used; try --interactions 10).
    #[arg(long)]
    pub calibrate: bool,
}

/// The study set-up from `path` (the default without one), its population replaced
/// by `population` if given, validated; errors name the file.
pub fn load_config(
    path: Option<&std::path::Path>,
    population: Option<&str>,
) -> Result<StudyConfig> {
    let mut config = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<StudyConfig>(&text)
                .with_context(|| format!("invalid study config {}", path.display()))?
        }
        None => StudyConfig::default(),
    };
    if let Some(population) = population {
        config.population = population.to_string();
    }
    config.validate().with_context(|| match path {
        Some(path) => format!("invalid study config {}", path.display()),
        None => "invalid study configuration".to_string(),
    })?;
    Ok(config)
}

/// Runs the study with a progress bar, writes its outputs and prints the checks.
pub fn run(args: StudyArgs) -> Result<()> {
    if args.show_default_config {
        print!("{}", crate::annotated::annotated_default()?);
        return Ok(());
    }
    let out = args.out.clone().context("--out DIR is required")?;
    anyhow::ensure!(
        !out.exists() || out.is_dir(),
        "--out {}: is a file, not a directory",
        out.display()
    );
    let config = load_config(args.config.as_deref(), args.population.as_deref())?;
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    anyhow::ensure!(threads >= 1, "--threads: at least 1");
    let per_study = (args.participants * super::StudyCondition::ALL.len()) as u64;
    if args.sensitivity {
        return sensitivity(&args, &config, threads, per_study, &out);
    }
    if args.calibrate {
        return calibrate(&args, &config, threads, per_study, &out);
    }
    let jobs = per_study * u64::from(args.seeds);
    let bar = progress_bar(jobs);
    let request = |seed| StudyRequest {
        config: config.clone(),
        participants: args.participants,
        interactions: args.interactions,
        seed,
        threads,
    };
    let mut first = None;
    let mut across: Vec<Vec<Check>> = Vec::new();
    let mut detections: Vec<DetectionFact> = Vec::new();
    let (mut ticks, mut seconds) = (0u64, 0.0f64);
    for k in 0..u64::from(args.seeds) {
        let seed = args.seed.wrapping_add(k);
        bar.set_message(format!("seed {seed}"));
        let run = super::run(request(seed), &|| bar.inc(1))?;
        ticks += run.ticks;
        seconds += run.elapsed.as_secs_f64();
        across.push(Summary::of(&run).checks());
        detections.extend(crate::report::detection_facts(&run));
        if first.is_none() {
            first = Some(run);
        }
    }
    bar.finish_and_clear();
    let run = first.context("no seed was run")?;
    let mut table = String::new();
    crate::report::discriminability_markdown(&mut table, &run);
    convey_node::outln!("{}", table.trim_end())?;
    let summary = crate::outputs::write_all(&run, &out, &across, &detections)?;
    let rate = ticks as f64 / seconds.max(1e-9);
    convey_node::outln!(
        "{ticks} planner ticks in {seconds:.1} s on {threads} threads ({rate:.0} ticks/s, {:.0} per thread)",
        rate / threads as f64
    )?;
    if across.len() == 1 {
        convey_node::outln!(
            "the paper's claims (✓ only where the test is significant in the claimed direction after Holm's correction across the claims; exact Mann–Whitney, TOST for a non-difference):"
        )?;
        for check in summary.checks() {
            convey_node::outln!(
                "{} {}: {}",
                if check.holds { "✓" } else { "✗" },
                check.claim,
                check.evidence
            )?;
        }
    } else {
        convey_node::outln!(
            "the paper's claims over {} seeds (holds: significant in the claimed direction after Holm's correction; over seeds, the power of a study this size):",
            across.len()
        )?;
        for (i, check) in across[0].iter().enumerate() {
            let holds = across
                .iter()
                .filter(|s| s.get(i).is_some_and(|c| c.holds))
                .count();
            convey_node::outln!("{holds:>4}/{} {}", across.len(), check.claim)?;
        }
    }
    convey_node::outln!(
        "wrote {}/{{results.json,details.json,summary.md,claims.json,regret.svg,success.svg}}",
        out.display()
    )?;
    Ok(())
}

fn progress_bar(jobs: u64) -> ProgressBar {
    ProgressBar::new(jobs).with_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} participant-conditions, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    )
}

/// `--sensitivity`: every variation over the same seeds; writes sensitivity.md and
/// sensitivity.json and prints the table.
fn sensitivity(
    args: &StudyArgs,
    config: &StudyConfig,
    threads: usize,
    per_study: u64,
    out: &std::path::Path,
) -> Result<()> {
    use crate::sensitivity::{Variation, json, markdown, variations};
    let all = variations(config);
    let bar = progress_bar(per_study * u64::from(args.seeds) * all.len() as u64);
    let mut runs = Vec::with_capacity(all.len());
    for (parameter, factor, varied) in all {
        let label = parameter.map_or("baseline".to_string(), |p| format!("{p} ×{factor}"));
        let mut checks = Vec::with_capacity(args.seeds as usize);
        for k in 0..u64::from(args.seeds) {
            let seed = args.seed.wrapping_add(k);
            bar.set_message(format!("{label}, seed {seed}"));
            let request = StudyRequest {
                config: varied.clone(),
                participants: args.participants,
                interactions: args.interactions,
                seed,
                threads,
            };
            let run = super::run(request, &|| bar.inc(1))?;
            checks.push(Summary::of(&run).checks());
        }
        runs.push(Variation {
            parameter,
            factor,
            checks,
        });
    }
    bar.finish_and_clear();
    let (md, js) = write_table(
        out,
        "sensitivity",
        "What decides the result",
        &markdown(&runs),
        &json(&runs, args.seed),
    )?;
    convey_node::outln!("wrote {} and {}", md.display(), js.display())?;
    Ok(())
}

/// Writes `NAME.md` (the table under a title) and `NAME.json` into `out` and prints the
/// table; returns both paths.
fn write_table(
    out: &std::path::Path,
    name: &str,
    title: &str,
    table: &str,
    value: &serde_json::Value,
) -> Result<(PathBuf, PathBuf)> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let md = out.join(format!("{name}.md"));
    std::fs::write(&md, format!("# {title}\n\n{table}"))
        .with_context(|| format!("writing {}", md.display()))?;
    let js = out.join(format!("{name}.json"));
    std::fs::write(&js, serde_json::to_string_pretty(value)?)
        .with_context(|| format!("writing {}", js.display()))?;
    convey_node::outln!("{}", table.trim_end())?;
    Ok((md, js))
}

/// `--calibrate`: the grid over the calibration seeds; writes calibration.md and
/// calibration.json and prints the table and the choice.
fn calibrate(
    args: &StudyArgs,
    config: &StudyConfig,
    threads: usize,
    per_study: u64,
    out: &std::path::Path,
) -> Result<()> {
    use crate::calibration::{ADOPTION_GRID, SEEDS, calibrate, json, markdown};
    let base_rate = config.operator_scales.adoption_rate;
    let runs = ADOPTION_GRID.len() as u64 * u64::from(SEEDS);
    let bar = progress_bar(per_study * runs);
    let base = StudyRequest {
        config: config.clone(),
        participants: args.participants,
        interactions: args.interactions,
        seed: 0,
        threads,
    };
    let caveat = crate::calibration::caveat(&config.population, args.participants);
    if let Some(caveat) = &caveat {
        convey_node::outln!("note: {caveat}")?;
    }
    let calibration = calibrate(
        &base,
        &ADOPTION_GRID,
        SEEDS,
        &|| bar.inc(1),
        &|scale, seed| {
            bar.set_message(format!("λ ×{scale}, seed {seed}"));
        },
    )?;
    bar.finish_and_clear();
    let (md, js) = write_table(
        out,
        "calibration",
        "Calibration",
        &markdown(&calibration, SEEDS, base_rate, caveat.as_deref()),
        &json(&calibration, SEEDS, base_rate, caveat.as_deref()),
    )?;
    convey_node::outln!("wrote {} and {}", md.display(), js.display())?;
    Ok(())
}
