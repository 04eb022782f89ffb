//! Every `fmu/*` crate is an FMU of `fmu_models::ALL`, and exports the model type its entry names.

use std::path::Path;

use diffdrive::fmu_models::ALL;

/// The one item of `fmu/<crate>/src/lib.rs`: the path handed to `export_fmu!`.
fn exported_type(lib_rs: &str) -> Option<&str> {
    let start = lib_rs.find("export_fmu!(")? + "export_fmu!(".len();
    let end = start + lib_rs[start..].find(')')?;
    Some(lib_rs[start..end].trim())
}

#[test]
fn every_fmu_crate_pairs_with_its_entry_in_all() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fmu");
    let mut crates: Vec<String> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("Cargo.toml").is_file())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    crates.sort();
    let mut listed: Vec<&str> = ALL.iter().map(|e| e.crate_name).collect();
    listed.sort_unstable();
    assert_eq!(
        crates, listed,
        "the crates under fmu/ and the entries of fmu_models::ALL differ"
    );

    for entry in ALL {
        let dir = root.join(entry.crate_name);
        let manifest = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
        assert!(
            manifest.contains(&format!("name = \"{}\"", entry.crate_name)),
            "fmu/{}/Cargo.toml: the package is not named after its folder",
            entry.crate_name
        );
        assert!(
            manifest.contains("crate-type = [\"cdylib\"]"),
            "fmu/{}/Cargo.toml: not a cdylib",
            entry.crate_name
        );
        assert!(
            manifest.contains("features = [\"fmu-binary\"]"),
            "fmu/{}/Cargo.toml: the library must be linked with feature fmu-binary (quiet panics)",
            entry.crate_name
        );
        let lib = std::fs::read_to_string(dir.join("src/lib.rs")).unwrap();
        let exported = exported_type(&lib)
            .unwrap_or_else(|| panic!("fmu/{}/src/lib.rs has no export_fmu!", entry.crate_name));
        assert_eq!(
            exported,
            (entry.type_name)(),
            "fmu/{} exports another type than fmu_models::ALL pairs it with",
            entry.crate_name
        );
        let module = format!("diffdrive::fmu_models::{}::", entry.crate_name);
        assert!(
            exported.starts_with(&module),
            "fmu/{}: the model should live in src/fmu_models/{}.rs",
            entry.crate_name,
            entry.crate_name
        );
    }
}
