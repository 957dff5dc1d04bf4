//! `convey-planner`: the planner service and its tools.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use convey_planner::json_input;
use convey_planner::scenario::Scenario;
use std::io::Read;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "convey-planner",
    version,
    about = "convey planner: infers the operator's task and reveals the robot's convention"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve one scenario of eq. (opt) and print the result as one JSON object
    /// (the audit contract; see planner/examples/).
    Solve {
        /// Scenario JSON file, or `-` for standard input.
        scenario: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Solve { scenario } => solve(&scenario),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("convey-planner: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn solve(path: &PathBuf) -> Result<()> {
    let text = if path.as_os_str() == "-" {
        let mut text = String::new();
        std::io::stdin()
            .read_to_string(&mut text)
            .context("reading the scenario from stdin")?;
        text
    } else {
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?
    };
    let scenario: Scenario = json_input::parse(&text).context("invalid scenario")?;
    let solution = scenario.solve().context("invalid scenario")?;
    println!("{}", serde_json::to_string(&solution)?);
    Ok(())
}
