//! The records of docs/compatibility.md from the Rust tests: a test that ran an importer or
//! checker on the FMUs calls [`record`] after its last assertion, so a record means the test
//! passed. The format and the page are scripts/compatibility.py's; each record is a file of
//! its own in `<target>/compatibility/runs/`, as the Python tests write them.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::Path;
use std::process::Command;

/// One passed run: who ran what on which FMUs or systems. `test` is the test file
/// (`file!()`), `subjects` model names or `<system>.ssp`.
pub struct Record<'a> {
    pub importer: &'a str,
    pub version: &'a str,
    pub interface: &'a str,
    pub platform: &'a str,
    pub check: &'a str,
    pub test: &'a str,
}

pub fn record<S: AsRef<str>>(r: &Record, subjects: impl IntoIterator<Item = S>) {
    let dir = diffdrive::package::target_dir().join("compatibility/runs");
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for subject in subjects {
        let json = serde_json::json!({
            "importer": r.importer,
            "version": r.version,
            "interface": r.interface,
            "platform": r.platform,
            "check": r.check,
            "subject": subject.as_ref(),
            "test": r.test,
        });
        // Named by its content: the test files sharing a binary each have their own copy
        // of this module, so a counter would not be unique, and a record written twice is
        // one record.
        let text = json.to_string();
        let mut hasher = DefaultHasher::new();
        text.hash(&mut hasher);
        let name = format!("rust-{}-{:016x}.json", std::process::id(), hasher.finish());
        let tmp = dir.join(format!("{name}.tmp"));
        std::fs::write(&tmp, format!("{text}\n")).unwrap();
        std::fs::rename(&tmp, dir.join(name)).unwrap();
    }
}

/// The version of a crate in Cargo.lock (the one the tests were built with).
pub fn locked_version(krate: &str) -> String {
    let lock = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.lock");
    let text = std::fs::read_to_string(&lock).unwrap();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if line == format!("name = \"{krate}\"") {
            let version = lines.next().and_then(|l| l.strip_prefix("version = \""));
            return version.unwrap().trim_end_matches('"').to_string();
        }
    }
    panic!("{krate} is not in {}", lock.display())
}

/// The first version-like word of `program --version` (`wine-8.0 (Debian ...)` gives 8.0,
/// `valgrind-3.19.0` gives 3.19.0): the upstream release, not the distribution's build.
pub fn tool_version(program: &Path) -> String {
    let out = Command::new(program)
        .arg("--version")
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", program.display()));
    let text = String::from_utf8_lossy(&out.stdout);
    let word = text.split_whitespace().next().unwrap_or_default();
    let version = word.rsplit('-').next().unwrap_or_default();
    assert!(
        version.starts_with(|c: char| c.is_ascii_digit()),
        "{}: no version in {text:?}",
        program.display()
    );
    version.to_string()
}
