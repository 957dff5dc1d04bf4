//! `convey-study`: re-runs the paper's user study with simulated operators,
//! in-process and deterministic from a seed; writes results.json, tables and plots.
//! `convey-study session` runs one participant of it on the live stack (or in-process),
//! `analyze` measures a study directory of sessions, `compare` checks two against
//! each other.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "convey-study",
    version,
    about = "Re-run the paper's user study with simulated operators (deterministic from a seed)"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    study: convey_study::command::StudyArgs,
}

#[derive(clap::Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once, at start
enum Command {
    /// Run one participant through the paper's protocol on the live stack (a station,
    /// the planner and the executor already running), recording into a study directory.
    Session(convey_study::session::SessionArgs),
    /// The paper's measures, tables and tests from the sessions of a study directory.
    Analyze(convey_study::session::analyze::AnalyzeArgs),
    /// Whether two studies of the same participants measure the same (a live one and
    /// its in-process reference, `session --in-process`).
    Compare(convey_study::session::compare::CompareArgs),
}

fn main() -> std::process::ExitCode {
    convey_node::init_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Session(args)) => convey_study::session::run(args),
        Some(Command::Analyze(args)) => convey_study::session::analyze::run(args),
        Some(Command::Compare(args)) => convey_study::session::compare::run(args),
        None => convey_study::command::run(cli.study),
    };
    convey_node::exit_with(
        "convey-study",
        result.map(|()| std::process::ExitCode::SUCCESS),
    )
}
