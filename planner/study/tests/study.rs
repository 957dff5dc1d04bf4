//! `convey-study`: the documented outputs, determinism from the seed, clear
//! refusals of bad input, and the paper's regret claim for the operators it assumes.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_operator_models::ModelKind;
use convey_study::report::{GrowthClass, Summary, growth};
use convey_study::{StudyCondition, StudyConfig, StudyRequest, run};
use std::path::{Path, PathBuf};
use std::process::Command;

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("convey-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn study(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_convey-study"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn writes_the_documented_outputs_and_the_same_seed_gives_the_same_files() {
    let a = out_dir("a");
    let b = out_dir("b");
    let args = |dir: &Path| {
        vec![
            "--participants".to_string(),
            "3".into(),
            "--interactions".into(),
            "8".into(),
            "--seed".into(),
            "5".into(),
            "--seeds".into(),
            "2".into(),
            "--out".into(),
            dir.display().to_string(),
        ]
    };
    for (dir, threads) in [(&a, "1"), (&b, "2")] {
        let mut args = args(dir);
        args.extend(["--threads".into(), threads.into()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, stdout, stderr) = study(&args);
        assert!(ok, "{stdout}\n{stderr}");
        assert!(stdout.contains("ticks/s"), "{stdout}");
    }
    let results = read_json(&a.join("results.json"));
    assert_eq!(results, read_json(&b.join("results.json")));
    assert_eq!(results["seed"], 5);
    let conditions = results["conditions"].as_object().unwrap();
    let names: Vec<&str> = conditions.keys().map(String::as_str).collect();
    for name in ["no_assist", "written", "ours", "ours_written"] {
        assert!(names.contains(&name), "{names:?}");
        let c = &conditions[name];
        let regret = c["regret"].as_array().unwrap();
        assert_eq!(regret.len(), 8);
        let regret: Vec<f64> = regret.iter().map(|v| v.as_f64().unwrap()).collect();
        assert!(
            regret.windows(2).all(|w| w[1] >= w[0]),
            "REG never falls: {regret:?}"
        );
        assert!(regret.iter().enumerate().all(|(k, r)| *r <= (k + 1) as f64));
        let part1 = c["success_rate"]["part1"].as_array().unwrap();
        assert_eq!(part1.len(), 3);
        for rate in part1.iter().chain([&c["success_rate"]["part3"]]) {
            assert!((0.0..=1.0).contains(&rate.as_f64().unwrap()), "{rate}");
        }
        assert!(c["belief_change"].as_f64().unwrap().abs() <= 1.0);
        assert!(c["inputs_mean"].as_f64().unwrap() > 0.0);
        assert_eq!(
            c.as_object().unwrap().len(),
            5,
            "exactly the documented keys"
        );
        let by_layout = c["regret_by_layout"].as_object().unwrap();
        assert_eq!(by_layout.len(), 3, "a REG run per part-1 layout");
    }
    let summary = std::fs::read_to_string(a.join("summary.md")).unwrap();
    for section in [
        "Part 1",
        "Part 2",
        "Part 3",
        "REG(k)",
        "Mann–Whitney",
        "claims",
        "Can the layouts tell the methods apart?",
        "seeds 5…6 (the claims over all of them",
    ] {
        assert!(summary.contains(section), "summary.md lacks {section}");
    }
    for plot in ["regret.svg", "success.svg"] {
        let svg = std::fs::read_to_string(a.join(plot)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("Ours"), "{plot}");
    }
    let details = read_json(&a.join("details.json"));
    let draws = details["draws"].as_array().unwrap();
    assert_eq!(
        draws.len(),
        StudyCondition::ALL.len(),
        "one set of participants per condition"
    );
    let detection = results["fighting_detection"].as_array().unwrap();
    assert_eq!(
        detection.len(),
        2 * 3,
        "both detector conditions, every participant"
    );
    assert!(draws.iter().all(|d| d.as_array().unwrap().len() == 3));
    assert_ne!(draws[0], draws[1], "different people in every condition");
    let discriminability = results["discriminability"].as_array().unwrap();
    assert_eq!(
        discriminability.len(),
        5,
        "part 1's three layouts, part 2's, part 3's"
    );
    assert_eq!(details["participants_per_condition"], 3);
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn bad_input_is_refused_with_a_clear_message_and_writes_nothing() {
    let dir = out_dir("bad");
    let out = dir.display().to_string();
    for (args, expected) in [
        (vec!["--population", "wizard=1"], "wizard"),
        (vec!["--population", "mimic=-1"], "mimic"),
        (vec!["--participants", "0"], "participants"),
        (vec!["--interactions", "0"], "interactions"),
        (vec!["--threads", "0"], "threads"),
        (
            vec!["--config", "/nonexistent/study.toml"],
            "/nonexistent/study.toml",
        ),
    ] {
        let mut all = args.clone();
        all.extend(["--out", &out]);
        let (ok, _, stderr) = study(&all);
        assert!(!ok, "{args:?} was accepted");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!dir.join("results.json").exists(), "{args:?} wrote results");
    }
    let (ok, _, stderr) = study(&[]);
    assert!(!ok && stderr.contains("--out"), "{stderr}");

    let (ok, default, _) = study(&["--show-default-config"]);
    assert!(ok);
    let parsed: StudyConfig = toml::from_str(&default).unwrap();
    assert_eq!(parsed, StudyConfig::default());
    assert!(default.contains("# Control period of the simulated teleoperation (s).\ndt = 0.02"));
    let config = std::env::temp_dir().join(format!("convey-study-{}.toml", std::process::id()));
    let config_path = config.to_str().unwrap();
    // Runs the study on `text` as its config file; its stderr, having failed.
    let refused = |text: String| {
        std::fs::write(&config, text).unwrap();
        let (ok, _, stderr) = study(&["--config", config_path, "--out", &out]);
        assert!(!ok, "accepted: {stderr}");
        stderr
    };
    let stderr = refused(format!("{default}\nspeed_of_light = 1\n"));
    assert!(stderr.contains("speed_of_light"), "{stderr}");
    let stderr = refused(default.replace("dt = 0.02", "dt = -1.0"));
    assert!(stderr.contains("dt"), "{stderr}");
    // The detector's settings are checked when the file is read, naming it.
    let stderr = refused(default.replace("mirroring_share = 0.4", "mirroring_share = 1.5"));
    assert!(
        stderr.contains("fighting.mirroring_share")
            && stderr.contains(config_path)
            && !stderr.contains("participant"),
        "{stderr}"
    );
    let stderr = refused(default.replace("adoption_rate = 1.0", "adoption_rate = 0.0"));
    assert!(stderr.contains("operator_scales.adoption_rate"), "{stderr}");
    assert!(!dir.join("results.json").exists());
    let _ = std::fs::remove_file(&config);
    // An --out that is a file is named before anything runs.
    let file = std::env::temp_dir().join(format!("convey-study-out-{}", std::process::id()));
    std::fs::write(&file, "").unwrap();
    let (ok, stdout, stderr) = study(&["--seeds", "1", "--out", file.to_str().unwrap()]);
    assert!(
        !ok && stderr.contains("is a file, not a directory"),
        "{stderr}"
    );
    assert!(stdout.is_empty(), "{stdout}");
    let _ = std::fs::remove_file(&file);
}

/// REG(1..=60) at the headline layout under Ours and under No Assist for six
/// participants of `population`, and whether every participant is of `kind`.
fn regret_of(population: &str, kind: ModelKind) -> (Vec<f64>, Vec<f64>) {
    let config = StudyConfig {
        population: population.into(),
        ..StudyConfig::default()
    };
    let result = run(
        StudyRequest {
            config,
            participants: 6,
            interactions: 60,
            seed: 3,
            threads: 2,
        },
        &|| {},
    )
    .unwrap();
    assert!(result.draws.iter().flatten().all(|d| d.kind == kind));
    let summary = Summary::of(&result);
    let regret = |c| summary.condition(c).unwrap().regret.clone();
    (
        regret(StudyCondition::Ours),
        regret(StudyCondition::NoAssist),
    )
}

/// The default operator (Proposition 1's: starts direct, explores by decaying
/// ε-greedy on the inputs a reach cost, follows what the robot demonstrates) stops
/// making uninformative inputs under Ours within a few reaches. Under No Assist the
/// same operator learns by trial and error alone: its REG(k) grows ever more slowly
/// (the second 30 reaches add less than three quarters of what the first 30 did, as
/// a bandit learner's logarithmic regret does), and stays well above Ours'.
#[test]
fn adapters_find_the_informative_input_when_the_robot_reveals_it() {
    let (ours, none) = regret_of("adapter=1", ModelKind::Adapter);
    assert!(ours[59] < 10.0, "{ours:?}");
    assert!(ours[59] - ours[29] < 3.0, "levels off: {ours:?}");
    assert!(
        none[59] - none[29] < 0.75 * none[29],
        "trial and error slows its regret: {none:?}"
    );
    assert!(none[59] > ours[59] + 10.0, "{none:?} vs {ours:?}");
}

/// The paper's assumption — every input has a non-zero initial probability and the
/// operator moves toward what the robot shows — gives a REG(k) that levels off under
/// Ours, while under No Assist the same operators never find the informative input.
#[test]
fn mimics_stop_making_uninformative_inputs_only_when_the_robot_reveals() {
    let (ours, none) = regret_of("mimic=1", ModelKind::Mimic);
    let g = growth(&ours).unwrap();
    assert_eq!(g.class, GrowthClass::LevelsOff, "Ours {g:?}: {ours:?}");
    assert!(ours[59] < 10.0, "{ours:?}");
    assert!(none[59] > 50.0, "{none:?}");
}

/// `--calibrate` runs its own seeds over λ's grid and writes the table and the
/// choice; it will not run together with `--sensitivity`.
#[test]
fn the_calibration_writes_its_grid_and_its_choice_on_its_own_seeds() {
    let dir = out_dir("calibrate");
    let out = dir.to_str().unwrap().to_string();
    let (ok, stdout, stderr) = study(&[
        "--calibrate",
        "--participants",
        "2",
        "--interactions",
        "3",
        "--out",
        &out,
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("Chosen: ×"), "{stdout}");
    // Two per condition cannot hold the paper's 8 adapters and 1 canceller: said.
    assert!(stdout.contains("note: the target"), "{stdout}");
    let table = std::fs::read_to_string(dir.join("calibration.md")).unwrap();
    assert_eq!(table.matches("(chosen)").count(), 1, "{table}");
    let js = read_json(&dir.join("calibration.json"));
    let grid = convey_study::calibration::ADOPTION_GRID;
    assert_eq!(js["points"].as_array().unwrap().len(), grid.len());
    let seeds: Vec<u64> = js["seeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert!(seeds.iter().all(|s| *s > 1000), "{seeds:?}");
    let chosen = js["chosen"]["scale"].as_f64().unwrap();
    assert!(grid.contains(&chosen), "{chosen}");
    // The value to put in a config: the config's own factor (1) times the scale.
    assert_eq!(js["chosen"]["operator_scales.adoption_rate"], chosen);
    assert!(js["caveat"].is_string());
    // Every point's share is a share.
    for p in js["points"].as_array().unwrap() {
        for a in p["adapted"].as_array().unwrap() {
            assert!((0.0..=1.0).contains(&a.as_f64().unwrap()), "{p}");
        }
    }
    assert!(!dir.join("results.json").exists(), "no study outputs");
    let (ok, _, stderr) = study(&["--calibrate", "--sensitivity", "--out", &out]);
    assert!(!ok && stderr.contains("--sensitivity"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
