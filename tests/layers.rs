//! The rooms of `src/` (its top-level modules) import only from rooms of lower layers, as
//! the table under "## Layers" in ARCHITECTURE.md draws them: so no import runs up a layer
//! and no two rooms import each other. A room missing from the table, or named there but
//! absent, fails too, so the table stays the map of the code.
//!
//! An import is a `crate::<room>` path, or a room in a `crate::{...}` group, outside
//! comments. Unit tests (a `tests.rs` file, and a `#[cfg(test)] mod tests` at a file's end)
//! may use higher rooms as fixtures: the export layer's tests drive real FMUs. `main.rs`
//! (the command line) sits above every room.

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The layer of each room, from ARCHITECTURE.md's table: `| 0 | `a`, `b` | ... |`.
fn layers() -> BTreeMap<String, usize> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let section = text
        .split("\n## Layers\n")
        .nth(1)
        .expect("ARCHITECTURE.md has a '## Layers' section");
    let section = section.split("\n## ").next().unwrap();
    let mut layers = BTreeMap::new();
    for line in section.lines().filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let Ok(layer) = cells[1].parse::<usize>() else {
            continue; // the header and its rule
        };
        for room in cells[2].split(',') {
            let room = room.trim().trim_matches('`');
            let before = layers.insert(room.to_string(), layer);
            assert!(
                before.is_none(),
                "ARCHITECTURE.md: room '{room}' is in two layers"
            );
        }
    }
    assert!(
        !layers.is_empty(),
        "ARCHITECTURE.md: the layer table has no rows"
    );
    layers
}

/// The rooms of `src/`: each directory and each file but lib.rs and main.rs.
fn rooms() -> Vec<String> {
    let mut rooms: Vec<String> = std::fs::read_dir(root().join("src"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter_map(|p| {
            let name = p.file_stem()?.to_str()?.to_string();
            let is_room = p.is_dir() || p.extension().is_some_and(|e| e == "rs");
            (is_room && name != "lib" && name != "main").then_some(name)
        })
        .collect();
    rooms.sort();
    rooms
}

/// The rooms a file's code names as `crate::<room>` or in a group `crate::{<room>::..,
/// <room>}` over any number of lines (comments and a trailing test module left out), with
/// the line of the first mention.
fn imports(text: &str) -> Vec<(String, usize)> {
    let code = match text.find("#[cfg(test)]\nmod tests {") {
        Some(i) => &text[..i],
        None => text,
    };
    // Comments out, lines kept: a byte's line is the count of newlines before it.
    let code: String = code
        .lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n");
    let line_of = |at: usize| code[..at].matches('\n').count() + 1;
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut found: Vec<(String, usize)> = Vec::new();
    let mut add = |room: String, at: usize| {
        if !room.is_empty() && !found.iter().any(|(r, _)| *r == room) {
            found.push((room, line_of(at)));
        }
    };
    let mut from = 0;
    while let Some(i) = code[from..].find("crate::") {
        let start = from + i + "crate::".len();
        from = start;
        if !code[start..].starts_with('{') {
            add(ident(&code[start..]), start);
            continue;
        }
        // A group: the first segment of each of its top-level items.
        let mut depth = 0;
        let mut item = start + 1;
        for (k, c) in code[start..].char_indices() {
            let at = start + k;
            match c {
                '{' => depth += 1,
                '}' | ',' if depth == 1 => {
                    let text = &code[item..at];
                    let lead = text.len() - text.trim_start().len();
                    add(ident(text.trim_start()), item + lead);
                    item = at + 1;
                    if c == '}' {
                        break;
                    }
                }
                '}' => depth -= 1,
                _ => {}
            }
        }
    }
    found
}

#[test]
fn the_layer_table_names_every_room_and_only_rooms() {
    let layers = layers();
    let rooms = rooms();
    let missing: Vec<&String> = rooms.iter().filter(|r| !layers.contains_key(*r)).collect();
    let absent: Vec<&String> = layers.keys().filter(|r| !rooms.contains(r)).collect();
    assert!(
        missing.is_empty() && absent.is_empty(),
        "ARCHITECTURE.md's layer table: rooms of src/ not in it: {missing:?}; rooms in it not in \
         src/: {absent:?}"
    );
}

#[test]
fn no_room_imports_from_its_own_layer_or_above() {
    let layers = layers();
    let src = root().join("src");
    let mut all: Vec<PathBuf> = common::files_under(&src)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    all.sort();
    let mut wrong = Vec::new();
    for path in &all {
        let relative = path.strip_prefix(&src).unwrap();
        let room = relative
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        let is_test = path.file_name().is_some_and(|n| n == "tests.rs");
        if room == "lib" || room == "main" || is_test {
            continue;
        }
        let own = layers[&room];
        let text = std::fs::read_to_string(path).unwrap();
        for (to, line) in imports(&text) {
            if to == room {
                continue;
            }
            let Some(&theirs) = layers.get(&to) else {
                wrong.push(format!(
                    "src/{}:{line}: crate::{to} is no room",
                    relative.display()
                ));
                continue;
            };
            if theirs >= own {
                wrong.push(format!(
                    "src/{}:{line}: {room} (layer {own}) imports {to} (layer {theirs})",
                    relative.display()
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports that run up or across:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_checker_sees_an_import_and_skips_comments_and_tests() {
    let text = "use crate::master::Simulation;\n// crate::sweep in a comment\nfn f() { \
                crate::output::write_text(); }\n#[cfg(test)]\nmod tests {\n use crate::sweep;\n}\n";
    let found: Vec<String> = imports(text).into_iter().map(|(r, _)| r).collect();
    assert_eq!(found, ["master", "output"]);
    // A group, over lines too, names each of its rooms, at the line of each.
    let text =
        "use crate::{\n    master::{Options, Simulation},\n    output::RowSink, sweep,\n};\n";
    assert_eq!(
        imports(text),
        [
            ("master".to_string(), 2),
            ("output".to_string(), 3),
            ("sweep".to_string(), 3)
        ]
    );
}
