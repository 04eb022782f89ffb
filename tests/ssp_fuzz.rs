//! A seeded fuzzer of system archives: the shipped PI loop's `.ssp` mutated at the level of
//! its bytes, its entries (removed, respelled, turned into links, renamed out of the
//! archive), its `SystemStructure.ssd` (lines cut or repeated, attribute values replaced
//! by hostile ones, deep nesting, stray bytes) and its FMUs' descriptions, each run by
//! `diffdrive simulate` in a private TMPDIR. Whatever the mutation, the command must end
//! by itself with status 0 or 1 (never a signal, never a hang), say why when it fails, and
//! leave TMPDIR empty. The FMU binaries themselves are never changed: code that crashes
//! is the FMU's, not the master's to survive.
//!
//! `FUZZ_SYSTEMS` mutated systems (120 by default) from seed `FUZZ_SEED` (1);
//! `scripts/fuzz.sh` runs a longer campaign.

mod common;

use std::io::{Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::Rng;

/// A run of 10 steps takes milliseconds; a command alive after this has hung.
const TIME_LIMIT: Duration = Duration::from_secs(30);

/// Hostile attribute values.
const VALUES: &[&str] = &[
    "",
    "NaN",
    "1e309",
    "-1",
    "0",
    "../../../../etc/passwd",
    "/dev/zero",
    "%00",
    "%zz",
    "resources/../../x.fmu",
    "&#0;",
    "true",
    "9223372036854775808",
];

/// An archive as its entries: (name, bytes, stored as a symbolic link).
type Entries = Vec<(String, Vec<u8>, bool)>;

fn read_entries(bytes: &[u8]) -> Entries {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    (0..zip.len())
        .map(|i| {
            let mut e = zip.by_index(i).unwrap();
            let mut data = Vec::new();
            e.read_to_end(&mut data).unwrap();
            (e.name().to_string(), data, false)
        })
        .collect()
}

fn write_entries(entries: &Entries) -> Vec<u8> {
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default();
    let mut written = std::collections::HashSet::new();
    for (name, data, link) in entries {
        if !written.insert(name) {
            continue; // the writer refuses a name twice
        }
        if *link {
            zip.add_symlink(name, String::from_utf8_lossy(data), opts)
                .unwrap();
        } else {
            zip.start_file(name, opts).unwrap();
            zip.write_all(data).unwrap();
        }
    }
    zip.finish().unwrap().into_inner()
}

/// One attribute value of `xml`, picked at random, replaced by a hostile one.
fn replace_attribute(xml: &str, rng: &mut Rng) -> String {
    let quotes: Vec<usize> = xml.match_indices("=\"").map(|(i, _)| i + 2).collect();
    if quotes.is_empty() {
        return xml.to_string();
    }
    let start = *rng.pick(&quotes);
    let end = start + xml[start..].find('"').unwrap_or(0);
    let long = "x".repeat(100_000);
    let value = if rng.chance(0.1) {
        long.as_str()
    } else {
        *rng.pick(VALUES)
    };
    format!("{}{value}{}", &xml[..start], &xml[end..])
}

fn mutate_xml(xml: &str, rng: &mut Rng) -> String {
    if xml.is_empty() {
        return "<".to_string();
    }
    let lines: Vec<&str> = xml.lines().collect();
    match rng.below(5) {
        0 => {
            let i = rng.below(lines.len());
            let mut l = lines.clone();
            l.remove(i);
            l.join("\n")
        }
        1 => {
            let i = rng.below(lines.len());
            let mut l = lines.clone();
            l.insert(i, lines[i]);
            l.join("\n")
        }
        2 => replace_attribute(xml, rng),
        3 => {
            let n = [10, 70, 2000][rng.below(3)];
            xml.replacen(
                "<ssd:Elements>",
                &format!(
                    "<ssd:Elements>{}",
                    "<ssd:System name=\"n\"><ssd:Elements>".repeat(n)
                        + &"</ssd:Elements></ssd:System>".repeat(n)
                ),
                1,
            )
        }
        _ => {
            let mut bytes = xml.as_bytes().to_vec();
            let at = rng.below(bytes.len());
            let strays: [&[u8]; 6] = [b"<", b"&", b"\0", b"]]>", b"<!--", b"\xff"];
            let stray = *rng.pick(&strays);
            bytes.splice(at..at, stray.iter().copied());
            String::from_utf8_lossy(&bytes).into_owned()
        }
    }
}

/// The PI loop's archive with one to three mutations.
fn mutant(original: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut entries = read_entries(original);
    let mut raw: Option<Vec<u8>> = None;
    for _ in 0..1 + rng.below(3) {
        let i = rng.below(entries.len());
        match rng.below(9) {
            0 => {
                entries.remove(i);
                if entries.is_empty() {
                    break;
                }
            }
            1 => {
                let (name, data, link) = entries[i].clone();
                entries.push((format!("./{name}"), data, link));
            }
            2 => {
                let target = *rng.pick(&["/dev/zero", "/etc/passwd", "../x"]);
                entries[i].1 = target.as_bytes().to_vec();
                entries[i].2 = true;
            }
            3 => {
                let prefix = *rng.pick(&["../", "/tmp/", "a/../../"]);
                entries[i].0 = format!("{prefix}{}", entries[i].0);
            }
            4 | 5 => {
                if let Some(ssd) = entries.iter_mut().find(|e| e.0 == "SystemStructure.ssd") {
                    let text = String::from_utf8_lossy(&ssd.1).into_owned();
                    ssd.1 = mutate_xml(&text, rng).into_bytes();
                }
            }
            6 | 7 => {
                // An FMU's description, its binaries untouched.
                let fmus: Vec<usize> = (0..entries.len())
                    .filter(|&k| entries[k].0.ends_with(".fmu") && !entries[k].2)
                    .collect();
                if fmus.is_empty() {
                    continue;
                }
                let k = *rng.pick(&fmus);
                let mut inner = read_entries(&entries[k].1);
                if let Some(md) = inner.iter_mut().find(|e| e.0 == "modelDescription.xml") {
                    let text = String::from_utf8_lossy(&md.1).into_owned();
                    md.1 = match rng.below(2) {
                        0 => replace_attribute(&text, rng),
                        _ => mutate_xml(&text, rng),
                    }
                    .into_bytes();
                }
                entries[k].1 = write_entries(&inner);
            }
            _ => {
                // Bytes of the archive itself: flipped, or the file cut short.
                let mut bytes = write_entries(&entries);
                if rng.chance(0.5) {
                    for _ in 0..1 + rng.below(8) {
                        let at = rng.below(bytes.len());
                        bytes[at] ^= 1 << rng.below(8);
                    }
                } else {
                    bytes.truncate(rng.below(bytes.len()));
                }
                raw = Some(bytes);
                break;
            }
        }
    }
    raw.unwrap_or_else(|| write_entries(&entries))
}

/// Runs `diffdrive simulate` on `ssp`: its status (None: ended by a signal), its stderr,
/// and whether it had to be killed.
fn simulate(ssp: &Path, tmp: &Path) -> (Option<i32>, String, bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .arg("simulate")
        .arg(ssp)
        .args(["--stop", "0.01", "--step", "0.001"])
        .arg("-o")
        .arg(tmp.join("out.csv"))
        .env("TMPDIR", tmp)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = stderr.read_to_string(&mut text);
        text
    });
    let started = Instant::now();
    let (status, killed) = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break (status, false);
        }
        if started.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            break (child.wait().unwrap(), true);
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (status.code(), reader.join().unwrap(), killed)
}

#[test]
fn mutated_systems_end_cleanly_with_a_reason() {
    let count: usize = std::env::var("FUZZ_SYSTEMS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(120);
    let seed: u64 = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let original = std::fs::read(common::ssp_file("pi_loop")).unwrap();
    let work = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    let (mut ran, mut refused) = (0, 0);
    for n in 0..count {
        let case_seed = seed.wrapping_add(n as u64);
        let mut rng = Rng(case_seed);
        let ssp = work.path().join(format!("case-{case_seed}.ssp"));
        std::fs::write(&ssp, mutant(&original, &mut rng)).unwrap();
        let tmp = work.path().join(format!("tmp-{case_seed}"));
        std::fs::create_dir(&tmp).unwrap();
        let (code, stderr, killed) = simulate(&ssp, &tmp);
        let left: Vec<String> = std::fs::read_dir(&tmp)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("diffdrive") || n.starts_with(".tmp"))
            .collect();
        let problem = match (code, killed) {
            (_, true) => Some("hung".to_string()),
            (None, _) => Some("ended by a signal".to_string()),
            (Some(0), _) => None,
            (Some(1), _) if stderr.contains("error: ") && stderr.len() < 20_000 => None,
            (Some(1), _) => Some(format!("status 1 with {} bytes of stderr", stderr.len())),
            (Some(c), _) => Some(format!("status {c}")),
        };
        match code {
            Some(0) => ran += 1,
            _ => refused += 1,
        }
        if let Some(p) = problem.or_else(|| (!left.is_empty()).then(|| format!("left {left:?}"))) {
            let last: String = stderr
                .chars()
                .rev()
                .take(600)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            failures.push(format!("seed {case_seed}: {p}: {last}"));
            // Keep the case for a look; the rest are removed.
            continue;
        }
        std::fs::remove_file(&ssp).unwrap();
        std::fs::remove_dir_all(&tmp).unwrap();
    }
    println!("{count} mutated systems: {ran} ran, {refused} refused");
    assert!(
        failures.is_empty(),
        "{} of {count} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // The mutations reach both outcomes, or they test too little.
    assert!(
        ran > 0 && refused > count / 4,
        "{ran} ran, {refused} refused"
    );
}
