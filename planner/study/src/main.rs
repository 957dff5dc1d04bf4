//! `convey-study`: re-runs the paper's user study with simulated operators,
//! in-process and deterministic from a seed; writes results.json, tables and plots.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "convey-study",
    version,
    about = "Re-run the paper's user study with simulated operators (deterministic from a seed)"
)]
struct Cli {
    #[command(flatten)]
    study: convey_study::command::StudyArgs,
}

fn main() -> std::process::ExitCode {
    convey_node::init_logging();
    let cli = Cli::parse();
    convey_node::exit_with(
        "convey-study",
        convey_study::command::run(cli.study).map(|()| std::process::ExitCode::SUCCESS),
    )
}
