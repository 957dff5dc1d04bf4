//! What a test does when something it needs is missing on this machine: under CI
//! (`CI=true` or `CI=1`, as `.ci/run` runs) it fails, naming what is missing — a
//! test that passes without running says nothing; elsewhere it skips, and says so
//! where the skip is seen: on the terminal, past the test harness's capture of a
//! passing test's output.

use std::io::Write;

/// Whether the tests run under CI (`CI=true` or `CI=1`).
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// `what` (a check) cannot run here because of `why`: under CI the test fails with
/// both; elsewhere a "SKIPPED" line goes to the terminal and the caller returns.
pub fn cannot_run(what: &str, why: &str) {
    assert!(!in_ci(), "{what} must run in CI, but: {why}");
    // Straight to the process's stderr: the harness captures `eprintln!` of a test
    // that passes, and a skip would go unseen.
    let _ = writeln!(std::io::stderr(), "SKIPPED: {what}: {why}");
}

/// One test at a time within a test binary whose tests run processes with real-time
/// loops (the harness runs a binary's tests on parallel threads). A test that panicked
/// while holding it does not stop the others.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}
