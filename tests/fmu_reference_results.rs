//! The reference result every packaged FMU carries (FMI-LS-REF): the manifest and its
//! fixed attributes, every `Related` file present with a role the schema allows, the CSV
//! headers naming the description's inputs and outputs, increasing times, and a run of the
//! packaged FMU through the importer on its `_in.csv` giving its `_ref.csv` to the bit.
//! Also: packaging is reproducible (the same archive twice), and the cross-check tree.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use diffdrive::archive::Archive;
use diffdrive::fmu_models::ALL;
use diffdrive::importer::description::Causality;
use diffdrive::importer::{Fmu, ModelDescription};
use diffdrive::package::reference::{self, Grid, Inputs, Table};

/// The role pattern of fmi3LayeredStandardReferenceManifest.xsd.
fn role_is_valid(role: &str) -> bool {
    const MAIN: [&str; 17] = [
        "document",
        "requirement",
        "specification",
        "model",
        "parameter",
        "system",
        "testcase",
        "result",
        "method",
        "rationale",
        "report",
        "request",
        "delivery",
        "configuration",
        "signature",
        "meta-data",
        "other",
    ];
    MAIN.contains(&role)
        || [
            "experiment",
            "experiment/smoke-test",
            "experiment/validation",
        ]
        .contains(&role)
        || role == "experiment/uncertainty-analysis"
        || role == "serialized-state"
        || role.starts_with("serialized-state/")
}

#[test]
fn the_role_pattern_is_the_schemas() {
    for ok in [
        "result",
        "testcase",
        "experiment/validation",
        "serialized-state/x",
    ] {
        assert!(role_is_valid(ok), "{ok}");
    }
    for bad in ["results", "experiment/other", "", "Result", "input"] {
        assert!(!role_is_valid(bad), "{bad}");
    }
}

/// The root's attributes (namespace prefixes resolved to their URIs) and each Related's.
type Manifest = (
    BTreeMap<(String, String), String>,
    Vec<BTreeMap<String, String>>,
);

fn parse_manifest(xml: &str) -> Manifest {
    use quick_xml::events::Event;
    use quick_xml::name::ResolveResult;
    let mut reader = quick_xml::NsReader::from_str(xml);
    let (mut root, mut related) = (BTreeMap::new(), Vec::new());
    let mut depth = 0;
    loop {
        let (resolved, event) = reader.read_resolved_event().unwrap();
        let ns = match resolved {
            ResolveResult::Bound(ns) => String::from_utf8(ns.as_ref().to_vec()).unwrap(),
            _ => String::new(),
        };
        let opens = matches!(event, Event::Start(_));
        match event {
            Event::Start(e) | Event::Empty(e) => {
                let local = String::from_utf8(e.local_name().as_ref().to_vec()).unwrap();
                if depth == 0 {
                    assert_eq!((ns.as_str(), local.as_str()), ("", "fmiReferences"));
                    for a in e.attributes() {
                        let a = a.unwrap();
                        let (ans, name) = reader.resolve_attribute(a.key);
                        let ans = match ans {
                            ResolveResult::Bound(n) => {
                                String::from_utf8(n.as_ref().to_vec()).unwrap()
                            }
                            _ => String::new(),
                        };
                        let name = String::from_utf8(name.as_ref().to_vec()).unwrap();
                        if ans == "http://www.w3.org/2000/xmlns/"
                            || a.key.as_ref().starts_with(b"xmlns")
                        {
                            continue;
                        }
                        root.insert((ans, name), a.unescape_value().unwrap().into_owned());
                    }
                } else {
                    assert_eq!(local, "Related", "only Related elements");
                    let attrs = e
                        .attributes()
                        .map(|a| {
                            let a = a.unwrap();
                            (
                                String::from_utf8(a.key.as_ref().to_vec()).unwrap(),
                                a.unescape_value().unwrap().into_owned(),
                            )
                        })
                        .collect();
                    related.push(attrs);
                }
                if opens {
                    depth += 1;
                }
            }
            Event::End(_) => depth -= 1,
            Event::Eof => break,
            _ => {}
        }
    }
    (root, related)
}

/// `base/rel` with `..` and `.` resolved, as the manifest's relative URIs are.
fn resolve(base: &str, rel: &str) -> String {
    let mut parts: Vec<&str> = base.split('/').filter(|p| !p.is_empty()).collect();
    for p in rel.split('/') {
        match p {
            ".." => {
                parts.pop();
            }
            "." | "" => {}
            p => parts.push(p),
        }
    }
    parts.join("/")
}

fn read(archive: &mut Archive<std::fs::File>, name: &str) -> String {
    String::from_utf8(archive.read(name).unwrap_or_else(|e| panic!("{e}"))).unwrap()
}

fn opt(text: &str, key: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key},")))
        .unwrap_or_else(|| panic!("no {key} in {text}"))
        .parse()
        .unwrap()
}

#[test]
fn every_fmu_carries_a_reference_result_its_binary_reproduces() {
    let dir = reference::DIR;
    for entry in ALL {
        let model = (entry.info)().model_name;
        let path = common::fmu_file(model);
        let mut archive = Archive::open(&path).unwrap();
        let md = ModelDescription::parse(&read(&mut archive, "modelDescription.xml")).unwrap();
        let (root, related) =
            parse_manifest(&read(&mut archive, &format!("{dir}/fmi-ls-manifest.xml")));
        let ls = |name: &str| root.get(&(reference::LS_NAMESPACE.to_string(), name.to_string()));
        assert_eq!(
            ls("fmi-ls-name").map(String::as_str),
            Some("org.fmi-standard.fmi-ls-ref")
        );
        assert_eq!(
            ls("fmi-ls-version").map(String::as_str),
            Some("1.0.0-alpha.1")
        );
        assert_eq!(
            ls("fmi-ls-description").map(String::as_str),
            Some("Layered Standard providing information on related files included in an FMU.")
        );
        assert_eq!(root.len(), 3, "{model}: root attributes {root:?}");
        let mut roles = BTreeMap::new();
        for r in &related {
            let (source, role) = (&r["source"], &r["role"]);
            assert!(role_is_valid(role), "{model}: role {role}");
            assert!(
                r.get("type").is_some_and(|t| t.contains('/')),
                "{model}: {r:?}"
            );
            assert!(
                r.get("description").is_some_and(|d| !d.is_empty()),
                "{model}: {r:?}"
            );
            let file = resolve(dir, source);
            assert!(
                archive.has(&file),
                "{model}: {source} ({file}) is not in the archive"
            );
            roles.insert(file, role.clone());
        }
        let has_inputs = md.variables.iter().any(|v| v.causality == Causality::Input);
        let in_csv = format!("{dir}/{model}_in.csv");
        let ref_csv = format!("{dir}/{model}_ref.csv");
        let ref_opt = format!("{dir}/{model}_ref.opt");
        assert_eq!(
            roles.get(&ref_csv).map(String::as_str),
            Some("result"),
            "{model}"
        );
        assert_eq!(
            roles.get(&ref_opt).map(String::as_str),
            Some("configuration"),
            "{model}"
        );
        assert_eq!(
            roles.get(&in_csv).map(String::as_str),
            has_inputs.then_some("testcase"),
            "{model}: the _in.csv is there exactly when the model has inputs"
        );
        assert_eq!(archive.has(&in_csv), has_inputs, "{model}");
        // The documentation links the page of the experiment, which is there.
        assert!(
            read(&mut archive, "documentation/index.html").contains("href=\"fmi-ls-ref.html\"")
        );
        assert!(read(&mut archive, reference::DOCUMENTATION).contains(&format!("{model}_ref.csv")));

        let names = |c: Causality| -> Vec<String> {
            md.variables
                .iter()
                .filter(|v| v.causality == c)
                .map(|v| v.name.clone())
                .collect()
        };
        let expected =
            Table::parse_csv(&read(&mut archive, &ref_csv), Path::new(&ref_csv)).unwrap();
        assert_eq!(
            expected.names,
            names(Causality::Output),
            "{model}: the _ref.csv columns"
        );
        let inputs = if has_inputs {
            let inputs =
                Inputs::parse_csv(&read(&mut archive, &in_csv), Path::new(&in_csv)).unwrap();
            assert_eq!(
                inputs.names,
                names(Causality::Input),
                "{model}: the _in.csv columns"
            );
            assert!(
                inputs.times.windows(2).all(|w| w[0] < w[1]),
                "{model}: _in.csv times"
            );
            inputs
        } else {
            Inputs {
                names: vec![],
                times: vec![],
                values: vec![],
            }
        };
        let times: Vec<f64> = expected.rows.iter().map(|r| r[0]).collect();
        assert!(
            times.windows(2).all(|w| w[0] < w[1]),
            "{model}: _ref.csv times"
        );
        assert!(times.len() <= 1000, "{model}: {} rows", times.len());
        let opts = read(&mut archive, &ref_opt);
        let grid = Grid::new(
            opt(&opts, "StartTime"),
            opt(&opts, "StepSize"),
            opt(&opts, "StopTime"),
        )
        .unwrap();
        assert!(opt(&opts, "RelTol") > 0.0);
        assert_eq!(
            grid.step,
            md.default_experiment.step_size.unwrap(),
            "{model}: the step"
        );
        assert_eq!(
            (times[0], *times.last().unwrap()),
            (grid.start, grid.stop()),
            "{model}"
        );
        assert_eq!(
            times.len(),
            grid.steps + 1,
            "{model}: a row per communication point"
        );
        // Some output moves: a reference of constants would check little.
        assert!(
            (1..=expected.names.len())
                .any(|j| expected.rows.iter().any(|r| r[j] != expected.rows[0][j])),
            "{model}: no output moves"
        );

        let fmu = Fmu::open(&path).unwrap();
        let again = reference::run(&fmu, &inputs, grid).unwrap();
        assert_eq!(again.names, expected.names);
        for (a, b) in again.rows.iter().zip(&expected.rows) {
            let bits = |r: &[f64]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(a),
                bits(b),
                "{model}: the run again differs at t = {}",
                a[0]
            );
        }
        assert_eq!(again.rows.len(), expected.rows.len());
    }
}

/// Packaging twice gives the same archives: each FMU written again from the same binaries
/// (its reference run too) is byte for byte the packaged one.
#[test]
fn packaging_again_gives_the_same_archives() {
    let platforms = diffdrive::package::selected_platforms().unwrap();
    let host = diffdrive::package::Platform::host().unwrap();
    let dir = tempfile::tempdir().unwrap();
    for entry in ALL {
        let model = (entry.info)().model_name;
        let packaged = std::fs::read(common::fmu_file(model)).unwrap();
        let binaries: Vec<_> = platforms
            .iter()
            .map(|&p| (p, diffdrive::package::built_binary(entry, p, false)))
            .collect();
        let out = dir.path().join(format!("{model}.fmu"));
        let host_binary = diffdrive::package::built_binary(entry, host, false);
        diffdrive::package::write_fmu(entry, &binaries, &host_binary, &out).unwrap();
        assert!(
            std::fs::read(&out).unwrap() == packaged,
            "{model}: another archive"
        );
    }
}

#[test]
fn the_cross_check_tree_has_every_interface_and_platform_and_refuses_unfit_targets() {
    use diffdrive::package::cross_check::check_target;
    common::fmu_file("WheelDrive");
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let full = tmp.path().join("full");
    std::fs::create_dir(&full).unwrap();
    std::fs::write(full.join("keep"), "x").unwrap();
    for (dir, says) in [
        (file.clone(), "is not a directory"),
        (full.clone(), "is not empty"),
        (file.join("sub"), "is not a directory"),
        (tmp.path().join("missing/sub"), "is not a directory"),
    ] {
        let e = format!("{:#}", check_target(&dir).unwrap_err());
        assert!(
            e.contains(says) && e.contains(&dir.display().to_string()),
            "{e}"
        );
        assert!(diffdrive::package::write_cross_check(&dir).is_err());
    }
    assert_eq!(std::fs::read(full.join("keep")).unwrap(), b"x");

    let tree = tmp.path().join("xc");
    let written = diffdrive::package::write_cross_check(&tree).unwrap();
    let platforms: Vec<_> = diffdrive::package::selected_platforms().unwrap();
    assert_eq!(
        written.len(),
        ALL.len() * 2 * platforms.len(),
        "{written:?}"
    );
    let version = env!("CARGO_PKG_VERSION");
    for entry in ALL {
        let model = (entry.info)().model_name;
        let packaged = std::fs::read(common::fmu_file(model)).unwrap();
        for kind in ["cs", "me"] {
            for p in &platforms {
                let leaf = tree
                    .join("fmus/2.0")
                    .join(kind)
                    .join(p.name())
                    .join("diffdrive-fmu")
                    .join(version)
                    .join(model);
                assert!(written.contains(&leaf), "{leaf:?}");
                assert!(std::fs::read(leaf.join(format!("{model}.fmu"))).unwrap() == packaged);
                for f in ["_ref.csv", "_ref.opt"] {
                    assert!(leaf.join(format!("{model}{f}")).is_file(), "{leaf:?} {f}");
                }
                assert_eq!(
                    leaf.join(format!("{model}_in.csv")).is_file(),
                    model != "LineReference"
                );
                let readme = std::fs::read_to_string(leaf.join("ReadMe.txt")).unwrap();
                assert_eq!(
                    readme.contains("model-exchange reference is the co-simulation run"),
                    kind == "me"
                );
            }
        }
    }
    // No temporary sibling is left beside the tree.
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 3, "{left:?}");
    // A second run into the now full tree is refused and changes nothing.
    assert!(diffdrive::package::write_cross_check(&tree).is_err());
}

/// Each FMU's experiment names every input of its description once, within its
/// range, on increasing breakpoints from the start to the stop time, in at most 999
/// steps of the DefaultExperiment's step that divides it.
#[test]
fn every_experiment_fits_its_model() {
    for fmu in ALL {
        let info = (fmu.info)();
        let name = info.model_name;
        let e = fmu.experiment;
        let md = ModelDescription::parse(&(fmu.model_description)()).unwrap();
        let mut declared: Vec<&str> = md
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Input)
            .map(|v| v.name.as_str())
            .collect();
        let mut named: Vec<&str> = e.inputs.iter().map(|(n, _)| *n).collect();
        declared.sort_unstable();
        named.sort_unstable();
        assert_eq!(named, declared, "{name}: the experiment's inputs");
        let d = info.default_experiment;
        let steps = (e.stop_time - d.start_time) / d.step_size;
        assert!(
            (steps - steps.round()).abs() < 1e-9 && steps.round() <= 999.0 && steps >= 1.0,
            "{name}: {steps} steps"
        );
        if e.inputs.is_empty() {
            assert!(e.times.is_empty(), "{name}: breakpoints without inputs");
            continue;
        }
        assert_eq!(e.times.first(), Some(&d.start_time), "{name}");
        assert_eq!(e.times.last(), Some(&e.stop_time), "{name}");
        assert!(
            e.times.windows(2).all(|w| w[0] < w[1]),
            "{name}: the breakpoints must increase (a repeated time is a jump)"
        );
        for (input, values) in e.inputs {
            assert_eq!(values.len(), e.times.len(), "{name}.{input}");
            let v = md.variable(input).unwrap();
            for x in *values {
                assert!(x.is_finite(), "{name}.{input}");
                assert!(v.min.is_none_or(|m| *x >= m), "{name}.{input} = {x}");
                assert!(v.max.is_none_or(|m| *x <= m), "{name}.{input} = {x}");
            }
        }
        assert!(
            e.inputs.iter().any(|(_, v)| v.iter().any(|x| *x != v[0])),
            "{name}: no input moves"
        );
    }
}
