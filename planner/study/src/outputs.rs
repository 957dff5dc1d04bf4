//! Writes a study's outputs: results.json, details.json, summary.md and the plots.

use crate::report::{self, Check, DetectionFact, Summary};
use crate::{StudyRun, plots};
use anyhow::{Context, Result};
use std::path::Path;

/// Writes every output into `dir` (created if missing): `run`'s, and the claims checked
/// on every seed that was run (`across`, `run`'s first).
/// `detections`: the fighting detector's outcome over those seeds.
pub fn write_all(
    run: &StudyRun,
    dir: &Path,
    across: &[Vec<Check>],
    detections: &[DetectionFact],
) -> Result<Summary> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let summary = Summary::of(run);
    let write = |name: &str, text: String| -> Result<()> {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write(
        "results.json",
        serde_json::to_string_pretty(&report::results_json(run, &summary))?,
    )?;
    write(
        "details.json",
        serde_json::to_string_pretty(&report::details_json(run, &summary))?,
    )?;
    write(
        "summary.md",
        report::summary_markdown(run, &summary, across, detections),
    )?;
    write(
        "claims.json",
        serde_json::to_string_pretty(&report::claims_json(run.request.seed, across))?,
    )?;
    plots::regret_svg(&dir.join("regret.svg"), &summary, run.request.interactions)?;
    plots::success_svg(&dir.join("success.svg"), &summary)?;
    Ok(summary)
}
