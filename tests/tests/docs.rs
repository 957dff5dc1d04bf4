//! The docs cannot drift: the README stays a short front page, every relative link of
//! the README and the book resolves (files and the headings they point at), and the
//! book's crate table and dependency diagram are what `cargo metadata` says
//! (`UPDATE_DOCS=1 cargo test -p convey-tests --test docs` rewrites them).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::workspace_root;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The README and every chapter of the book.
fn documents() -> Vec<PathBuf> {
    let root = workspace_root();
    let mut docs = vec![root.join("README.md")];
    let mut chapters: Vec<PathBuf> = std::fs::read_dir(root.join("docs/src"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    chapters.sort();
    docs.extend(chapters);
    docs
}

/// Lines outside fenced code blocks.
fn prose(text: &str) -> Vec<&str> {
    let mut fenced = false;
    text.lines()
        .filter(|line| {
            if line.starts_with("```") {
                fenced = !fenced;
                return false;
            }
            !fenced
        })
        .collect()
}

/// mdBook's id of a heading: lower case, spaces to `-`, other punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn headings(path: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    prose(&text)
        .into_iter()
        .filter_map(|l| l.strip_prefix('#'))
        .map(|l| slug(l.trim_start_matches('#')))
        .collect()
}

/// The `](target)` links of a document's prose.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in prose(text) {
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            rest = &rest[at + 2..];
            if let Some(end) = rest.find(')') {
                out.push(rest[..end].to_string());
                rest = &rest[end..];
            }
        }
    }
    out
}

#[test]
fn the_readme_is_a_front_page() {
    let text = std::fs::read_to_string(workspace_root().join("README.md")).unwrap();
    let lines = text.lines().count();
    assert!(lines <= 200, "the README has {lines} lines (at most 200)");
    for part in [
        "bash tools/demo.sh",
        "bash .ci/run",
        "<!-- quick-start",
        "docs/src/",
    ] {
        assert!(text.contains(part), "the README lacks {part:?}");
    }
}

#[test]
fn every_relative_link_resolves() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        for link in links(&text) {
            if link.starts_with("http://") || link.starts_with("https://") {
                continue;
            }
            let (file, anchor) = link.split_once('#').unwrap_or((&link, ""));
            let target = if file.is_empty() {
                doc.clone()
            } else {
                doc.parent().unwrap().join(file)
            };
            checked += 1;
            if !target.exists() {
                broken.push(format!("{}: {link} (no such file)", doc.display()));
            } else if !anchor.is_empty() && !headings(&target).contains(anchor) {
                broken.push(format!("{}: {link} (no such heading)", doc.display()));
            }
        }
    }
    eprintln!("{checked} relative links checked");
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    // Every chapter is in the book's table of contents.
    let summary = std::fs::read_to_string(workspace_root().join("docs/src/SUMMARY.md")).unwrap();
    for doc in documents().iter().skip(1) {
        let name = doc.file_name().unwrap().to_str().unwrap();
        assert!(
            name == "SUMMARY.md" || summary.contains(&format!("({name})")),
            "{name} is not in SUMMARY.md"
        );
    }
}

/// Outside crates worth naming in the diagram: the heavy or defining ones.
const NOTABLE: [&str; 16] = [
    "zenoh",
    "rerun",
    "tokio",
    "clarabel",
    "nalgebra",
    "plotters",
    "statrs",
    "rayon",
    "gilrs",
    "crossterm",
    "mcap",
    "triple_buffer",
    "urdf-rs",
    "rand",
    "indicatif",
    "xxhash-rust",
];

/// The crate table and the diagram, from `cargo metadata`.
fn generated() -> (String, String) {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(workspace_root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).unwrap();
    let root = PathBuf::from(meta["workspace_root"].as_str().unwrap());
    let mut crates = BTreeMap::new();
    for p in meta["packages"].as_array().unwrap() {
        let dir = Path::new(p["manifest_path"].as_str().unwrap())
            .parent()
            .unwrap()
            .strip_prefix(&root)
            .unwrap()
            .display()
            .to_string();
        let name = p["name"].as_str().unwrap().to_string();
        let normal = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null());
        let (mut ours, mut outside): (Vec<String>, Vec<String>) = (Vec::new(), Vec::new());
        for d in normal {
            let dep = d["name"].as_str().unwrap().to_string();
            if d["path"].is_string() {
                ours.push(dep);
            } else if NOTABLE.contains(&dep.as_str()) {
                outside.push(dep);
            }
        }
        ours.sort();
        outside.sort();
        let what = p["description"].as_str().unwrap_or("").to_string();
        crates.insert(dir, (name, what, ours, outside));
    }
    let mut table = String::from("| path | crate | what |\n|---|---|---|\n");
    let mut diagram = String::from("```text\n");
    for (dir, (name, what, ours, outside)) in &crates {
        table.push_str(&format!("| `{dir}/` | `{name}` | {what} |\n"));
        let mut line = format!("{name:<24}");
        if !ours.is_empty() {
            line.push_str(&format!(" ─▶ {}", ours.join("  ")));
        }
        if !outside.is_empty() {
            line.push_str(&format!("   [{}]", outside.join(" ")));
        }
        diagram.push_str(line.trim_end());
        diagram.push('\n');
    }
    diagram.push_str("```\n");
    (table, diagram)
}

/// Replaces what stands between `<!-- begin NAME -->` and `<!-- end NAME -->`.
fn splice(text: &str, name: &str, content: &str) -> Option<String> {
    let begin = format!("<!-- begin {name}");
    let end = format!("<!-- end {name} -->");
    let start = text.find(&begin)?;
    let body = start + text[start..].find('\n')? + 1;
    let stop = text.find(&end)?;
    (stop >= body).then(|| format!("{}{content}{}", &text[..body], &text[stop..]))
}

#[test]
fn the_crate_table_and_the_diagram_are_what_cargo_metadata_says() {
    let path = workspace_root().join("docs/src/architecture.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let (table, diagram) = generated();
    let fresh = splice(&text, "crates", &table)
        .and_then(|t| splice(&t, "uses", &diagram))
        .expect("architecture.md lacks its <!-- begin crates/uses --> markers");
    if std::env::var_os("UPDATE_DOCS").is_some() {
        std::fs::write(&path, &fresh).unwrap();
        return;
    }
    assert!(
        fresh == text,
        "docs/src/architecture.md is not what cargo metadata says; regenerate it with \
         UPDATE_DOCS=1 cargo test -p convey-tests --test docs"
    );
}
