//! `diffdrive package --cross-check DIR`: the FMI cross-check tree of every packaged FMU,
//! `DIR/fmus/2.0/{cs,me}/<platform>/diffdrive-fmu/<version>/<Model>/` with the FMU, its
//! `_in.csv`, `_ref.csv`, `_ref.opt` (the reference files the FMU carries) and a
//! `ReadMe.txt`, for each interface the FMU declares and each platform it has binaries
//! for.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::reference::DIR;
use super::{Platform, fmu_path};
use crate::archive::Archive;
use crate::fmu_models::ALL;
use crate::importer::ModelDescription;

/// The exporting tool's name in the tree.
pub const TOOL: &str = "diffdrive-fmu";

/// Checks `dir` before anything is built: it must not exist, or be an empty directory, and
/// its parent must be a directory.
pub fn check_target(dir: &Path) -> Result<()> {
    if dir.as_os_str().is_empty() {
        bail!("--cross-check: the directory name is empty");
    }
    match std::fs::symlink_metadata(dir) {
        Ok(meta) if meta.is_dir() => {
            let mut entries = std::fs::read_dir(dir)
                .with_context(|| format!("--cross-check: reading {}", dir.display()))?;
            if entries.next().is_some() {
                bail!(
                    "--cross-check: {} exists and is not empty (name a new directory, or \
                     remove it first)",
                    dir.display()
                );
            }
        }
        Ok(_) => bail!(
            "--cross-check: {} exists and is not a directory",
            dir.display()
        ),
        // Absent, or under a parent that is a file: the parent check says which.
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
            ) => {}
        Err(e) => bail!("--cross-check: {}: {e}", dir.display()),
    }
    let parent = parent_of(dir);
    if !parent.is_dir() {
        bail!(
            "--cross-check: the parent {} of {} is not a directory",
            parent.display(),
            dir.display()
        );
    }
    Ok(())
}

fn parent_of(dir: &Path) -> PathBuf {
    match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes the tree of the FMUs in target/fmu into `dir`: built in a temporary sibling and
/// renamed into place at the end, so `dir` is either absent (or as empty as it was) or
/// whole. Returns the model folders written.
pub fn write_cross_check(dir: &Path) -> Result<Vec<PathBuf>> {
    check_target(dir)?;
    let parent = parent_of(dir);
    let prefix = format!(
        ".{}.partial-",
        dir.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "cross-check".into())
    );
    let scratch = crate::scratch::ScratchDir::new_in(&parent, &prefix).with_context(|| {
        format!(
            "--cross-check: creating a directory in {}",
            parent.display()
        )
    })?;
    let version = env!("CARGO_PKG_VERSION");
    let mut written = Vec::new();
    for fmu in ALL {
        let name = (fmu.info)().model_name;
        let path = fmu_path(name);
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let mut archive = Archive::new(
            std::io::Cursor::new(bytes.as_slice()),
            &path,
            crate::archive::Limits::from_env().map_err(|e| anyhow::anyhow!(e))?,
        )
        .map_err(|e| anyhow::anyhow!(e))?;
        let xml = archive
            .read("modelDescription.xml")
            .map_err(|e| anyhow::anyhow!(e))?;
        let md = ModelDescription::parse(&String::from_utf8_lossy(&xml))
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let mut files = Vec::new();
        for suffix in ["_in.csv", "_ref.csv", "_ref.opt"] {
            let file = format!("{name}{suffix}");
            let entry = format!("{DIR}/{file}");
            if archive.has(&entry) {
                files.push((file, archive.read(&entry).map_err(|e| anyhow::anyhow!(e))?));
            } else if suffix != "_in.csv" {
                bail!(
                    "{}: no {entry} (package it again with this version)",
                    path.display()
                );
            }
        }
        let mut interfaces = Vec::new();
        if let Some(id) = &md.model_identifier {
            interfaces.push(("cs", id.as_str()));
        }
        if let Some(me) = &md.model_exchange {
            interfaces.push(("me", me.model_identifier.as_str()));
        }
        for (kind, id) in interfaces {
            for platform in Platform::ALL {
                if !archive.has(&platform.fmu_entry(id)) {
                    continue;
                }
                let leaf = scratch
                    .path()
                    .join("fmus/2.0")
                    .join(kind)
                    .join(platform.name())
                    .join(TOOL)
                    .join(version)
                    .join(name);
                std::fs::create_dir_all(&leaf)
                    .with_context(|| format!("creating {}", leaf.display()))?;
                std::fs::write(leaf.join(format!("{name}.fmu")), &bytes)?;
                for (file, content) in &files {
                    std::fs::write(leaf.join(file), content)?;
                }
                std::fs::write(leaf.join("ReadMe.txt"), readme(name, kind, platform))?;
                written.push(
                    dir.join("fmus/2.0")
                        .join(kind)
                        .join(platform.name())
                        .join(TOOL)
                        .join(version)
                        .join(name),
                );
            }
        }
    }
    scratch
        .rename_to(dir)
        .with_context(|| format!("--cross-check: renaming the tree into {}", dir.display()))?;
    Ok(written)
}

fn readme(name: &str, kind: &str, platform: Platform) -> String {
    let version = env!("CARGO_PKG_VERSION");
    let interface = if kind == "cs" {
        "co-simulation"
    } else {
        "model exchange"
    };
    let mut text = format!(
        "{name}.fmu: an FMI 2.0 FMU of diffdrive-fmu {version} (a differential-drive robot and \
         its controllers), packaged by `diffdrive package`. This folder is its {interface} \
         entry for {platform}: the same .fmu carries both interfaces and the binaries of \
         every platform it was built for.\n\n\
         {name}_ref.csv is the reference result the FMU carries in \
         {DIR}/ (FMI-LS-REF): when the FMU was packaged, its binary for the packaging host \
         (linux64) was run for co-simulation through the project's own importer from \
         StartTime to StopTime at the communication step StepSize of {name}_ref.opt (the \
         DefaultExperiment's step), every output recorded at every communication point; at \
         each point the inputs at that time are set, the outputs read, then the step \
         taken. {name}_in.csv (where the model has inputs) gives the inputs as the \
         breakpoints of continuous, piecewise-linear signals: interpolate linearly. \
         documentation/fmi-ls-ref.html inside the FMU describes the experiment and what to \
         expect.\n",
        platform = platform.name()
    );
    if kind == "me" {
        text.push_str(
            "\nThe model-exchange reference is the co-simulation run. That is fair: the \
             co-simulation interface integrates the same model equations (the plants with \
             an exponential integrator accurate far beyond the cross-check's tolerance \
             band), and the controllers take their samples at the same instants, which \
             model exchange makes time events. The inputs are continuous, so holding them \
             over a communication step, as co-simulation does, differs from an importer's \
             continuous interpolation by a fraction of one step's change: far inside the \
             band.\n",
        );
    }
    text
}
