//! `convey-probe`: a local monitor for the multi-host tests. Runs on the robot's host
//! next to the executor and prints every robot state it sees as one line of hex (the
//! wire encoding), so a test keeps watching the arm while the host's uplink is cut.

use anyhow::Result;
use clap::Parser;
use convey_node::{self as node, ZenohArgs};
use convey_protocol::keys::{Keys, RobotId};
use std::io::Write;
use zenoh::Wait;

#[derive(Parser)]
#[command(name = "convey-probe", about = "Print a robot's states as hex lines")]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[arg(long, value_parser = clap::value_parser!(RobotId))]
    robot_id: RobotId,
}

fn main() -> std::process::ExitCode {
    node::init_logging();
    let args = Args::parse();
    node::exit_with(
        "convey-probe",
        run(args).map(|()| std::process::ExitCode::SUCCESS),
    )
}

fn run(args: Args) -> Result<()> {
    let keys = Keys::new(&args.robot_id);
    let session = zenoh::open(args.zenoh.to_config()?)
        .wait()
        .map_err(convey_node::zenoh_error)?;
    let (tx, rx) = std::sync::mpsc::channel::<Vec<u8>>();
    let _states = session
        .declare_subscriber(keys.robot_state())
        .callback(move |sample| {
            let _ = tx.send(sample.payload().to_bytes().into_owned());
        })
        .wait()
        .map_err(convey_node::zenoh_error)?;
    println!("ready");
    let mut out = std::io::stdout().lock();
    for payload in rx {
        let mut line = String::with_capacity(payload.len() * 2 + 1);
        for b in &payload {
            line.push_str(&format!("{b:02x}"));
        }
        if writeln!(out, "{line}").and_then(|()| out.flush()).is_err() {
            break;
        }
    }
    Ok(())
}
