//! The docs cannot drift: the README stays a short front page, every relative link of
//! the README and the book resolves (files and the headings they point at), and the
//! book's crate table and dependency diagram are what `cargo metadata` says
//! (`UPDATE_DOCS=1 cargo test -p convey-tests --test docs` rewrites them), and the
//! troubleshooting chapter quotes messages the programs really print.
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

/// The lines with a string literal of the programs' Rust sources (not this test
/// crate's, which quotes messages to check them), a literal's line continuations (`\`
/// then a newline and indentation) joined as the compiler joins them.
fn source_text() -> String {
    fn walk(dir: &Path, out: &mut String) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy();
            if path.is_dir() {
                if name != "target"
                    && !name.starts_with('.')
                    && path != workspace_root().join("tests")
                {
                    walk(&path, out);
                }
            } else if name.ends_with(".rs") {
                let text = std::fs::read_to_string(&path).unwrap();
                let mut joined = String::new();
                let mut pieces = text.split("\\\n");
                joined.push_str(pieces.next().unwrap_or_default());
                for piece in pieces {
                    joined.push_str(piece.trim_start());
                }
                for line in joined.lines().filter(|l| l.contains('"')) {
                    out.push_str(line.trim());
                    out.push('\n');
                }
            }
        }
    }
    let mut out = String::new();
    walk(&workspace_root(), &mut out);
    out
}

/// The messages the troubleshooting chapter quotes: each entry's heading, `**`…`**`
/// opening a paragraph, its code spans joined across line breaks.
fn quoted_messages(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut paragraph = String::new();
    for line in prose(text).into_iter().chain([""]) {
        if line.trim().is_empty() {
            if let Some(heading) = paragraph.strip_prefix("**`")
                && let Some(end) = heading.find("`**")
            {
                out.push(heading[..end].to_string());
            }
            paragraph.clear();
        } else {
            if !paragraph.is_empty() {
                paragraph.push(' ');
            }
            paragraph.push_str(line.trim());
        }
    }
    out
}

/// The share of `message`'s characters that lie in a run of at least `run` characters
/// found in `source`.
fn covered(message: &str, source: &str, run: usize) -> f64 {
    let chars: Vec<char> = message.chars().collect();
    let mut hit = vec![false; chars.len()];
    for start in 0..chars.len().saturating_sub(run - 1) {
        let window: String = chars[start..start + run].iter().collect();
        if source.contains(&window) {
            hit[start..start + run].iter_mut().for_each(|h| *h = true);
        }
    }
    hit.iter().filter(|h| **h).count() as f64 / chars.len().max(1) as f64
}

/// Messages mostly in a dependency's words (clap, serde, zenoh, the OS), not convey's.
const FROM_DEPENDENCIES: [&str; 4] = [
    "ERROR Received Data for unknown expr_id: 2",
    "starting the MCAP bag: bag runs/x.mcap: Permission denied (os error 13)",
    "unknown field `layuot`, expected one of …",
    "the argument '--robots <ID,...>' cannot be used with '--robot-id <ROBOT_ID>'",
];

#[test]
fn the_troubleshooting_chapter_quotes_messages_the_programs_print() {
    let chapter =
        std::fs::read_to_string(workspace_root().join("docs/src/troubleshooting.md")).unwrap();
    let source = source_text();
    let messages = quoted_messages(&chapter);
    assert!(messages.len() >= 20, "{messages:#?}");
    // A message is found when half of it or more is in the source in runs of 12 characters or
    // more: the rest are the values filled in (a robot id, a path, an OS error).
    const RUN: usize = 12;
    let stale: Vec<(&String, f64)> = messages
        .iter()
        .filter(|m| !FROM_DEPENDENCIES.contains(&m.as_str()))
        .map(|m| (m, covered(m, &source, RUN)))
        .filter(|(_, share)| *share < 0.5)
        .collect();
    assert!(
        stale.is_empty(),
        "the troubleshooting chapter quotes messages no program prints (reword them as \
         the program does, or list a dependency's in FROM_DEPENDENCIES): {stale:#?}"
    );
}
