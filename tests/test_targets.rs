//! Every file directly in `tests/` is built: Cargo.toml turns off cargo's discovery of test
//! targets (`autotests = false`) so that most files share a binary, and then a file that is
//! neither a `[[test]]` target nor a `#[path]` module of one would never run, silently.
//! Each file is in exactly one place.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `[[test]]` targets of Cargo.toml: name -> file under the repository.
fn targets() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let manifest: toml::Table = text.parse().unwrap();
    let tests = manifest["test"]
        .as_array()
        .expect("[[test]] targets in Cargo.toml");
    tests
        .iter()
        .map(|t| {
            let name = t["name"].as_str().unwrap().to_string();
            let path = t
                .get("path")
                .and_then(|p| p.as_str())
                .map(str::to_string)
                .unwrap_or_else(|| format!("tests/{name}.rs"));
            (name, path)
        })
        .collect()
}

/// The test files a target includes as `#[path = "x.rs"] mod x;` (helpers under
/// `tests/common/` included the same way are not test files).
fn modules(target: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(target).unwrap();
    text.lines()
        .filter_map(|l| l.trim().strip_prefix("#[path = \"")?.strip_suffix("\"]"))
        .filter(|p| !p.contains('/'))
        .map(|p| format!("tests/{p}"))
        .collect()
}

#[test]
fn every_test_file_is_a_target_or_a_module_of_one_and_only_one() {
    let mut owner: BTreeMap<String, String> = BTreeMap::new();
    let mut claim = |file: String, by: String| {
        if let Some(first) = owner.insert(file.clone(), by.clone()) {
            panic!("{file} is built twice: by {first} and by {by}");
        }
    };
    for (name, path) in targets() {
        assert!(
            root().join(&path).is_file(),
            "[[test]] {name}: no file {path}"
        );
        for module in modules(&root().join(&path)) {
            assert!(
                root().join(&module).is_file(),
                "{path} includes {module}, which does not exist"
            );
            claim(module, format!("{path} (a module)"));
        }
        claim(path, format!("[[test]] {name}"));
    }
    let mut files: Vec<String> = std::fs::read_dir(root().join("tests"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .map(|p| format!("tests/{}", p.file_name().unwrap().to_string_lossy()))
        .collect();
    files.sort();
    let missing: Vec<&String> = files.iter().filter(|f| !owner.contains_key(*f)).collect();
    assert!(
        missing.is_empty(),
        "never built (add each to a [[test]] in Cargo.toml or as a module of tests/fmus.rs, \
         ssp.rs, master.rs or repository.rs): {missing:?}"
    );
    // The modules are plain test files, not aggregators of their own.
    for (file, by) in &owner {
        if by.ends_with("(a module)") {
            assert!(
                modules(&root().join(file)).is_empty(),
                "{file} is a module of a target and includes modules itself"
            );
        }
    }
}
