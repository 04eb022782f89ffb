//! The layout tree of ARCHITECTURE.md (the first fenced block under "## Layout") names only
//! what exists: each entry, nested by its indentation (two spaces a level), is a path of
//! the repository, and each file name with a code extension (`.rs`, `.py`, `.sh`, `.c`)
//! in a directory's description is a file somewhere under that directory (or, written
//! with a folder, a path from the root or from that directory). A pattern entry
//! (`fmu/<crate>/`) names a directory with at least one entry.

mod common;

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The layout block's lines with their line numbers in the file.
fn layout() -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let start = text
        .lines()
        .position(|l| l == "## Layout")
        .expect("ARCHITECTURE.md has a '## Layout' section");
    let mut lines = text.lines().enumerate().skip(start + 1);
    lines
        .by_ref()
        .find(|(_, l)| l.starts_with("```"))
        .expect("a fenced block under '## Layout'");
    lines
        .take_while(|(_, l)| !l.starts_with("```"))
        .map(|(n, l)| (n + 1, l.to_string()))
        .collect()
}

/// An entry of the tree: (depth, name, description) for a line that starts one; the
/// description column is wider than any entry's indentation.
fn entry(line: &str) -> Option<(usize, &str, &str)> {
    let indent = line.len() - line.trim_start().len();
    if indent >= 12 || line.trim().is_empty() {
        return None;
    }
    let rest = line.trim_start();
    let name = rest.split_whitespace().next()?;
    Some((indent / 2, name, rest[name.len()..].trim()))
}

/// The file names with a code extension that a description mentions.
fn code_files(text: &str) -> Vec<String> {
    text.split(|c: char| !(c.is_ascii_alphanumeric() || "_.-/".contains(c)))
        .map(|w| w.trim_end_matches('.'))
        .filter(|w| {
            let ext = w.rsplit_once('.').map(|(_, e)| e);
            matches!(ext, Some("rs" | "py" | "sh" | "c")) && !w.starts_with('.')
        })
        .map(str::to_string)
        .collect()
}

#[test]
fn the_layout_tree_names_only_what_exists() {
    let lines = layout();
    assert!(lines.len() > 20, "the layout block is nearly empty");
    let mut stack: Vec<String> = Vec::new();
    // Each directory entry: its path, line and description (continuation lines included).
    let mut described: Vec<(PathBuf, usize, String)> = Vec::new();
    let mut in_directory = false;
    let mut wrong = Vec::new();
    for (n, line) in &lines {
        let Some((depth, name, description)) = entry(line) else {
            if in_directory {
                described.last_mut().unwrap().2.push_str(line);
            }
            continue;
        };
        stack.truncate(depth);
        stack.push(name.trim_end_matches('/').to_string());
        let path: PathBuf = stack.iter().collect();
        in_directory = false;
        if name.contains('<') {
            let parent = root().join(path.parent().unwrap_or(Path::new("")));
            let has_one = std::fs::read_dir(&parent).is_ok_and(|mut d| d.next().is_some());
            if !has_one {
                wrong.push(format!(
                    "ARCHITECTURE.md:{n}: {} has no entries",
                    parent.display()
                ));
            }
            continue;
        }
        if !root().join(&path).exists() {
            wrong.push(format!(
                "ARCHITECTURE.md:{n}: {} does not exist",
                path.display()
            ));
        }
        if name.ends_with('/') {
            in_directory = true;
            described.push((path, *n, description.to_string()));
        }
    }
    for (dir, n, text) in &described {
        let present: Vec<String> = common::files_under(&root().join(dir))
            .iter()
            .filter_map(|p| Some(p.file_name()?.to_str()?.to_string()))
            .collect();
        for f in code_files(text) {
            // A mention with a folder is a path from the root or from `dir`; a bare name is
            // a file anywhere under `dir`.
            let found = if f.contains('/') {
                root().join(&f).exists() || root().join(dir).join(&f).exists()
            } else {
                present.contains(&f)
            };
            if !found {
                wrong.push(format!(
                    "ARCHITECTURE.md:{n}: the description of {}/ names {f}, which is not under it",
                    dir.display()
                ));
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_reader_of_the_tree_sees_entries_and_mentions() {
    assert_eq!(
        entry("  master/           the execution: load.rs"),
        Some((1, "master/", "the execution: load.rs"))
    );
    assert_eq!(entry("                    continued text plan.rs"), None);
    assert_eq!(
        code_files("load.rs (instances), plan.rs. and scripts/fuzz.sh; not .cargo"),
        ["load.rs", "plan.rs", "scripts/fuzz.sh"]
    );
}
