//! `convey-netem`: a network link emulated in userspace, for kernels built without
//! `sch_netem` (this machine's is: `CONFIG_NET_SCH_NETEM` is not set, so `tc qdisc …
//! netem` answers "Specified qdisc kind is unknown"). It creates two TUN devices and
//! forwards IP packets between them, each direction on its own, with what `tc netem
//! loss P% delay D J` does: independent loss with probability P, and a delay drawn
//! uniformly from D ± J per packet (so late packets may be overtaken, as in netem).
//!
//! The test moves the devices into the two namespaces the link joins. The impairment
//! is set on stdin, one line at a time: `loss 20% delay 50ms 20ms`, or `clear`. The
//! devices go away when the process ends.

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::collections::BinaryHeap;
use std::io::BufRead;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "convey-netem",
    about = "A lossy, late link between two TUN devices"
)]
struct Args {
    /// Names of the two TUN devices to create.
    #[arg(long, num_args = 2, value_names = ["A", "B"])]
    devices: Vec<String>,
    /// Seed of the loss and delay draws.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// What the link does to each packet.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Impairment {
    loss: f64,
    delay: Duration,
    jitter: Duration,
}

impl std::str::FromStr for Impairment {
    type Err = anyhow::Error;

    /// `clear`, or netem's words: `loss 20%`, `delay 50ms [20ms]`, in any order.
    fn from_str(s: &str) -> Result<Self> {
        let mut out = Impairment::default();
        let words: Vec<&str> = s.split_whitespace().collect();
        let mut i = 0;
        let millis = |w: &str| -> Result<Duration> {
            let n: f64 = w
                .strip_suffix("ms")
                .with_context(|| format!("{w:?}: times are in ms"))?
                .parse()
                .with_context(|| format!("{w:?} is not a time"))?;
            if !(0.0..=60_000.0).contains(&n) {
                bail!("{w:?} is out of range");
            }
            Ok(Duration::from_secs_f64(n / 1000.0))
        };
        while i < words.len() {
            match words[i] {
                "clear" => {}
                "loss" => {
                    let w = words.get(i + 1).context("loss needs a percentage")?;
                    let p: f64 = w
                        .strip_suffix('%')
                        .with_context(|| format!("{w:?}: loss is a percentage"))?
                        .parse()
                        .with_context(|| format!("{w:?} is not a number"))?;
                    if !(0.0..=100.0).contains(&p) {
                        bail!("loss {p}% is out of range");
                    }
                    out.loss = p / 100.0;
                    i += 1;
                }
                "delay" => {
                    out.delay = millis(words.get(i + 1).context("delay needs a time")?)?;
                    i += 1;
                    if let Some(j) = words.get(i + 1).filter(|w| w.ends_with("ms")) {
                        out.jitter = millis(j)?;
                        i += 1;
                    }
                }
                other => bail!("unknown word {other:?} (expected loss, delay or clear)"),
            }
            i += 1;
        }
        if out.jitter > out.delay {
            bail!("jitter larger than the delay");
        }
        Ok(out)
    }
}

/// xorshift64*: the draws need to be cheap and reproducible, not cryptographic.
struct Draws(u64);

impl Draws {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

const TUNSETIFF: libc::c_ulong = 0x4004_54ca;

#[repr(C)]
struct IfReq {
    name: [u8; libc::IFNAMSIZ],
    flags: libc::c_short,
    _pad: [u8; 22],
}

#[allow(unsafe_code)] // open(2) and ioctl(2) on the TUN device: see the SAFETY notes
fn open_tun(name: &str) -> Result<OwnedFd> {
    if name.is_empty() || name.len() >= libc::IFNAMSIZ {
        bail!("device name {name:?} must be 1–15 characters");
    }
    // SAFETY: open(2) on a NUL-terminated path; the result is checked.
    let fd = unsafe { libc::open(c"/dev/net/tun".as_ptr(), libc::O_RDWR | libc::O_CLOEXEC) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error()).context("opening /dev/net/tun");
    }
    // SAFETY: fd is a freshly opened descriptor that nothing else owns.
    let fd = unsafe { OwnedFd::from_raw_fd(fd) };
    let mut req = IfReq {
        name: [0; libc::IFNAMSIZ],
        flags: (libc::IFF_TUN | libc::IFF_NO_PI) as libc::c_short,
        _pad: [0; 22],
    };
    req.name[..name.len()].copy_from_slice(name.as_bytes());
    // SAFETY: TUNSETIFF reads and writes one `struct ifreq`, which `req` is laid out as.
    let r = unsafe { libc::ioctl(fd.as_raw_fd(), TUNSETIFF, &mut req) };
    if r < 0 {
        return Err(std::io::Error::last_os_error()).with_context(|| format!("creating {name}"));
    }
    Ok(fd)
}

/// Packets in flight in one direction, released in order of their due time.
#[derive(Default)]
struct InFlight {
    queue: BinaryHeap<std::cmp::Reverse<(Instant, u64, Vec<u8>)>>,
    next_id: u64,
}

#[allow(unsafe_code)] // read(2) and write(2) on the TUN devices: see the SAFETY notes
fn forward(
    from: Arc<OwnedFd>,
    to: Arc<OwnedFd>,
    impairment: Arc<Mutex<Impairment>>,
    mut draws: Draws,
) {
    let flight = Arc::new((Mutex::new(InFlight::default()), Condvar::new()));
    let releaser = flight.clone();
    std::thread::spawn(move || {
        let (lock, wake) = &*releaser;
        let Ok(mut f) = lock.lock() else { return };
        loop {
            let now = Instant::now();
            match f.queue.peek().map(|p| p.0.0) {
                Some(due) if due <= now => {
                    if let Some(std::cmp::Reverse((_, _, packet))) = f.queue.pop() {
                        // SAFETY: write(2) from a live buffer to our own descriptor. A
                        // failed write (the device is down) loses the packet, like a wire.
                        unsafe {
                            libc::write(to.as_raw_fd(), packet.as_ptr().cast(), packet.len());
                        }
                    }
                }
                Some(due) => {
                    let Ok((g, _)) = wake.wait_timeout(f, due - now) else {
                        return;
                    };
                    f = g;
                }
                None => {
                    let Ok(g) = wake.wait(f) else { return };
                    f = g;
                }
            }
        }
    });
    let mut buf = vec![0u8; 65_536];
    loop {
        // SAFETY: read(2) into a buffer we own, of the length we pass.
        let n = unsafe { libc::read(from.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            // The device is down (moved or brought down): wait and try again.
            std::thread::sleep(Duration::from_millis(10));
            continue;
        }
        let imp = impairment.lock().map(|i| *i).unwrap_or_default();
        if imp.loss > 0.0 && draws.unit() < imp.loss {
            continue;
        }
        let spread = imp.jitter.as_secs_f64() * (2.0 * draws.unit() - 1.0);
        let delay = Duration::from_secs_f64((imp.delay.as_secs_f64() + spread).max(0.0));
        let (lock, wake) = &*flight;
        if let Ok(mut f) = lock.lock() {
            let id = f.next_id;
            f.next_id += 1;
            f.queue.push(std::cmp::Reverse((
                Instant::now() + delay,
                id,
                buf[..n as usize].to_vec(),
            )));
            wake.notify_one();
        }
    }
}

fn main() -> std::process::ExitCode {
    convey_node::init_logging();
    let args = Args::parse();
    match run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("convey-netem: {}", convey_node::error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<()> {
    let [a, b] = [&args.devices[0], &args.devices[1]].map(|n| open_tun(n).map(Arc::new));
    let (a, b) = (a?, b?);
    let impairment = Arc::new(Mutex::new(Impairment::default()));
    for (i, (from, to)) in [(a.clone(), b.clone()), (b, a)].into_iter().enumerate() {
        let imp = impairment.clone();
        let draws = Draws(args.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (i as u64 + 1) | 1);
        std::thread::spawn(move || forward(from, to, imp, draws));
    }
    println!("ready");
    for line in std::io::stdin().lock().lines() {
        let line = line.context("reading stdin")?;
        match line.parse::<Impairment>() {
            Ok(new) => {
                if let Ok(mut imp) = impairment.lock() {
                    *imp = new;
                }
                println!("ok {new:?}");
            }
            Err(e) => println!("error: {}", convey_node::error_chain(&e)),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_netem_words() {
        let i: Impairment = "loss 20% delay 50ms 20ms".parse().unwrap();
        assert_eq!(i.loss, 0.2);
        assert_eq!(i.delay, Duration::from_millis(50));
        assert_eq!(i.jitter, Duration::from_millis(20));
        assert_eq!(
            "clear".parse::<Impairment>().unwrap(),
            Impairment::default()
        );
        for bad in [
            "loss",
            "loss 120%",
            "delay 5s",
            "delay 10ms 20ms",
            "rate 1mbit",
        ] {
            assert!(bad.parse::<Impairment>().is_err(), "{bad}");
        }
    }

    #[test]
    fn draws_are_uniform_enough() {
        let mut d = Draws(12345);
        let n = 100_000;
        let mean = (0..n).map(|_| d.unit()).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
    }
}
