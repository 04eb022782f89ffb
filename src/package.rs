//! Builds every FMU crate and writes `target/fmu/<ModelName>.fmu`, and refreshes the
//! committed `modelDescription/<ModelName>.xml`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::fmus::{ALL, FmuEntry};

/// The workspace this binary was built from.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `CARGO_TARGET_DIR` (relative to the workspace when relative), else `target/`.
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| {
            if p.is_absolute() {
                p
            } else {
                workspace_root().join(p)
            }
        })
        .unwrap_or_else(|| workspace_root().join("target"))
}

pub fn fmu_dir() -> PathBuf {
    target_dir().join("fmu")
}

pub fn fmu_path(model_name: &str) -> PathBuf {
    fmu_dir().join(format!("{model_name}.fmu"))
}

/// The cargo profile the FMU binaries are built with (see Cargo.toml), and its directory
/// under the target directory.
fn fmu_profile(debug: bool) -> (&'static str, &'static str) {
    if debug {
        ("dev", "debug")
    } else {
        ("fmu-release", "fmu-release")
    }
}

/// `cargo build` of the FMU crates, with the `fmu-release` profile unless `debug`.
pub fn build_binaries(debug: bool) -> Result<()> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.arg("build").current_dir(workspace_root());
    cmd.args(["--profile", fmu_profile(debug).0]);
    for fmu in ALL {
        cmd.args(["-p", fmu.crate_name]);
    }
    let status = cmd
        .status()
        .context("cannot run cargo to build the FMU binaries")?;
    if !status.success() {
        bail!("building the FMU binaries failed ({status})");
    }
    Ok(())
}

/// The model icon: a top view of the robot, drawn so that no font is needed.
fn write_icon(path: &Path) -> Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (128, 128)).into_drawing_area();
    root.fill(&WHITE)?;
    root.draw(&Circle::new(
        (64, 64),
        46,
        ShapeStyle::from(&RGBColor(60, 110, 170)).filled(),
    ))?;
    for y in [14, 98] {
        root.draw(&Rectangle::new(
            [(40, y), (88, y + 16)],
            ShapeStyle::from(&BLACK).filled(),
        ))?;
    }
    root.draw(&PathElement::new(
        vec![(64, 64), (108, 64)],
        ShapeStyle::from(&WHITE).stroke_width(5),
    ))?;
    root.draw(&Polygon::new(
        vec![(110, 64), (98, 56), (98, 72)],
        ShapeStyle::from(&WHITE).filled(),
    ))?;
    root.present()?;
    Ok(())
}

/// Writes one .fmu from a built binary. Entries carry a fixed timestamp so that the same
/// inputs give the same archive.
pub fn write_fmu(fmu: &FmuEntry, binary: &Path, out: &Path) -> Result<()> {
    let problems = (fmu.problems)();
    let info = (fmu.info)();
    if !problems.is_empty() {
        bail!(
            "{}: the declaration is not legal:\n  {}",
            info.model_name,
            problems.join("\n  ")
        );
    }
    let so = std::fs::read(binary).with_context(|| format!("reading {}", binary.display()))?;
    let icon_dir = tempfile::tempdir()?;
    let icon = icon_dir.path().join("model.png");
    write_icon(&icon)?;
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default());
    let mut add = |name: &str, bytes: &[u8]| -> Result<()> {
        zip.start_file(name, options)?;
        zip.write_all(bytes)?;
        Ok(())
    };
    add("modelDescription.xml", (fmu.model_description)().as_bytes())?;
    add(
        &format!("binaries/linux64/{}.so", info.model_identifier),
        &so,
    )?;
    add("documentation/index.html", (fmu.documentation)().as_bytes())?;
    add("model.png", &std::fs::read(&icon)?)?;
    let resources = workspace_root()
        .join("fmu")
        .join(fmu.crate_name)
        .join("resources");
    let mut resource_files = Vec::new();
    if resources.is_dir() {
        for entry in std::fs::read_dir(&resources)? {
            let path = entry?.path();
            if path.is_file() {
                resource_files.push(path);
            }
        }
    }
    resource_files.sort();
    for path in &resource_files {
        let name = path.file_name().unwrap().to_string_lossy();
        add(&format!("resources/{name}"), &std::fs::read(path)?)?;
    }
    if resource_files.is_empty() {
        zip.add_directory("resources/", options)?;
    }
    write_if_changed(out, &zip.finish()?.into_inner())
}

/// Writes `bytes` to `path` unless it holds them already: through a temporary file beside
/// it, renamed into place, so a reader (a test in another process, an importer) sees the
/// old file or the new one, never a part.
fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<()> {
    if std::fs::read(path).is_ok_and(|old| old == bytes) {
        return Ok(());
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .with_context(|| format!("writing {}", tmp.path().display()))?;
    tmp.persist(path)
        .with_context(|| format!("replacing {}", path.display()))?;
    Ok(())
}

/// Rewrites `modelDescription/<ModelName>.xml` when it differs; returns the stale names.
pub fn refresh_descriptions() -> Result<Vec<String>> {
    let dir = workspace_root().join("modelDescription");
    std::fs::create_dir_all(&dir)?;
    let mut changed = Vec::new();
    for fmu in ALL {
        let name = (fmu.info)().model_name;
        let path = dir.join(format!("{name}.xml"));
        let xml = (fmu.model_description)();
        if std::fs::read_to_string(&path).ok().as_deref() != Some(xml.as_str()) {
            std::fs::write(&path, xml).with_context(|| format!("writing {}", path.display()))?;
            changed.push(name.to_string());
        }
    }
    Ok(changed)
}

/// The whole `package` command: build, write each .fmu and .ssp, refresh the descriptions.
pub fn package(debug: bool) -> Result<Vec<PathBuf>> {
    let written = package_fmus(debug)?;
    for name in refresh_descriptions()? {
        eprintln!("updated modelDescription/{name}.xml");
    }
    Ok(written)
}

/// What the tests load, current with the source: `target/fmu/*.fmu` and `target/ssp/*.ssp`
/// as `package` writes them (release binaries), built at most once per process and never
/// by two processes at once (a lock file in the target directory). It leaves
/// `modelDescription/` alone, so that a stale committed description still fails its test.
pub fn ensure_packaged() -> Result<()> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        let lock = || -> Result<()> {
            std::fs::create_dir_all(target_dir())?;
            let path = target_dir().join(".package.lock");
            let file = std::fs::File::create(&path)
                .with_context(|| format!("creating {}", path.display()))?;
            file.lock()
                .with_context(|| format!("locking {}", path.display()))?;
            package_fmus(false)?;
            Ok(())
        };
        lock().map_err(|e| format!("{e:#}"))
    })
    .clone()
    .map_err(|e| anyhow::anyhow!("packaging the FMUs for the tests failed: {e}"))
}

/// Builds the FMU binaries and writes every .fmu and example .ssp.
fn package_fmus(debug: bool) -> Result<Vec<PathBuf>> {
    build_binaries(debug)?;
    let profile = fmu_profile(debug).1;
    std::fs::create_dir_all(fmu_dir())?;
    let mut written = Vec::new();
    for fmu in ALL {
        let binary = target_dir()
            .join(profile)
            .join(format!("lib{}.so", fmu.crate_name));
        let out = fmu_path((fmu.info)().model_name);
        write_fmu(fmu, &binary, &out)?;
        written.push(out);
    }
    for ssp in write_example_systems()? {
        written.push(ssp);
    }
    Ok(written)
}

pub fn ssp_dir() -> PathBuf {
    target_dir().join("ssp")
}

/// Every `examples/<name>/SystemStructure.ssd` as `target/ssp/<name>.ssp`, with the FMUs
/// its components name (from `target/fmu`) under `resources/`.
pub fn write_example_systems() -> Result<Vec<PathBuf>> {
    let examples = workspace_root().join("examples");
    let mut written = Vec::new();
    std::fs::create_dir_all(ssp_dir())?;
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&examples)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("SystemStructure.ssd").is_file())
        .collect();
    dirs.sort();
    for dir in dirs {
        let ssd_path = dir.join("SystemStructure.ssd");
        let xml = std::fs::read_to_string(&ssd_path)?;
        let desc = crate::master::ssd::SystemDesc::parse(&xml, &ssd_path)
            .map_err(|e| anyhow::anyhow!(e))?;
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let out = ssp_dir().join(format!("{name}.ssp"));
        let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default());
        zip.start_file("SystemStructure.ssd", options)?;
        zip.write_all(xml.as_bytes())?;
        let mut sources: Vec<&str> = desc.components.iter().map(|c| c.source.as_str()).collect();
        sources.sort_unstable();
        sources.dedup();
        for source in sources {
            let file = Path::new(source).file_name().with_context(|| {
                format!("{}: bad component source '{source}'", ssd_path.display())
            })?;
            let fmu = fmu_dir().join(file);
            let bytes = std::fs::read(&fmu).with_context(|| {
                format!(
                    "{}: component source '{source}' is not a packaged FMU ({})",
                    ssd_path.display(),
                    fmu.display()
                )
            })?;
            // An FMU is a deflated archive already: stored as is, it is read without a
            // second inflate (about a tenth of a `simulate` run's start-up).
            zip.start_file(
                source,
                options.compression_method(zip::CompressionMethod::Stored),
            )?;
            zip.write_all(&bytes)?;
        }
        write_if_changed(&out, &zip.finish()?.into_inner())?;
        written.push(out);
    }
    Ok(written)
}
