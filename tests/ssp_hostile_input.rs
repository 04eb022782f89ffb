//! Hostile and careless systems and archives, generated here: each is refused with a
//! message naming what was wrong (or runs correctly), nothing overflows a stack, reads a
//! file outside the system or loads a library from elsewhere, and nothing is left in
//! TMPDIR.

#[path = "common/test_fmu.rs"]
mod test_fmu;

use std::io::Write;
use std::path::{Path, PathBuf};

use diffdrive::ssp::System;
use test_fmu::*;

fn err_of(r: anyhow::Result<System>) -> String {
    match r {
        Ok(s) => panic!("accepted: {s:?}"),
        Err(e) => format!("{e:#}"),
    }
}

/// The `diffdrive-*` entries of a private TMPDIR.
fn leftovers(tmp: &Path) -> Vec<String> {
    std::fs::read_dir(tmp)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("diffdrive"))
        .collect()
}

/// An archive entry: its name, and its bytes or (Err) the target of a symbolic link.
type Entry<'a> = (&'a str, Result<Vec<u8>, &'a str>);

/// An archive of `entries`.
fn write_zip(path: &Path, entries: &[Entry]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    for (name, content) in entries {
        match content {
            Ok(bytes) => {
                zip.start_file(*name, opts).unwrap();
                zip.write_all(bytes).unwrap();
            }
            Err(target) => zip.add_symlink(*name, *target, opts).unwrap(),
        }
    }
    zip.finish().unwrap();
}

fn fmu_bytes(d: &Declared) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.fmu");
    write_fmu(&path, d);
    std::fs::read(path).unwrap()
}

fn ssd(body: &str) -> Vec<u8> {
    format!("{SSD_HEAD}>\n{body}\n</ssd:SystemStructureDescription>\n").into_bytes()
}

fn one_component(source: &str) -> String {
    in_system(
        &component("a", &[("u", "2")]).replace("resources/test.fmu", source),
        "",
        "",
    )
}

#[test]
fn systems_nested_deeper_than_the_bound_are_refused_on_any_thread() {
    // 100 and 5,000 levels of systems; 70,000 levels of vendor XML inside an annotation.
    let nested = |levels: usize| {
        let mut deep = String::new();
        for i in 0..levels {
            deep.push_str(&format!("<ssd:System name=\"s{i}\"><ssd:Elements>"));
        }
        deep.push_str(&component("a", &[("u", "2")]));
        for _ in 0..levels {
            deep.push_str("</ssd:Elements></ssd:System>");
        }
        deep
    };
    let vendor = format!(
        "<ssd:System name=\"s\"><ssd:Elements>{}</ssd:Elements><ssd:Annotations>\
         <ssc:Annotation type=\"x\">{}{}</ssc:Annotation></ssd:Annotations></ssd:System>",
        component("a", &[]),
        "<v>".repeat(70_000),
        "</v>".repeat(70_000)
    );
    let systems = [system(&nested(100)), system(&nested(5000)), system(&vendor)];
    let expected = [
        "system 's65' is nested more than 64 systems deep",
        "is nested more than 1000 elements deep",
        "<v> is nested more than 1000 elements deep",
    ];
    for (sys, expected) in systems.iter().zip(expected) {
        let e = err_of(System::open(&sys.ssd));
        assert!(e.contains(expected), "{e}");
        // A thread with a small stack (a sweep's worker has more) is safe too.
        let ssd = sys.ssd.clone();
        let e = std::thread::Builder::new()
            .stack_size(512 * 1024)
            .spawn(move || err_of(System::open(&ssd)))
            .unwrap()
            .join()
            .expect("the thread overflowed its stack");
        assert!(e.contains(expected), "{e}");
    }
    // 64 levels are within the bound.
    let ok = nested(65);
    let sys = System::open(&system(&ok).ssd).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sys.components.len(), 1);
    assert!(sys.components[0].name.ends_with(".s64.a"));
}

#[test]
fn long_chains_through_system_connectors_resolve_and_cycles_are_refused() {
    // a.y -> s0.c -> s1.c -> ... : 20,000 hops through connectors of nested systems is
    // beyond the depth bound, so the chain runs through connectors of one system, each
    // feeding the next; the last feeds b.u, scaled by 2 at every hop.
    let n = 20_000;
    let mut connectors = String::new();
    let mut connections =
        String::from(r#"<ssd:Connection startElement="a" startConnector="y" endConnector="c0"/>"#);
    for i in 0..n {
        connectors.push_str(&format!(
            r#"<ssd:Connector name="c{i}" kind="inout"><ssc:Real/></ssd:Connector>"#
        ));
        if i + 1 < n {
            connections.push_str(&format!(
                r#"<ssd:Connection startConnector="c{i}" endConnector="c{}"/>"#,
                i + 1
            ));
        }
    }
    connections.push_str(&format!(
        r#"<ssd:Connection startConnector="c{}" endElement="b" endConnector="u"><ssc:LinearTransformation factor="3"/></ssd:Connection>"#,
        n - 1
    ));
    let body = format!(
        "<ssd:System name=\"s\"><ssd:Connectors>{connectors}</ssd:Connectors><ssd:Elements>{}{}\
         </ssd:Elements><ssd:Connections>{connections}</ssd:Connections></ssd:System>",
        component("a", &[("u", "2"), ("gain", "3")]),
        component("b", &[]),
    );
    let sys = System::open(&system(&body).ssd).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sys.connections.len(), 1);
    assert_eq!(sys.connections[0].scale, Some((3.0, 0.0)));
    assert_eq!(sys.name_of(sys.connections[0].from), "a.y");

    // The same chain closed on itself (c0 fed by the last) feeds b.u from a cycle.
    let cyclic = body.replace(
        r#"<ssd:Connection startElement="a" startConnector="y" endConnector="c0"/>"#,
        &format!(
            r#"<ssd:Connection startConnector="c{}" endConnector="c0"/>"#,
            n - 1
        ),
    );
    let e = err_of(System::open(&system(&cyclic).ssd));
    assert!(e.contains("form a cycle"), "{e}");
}

#[test]
fn sources_outside_the_system_are_refused_unless_allowed() {
    let sys = system(&one_component("resources/test.fmu"));
    let outside = tempfile::tempdir().unwrap();
    let fmu = outside.path().join("elsewhere.fmu");
    write_fmu(&fmu, &Declared::default());
    std::os::unix::fs::symlink(&fmu, sys.dir.path().join("resources/link.fmu")).unwrap();
    let ssd = sys.dir.path().join("SystemStructure.ssd");
    let write = |source: &str| std::fs::write(&ssd, ssd_text(&one_component(source))).unwrap();
    for source in [
        "../elsewhere.fmu",
        "resources/../../x.fmu",
        fmu.to_str().unwrap(),
        "/dev/zero",
        "resources/link.fmu",
    ] {
        write(source);
        let e = err_of(System::open(&ssd));
        assert!(
            e.contains("leaves the system's folder") && e.contains("--allow-outside-sources"),
            "{source}: {e}"
        );
    }
    // Allowed by the option: an absolute path and a link run; a device is still no FMU.
    for source in [fmu.to_str().unwrap(), "resources/link.fmu"] {
        write(source);
        let s = System::open_with(&ssd, true).unwrap_or_else(|e| panic!("{source}: {e:#}"));
        assert_eq!(s.components.len(), 1);
    }
    write("/dev/zero");
    let e = err_of(System::open_with(&ssd, true));
    assert!(e.contains("FMU '/dev/zero' not found"), "{e}");

    // A parameter file outside the folder is refused as an FMU is.
    let body = one_component("resources/test.fmu").replace(
        "<ssd:ParameterBinding>",
        "<ssd:ParameterBinding source=\"../p.ssv\">",
    );
    std::fs::write(&ssd, ssd_text(&body)).unwrap();
    let e = err_of(System::open(&ssd));
    assert!(e.contains("source=\"../p.ssv\" leaves"), "{e}");
}

fn ssd_text(body: &str) -> String {
    String::from_utf8(ssd(body)).unwrap()
}

#[test]
fn archives_keep_their_sources_inside_and_refuse_links() {
    let tmp = tempfile::tempdir().unwrap();
    let ssp = tmp.path().join("s.ssp");
    let fmu = fmu_bytes(&Declared::default());
    let cases: Vec<(Vec<Entry>, &str)> = vec![
        (
            vec![("SystemStructure.ssd", Err("/dev/zero"))],
            "SystemStructure.ssd is a symbolic link, which is refused",
        ),
        (
            vec![
                (
                    "SystemStructure.ssd",
                    Ok(ssd(&one_component("resources/t.fmu"))),
                ),
                ("resources/t.fmu", Err("/etc/passwd")),
            ],
            "resources/t.fmu is a symbolic link",
        ),
        (
            vec![
                ("SystemStructure.ssd", Ok(ssd(&one_component("../t.fmu")))),
                ("resources/t.fmu", Ok(fmu.clone())),
            ],
            "source=\"../t.fmu\" leaves the archive",
        ),
        (
            vec![
                ("SystemStructure.ssd", Ok(ssd(&one_component("/dev/zero")))),
                ("resources/t.fmu", Ok(fmu.clone())),
            ],
            "source=\"/dev/zero\" leaves the archive",
        ),
        (
            vec![(
                "SystemStructure.ssd",
                Ok(ssd(&one_component("resources/missing.fmu"))),
            )],
            "FMU 'resources/missing.fmu' not found in",
        ),
    ];
    for (entries, expected) in cases {
        write_zip(&ssp, &entries);
        let e = err_of(System::open(&ssp));
        assert!(e.contains(expected), "{expected}: {e}");
    }
}

#[test]
fn each_fmu_is_unpacked_once_with_only_what_a_run_needs() {
    let fmu = fmu_bytes(&Declared::default());
    // The FMU with documentation, another platform's binary and sources beside its own.
    let mut rich = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let mut plain = zip::ZipArchive::new(std::io::Cursor::new(fmu)).unwrap();
    for i in 0..plain.len() {
        rich.raw_copy_file(plain.by_index(i).unwrap()).unwrap();
    }
    let opts = zip::write::SimpleFileOptions::default();
    for name in [
        "binaries/win64/test_fmu.dll",
        "documentation/index.html",
        "sources/test.c",
        "resources/data.txt",
    ] {
        rich.start_file(name, opts).unwrap();
        rich.write_all(name.as_bytes()).unwrap();
    }
    let rich = rich.finish().unwrap().into_inner();
    let body = in_system(
        &format!(
            "{}{}{}",
            component("a", &[("u", "2")]),
            component("b", &[]).replace("resources/test.fmu", "./resources//test.fmu"),
            component("c", &[]).replace("resources/test.fmu", "resources/x/../test.fmu")
        ),
        "",
        "",
    );
    let tmp = tempfile::tempdir().unwrap();
    let ssp = tmp.path().join("s.ssp");
    write_zip(
        &ssp,
        &[
            ("SystemStructure.ssd", Ok(ssd(&body))),
            ("resources/test.fmu", Ok(rich)),
            ("resources/unused.bin", Ok(vec![0; 100_000])),
        ],
    );
    let sys = System::open(&ssp).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sys.components.len(), 3);
    assert_eq!(sys.fmus.len(), 1, "three spellings of one source, one FMU");
    let dir = &sys.fmus[0].dir;
    let mut files: Vec<String> = walk(dir)
        .iter()
        .map(|p| p.strip_prefix(dir).unwrap().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "binaries/linux64/test_fmu.so",
            "modelDescription.xml",
            "resources/data.txt"
        ]
    );
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn archive_bounds_are_counted_by_real_bytes_and_named_with_their_variables() {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = fmu_bytes(&Declared::default());
    let ssp = tmp.path().join("s.ssp");
    let body = one_component("resources/test.fmu");
    write_zip(
        &ssp,
        &[
            ("SystemStructure.ssd", Ok(ssd(&body))),
            ("resources/test.fmu", Ok(fmu)),
            // Never read: not unpacked, so no bound applies to it.
            ("resources/unused.bin", Ok(vec![0; 3 << 20])),
        ],
    );
    let work = tempfile::tempdir().unwrap();
    let run = |env: &[(&str, &str)]| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_diffdrive"));
        cmd.args(["simulate", s(&ssp), "--stop", "0.1", "--step", "0.1", "-o"])
            .arg(work.path().join("out.csv"))
            .env("TMPDIR", work.path());
        for (k, v) in env {
            cmd.env(k, v);
        }
        let out = cmd.output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // The unused 3 MiB entry is over a 1 MiB bound but never unpacked: the run succeeds.
    let (code, stderr) = run(&[("DIFFDRIVE_MAX_ENTRY_MB", "1")]);
    assert_eq!(code, Some(0), "{stderr}");
    let (code, stderr) = run(&[("DIFFDRIVE_MAX_ENTRIES", "2")]);
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("3 entries, more than the bound of 2 (DIFFDRIVE_MAX_ENTRIES raises it)"),
        "{stderr}"
    );
    let (code, stderr) = run(&[("DIFFDRIVE_MAX_ENTRY_MB", "zero")]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("DIFFDRIVE_MAX_ENTRY_MB=\"zero\" is not a whole number"));

    // An FMU whose binary is over the bound of one entry, and over the total bound.
    let big = tmp.path().join("big.ssp");
    let mut fmu = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default();
    fmu.start_file("modelDescription.xml", opts).unwrap();
    fmu.write_all(model_description(&Declared::default()).as_bytes())
        .unwrap();
    fmu.start_file("resources/big.bin", opts).unwrap();
    fmu.write_all(&vec![1; 2 << 20]).unwrap();
    let fmu = fmu.finish().unwrap().into_inner();
    write_zip(
        &big,
        &[
            ("SystemStructure.ssd", Ok(ssd(&body))),
            ("resources/test.fmu", Ok(fmu)),
        ],
    );
    let run_big = |env: (&str, &str)| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_diffdrive"))
            .args(["simulate", s(&big), "-o"])
            .arg(work.path().join("out.csv"))
            .env("TMPDIR", work.path())
            .env(env.0, env.1)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, stderr) = run_big(("DIFFDRIVE_MAX_ENTRY_MB", "1"));
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("resources/big.bin is larger than the bound of 1 MiB for one entry (DIFFDRIVE_MAX_ENTRY_MB raises it)"),
        "{stderr}"
    );
    let (code, stderr) = run_big(("DIFFDRIVE_MAX_UNPACKED_MB", "1"));
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("past the bound of 1 MiB in all (DIFFDRIVE_MAX_UNPACKED_MB raises it)"),
        "{stderr}"
    );
    assert!(
        leftovers(work.path()).is_empty(),
        "{:?}",
        leftovers(work.path())
    );
}

#[test]
fn an_entry_holding_more_than_its_header_says_is_refused() {
    // A deflated entry whose sizes in both headers are patched down: the bytes it yields
    // are what count.
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    zip.start_file(
        "modelDescription.xml",
        zip::write::SimpleFileOptions::default(),
    )
    .unwrap();
    let xml = model_description(&Declared::default());
    zip.write_all(xml.as_bytes()).unwrap();
    let mut bytes = zip.finish().unwrap().into_inner();
    let real = (xml.len() as u32).to_le_bytes();
    let claimed = 10u32.to_le_bytes();
    let mut patched = 0;
    for i in 0..bytes.len() - 4 {
        if bytes[i..i + 4] == real {
            bytes[i..i + 4].copy_from_slice(&claimed);
            patched += 1;
        }
    }
    assert!(patched >= 2, "both headers carry the size");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("liar.fmu");
    std::fs::write(&path, bytes).unwrap();
    let e = diffdrive::importer::Unpacked::open(&path).err().unwrap();
    assert!(e.contains("where its header says 10"), "{e}");
}

#[test]
fn malformed_model_descriptions_are_refused_before_any_library_is_loaded() {
    let good = model_description(&Declared::default());
    let cases = [
        (
            good.replace(
                "modelIdentifier=\"test_fmu\"",
                "modelIdentifier=\"../../../tmp/evil\"",
            ),
            "modelIdentifier=\"../../../tmp/evil\" is not a plain identifier",
        ),
        (
            good.replace("name=\"x\"", "name=\"y\""),
            "two variables are named 'y'",
        ),
        (
            good.replace("<Unknown index=\"2\"", "<Unknown index=\"0\""),
            "index 0",
        ),
        (
            good.replace("<Unknown index=\"2\"", "<Unknown index=\"9999\""),
            "names variable 9999",
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (xml, expected) in cases {
        let path = dir.path().join("bad.fmu");
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        zip.start_file(
            "modelDescription.xml",
            zip::write::SimpleFileOptions::default(),
        )
        .unwrap();
        zip.write_all(xml.as_bytes()).unwrap();
        zip.finish().unwrap();
        let e = diffdrive::importer::Unpacked::open(&path).err().unwrap();
        assert!(e.contains(expected), "{expected}: {e}");
    }
}

#[test]
fn long_values_are_quoted_short_in_messages() {
    let long = "x".repeat(1_000_000);
    let sys = system(&one_component(&long));
    let out = diffdrive(&["simulate", s(&sys.ssd)], sys.dir.path());
    assert_eq!(out.status.code(), Some(1));
    assert!(
        out.stderr.len() < 5000,
        "{} bytes of stderr",
        out.stderr.len()
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("more bytes)"), "{stderr}");
}
