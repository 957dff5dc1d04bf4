//! Hosts on one machine for the multi-host tests: Linux network namespaces joined to a
//! router namespace by veth pairs (`ip netns`, iproute2; needs root). Each host has its
//! own subnet to the router host, so every byte between hosts crosses a link the test
//! can cut (`link down`). A host may instead get an emulated link, two TUN devices
//! joined by `convey-netem`, whose loss and delay the test sets like `tc netem`'s (this
//! machine's kernel has no `sch_netem`). The test process itself stays in the root
//! namespace and reaches the router over one more veth, as a monitoring host.

use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader, Write};
use std::net::Ipv4Addr;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// The zenoh port of the router host.
pub const ROUTER_PORT: u16 = 7447;

/// Whether this process may create network namespaces (root with `ip` available).
#[allow(unsafe_code)] // geteuid(2)
pub fn available() -> Result<(), String> {
    // SAFETY: geteuid(2) has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Err("not root".into());
    }
    match Command::new("ip").arg("-V").output() {
        Ok(o) if o.status.success() => {}
        _ => return Err("`ip` (iproute2) not found".into()),
    }
    if !std::path::Path::new("/dev/net/tun").exists() {
        return Err("no /dev/net/tun for the emulated links".into());
    }
    Ok(())
}

fn run(program: &str, args: &[&str]) -> Result<()> {
    let out = Command::new(program)
        .args(args)
        .output()
        .with_context(|| format!("running {program}"))?;
    if !out.status.success() {
        bail!(
            "`{program} {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

/// One host: a namespace (or the root namespace, for the monitor) and its link to the
/// router host.
#[derive(Clone, Debug)]
pub struct Host {
    /// Its name (the namespace is named after it).
    pub name: String,
    /// The namespace; `None` for the monitoring host (the test's own namespace).
    pub netns: Option<String>,
    /// This host's end of its link, and the router's end (in the router namespace).
    pub veth: String,
    /// The router's end of its link.
    pub router_veth: String,
    /// Its address on its link.
    pub addr: Ipv4Addr,
    /// The router host's address on that link.
    pub router_addr: Ipv4Addr,
}

impl Host {
    /// The router as this host reaches it.
    pub fn router_endpoint(&self) -> String {
        format!("tcp/{}:{ROUTER_PORT}", self.router_addr)
    }
}

/// The `convey-netem` process behind an emulated link, and its control pipe.
struct Emulator {
    host: String,
    child: Child,
    control: ChildStdin,
    replies: BufReader<ChildStdout>,
}

impl Emulator {
    fn start(a: &str, b: &str) -> Result<Emulator> {
        let mut child = Command::new(crate::binary("convey-netem")?)
            .args(["--devices", a, b])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .context("starting convey-netem")?;
        let control = child.stdin.take().context("netem stdin")?;
        let mut replies = BufReader::new(child.stdout.take().context("netem stdout")?);
        let mut line = String::new();
        replies.read_line(&mut line)?;
        if line.trim() != "ready" {
            let _ = child.kill();
            bail!("convey-netem did not start: {line:?}");
        }
        Ok(Emulator {
            host: String::new(),
            child,
            control,
            replies,
        })
    }

    fn set(&mut self, spec: &str) -> Result<()> {
        writeln!(self.control, "{spec}")?;
        let mut line = String::new();
        self.replies.read_line(&mut line)?;
        if !line.starts_with("ok") {
            bail!("convey-netem refused {spec:?}: {}", line.trim());
        }
        Ok(())
    }
}

/// A router host and the hosts linked to it; everything is removed on drop.
pub struct Lab {
    /// The router host's namespace.
    pub router_netns: String,
    /// The other hosts.
    pub hosts: Vec<Host>,
    emulators: Vec<Emulator>,
}

impl Lab {
    /// Creates the router namespace, one namespace per name in `hosts`, and the
    /// monitoring link from the root namespace. The hosts named in `emulated` get an
    /// emulated link instead of a veth pair.
    pub fn new(hosts: &[&str], emulated: &[&str]) -> Result<Lab> {
        let pid = std::process::id();
        let tag = format!("cv{}", pid % 100_000);
        // 198.18.0.0/15 is set aside for benchmarking networks (RFC 2544), so it does
        // not clash with the machine's own; one /24 per link, per test process.
        let block = (pid % 60) as u8 * 4;
        let router_netns = format!("{tag}-router");
        let mut lab = Lab {
            router_netns: router_netns.clone(),
            hosts: Vec::new(),
            emulators: Vec::new(),
        };
        run("ip", &["netns", "add", &router_netns])?;
        run("ip", &["-n", &router_netns, "link", "set", "lo", "up"])?;
        let names: Vec<&str> = hosts.iter().copied().chain(["monitor"]).collect();
        for (i, name) in names.iter().enumerate() {
            let n = i as u8 + 1;
            let netns = (*name != "monitor").then(|| format!("{tag}-{name}"));
            let host = Host {
                name: name.to_string(),
                netns: netns.clone(),
                veth: format!("{tag}h{n}"),
                router_veth: format!("{tag}r{n}"),
                addr: Ipv4Addr::new(198, 18, block + n - 1, 2),
                router_addr: Ipv4Addr::new(198, 18, block + n - 1, 1),
            };
            // Registered before it exists, so a failure half-way still cleans up.
            lab.hosts.push(host.clone());
            if let Some(ns) = &netns {
                run("ip", &["netns", "add", ns])?;
                run("ip", &["-n", ns, "link", "set", "lo", "up"])?;
            }
            let emulate = emulated.contains(name);
            if emulate {
                let mut e = Emulator::start(&host.veth, &host.router_veth)?;
                e.host = name.to_string();
                lab.emulators.push(e);
            } else {
                run(
                    "ip",
                    &[
                        "link",
                        "add",
                        &host.veth,
                        "type",
                        "veth",
                        "peer",
                        "name",
                        &host.router_veth,
                    ],
                )?;
            }
            // A TUN link is point to point: each end names the other as its peer.
            let addresses = |local: Ipv4Addr, remote: Ipv4Addr| -> Vec<String> {
                if emulate {
                    vec![format!("{local}/32"), "peer".into(), format!("{remote}/32")]
                } else {
                    vec![format!("{local}/24")]
                }
            };
            run(
                "ip",
                &["link", "set", &host.router_veth, "netns", &router_netns],
            )?;
            let mut a: Vec<String> = vec![
                "-n".into(),
                router_netns.clone(),
                "addr".into(),
                "add".into(),
            ];
            a.extend(addresses(host.router_addr, host.addr));
            a.extend(["dev".into(), host.router_veth.clone()]);
            run("ip", &a.iter().map(String::as_str).collect::<Vec<_>>())?;
            run(
                "ip",
                &["-n", &router_netns, "link", "set", &host.router_veth, "up"],
            )?;
            let mut a: Vec<String> = Vec::new();
            if let Some(ns) = &netns {
                run("ip", &["link", "set", &host.veth, "netns", ns])?;
                a.extend(["-n".into(), ns.clone()]);
            }
            let prefix = a.clone();
            a.extend(["addr".into(), "add".into()]);
            a.extend(addresses(host.addr, host.router_addr));
            a.extend(["dev".into(), host.veth.clone()]);
            run("ip", &a.iter().map(String::as_str).collect::<Vec<_>>())?;
            let mut a = prefix;
            a.extend(["link".into(), "set".into(), host.veth.clone(), "up".into()]);
            run("ip", &a.iter().map(String::as_str).collect::<Vec<_>>())?;
        }
        Ok(lab)
    }

    /// The host `name` (a test's own name: it must exist).
    pub fn host(&self, name: &str) -> &Host {
        self.hosts
            .iter()
            .find(|h| h.name == name)
            .unwrap_or_else(|| panic!("no host {name} in the lab"))
    }

    /// Brings the router's end of `host`'s link down (`up = false`) or up: the host
    /// is cut off from everyone, as if its cable were pulled.
    pub fn set_link(&self, host: &str, up: bool) -> Result<()> {
        let h = self.host(host);
        run(
            "ip",
            &[
                "-n",
                &self.router_netns,
                "link",
                "set",
                &h.router_veth,
                if up { "up" } else { "down" },
            ],
        )
    }

    /// Sets the impairment of `host`'s emulated link, in `tc netem`'s words (`loss
    /// 20% delay 50ms 20ms`, or `clear`); both directions suffer it.
    pub fn impair(&mut self, host: &str, spec: &str) -> Result<()> {
        let e = self
            .emulators
            .iter_mut()
            .find(|e| e.host == host)
            .with_context(|| format!("{host} has no emulated link"))?;
        e.set(spec)
    }
}

impl Drop for Lab {
    fn drop(&mut self) {
        for e in &mut self.emulators {
            let _ = e.child.kill();
            let _ = e.child.wait();
        }
        for host in &self.hosts {
            match &host.netns {
                Some(ns) => {
                    let _ = run("ip", &["netns", "del", ns]);
                }
                None => {
                    let _ = run("ip", &["link", "del", &host.veth]);
                }
            }
        }
        let _ = run("ip", &["netns", "del", &self.router_netns]);
    }
}
