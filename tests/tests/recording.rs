//! A demo run writes a rerun recording; read it back and check that the dashboard is
//! all there: a belief series per task, the trajectory, the three arrows, the goals,
//! the table and every link of the arm, with as many rows as the run implies. The CLI of
//! `rerun-sdk==0.36.3` (PyPI) verifies the file as well — under CI it must.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn rows_per_entity(path: &Path) -> BTreeMap<String, usize> {
    let mut file = std::fs::File::open(path).unwrap();
    let stores =
        rerun::ChunkStore::from_rrd_reader(&rerun::ChunkStoreConfig::DEFAULT, &mut file).unwrap();
    let recordings: Vec<_> = stores
        .iter()
        .filter(|(id, _)| id.kind() == rerun::StoreKind::Recording)
        .collect();
    assert_eq!(
        recordings.len(),
        1,
        "expected one recording in {}",
        path.display()
    );
    let mut rows = BTreeMap::new();
    for chunk in recordings[0].1.iter_physical_chunks() {
        *rows
            .entry(
                chunk
                    .entity_path()
                    .to_string()
                    .trim_start_matches('/')
                    .to_string(),
            )
            .or_insert(0) += chunk.num_rows();
    }
    rows
}

#[test]
fn a_demo_run_records_the_whole_dashboard() {
    let dir = std::env::temp_dir().join(format!("convey-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("demo.rrd");
    let status = Command::new(convey_tests::binary("convey-demo").unwrap())
        .arg("--out")
        .arg(&dir)
        .args([
            "--timeout",
            "30",
            "--rerun",
            &format!("save:{}", rrd.display()),
        ])
        .status()
        .unwrap();
    assert!(status.success(), "the demo failed");
    let rows = rows_per_entity(&rrd);
    let count = |entity: &str| rows.get(entity).copied().unwrap_or(0);
    eprintln!("{rows:#?}");
    // The demo's grasp layout: two skills of ~5 s each, status at 25 Hz.
    for task in ["soup_can", "drawer"] {
        assert!(
            count(&format!("belief/{task}")) >= 50,
            "belief/{task}: {} rows",
            count(&format!("belief/{task}"))
        );
    }
    for entity in [
        "world/arrows/human",
        "world/arrows/robot",
        "world/arrows/blended",
        "planner/epsilon",
    ] {
        assert!(count(entity) >= 50, "{entity}: {} rows", count(entity));
    }
    assert!(
        count("world/trajectory") >= 10,
        "trajectory: {} rows",
        count("world/trajectory")
    );
    assert!(count("world/goals") >= 1 && count("world/table") >= 1);
    // The layout's objects on the table; the soup can carried with the gripper while
    // it holds it (about a second at 50 Hz), then set down.
    assert!(count("world/objects/cabinet") >= 1);
    assert!(
        count("world/objects/soup_can") >= 20,
        "world/objects/soup_can: {} rows",
        count("world/objects/soup_can")
    );
    // The gripper at the flange, with the arm (50 Hz) and on each change.
    assert!(
        count("world/gripper") >= 50,
        "world/gripper: {} rows",
        count("world/gripper")
    );
    assert!(
        count("planner/theta_star") >= 2,
        "θ* should change at least once per reach"
    );
    for link in [
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
        "tool0",
    ] {
        let entity = format!("world/arm/{link}");
        assert!(count(&entity) >= 100, "{entity}: {} rows", count(&entity));
    }
    for link in [
        "base_link",
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
    ] {
        assert!(
            count(&format!("world/arm/{link}/visual_0")) >= 1,
            "no geometry for {link}"
        );
    }
    verify_with_the_rerun_cli(&rrd);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rerun rrd verify` from the PyPI wheel, in a venv under target/ (pip unable to
/// install it: fails under CI, skipped with a message elsewhere).
fn verify_with_the_rerun_cli(rrd: &Path) {
    let Some(venv) = convey_tests::venv_or_skip("rerun", &["rerun-sdk==0.36.3"]) else {
        return;
    };
    let cli: PathBuf = venv.join("bin/rerun");
    // Without CI=1 the CLI may try to reach the network and hang offline.
    let out = Command::new(&cli)
        .env("CI", "1")
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rerun rrd verify failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
