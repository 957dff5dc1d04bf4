//! `convey-ursim`: a UR controller simulator that speaks the controller's own
//! protocols on its standard ports (30004 RTDE, 29999 dashboard, 30001–30003
//! scripts), driving a kinematic UR10 / UR10e from the programs it recognises.

mod controller;
mod dashboard;
mod rtde_server;
mod script_port;

use anyhow::{Context, Result};
use controller::Controller;
use convey_arm::{ArmModel, Joints};
use convey_node::Pacer;
use std::net::{IpAddr, SocketAddr, TcpListener};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The simulator's command line.
#[derive(Clone, Debug, clap::Args)]
pub struct UrSimArgs {
    /// Which controller to simulate: ur10 (CB3, 125 Hz) or ur10e (e-Series, 500 Hz).
    #[arg(long, value_enum, default_value = "ur10")]
    pub arm: ArmModel,
    /// Address to listen on (any loopback address works for parallel simulators).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Initial joint positions (rad), six values separated by commas (e.g.
    /// `--joints=-2.5,-1.2,1.6,1.4,1.3,0.8`); default: the executor's default home pose.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub joints: Option<Vec<f64>>,
    /// RTDE port.
    #[arg(long, default_value_t = 30004)]
    pub rtde_port: u16,
    /// Dashboard server port.
    #[arg(long, default_value_t = 29999)]
    pub dashboard_port: u16,
    /// Primary, secondary and realtime script ports.
    #[arg(long, value_delimiter = ',', num_args = 3, default_values_t = [30001, 30002, 30003])]
    pub script_ports: Vec<u16>,
}

/// Serves until SIGINT or SIGTERM.
pub fn run(args: UrSimArgs) -> Result<()> {
    let chain = args.arm.chain()?;
    let joints: Joints = match &args.joints {
        Some(v) => {
            let q: Joints = v.as_slice().try_into().map_err(|_| {
                anyhow::anyhow!(
                    "--joints needs 6 values separated by commas, got {}",
                    v.len()
                )
            })?;
            if !q.iter().all(|x| x.is_finite()) {
                anyhow::bail!("--joints must be finite");
            }
            q
        }
        None => convey_arm::home_joints(
            &chain,
            &convey_arm::DEFAULT_HOME_SEED,
            convey_arm::DEFAULT_HOME_POSITION,
        )
        .context("the default home pose")?,
    };
    let controller = Arc::new(Mutex::new(Controller::new(args.arm, chain, joints)));
    let bind = |port: u16| -> Result<TcpListener> {
        let addr = SocketAddr::new(args.host, port);
        TcpListener::bind(addr).with_context(|| format!("listening on {addr}"))
    };
    let rtde = bind(args.rtde_port)?;
    let dashboard = bind(args.dashboard_port)?;
    let scripts: Vec<TcpListener> = args
        .script_ports
        .iter()
        .map(|p| bind(*p))
        .collect::<Result<_>>()?;
    let owners = Arc::new(Mutex::new(Default::default()));
    let c = controller.clone();
    std::thread::Builder::new()
        .name("rtde-server".into())
        .spawn(move || rtde_server::serve(rtde, c, owners))?;
    let c = controller.clone();
    std::thread::Builder::new()
        .name("dashboard-server".into())
        .spawn(move || dashboard::serve(dashboard, c))?;
    for listener in scripts {
        let c = controller.clone();
        std::thread::Builder::new()
            .name("script-server".into())
            .spawn(move || script_port::serve(listener, c))?;
    }
    let step_time = controller.lock().map(|c| c.step_time).unwrap_or(0.008);
    let c = controller.clone();
    std::thread::Builder::new()
        .name("controller".into())
        .spawn(move || {
            let mut pacer = Pacer::new(Duration::from_secs_f64(step_time));
            loop {
                let event = match c.lock() {
                    Ok(mut c) => c.step(),
                    Err(_) => return,
                };
                if let Some(event) = event {
                    tracing::info!("{event}");
                }
                pacer.wait();
            }
        })?;
    tracing::info!(
        "ursim {:?} on {}: RTDE {}, dashboard {}, scripts {:?}; controller step {} ms; joints {:?}",
        args.arm,
        args.host,
        args.rtde_port,
        args.dashboard_port,
        args.script_ports,
        step_time * 1e3,
        joints
    );
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(convey_node::shutdown_signal());
    tracing::info!("ursim stopping");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        ursim: UrSimArgs,
    }

    /// `--joints` takes six comma-separated values, negative ones first included,
    /// with or without `=`.
    #[test]
    fn joints_are_six_values_separated_by_commas() {
        let q = [2.55, -1.25, 1.65, 1.45, 1.35, 0.85];
        for args in [
            vec!["ursim", "--joints", "2.55,-1.25,1.65,1.45,1.35,0.85"],
            vec!["ursim", "--joints=2.55,-1.25,1.65,1.45,1.35,0.85"],
        ] {
            let cli = Cli::try_parse_from(args).unwrap();
            assert_eq!(cli.ursim.joints.as_deref(), Some(&q[..]));
        }
        let cli = Cli::try_parse_from(["ursim", "--joints", "-2.5,-1.2,1.6,1.4,1.3,0.8"]).unwrap();
        assert_eq!(cli.ursim.joints.map(|v| v[0]), Some(-2.5));
        assert!(Cli::try_parse_from(["ursim", "--joints", "1,x,3,4,5,6"]).is_err());
    }
}
