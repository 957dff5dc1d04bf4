//! `convey-planner solve`: output shape and one-line errors naming the field.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::io::Write;
use std::process::{Command, Stdio};

fn solve(input: &str) -> (bool, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_convey-planner"))
        .args(["solve", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

const GOOD: &str = r#"{"dt": 1, "v_max": 0.05, "state": [-0.8, 0], "tasks": [{"name": "a", "goal": [0.7, 0.3]}, {"name": "b", "goal": [0.7, -0.3]}], "epsilon": 0.01, "convention": {"kind": "boltzmann", "beta": 20}}"#;

#[test]
fn prints_one_json_object_with_the_contract_fields() {
    let (ok, out, err) = solve(GOOD);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    assert_eq!(keys.len(), 5, "{keys:?}");
    for k in ["belief", "theta_star", "robot_action", "objective", "slack"] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert_eq!(out.trim().lines().count(), 1);
}

#[test]
fn human_action_updates_the_belief_before_theta_star() {
    let with_human = GOOD.replace(
        r#""epsilon""#,
        r#""human_action": [0.03, -0.04], "epsilon""#,
    );
    let (ok, out, err) = solve(&with_human);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["theta_star"], "b");
    assert!(v["belief"][1].as_f64().unwrap() > 0.5);
}

#[test]
fn bad_scenarios_fail_with_one_line_naming_the_field() {
    let cases = [
        (
            GOOD.replace("[0.7, -0.3]", "[0.7, -0.3, 1]"),
            "tasks[1].goal",
        ),
        (
            GOOD.replace(
                r#"[{"name": "a", "goal": [0.7, 0.3]}, {"name": "b", "goal": [0.7, -0.3]}]"#,
                "[]",
            ),
            "tasks",
        ),
        (GOOD.replace(r#""v_max": 0.05"#, r#""v_max": -1"#), "v_max"),
        (GOOD.replace("[-0.8, 0]", "[NaN, 0]"), "state[0]"),
        (
            GOOD.replace(r#""epsilon": 0.01"#, r#""epsilon": 0.01, "bogus": 1"#),
            "bogus",
        ),
        (
            GOOD.replace(r#""beta": 20"#, r#""beta": Infinity"#),
            "convention.beta",
        ),
        (
            GOOD.replace(r#""epsilon": 0.01"#, r#""epsilon": 0.01, "prior": [1]"#),
            "prior",
        ),
        (
            GOOD.replace(
                r#""epsilon": 0.01"#,
                r#""epsilon": 0.01, "actions": [[1, 2, 3]]"#,
            ),
            "actions[0]",
        ),
        (
            GOOD.replace(r#""epsilon": 0.01"#, r#""epsilon": -0.01"#),
            "epsilon",
        ),
        (GOOD.replace(r#""dt": 1,"#, ""), "dt"),
        ("{".to_string(), "JSON"),
    ];
    for (input, field) in cases {
        let (ok, out, err) = solve(&input);
        assert!(!ok, "accepted: {input}");
        assert!(out.is_empty());
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(field), "error for {field}: {err}");
    }
}

#[test]
fn several_scenarios_give_one_line_each_in_order() {
    let examples = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples");
    let files: Vec<String> = [
        "paper-2d-ball.json",
        "directional-3d.json",
        "paper-2d-discrete.json",
    ]
    .iter()
    .map(|f| format!("{examples}/{f}"))
    .collect();
    let out = Command::new(env!("CARGO_BIN_EXE_convey-planner"))
        .arg("solve")
        .args(&files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 3, "{stdout}");
    for (line, file) in lines.iter().zip(&files) {
        let alone = Command::new(env!("CARGO_BIN_EXE_convey-planner"))
            .args(["solve", file])
            .output()
            .unwrap();
        assert_eq!(String::from_utf8(alone.stdout).unwrap().trim(), *line);
    }
    // A missing file stops the run with an error naming it.
    let out = Command::new(env!("CARGO_BIN_EXE_convey-planner"))
        .args(["solve", &files[0], "/nonexistent/x.json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 1);
    assert!(
        String::from_utf8(out.stderr)
            .unwrap()
            .contains("/nonexistent/x.json")
    );
}
