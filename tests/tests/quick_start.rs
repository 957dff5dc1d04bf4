//! The README's three-terminal quick start, run as it is written: the command lines are
//! read from the README (the block after its `<!-- quick-start` marker), not copied
//! here, so the front page cannot rot. The planner and the executor are started as
//! given, the simulated operator runs to its end, and the planner's status then says
//! what the quick start promises: it inferred the operator's task.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_protocol::status::PlannerStatus;
use convey_tests::{NodeProcess, binary, workspace_root};
use std::time::{Duration, Instant};

/// The quick start's command lines, each split into words, comments dropped.
fn quick_start() -> Vec<Vec<String>> {
    let readme = std::fs::read_to_string(workspace_root().join("README.md")).unwrap();
    let after = readme
        .split_once("<!-- quick-start")
        .expect("the README has no quick-start marker")
        .1;
    let block = after
        .split_once("```sh\n")
        .expect("no code block after the quick-start marker")
        .1
        .split_once("```")
        .unwrap()
        .0;
    block
        .lines()
        .map(|line| line.split_once('#').map_or(line, |(command, _)| command))
        .map(|line| {
            line.split_whitespace()
                .map(String::from)
                .collect::<Vec<_>>()
        })
        .filter(|words| !words.is_empty())
        .collect()
}

#[test]
fn the_readme_quick_start_runs_as_written() {
    let _serial = convey_tests::serial();
    let commands = quick_start();
    let programs: Vec<&str> = commands.iter().map(|c| c[0].as_str()).collect();
    assert_eq!(
        programs,
        ["convey-planner", "convey-robot", "convey-operator"],
        "the quick start's commands: {commands:?}"
    );
    // Terminals 1 and 2, as written (the default robot id, found by multicast).
    let mut nodes: Vec<NodeProcess> = commands[..2]
        .iter()
        .map(|c| NodeProcess::spawn(&c[0], &c[0], &c[1..], false).unwrap())
        .collect();
    // Terminal 3: the simulated operator reaches its goal and exits.
    let operator = &commands[2];
    let goal = operator
        .iter()
        .position(|w| w == "--goal")
        .map(|i| operator[i + 1].clone())
        .expect("the operator's line names no --goal");
    let started = Instant::now();
    let out = std::process::Command::new(binary(&operator[0]).unwrap())
        .args(&operator[1..])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{}: {log}", operator.join(" "));
    eprintln!("the simulated operator finished in {:?}", started.elapsed());
    // It says that it got there, not only that it stopped.
    assert!(log.contains(&format!("reached {goal}: ")), "{log}");
    // The planner inferred the operator's task (its status, as the tools read it).
    let status = std::process::Command::new(binary("convey-planner").unwrap())
        .args(["status", "--json", "--timeout", "10"])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let status = PlannerStatus::decode(status.stdout.trim_ascii()).unwrap();
    assert_eq!(status.theta_star, goal, "{status:?}");
    assert!(status.counters.ticks > 50, "{:?}", status.counters);
    for node in &mut nodes {
        let exit = node.terminate(Duration::from_secs(10));
        assert!(
            exit.is_some_and(|e| e.success()),
            "{} on SIGTERM: {exit:?}",
            node.name
        );
    }
}
