//! The declarations behind every FMU: legal, current in git, and with a GUID that follows
//! the description.

use diffdrive::fmu_models::ALL;

#[test]
fn every_declaration_is_legal() {
    for fmu in ALL {
        let problems = (fmu.problems)();
        assert!(
            problems.is_empty(),
            "{}: {problems:#?}",
            (fmu.info)().model_name
        );
    }
}

#[test]
fn committed_model_descriptions_are_current() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("modelDescription");
    for fmu in ALL {
        let name = (fmu.info)().model_name;
        let path = dir.join(format!("{name}.xml"));
        let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; run `cargo run --release -- package`",
                path.display()
            )
        });
        assert!(
            committed == (fmu.model_description)(),
            "{} is stale: run `cargo run --release -- package` and commit it",
            path.display()
        );
    }
}

#[test]
fn guids_are_deterministic_distinct_and_in_the_description() {
    let guids: Vec<String> = ALL.iter().map(|u| (u.guid)()).collect();
    for (fmu, guid) in ALL.iter().zip(&guids) {
        assert_eq!(&(fmu.guid)(), guid);
        assert!((fmu.model_description)().contains(&format!("guid=\"{guid}\"")));
        assert_eq!(guid.len(), 38, "braced UUID: {guid}");
    }
    assert_ne!(guids[0], guids[1]);
}

#[test]
fn documentation_lists_every_variable() {
    for fmu in ALL {
        let html = (fmu.documentation)();
        let xml = (fmu.model_description)();
        for name in xml
            .split("name=\"")
            .skip(1)
            .filter_map(|s| s.split('"').next())
        {
            if xml.contains(&format!("ScalarVariable\n    name=\"{name}\""))
                || xml.contains(&format!("<ScalarVariable name=\"{name}\""))
            {
                assert!(
                    html.contains(&format!("<code>{name}</code>")),
                    "{name} documented"
                );
            }
        }
        assert!(html.contains((fmu.guid)().as_str()));
    }
}
