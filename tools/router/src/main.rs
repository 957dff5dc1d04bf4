//! `convey-router`: a zenoh router built from the same zenoh crate and the same
//! command-line options as the three nodes. The multi-host tests and the scale
//! benchmark route through it; on real sites `zenohd` (same version) does the same job
//! with the same config files (`deploy/zenoh/router.json5`, `deploy/zenoh/tls/`).

use anyhow::{Context, Result};
use clap::Parser;
use convey_node::{self as node, ZenohArgs};

#[derive(Parser)]
#[command(
    name = "convey-router",
    version,
    about = "A zenoh router for convey nodes on several hosts"
)]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn main() -> std::process::ExitCode {
    // A router forwards every cell's traffic: two workers, one per core here.
    if let Err(e) = node::prefer_lean_runtime(2) {
        return node::exit_with("convey-router", Err(e.into()));
    }
    node::init_logging();
    let args = Args::parse();
    node::exit_with(
        "convey-router",
        run(args).map(|()| std::process::ExitCode::SUCCESS),
    )
}

fn run(mut args: Args) -> Result<()> {
    if args.zenoh.mode.is_none() && args.zenoh.zenoh_config.is_none() {
        args.zenoh.mode = Some(node::Mode::Router);
    }
    let runtime = convey_node::async_runtime(1).context("starting the async runtime")?;
    runtime.block_on(async {
        let session = args.zenoh.open().await?;
        tracing::info!("router {} up", session.zid());
        node::shutdown_signal().await;
        session
            .close()
            .await
            .map_err(convey_node::zenoh_error)
            .context("closing the router session")
    })
}
