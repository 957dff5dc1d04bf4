//! `convey-ursim`: a UR controller simulator that speaks the controller's own
//! protocols on its standard ports (30004 RTDE, 29999 dashboard, 30001–30003
//! scripts), driving a kinematic UR10 / UR10e from the programs it recognises.

use clap::Parser;
use convey_node as node;

#[derive(Parser)]
#[command(
    name = "convey-ursim",
    version,
    about = "Simulate a UR controller on its standard ports (RTDE, dashboard, scripts)"
)]
struct Cli {
    #[command(flatten)]
    ursim: convey_ursim::UrSimArgs,
}

fn main() -> std::process::ExitCode {
    node::init_logging();
    let cli = Cli::parse();
    node::exit_with(
        "convey-ursim",
        convey_ursim::run(cli.ursim).map(|()| std::process::ExitCode::SUCCESS),
    )
}
