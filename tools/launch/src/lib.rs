//! Start convey's programs as child processes — for the demo, the benchmarks and the
//! cross-process tests: find the binaries, start nodes on loopback with explicit
//! endpoints (multicast scouting off), and stop them — SIGTERM for a clean shutdown,
//! SIGKILL for a crash — always reaping them.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Directory holding the workspace binaries (next to the running executable, or its
/// parent for test executables under `deps/`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.parent().map(Path::to_path_buf).unwrap_or(dir)
    } else {
        dir
    }
}

/// The path of the workspace program `name`, or an error saying how to build it.
pub fn binary(name: &str) -> Result<PathBuf> {
    let path = bin_dir().join(name);
    if path.exists() {
        Ok(path)
    } else {
        anyhow::bail!(
            "{} not found: build the binaries first (`cargo build --workspace --bins`)",
            path.display()
        )
    }
}

/// The workspace root (for `deploy/`), from the current directory or the binaries'.
pub fn workspace_root() -> PathBuf {
    let candidates = [
        std::env::current_dir().unwrap_or_default(),
        bin_dir().join("../.."),
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."),
    ];
    candidates
        .into_iter()
        .find(|p| p.join("deploy/scenes/paper.toml").exists())
        .unwrap_or_else(|| PathBuf::from("."))
}

/// A port on 127.0.0.1 that no one listens on now, for a node to listen on: below the
/// kernel's ephemeral range (Linux's 32768–60999, where outgoing connections take
/// their local ports — one could take a port handed out from there before its node
/// binds it), and never the same twice in one process (tests start stacks at once).
pub fn free_port() -> Result<u16> {
    use std::collections::BTreeSet;
    use std::sync::Mutex;
    const FIRST: u32 = 20_000;
    const SPAN: u32 = 12_000;
    static GIVEN: Mutex<BTreeSet<u16>> = Mutex::new(BTreeSet::new());
    let mut given = GIVEN
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    // Where to start looking: apart for each process, so that test binaries run one
    // after another do not walk the same ports.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let start = (std::process::id() ^ nanos) % SPAN;
    for step in 0..SPAN {
        let port = (FIRST + (start + step * 7_919) % SPAN) as u16;
        if given.contains(&port) {
            continue;
        }
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
            given.insert(port);
            return Ok(port);
        }
    }
    let listener = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free port")?;
    Ok(listener.local_addr()?.port())
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port` (a node that
/// has started listening), for at most `limit`.
pub fn wait_for_listener(port: u16, limit: Duration) -> bool {
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Polls `f` every 5 ms until it gives a value, for at most `limit` (`None` then).
pub fn poll_until<T>(limit: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Waits until something accepts TCP connections on `addr`, for at most `limit`.
pub fn wait_for_address(addr: std::net::SocketAddr, limit: Duration) -> bool {
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// A loopback address of its own (127.x.y.z, never 127.0.0.1) whose UR controller
/// ports are free, so simulators in parallel tests and demos do not collide.
pub fn private_loopback() -> Result<std::net::IpAddr> {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let pid = std::process::id();
    for _ in 0..64 {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let ip = std::net::Ipv4Addr::new(
            127,
            1 + (pid % 200) as u8,
            ((pid / 200) % 250) as u8,
            2 + (n % 250) as u8,
        );
        let free = [30001, 30002, 30003, 30004, 29999]
            .iter()
            .all(|p| std::net::TcpListener::bind((ip, *p)).is_ok());
        if free {
            return Ok(ip.into());
        }
    }
    anyhow::bail!("no free loopback address for a UR controller simulator")
}

/// `convey-ursim` on a private loopback address, once it accepts RTDE clients.
pub fn spawn_ursim(arm: &str) -> Result<(NodeProcess, std::net::IpAddr)> {
    spawn_ursim_at(arm, None)
}

/// [`spawn_ursim`] with the simulated arm starting at `joints` (rad) instead of home.
pub fn spawn_ursim_at(
    arm: &str,
    joints: Option<[f64; 6]>,
) -> Result<(NodeProcess, std::net::IpAddr)> {
    let host = private_loopback()?;
    let mut args = vec![
        "--arm".to_string(),
        arm.into(),
        "--host".into(),
        host.to_string(),
    ];
    if let Some(q) = joints {
        let list: Vec<String> = q.iter().map(|v| format!("{v}")).collect();
        args.push(format!("--joints={}", list.join(",")));
    }
    let process = NodeProcess::spawn("ursim", "convey-ursim", &args, false)?;
    let rtde = std::net::SocketAddr::new(host, 30004);
    if !wait_for_address(rtde, Duration::from_secs(20)) {
        anyhow::bail!("ursim did not start listening on {rtde} within 20 s");
    }
    Ok((process, host))
}

/// A TCP endpoint on 127.0.0.1.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A zenoh client of the router at `endpoint`, no scouting, built by the nodes' own
/// options.
pub fn client_config_for(endpoint: &str) -> Result<zenoh::Config> {
    convey_node::ZenohArgs {
        mode: Some(convey_node::Mode::Client),
        connect: vec![endpoint.to_string()],
        no_multicast: true,
        ..Default::default()
    }
    .to_config()
}

/// A child process that is killed and reaped when dropped.
pub struct NodeProcess {
    /// What the process is called in messages.
    pub name: String,
    child: Option<Child>,
}

impl NodeProcess {
    /// Starts the program `binary_name` with `args` (`quiet`: its output discarded).
    pub fn spawn(
        name: &str,
        binary_name: &str,
        args: &[String],
        quiet: bool,
    ) -> Result<NodeProcess> {
        let mut command = Command::new(binary(binary_name)?);
        command.args(args);
        Self::start(name, binary_name, command, quiet)
    }

    /// Like [`NodeProcess::spawn`], inside the network namespace `netns` (`ip netns
    /// exec` replaces itself with the binary, so signals reach the node).
    pub fn spawn_in(
        netns: &str,
        name: &str,
        binary_name: &str,
        args: &[String],
        quiet: bool,
    ) -> Result<NodeProcess> {
        let mut command = Command::new("ip");
        command
            .args(["netns", "exec", netns])
            .arg(binary(binary_name)?)
            .args(args);
        Self::start(name, binary_name, command, quiet)
    }

    /// Like [`NodeProcess::spawn`], with its log (stderr, what a node logs by default)
    /// and stdout written to `log`, so a test can read what the node said last.
    pub fn spawn_logged(
        name: &str,
        binary_name: &str,
        args: &[String],
        log: &Path,
    ) -> Result<NodeProcess> {
        let file = std::fs::File::create(log)
            .with_context(|| format!("creating the log {}", log.display()))?;
        let mut command = Command::new(binary(binary_name)?);
        command
            .args(args)
            .env("RUST_LOG", convey_node::DEFAULT_LOG_FILTER)
            .stdout(file.try_clone()?)
            .stderr(file);
        Self::start(name, binary_name, command, false)
    }

    /// Starts `command` with its stdout piped; returns the process and its stdout.
    pub fn spawn_piped(
        name: &str,
        mut command: Command,
    ) -> Result<(NodeProcess, std::process::ChildStdout)> {
        command.stdout(Stdio::piped()).stdin(Stdio::null());
        let mut child = command
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        let stdout = child.stdout.take().context("no stdout")?;
        Ok((
            NodeProcess {
                name: name.into(),
                child: Some(child),
            },
            stdout,
        ))
    }

    fn start(name: &str, binary_name: &str, mut command: Command, quiet: bool) -> Result<Self> {
        command.stdin(Stdio::null());
        if quiet {
            command.stdout(Stdio::null()).stderr(Stdio::null());
        }
        let log_level_set = command.get_envs().any(|(k, _)| k == "RUST_LOG");
        if std::env::var_os("RUST_LOG").is_none() && !log_level_set {
            command.env("RUST_LOG", "warn");
        }
        let child = command
            .spawn()
            .with_context(|| format!("starting {binary_name}"))?;
        Ok(NodeProcess {
            name: name.into(),
            child: Some(child),
        })
    }

    /// The process id, while it runs.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Sends `signal` to the process.
    pub fn signal(&self, signal: i32) {
        if let Some(child) = &self.child {
            Self::signal_pid(child.id(), signal);
        }
    }

    /// Sends `signal` to the process `pid` (one this program started).
    #[allow(unsafe_code)] // kill(2): see the SAFETY note
    pub fn signal_pid(pid: u32, signal: i32) {
        // SAFETY: kill(2) takes two integers; no memory is involved.
        unsafe {
            libc::kill(pid as i32, signal);
        }
    }

    /// SIGTERM, then wait up to `grace` for a clean exit (SIGKILL after that).
    pub fn terminate(&mut self, grace: Duration) -> Option<std::process::ExitStatus> {
        self.signal(libc::SIGTERM);
        let status = self.wait(grace);
        if status.is_none() {
            self.kill();
        }
        status
    }

    /// SIGKILL: the node dies without any chance to clean up.
    pub fn kill(&mut self) {
        self.signal(libc::SIGKILL);
        if let Some(mut child) = self.child.take() {
            let _ = child.wait();
        }
    }

    /// The exit status if the process has exited (never waits).
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        let status = self.child.as_mut()?.try_wait().ok()??;
        self.child = None;
        Some(status)
    }

    /// Waits until the node listens on `port` (within `limit`), reporting at once a
    /// node that exits first (with its exit status; its own error is in its output),
    /// and giving up when `stop` is set.
    pub fn wait_listening(
        &mut self,
        port: u16,
        limit: Duration,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<()> {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(status) = self.exited() {
                anyhow::bail!(
                    "the {} exited at start ({status}); its error is above",
                    self.name
                );
            }
            if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
                // Another's listener on the port, and this node exiting on it, look
                // alike for a moment: only one still running counts.
                std::thread::sleep(Duration::from_millis(100));
                if let Some(status) = self.exited() {
                    anyhow::bail!(
                        "the {} exited at start ({status}): is port {port} another's? Its error is above",
                        self.name
                    );
                }
                return Ok(());
            }
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                anyhow::bail!("stopped by a signal");
            }
            if Instant::now() >= deadline {
                anyhow::bail!(
                    "the {} did not start listening within {} s",
                    self.name,
                    limit.as_secs()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Waits up to `limit` for the process to exit.
    pub fn wait(&mut self, limit: Duration) -> Option<std::process::ExitStatus> {
        let deadline = Instant::now() + limit;
        while Instant::now() < deadline {
            if let Some(child) = self.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                self.child = None;
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for NodeProcess {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Starts `convey-<node>` with `args` and waits (20 s at most) until it listens on `port`.
fn start_listening(node: &str, args: &[String], port: u16) -> Result<NodeProcess> {
    let mut process = NodeProcess::spawn(node, &format!("convey-{node}"), args, false)?;
    let never = std::sync::atomic::AtomicBool::new(false);
    process.wait_listening(port, Duration::from_secs(20), &never)?;
    Ok(process)
}

/// Endpoints and robot id of a stack on this machine: the planner and the robot
/// listen on their own ports, everyone connects to everyone explicitly.
#[derive(Clone, Debug)]
pub struct Topology {
    /// The robot id the nodes serve.
    pub robot_id: String,
    /// The planner's listening port.
    pub planner_port: u16,
    /// The executor's listening port.
    pub robot_port: u16,
}

impl Topology {
    /// Free ports for the nodes of `robot_id`.
    pub fn new(robot_id: &str) -> Result<Self> {
        Ok(Topology {
            robot_id: robot_id.into(),
            planner_port: free_port()?,
            robot_port: free_port()?,
        })
    }

    /// The options every node of this topology takes; `--robot-id` unless `extra`
    /// names the robots itself (`--robots`, `--all-robots`), which refuse it.
    fn common(&self, extra: &[&str]) -> Vec<String> {
        let mut a = Vec::new();
        if !extra
            .iter()
            .any(|x| *x == "--robots" || *x == "--all-robots")
        {
            a.extend(["--robot-id".into(), self.robot_id.clone()]);
        }
        a.extend([
            "--no-multicast".into(),
            "--cfg".into(),
            "transport/link/tx/lease:1000".into(),
        ]);
        a
    }

    /// `convey-planner run` arguments for this topology, then `extra`.
    pub fn planner_args(&self, extra: &[&str]) -> Vec<String> {
        let mut a = vec!["run".to_string()];
        a.extend(self.common(extra));
        a.extend(["--listen".into(), endpoint(self.planner_port)]);
        // The repository's paper scene, wherever the test runs, unless `extra` names one.
        if !extra.contains(&"--scene") {
            a.extend([
                "--scene".into(),
                workspace_root()
                    .join("deploy/scenes/paper.toml")
                    .display()
                    .to_string(),
            ]);
        }
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    }

    /// Starts `convey-planner` for this topology (with `extra`) and waits until it
    /// listens.
    pub fn start_planner(&self, extra: &[&str]) -> Result<NodeProcess> {
        start_listening("planner", &self.planner_args(extra), self.planner_port)
    }

    /// Starts `convey-robot` for this topology (with `extra`) and waits until it listens.
    pub fn start_robot(&self, extra: &[&str]) -> Result<NodeProcess> {
        start_listening("robot", &self.robot_args(extra), self.robot_port)
    }

    /// `convey-robot run` arguments for this topology, then `extra`.
    pub fn robot_args(&self, extra: &[&str]) -> Vec<String> {
        let mut a = vec!["run".to_string()];
        a.extend(self.common(extra));
        a.extend([
            "--listen".into(),
            endpoint(self.robot_port),
            "--connect".into(),
            endpoint(self.planner_port),
        ]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    }

    /// Arguments for an operator subcommand (`run`, `episodes`).
    pub fn operator_args(&self, subcommand: &str, extra: &[&str]) -> Vec<String> {
        self.client_args(subcommand, extra)
    }

    /// Arguments for a subcommand that joins this stack without listening (the
    /// station, `convey-planner status`, `convey-robot home`, …), then `extra`.
    pub fn client_args(&self, subcommand: &str, extra: &[&str]) -> Vec<String> {
        let mut a = vec![subcommand.to_string()];
        a.extend(self.common(extra));
        a.extend([
            "--connect".into(),
            endpoint(self.planner_port),
            "--connect".into(),
            endpoint(self.robot_port),
        ]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    }

    /// A zenoh config for an in-process client of this stack (tests, benchmarks).
    pub fn client_config(&self) -> Result<zenoh::Config> {
        let mut c = zenoh::Config::default();
        let set = |c: &mut zenoh::Config, k: &str, v: &str| {
            c.insert_json5(k, v)
                .map_err(|e| anyhow::anyhow!("{k}: {e}"))
        };
        set(&mut c, "mode", r#""peer""#)?;
        set(&mut c, "scouting/multicast/enabled", "false")?;
        set(
            &mut c,
            "connect/endpoints",
            &serde_json::to_string(&[endpoint(self.planner_port), endpoint(self.robot_port)])?,
        )?;
        set(&mut c, "listen/endpoints", "[]")?;
        Ok(c)
    }
}

/// The current UTC time as `YYYYmmdd-HHMMSS`, for file names.
pub fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn stamps_look_like_dates() {
        let s = super::utc_stamp();
        assert_eq!(s.len(), 15, "{s}");
        assert!(s.starts_with("20"), "{s}");
        assert_eq!(&s[8..9], "-");
    }
}
