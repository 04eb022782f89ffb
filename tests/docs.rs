//! The documentation against the code it describes: README.md, ARCHITECTURE.md and
//! docs/*.md.
//!
//! - `help_blocks_match_the_cli`: every `diffdrive ... --help` (the tool's, each
//!   subcommand's and each subcommand's subcommand's, as the help lists them) is held
//!   verbatim in exactly one page, in a fenced block between the lines
//!   `<!-- diffdrive CMD --help -->` and `<!-- end -->`; a block that differs from the
//!   output fails with a line diff. Lines are compared without trailing whitespace.
//!   `DIFFDRIVE_BLESS=1 cargo test --release --test docs` rewrites the blocks instead.
//!   The help does not depend on the terminal's width (clap wraps only with its
//!   `wrap_help` feature, which the project leaves off); the test checks that too.
//! - `paths_named_in_the_docs_exist` and `rust_paths_named_in_the_docs_resolve`: the
//!   names in backticks (inline code, and the command words of ```sh blocks before any
//!   `#`) that name something of the repository.
//!
//! What counts as a name, word by word (a span is split at white space; leading `(`
//! and quotes and trailing `.,;:)` and quotes are dropped):
//!
//! - Skipped: a word with `<`, `>`, `*`, `{`, `}`, `$`, `|` or `...` (a pattern or
//!   placeholder), one starting with `/`, `~` or `http`, and one under a path the
//!   repository's .gitignore anchors at its root (`/target`, `/results`, `/.venv`,
//!   `/python/diffdrive/data/`, ...: generated, absent on a fresh clone).
//! - A repository path: a word with `/` whose first component is an entry of the
//!   repository's top level (`src/`, `tests/`, `.ci/`, ...), else a directory of `src/`
//!   (`fmi2/instance/`), else an entry of `python/` (`diffdrive/_sweep.py`); it must
//!   exist there. A word with `/` whose first component is none of these is not the
//!   repository's (`binaries/linux64/`, `resources/`, `lib/rustlib`). A bare file name
//!   is checked when it is a Rust source (`machine.rs`: some file of the repository has
//!   that name) or a top-level file (`Cargo.toml`, `README.md`: a capitalised stem and
//!   the extension `md`, `toml` or `lock`; it must be at the top level).
//! - A Rust path: a word with `::` of identifiers, after dropping what follows a `(`,
//!   a trailing `!`, turbofish groups `::<...>` and a leading `crate::` or
//!   `diffdrive::`. External ones are skipped: a first segment `std`, `core`, `alloc`,
//!   `clippy` (lint names), a dependency of Cargo.toml or python/Cargo.toml (`anyhow::`,
//!   `clap::`), or a foreign type of `EXTERNAL_TYPES` (`Box::from_raw`). The
//!   segments then name modules as long as they can (from the crate root, or from any
//!   module of the crate by its own name: `ffi::guard` for `fmi2::ffi::guard`), a module
//!   being `src/<path>.rs`, `src/<path>/mod.rs` or an inline `mod` in its parent's
//!   files; the next segment must be an item (`fn`, `struct`, `enum`, `trait`, `type`,
//!   `const`, `static`, `mod`, `union`, `macro_rules!`) defined in that module's files
//!   (its file, or every file of its directory), or, for a first segment that is a type
//!   (`Simulation::run`), a type defined in src/ or python/src/; a segment after a type
//!   must be one of its methods, associated items, fields or variants (in the files that
//!   define or `impl` it). What is left as one segment (`diffdrive::export_fmu!`,
//!   `entry::<Type>`) is found in any file of src/ (`#[macro_export]` puts a macro at the
//!   crate root).
//!
//! Each failure names the file, the line and the word.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Types of std and PyO3 the docs name as `Type::item`.
const EXTERNAL_TYPES: &[&str] = &["Box", "Vec", "String", "Option", "Result", "Python"];

const END_MARKER: &str = "<!-- end -->";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md, ARCHITECTURE.md and docs/*.md, relative to the root.
fn doc_files() -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md"), PathBuf::from("ARCHITECTURE.md")];
    let mut pages: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/ is readable")
        .map(|e| e.expect("a docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .map(|p| p.strip_prefix(root()).unwrap().to_path_buf())
        .collect();
    pages.sort();
    files.extend(pages);
    files
}

fn read(rel: &Path) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{}: {e}", rel.display()))
}

// ---------------------------------------------------------------------------------------
// The help blocks

/// `diffdrive ARGS --help` with the terminal `columns` wide; trailing white space of each
/// line and trailing empty lines dropped.
fn help_at(args: &[&str], columns: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .args(args)
        .arg("--help")
        .env("COLUMNS", columns)
        .env_remove("LINES")
        .output()
        .expect("the diffdrive binary runs");
    assert!(
        out.status.success(),
        "diffdrive {} --help failed: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    normalise(&String::from_utf8(out.stdout).expect("the help is UTF-8"))
}

fn normalise(text: &str) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim_end).collect();
    let mut text = lines.join("\n");
    text.truncate(text.trim_end().len());
    text
}

/// The subcommands a help text lists under `Commands:` (without `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| *l != "Commands:")
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// Every command line whose help the docs hold ("" the tool's own), with its help.
fn every_help() -> BTreeMap<String, String> {
    let mut helps = BTreeMap::new();
    let mut queue = vec![String::new()];
    while let Some(cmd) = queue.pop() {
        let args: Vec<&str> = cmd.split_whitespace().collect();
        let help = help_at(&args, "60");
        let wide = help_at(&args, "250");
        assert_eq!(
            help,
            wide,
            "{} depends on the terminal's width (clap's wrap_help feature?)",
            command_line(&cmd)
        );
        for sub in subcommands(&help) {
            queue.push(format!("{cmd} {sub}").trim().to_string());
        }
        helps.insert(cmd, help);
    }
    helps
}

struct HelpBlock {
    file: PathBuf,
    /// 1-based line of the opening marker.
    line: usize,
    cmd: String,
    /// Whether one ```text fence is all that lies between the marker lines.
    fenced: bool,
    /// The lines between the fences.
    body: String,
    /// Byte range of what lies between the marker lines (the fenced block).
    inner: std::ops::Range<usize>,
}

/// `diffdrive CMD --help` as the docs write it.
fn command_line(cmd: &str) -> String {
    if cmd.is_empty() {
        "diffdrive --help".into()
    } else {
        format!("diffdrive {cmd} --help")
    }
}

/// The command of an opening marker line, `<!-- diffdrive train fit --help -->`.
fn marker_command(line: &str) -> Option<String> {
    let inner = line
        .trim()
        .strip_prefix("<!--")?
        .strip_suffix("-->")?
        .trim();
    let words: Vec<&str> = inner.split_whitespace().collect();
    match words.as_slice() {
        ["diffdrive", mid @ .., "--help"] => Some(mid.join(" ")),
        _ => None,
    }
}

fn help_blocks(file: &Path, text: &str, problems: &mut Vec<String>) -> Vec<HelpBlock> {
    let mut blocks = Vec::new();
    let mut offset = 0;
    let mut lines = Vec::new();
    for l in text.split_inclusive('\n') {
        lines.push((offset, l));
        offset += l.len();
    }
    let mut i = 0;
    while i < lines.len() {
        let (_, l) = lines[i];
        let Some(cmd) = marker_command(l) else {
            i += 1;
            continue;
        };
        let start = i;
        let Some(end) = (start + 1..lines.len()).find(|&k| lines[k].1.trim() == END_MARKER) else {
            problems.push(format!(
                "{}:{}: `{}` has no {END_MARKER} line",
                file.display(),
                start + 1,
                command_line(&cmd)
            ));
            break;
        };
        let inside: Vec<&str> = lines[start + 1..end].iter().map(|(_, l)| *l).collect();
        let fenced = inside.len() >= 2
            && inside[0].trim_end() == "```text"
            && inside[inside.len() - 1].trim_end() == "```";
        let body = if fenced {
            normalise(&inside[1..inside.len() - 1].concat())
        } else {
            String::new()
        };
        blocks.push(HelpBlock {
            file: file.to_path_buf(),
            line: start + 1,
            cmd,
            fenced,
            body,
            inner: lines[start + 1].0..lines[end].0,
        });
        i = end + 1;
    }
    blocks
}

/// A line diff (longest common subsequence): `-` lines of the docs, `+` of the CLI.
fn line_diff(docs: &str, cli: &str) -> String {
    let a: Vec<&str> = docs.lines().collect();
    let b: Vec<&str> = cli.lines().collect();
    let mut lcs = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for i in (0..a.len()).rev() {
        for j in (0..b.len()).rev() {
            lcs[i][j] = if a[i] == b[j] {
                lcs[i + 1][j + 1] + 1
            } else {
                lcs[i + 1][j].max(lcs[i][j + 1])
            };
        }
    }
    let (mut i, mut j, mut out) = (0, 0, String::new());
    while i < a.len() || j < b.len() {
        if i < a.len() && j < b.len() && a[i] == b[j] {
            i += 1;
            j += 1;
        } else if i < a.len() && (j == b.len() || lcs[i + 1][j] >= lcs[i][j + 1]) {
            let _ = writeln!(out, "  - {}", a[i]);
            i += 1;
        } else {
            let _ = writeln!(out, "  + {}", b[j]);
            j += 1;
        }
    }
    out
}

#[test]
fn help_blocks_match_the_cli() {
    let helps = every_help();
    assert!(
        helps.contains_key("simulate") && helps.contains_key("train fit"),
        "the commands were not found in the help: {:?}",
        helps.keys()
    );
    let bless = std::env::var_os("DIFFDRIVE_BLESS").is_some_and(|v| v == "1");
    let mut problems = Vec::new();
    let mut held: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for file in doc_files() {
        let text = read(&file);
        let blocks = help_blocks(&file, &text, &mut problems);
        let mut blessed = text.clone();
        // From the last block back, so that the earlier ranges stay valid.
        for b in blocks.iter().rev() {
            let place = format!("{}:{}", b.file.display(), b.line);
            held.entry(b.cmd.clone()).or_default().push(place.clone());
            let Some(help) = helps.get(&b.cmd) else {
                problems.push(format!(
                    "{place}: `{}`: the CLI has no such command",
                    command_line(&b.cmd)
                ));
                continue;
            };
            if !b.fenced || &b.body != help {
                if bless {
                    blessed.replace_range(b.inner.clone(), &format!("```text\n{help}\n```\n"));
                } else if !b.fenced {
                    problems.push(format!(
                        "{place}: the block of `{}` is not one ```text fence \
                         (DIFFDRIVE_BLESS=1 writes it)",
                        command_line(&b.cmd)
                    ));
                } else {
                    problems.push(format!(
                        "{place}: the block differs from `{}` (- docs, + CLI; \
                         DIFFDRIVE_BLESS=1 rewrites it):\n{}",
                        command_line(&b.cmd),
                        line_diff(&b.body, help)
                    ));
                }
            }
        }
        if bless && blessed != text {
            std::fs::write(root().join(&file), blessed).expect("the page is writable");
            eprintln!("rewrote the help blocks of {}", file.display());
        }
    }
    for cmd in helps.keys() {
        match held.get(cmd).map(Vec::len) {
            Some(1) => {}
            None => problems.push(format!(
                "no page holds `{0}`: add the lines `<!-- {0} -->` and `{END_MARKER}` to the \
                 page that documents it, then run DIFFDRIVE_BLESS=1 cargo test --release \
                 --test docs",
                command_line(cmd)
            )),
            Some(_) => problems.push(format!(
                "`{}` is held in more than one place: {}",
                command_line(cmd),
                held[cmd].join(", ")
            )),
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

// ---------------------------------------------------------------------------------------
// Names in backticks

/// A word of the docs and where it stands.
struct Word {
    file: PathBuf,
    line: usize,
    text: String,
}

/// The words of inline code spans outside fences, and the command words of ```sh fences.
fn code_words(file: &Path, text: &str) -> Vec<Word> {
    let mut words = Vec::new();
    let mut prose = String::new();
    let mut fence: Option<String> = None;
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some(lang) = trimmed.strip_prefix("```") {
            fence = match fence {
                None => Some(lang.trim().to_string()),
                Some(_) => None,
            };
            prose.push('\n');
            continue;
        }
        match &fence {
            Some(lang) => {
                if lang == "sh" {
                    let command = line.split('#').next().unwrap_or("");
                    for w in command.split_whitespace() {
                        words.push(Word {
                            file: file.to_path_buf(),
                            line: n + 1,
                            text: w.to_string(),
                        });
                    }
                }
                prose.push('\n');
            }
            None => {
                prose.push_str(line);
                prose.push('\n');
            }
        }
    }
    // Inline code: a run of n backticks up to the next run of exactly n.
    let bytes = prose.as_bytes();
    let (mut i, mut line) = (0, 1);
    while i < bytes.len() {
        match bytes[i] {
            b'\n' => {
                line += 1;
                i += 1;
            }
            b'`' => {
                let run = bytes[i..].iter().take_while(|&&c| c == b'`').count();
                let start = i + run;
                let mut k = start;
                let mut close = None;
                while k < bytes.len() {
                    if bytes[k] == b'`' {
                        let r = bytes[k..].iter().take_while(|&&c| c == b'`').count();
                        if r == run {
                            close = Some(k);
                            break;
                        }
                        k += r;
                    } else {
                        k += 1;
                    }
                }
                let Some(close) = close else {
                    i = start;
                    continue;
                };
                for w in prose[start..close].split_whitespace() {
                    words.push(Word {
                        file: file.to_path_buf(),
                        line,
                        text: w.to_string(),
                    });
                }
                line += prose[start..close].matches('\n').count();
                i = close + run;
            }
            _ => i += 1,
        }
    }
    words
}

fn trim_word(w: &str) -> &str {
    w.trim_start_matches(['(', '"', '\''])
        .trim_end_matches(['.', ',', ';', ':', ')', '"', '\''])
}

fn is_pattern(w: &str) -> bool {
    w.contains(['<', '>', '*', '{', '}', '$', '|'])
        || w.contains("...")
        || w.starts_with(['/', '~'])
        || w.starts_with("http")
}

/// The root-anchored entries of .gitignore without wildcards: generated paths.
fn ignored_prefixes() -> Vec<String> {
    read(Path::new(".gitignore"))
        .lines()
        .filter_map(|l| l.trim().strip_prefix('/'))
        .filter(|l| !l.contains(['*', '?', '[']))
        .map(|l| l.trim_end_matches('/').to_string())
        .collect()
}

fn under(path: &str, prefix: &str) -> bool {
    path == prefix
        || path
            .strip_prefix(prefix)
            .is_some_and(|rest| rest.starts_with('/'))
}

/// Every file of the repository below `dir` (without .git and the ignored entries).
fn files_below(dir: &Path, ignored: &[String], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries {
        let path = e.expect("a directory entry").path();
        let rel = path
            .strip_prefix(root())
            .unwrap()
            .to_string_lossy()
            .into_owned();
        if rel == ".git" || ignored.iter().any(|p| under(&rel, p)) {
            continue;
        }
        if path.is_dir() {
            files_below(&path, ignored, out);
        } else {
            out.push(path);
        }
    }
}

/// Why a path word names nothing of the repository, or None when it is fine or not the
/// repository's.
fn path_problem(w: &str, ignored: &[String], file_names: &BTreeSet<String>) -> Option<String> {
    if w.contains("::") || is_pattern(w) {
        return None;
    }
    let root = root();
    if let Some((first, _)) = w.split_once('/') {
        if first.is_empty() || first == "." || first == ".." {
            return None;
        }
        let base = if root.join(first).exists() {
            if ignored.iter().any(|p| under(w.trim_end_matches('/'), p)) {
                return None;
            }
            root.clone()
        } else if root.join("src").join(first).is_dir() {
            root.join("src")
        } else if root.join("python").join(first).exists() {
            root.join("python")
        } else {
            return None;
        };
        let path = base.join(w);
        let exists = if w.ends_with('/') {
            path.is_dir()
        } else {
            path.exists()
        };
        return (!exists).then(|| {
            format!(
                "no such path: {}",
                path.strip_prefix(&root).unwrap().display()
            )
        });
    }
    let (stem, ext) = w.rsplit_once('.')?;
    if stem.is_empty()
        || !stem
            .chars()
            .all(|c| c.is_alphanumeric() || "_-.".contains(c))
    {
        return None;
    }
    if ext == "rs" {
        return (!file_names.contains(w)).then(|| format!("no Rust source is named {w}"));
    }
    if stem.starts_with(|c: char| c.is_ascii_uppercase()) && ["md", "toml", "lock"].contains(&ext) {
        return (!root.join(w).is_file()).then(|| format!("no top-level file {w}"));
    }
    None
}

#[test]
fn paths_named_in_the_docs_exist() {
    let ignored = ignored_prefixes();
    assert!(
        ignored.iter().any(|p| p == "target"),
        ".gitignore should anchor /target: {ignored:?}"
    );
    let mut files = Vec::new();
    files_below(&root(), &ignored, &mut files);
    let file_names: BTreeSet<String> = files
        .iter()
        .filter_map(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .collect();
    let mut problems = Vec::new();
    let mut checked = 0;
    for file in doc_files() {
        for w in code_words(&file, &read(&file)) {
            let t = trim_word(&w.text);
            if t.contains('/') || t.contains('.') {
                checked += 1;
            }
            if let Some(why) = path_problem(t, &ignored, &file_names) {
                problems.push(format!("{}:{}: `{t}`: {why}", w.file.display(), w.line));
            }
        }
    }
    assert!(checked > 100, "only {checked} path-like words found");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

// ---------------------------------------------------------------------------------------
// Rust paths

fn is_ident(s: &str) -> bool {
    !s.is_empty()
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !s.starts_with(|c: char| c.is_ascii_digit())
}

/// The identifier tokens of a line of code, comments dropped.
fn tokens(line: &str) -> Vec<&str> {
    let code = line.split("//").next().unwrap_or("");
    code.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|t| !t.is_empty())
        .collect()
}

const ITEM_KEYWORDS: &[&str] = &[
    "fn",
    "struct",
    "enum",
    "trait",
    "type",
    "const",
    "static",
    "mod",
    "union",
    "macro_rules",
];

struct Sources {
    /// Every .rs file of src/ and python/src/, with its text.
    files: BTreeMap<PathBuf, String>,
    external: BTreeSet<String>,
}

impl Sources {
    fn load() -> Sources {
        let mut paths = Vec::new();
        files_below(&root().join("src"), &[], &mut paths);
        files_below(&root().join("python/src"), &[], &mut paths);
        let files = paths
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == "rs"))
            .map(|p| {
                let text = std::fs::read_to_string(&p).unwrap();
                (p, text)
            })
            .collect();
        let mut external: BTreeSet<String> = ["std", "core", "alloc", "clippy"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for manifest in ["Cargo.toml", "python/Cargo.toml"] {
            let mut in_deps = false;
            for line in read(Path::new(manifest)).lines() {
                let line = line.trim();
                if line.starts_with('[') {
                    in_deps = line.ends_with("dependencies]");
                } else if in_deps && let Some((name, _)) = line.split_once('=') {
                    external.insert(name.trim().replace('-', "_"));
                }
            }
        }
        Sources { files, external }
    }

    fn defines(text: &str, name: &str) -> bool {
        text.lines().any(|l| {
            let t = tokens(l);
            t.windows(2)
                .any(|w| w[1] == name && ITEM_KEYWORDS.contains(&w[0]))
        })
    }

    fn defines_type(text: &str, name: &str) -> bool {
        text.lines().any(|l| {
            let t = tokens(l);
            t.windows(2).any(|w| {
                w[1] == name && ["struct", "enum", "trait", "type", "union"].contains(&w[0])
            })
        })
    }

    /// A method, associated item, field or variant `member` of the type `ty`.
    fn has_member(&self, ty: &str, member: &str) -> bool {
        self.files.values().any(|text| {
            let relevant = Self::defines_type(text, ty)
                || text.lines().any(|l| {
                    let t = tokens(l);
                    t.first() == Some(&"impl") && t.contains(&ty)
                        || t.starts_with(&["unsafe", "impl"]) && t.contains(&ty)
                });
            relevant
                && (Self::defines(text, member)
                    || text.lines().any(|l| {
                        let l = l.trim_start();
                        let l = l
                            .strip_prefix("pub(crate) ")
                            .or_else(|| l.strip_prefix("pub "))
                            .unwrap_or(l);
                        l.strip_prefix(member).is_some_and(|rest| {
                            let rest = rest.trim_start();
                            rest.is_empty()
                                || (rest.starts_with(':') && !rest.starts_with("::"))
                                || rest.starts_with([',', '(', '{', '='])
                        })
                    }))
        })
    }

    /// The files of the module at `src/<dir>` (its .rs file, or its directory's files).
    fn module_at(&self, dir: &Path) -> Option<Vec<PathBuf>> {
        let file = dir.with_extension("rs");
        if self.files.contains_key(&file) {
            return Some(vec![file]);
        }
        if self.files.contains_key(&dir.join("mod.rs")) {
            return Some(
                self.files
                    .keys()
                    .filter(|p| p.starts_with(dir))
                    .cloned()
                    .collect(),
            );
        }
        None
    }

    /// Every module whose own name is `name`: (its directory path, its files).
    fn modules_named(&self, name: &str) -> Vec<(PathBuf, Vec<PathBuf>)> {
        let mut found = Vec::new();
        for p in self.files.keys() {
            let dir = if p.file_name().is_some_and(|f| f == "mod.rs") {
                p.parent().unwrap().to_path_buf()
            } else {
                p.with_extension("")
            };
            if dir.file_name().is_some_and(|f| f == name)
                && let Some(files) = self.module_at(&dir)
            {
                found.push((dir.clone(), files));
            }
            if Self::inline_mod(&self.files[p], name) {
                found.push((dir.join(name), vec![p.clone()]));
            }
        }
        found
    }

    /// Whether `text` holds an inline `mod name { ... }`.
    fn inline_mod(text: &str, name: &str) -> bool {
        text.lines().any(|l| {
            let t = tokens(l);
            t.windows(2).any(|w| w == ["mod", name]) && l.trim_end().ends_with('{')
        })
    }

    /// The submodule `name` of the module at `dir` with `files`: a file module or an
    /// inline `mod name`.
    fn submodule(
        &self,
        dir: &Path,
        files: &[PathBuf],
        name: &str,
    ) -> Option<(PathBuf, Vec<PathBuf>)> {
        let sub = dir.join(name);
        if let Some(f) = self.module_at(&sub) {
            return Some((sub, f));
        }
        let inline = files.iter().any(|f| Self::inline_mod(&self.files[f], name));
        inline.then(|| (sub, files.to_vec()))
    }

    /// Why the Rust path `word` does not resolve, or None (also when it is not one).
    fn problem(&self, word: &str) -> Option<String> {
        let word = word.split('(').next().unwrap_or(word);
        if !word.contains("::") {
            return None;
        }
        let macro_call = word.ends_with('!');
        let mut path = word.trim_end_matches('!').to_string();
        // Turbofish groups: `Instance::<M>::new` is `Instance::new`.
        while let Some(start) = path.find("::<") {
            let mut depth = 0;
            let mut end = None;
            for (k, c) in path[start + 2..].char_indices() {
                match c {
                    '<' => depth += 1,
                    '>' => {
                        depth -= 1;
                        if depth == 0 {
                            end = Some(start + 2 + k + 1);
                            break;
                        }
                    }
                    _ => {}
                }
            }
            let end = end?;
            path.replace_range(start..end, "");
        }
        let mut segs: Vec<&str> = path.split("::").collect();
        if !segs.iter().all(|s| is_ident(s)) {
            return None;
        }
        if matches!(segs[0], "crate" | "diffdrive") {
            segs.remove(0);
        }
        let first = *segs.first()?;
        if self.external.contains(first) || EXTERNAL_TYPES.contains(&first) {
            return None;
        }
        if segs.len() == 1 {
            // `export_fmu!`, or what is left of `entry::<Type>`.
            let found = self.files.values().any(|t| Self::defines(t, first));
            let kind = if macro_call { "macro" } else { "item" };
            return (!found).then(|| format!("no {kind} {first} in src/"));
        }
        let src = root().join("src");
        // The modules, from the root or from a module of that name anywhere.
        let mut starts: Vec<(PathBuf, Vec<PathBuf>, usize)> = Vec::new();
        match self.module_at(&src.join(first)) {
            Some(files) => starts.push((src.join(first), files, 1)),
            None => starts.extend(
                self.modules_named(first)
                    .into_iter()
                    .map(|(d, f)| (d, f, 1)),
            ),
        }
        if starts.is_empty() {
            starts.push((src.clone(), vec![src.join("lib.rs")], 0));
        }
        let mut why = String::new();
        for (mut dir, mut files, mut i) in starts {
            while i < segs.len() {
                match self.submodule(&dir, &files, segs[i]) {
                    Some((d, f)) => {
                        dir = d;
                        files = f;
                        i += 1;
                    }
                    None => break,
                }
            }
            if i == segs.len() {
                return None;
            }
            let item = segs[i];
            let module = dir.strip_prefix(root()).unwrap().display().to_string();
            let defined = if i == 0 {
                self.files.values().any(|t| Self::defines_type(t, item))
            } else {
                files.iter().any(|f| Self::defines(&self.files[f], item))
            };
            if !defined {
                why = if i == 0 {
                    format!("{item} is no module of the crate and no type of src/")
                } else {
                    format!("no item {item} in {module}")
                };
                continue;
            }
            match segs.get(i + 1) {
                None => return None,
                Some(member) if self.has_member(item, member) => return None,
                Some(member) => why = format!("{item} has no {member}"),
            }
        }
        Some(why)
    }
}

#[test]
fn rust_paths_named_in_the_docs_resolve() {
    let sources = Sources::load();
    assert!(sources.external.contains("anyhow") && sources.external.contains("pyo3"));
    let mut problems = Vec::new();
    let mut checked = 0;
    for file in doc_files() {
        for w in code_words(&file, &read(&file)) {
            let t = trim_word(&w.text);
            if t.contains("::") {
                checked += 1;
            }
            if let Some(why) = sources.problem(t) {
                problems.push(format!("{}:{}: `{t}`: {why}", w.file.display(), w.line));
            }
        }
    }
    assert!(checked > 20, "only {checked} Rust paths found");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The rules on names the pages hold, one by one.
#[test]
fn the_rules_find_what_they_should() {
    let ignored = ignored_prefixes();
    let names: BTreeSet<String> = ["machine.rs".to_string()].into();
    assert!(path_problem("src/master/mod.rs", &ignored, &names).is_none());
    assert!(path_problem("src/integrator.rs", &ignored, &names).is_some());
    assert!(path_problem("fmi2/instance.rs", &ignored, &names).is_some());
    assert!(path_problem("fmi2/instance/", &ignored, &names).is_none());
    assert!(path_problem("target/fmu/WheelDrive.fmu", &ignored, &names).is_none());
    assert!(path_problem("binaries/linux64/x.so", &ignored, &names).is_none());
    assert!(path_problem("Cargo.toml", &ignored, &names).is_none());
    assert!(path_problem("ARCHITECTUR.md", &ignored, &names).is_some());
    assert!(path_problem("instance.rs", &ignored, &names).is_some());
    let s = Sources::load();
    for fine in [
        "master::Simulation",
        "fmi2::ffi::guard",
        "ffi::guard",
        "output::OutputFile",
        "Simulation::run",
        "Simulation::text_names",
        "fmi2::ffi::instantiate::<M>",
        "Instance::<M>::new",
        "cli::finite",
        "StepError::Discard",
        "diffdrive::export_fmu!",
        "anyhow::Context",
    ] {
        assert_eq!(s.problem(fine), None, "{fine}");
    }
    for stale in [
        "ffi::with",
        "ffi::with::<M>",
        "training::cli::values",
        "master::Simulaton",
        "Simulation::runn",
        "nosuchmodule::thing",
        "fmi2::ffi::nothing",
    ] {
        assert!(s.problem(stale).is_some(), "{stale} passed");
    }
}
