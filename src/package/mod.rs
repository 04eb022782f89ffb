//! Builds every FMU crate and writes `target/fmu/<ModelName>.fmu`, and refreshes the
//! committed `modelDescription/<ModelName>.xml`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::fmu_models::{ALL, FmuEntry};

pub mod cross_check;
mod licenses;
pub mod reference;

pub use cross_check::write_cross_check;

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

/// A platform of the FMI 2.0 standard the packager can build binaries for: the folder
/// under `binaries/` and the file the binary has there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Platform {
    /// `binaries/linux64/<id>.so`, target x86_64-unknown-linux-gnu.
    Linux64,
    /// `binaries/win64/<id>.dll`, target x86_64-pc-windows-gnu, linked by mingw-w64's gcc
    /// (.cargo/config.toml). Rust links libgcc and mingw's runtime statically on this
    /// target, so the DLL needs only DLLs of Windows itself (tests/windows.rs checks its
    /// import table).
    Win64,
    /// `binaries/darwin64/<id>.dylib`, the Mac's own target; built only on a Mac (Apple's
    /// linker and SDK), and not tested by this project.
    Darwin64,
}

impl Platform {
    pub const ALL: [Platform; 3] = [Platform::Linux64, Platform::Win64, Platform::Darwin64];

    /// The FMI name (the folder under `binaries/`).
    pub fn name(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
            Platform::Darwin64 => "darwin64",
        }
    }

    /// The Rust target triple.
    pub fn triple(self) -> &'static str {
        match self {
            Platform::Linux64 => "x86_64-unknown-linux-gnu",
            Platform::Win64 => "x86_64-pc-windows-gnu",
            // FMI 2.0 names one darwin64; a Mac builds for its own processor.
            Platform::Darwin64 if cfg!(target_arch = "aarch64") => "aarch64-apple-darwin",
            Platform::Darwin64 => "x86_64-apple-darwin",
        }
    }

    /// The extension of the binary inside the FMU.
    pub fn extension(self) -> &'static str {
        match self {
            Platform::Linux64 => "so",
            Platform::Win64 => "dll",
            Platform::Darwin64 => "dylib",
        }
    }

    /// The file cargo writes for a cdylib crate.
    fn cargo_file(self, crate_name: &str) -> String {
        match self {
            Platform::Win64 => format!("{crate_name}.dll"),
            _ => format!("lib{crate_name}.{}", self.extension()),
        }
    }

    /// The platform this program runs on, whose binaries cargo builds without `--target`.
    pub fn host() -> Option<Platform> {
        match (std::env::consts::OS, std::env::consts::ARCH) {
            ("linux", "x86_64") => Some(Platform::Linux64),
            ("windows", "x86_64") => Some(Platform::Win64),
            ("macos", _) => Some(Platform::Darwin64),
            _ => None,
        }
    }

    /// `binaries/<platform>/<id>.<ext>` inside the FMU.
    pub fn fmu_entry(self, model_identifier: &str) -> String {
        format!(
            "binaries/{}/{model_identifier}.{}",
            self.name(),
            self.extension()
        )
    }

    /// Ok when this machine can build the platform's binaries, else why not.
    pub fn availability(self) -> Result<(), String> {
        if Platform::host() == Some(self) {
            return Ok(());
        }
        if self == Platform::Darwin64 {
            return Err("needs a macOS host (Apple's linker and SDK)".into());
        }
        let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
        let sysroot = Command::new(&rustc)
            .args(["--print", "sysroot"])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()))
            .ok_or("cannot run rustc --print sysroot")?;
        let std_dir = sysroot.join("lib/rustlib").join(self.triple()).join("lib");
        if !std_dir.is_dir() {
            return Err(format!(
                "the Rust target is not installed (rustup target add {})",
                self.triple()
            ));
        }
        if self == Platform::Win64 {
            let linker = "x86_64-w64-mingw32-gcc";
            let found = Command::new(linker)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success());
            if !found {
                return Err(format!(
                    "the linker {linker} is missing (Debian: apt-get install gcc-mingw-w64-x86-64)"
                ));
            }
        }
        Ok(())
    }
}

impl std::str::FromStr for Platform {
    type Err = String;
    fn from_str(s: &str) -> Result<Platform, String> {
        Platform::ALL
            .into_iter()
            .find(|p| p.name() == s.trim())
            .ok_or_else(|| format!("unknown platform '{s}' (linux64, win64, darwin64)"))
    }
}

/// A comma-separated list of platforms, as `--platforms linux64,win64` takes it.
pub fn parse_platforms(list: &str) -> Result<Vec<Platform>, String> {
    let mut out = Vec::new();
    for p in list.split(',').filter(|p| !p.trim().is_empty()) {
        let p: Platform = p.parse()?;
        if !out.contains(&p) {
            out.push(p);
        }
    }
    if out.is_empty() {
        return Err("no platform named (linux64, win64, darwin64)".into());
    }
    Ok(out)
}

/// What to build: `DIFFDRIVE_PLATFORMS` (as `--platforms` takes it) when set, else every
/// platform whose toolchain is installed; says on stderr which it skips and why.
pub fn selected_platforms() -> Result<Vec<Platform>> {
    if let Some(list) = std::env::var_os("DIFFDRIVE_PLATFORMS") {
        let list = list.to_string_lossy();
        let chosen =
            parse_platforms(&list).map_err(|e| anyhow::anyhow!("DIFFDRIVE_PLATFORMS: {e}"))?;
        for p in &chosen {
            if let Err(why) = p.availability() {
                bail!("cannot build the {} binaries: {why}", p.name());
            }
        }
        return Ok(chosen);
    }
    let mut chosen = Vec::new();
    for p in Platform::ALL {
        match p.availability() {
            Ok(()) => chosen.push(p),
            Err(why) => eprintln!("package: skipping {}: {why}", p.name()),
        }
    }
    if chosen.is_empty() {
        bail!("no platform can be built here");
    }
    Ok(chosen)
}

/// Where cargo writes a platform's FMU binaries.
fn binary_dir(platform: Platform, debug: bool) -> PathBuf {
    let profile = fmu_profile(debug).1;
    if Platform::host() == Some(platform) {
        target_dir().join(profile)
    } else {
        target_dir().join(platform.triple()).join(profile)
    }
}

/// `cargo build` of the FMU crates for one platform, with the `fmu-release` profile
/// unless `debug`. The host platform builds without `--target` (binaries in
/// `target/<profile>/`), the others in `target/<triple>/<profile>/`.
pub fn build_binaries(platform: Platform, debug: bool) -> Result<()> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.arg("build").current_dir(workspace_root());
    cmd.args(["--profile", fmu_profile(debug).0]);
    if Platform::host() != Some(platform) {
        cmd.args(["--target", platform.triple()]);
    }
    for fmu in ALL {
        cmd.args(["-p", fmu.crate_name]);
    }
    let status = cmd
        .status()
        .context("cannot run cargo to build the FMU binaries")?;
    if !status.success() {
        bail!(
            "building the FMU binaries for {} failed ({status})",
            platform.name()
        );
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

/// The files of `fmu/<crate>/resources/`, sorted (none when the folder is absent).
pub fn resource_files(crate_name: &str) -> Result<Vec<PathBuf>> {
    let resources = workspace_root()
        .join("fmu")
        .join(crate_name)
        .join("resources");
    let mut files = Vec::new();
    if resources.is_dir() {
        for entry in std::fs::read_dir(&resources)
            .with_context(|| format!("reading {}", resources.display()))?
        {
            let path = entry?.path();
            if path.is_file() {
                files.push(path);
            }
        }
    }
    files.sort();
    Ok(files)
}

/// Writes one .fmu from its built binaries, one per platform, with the reference result
/// (`extra/org.fmi-standard.fmi-ls-ref/`, `documentation/fmi-ls-ref.html`) of a run of
/// `host_binary`, this machine's build of the same crate. Entries carry a fixed timestamp
/// so that the same inputs give the same archive.
pub fn write_fmu(
    fmu: &FmuEntry,
    binaries: &[(Platform, PathBuf)],
    host_binary: &Path,
    out: &Path,
) -> Result<()> {
    let problems = (fmu.problems)();
    let info = (fmu.info)();
    if !problems.is_empty() {
        bail!(
            "{}: the declaration is not legal:\n  {}",
            info.model_name,
            problems.join("\n  ")
        );
    }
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
    for (platform, binary) in binaries {
        let bytes =
            std::fs::read(binary).with_context(|| format!("reading {}", binary.display()))?;
        add(&platform.fmu_entry(info.model_identifier), &bytes)?;
    }
    add("documentation/index.html", (fmu.documentation)().as_bytes())?;
    let platforms: Vec<Platform> = binaries.iter().map(|(p, _)| *p).collect();
    for (name, bytes) in licenses::license_files(fmu.crate_name, &platforms)? {
        add(&format!("documentation/licenses/{name}"), &bytes)?;
    }
    add("model.png", &std::fs::read(&icon)?)?;
    let resource_files = resource_files(fmu.crate_name)?;
    for path in &resource_files {
        let name = path.file_name().unwrap().to_string_lossy();
        add(&format!("resources/{name}"), &std::fs::read(path)?)?;
    }
    for (name, bytes) in reference::reference_files(fmu, host_binary)? {
        add(&name, &bytes)?;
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
    // Through a temporary file renamed into place, with the mode the umask gives.
    crate::output::write_bytes(path, bytes)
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
/// The platforms are those of `selected_platforms`.
pub fn package(debug: bool) -> Result<Vec<PathBuf>> {
    package_for(debug, &selected_platforms()?)
}

/// `package` for the given platforms (`diffdrive package --platforms linux64,win64`).
pub fn package_for(debug: bool, platforms: &[Platform]) -> Result<Vec<PathBuf>> {
    let written = package_fmus(debug, platforms)?;
    for name in refresh_descriptions()? {
        eprintln!("updated modelDescription/{name}.xml");
    }
    copy_into_python_package(&written)?;
    Ok(written)
}

/// Where the Python package keeps the packaged FMUs and systems: its wheel ships them.
pub fn python_data_dir() -> PathBuf {
    workspace_root().join("python/diffdrive/data")
}

/// Copies each written .fmu and .ssp into [`python_data_dir`] (`fmu/`, `ssp/`), and
/// removes the files there that this packaging did not write, so the wheel ships exactly
/// what `target/` has. Nothing happens in a tree without the Python package.
fn copy_into_python_package(written: &[PathBuf]) -> Result<()> {
    let data = python_data_dir();
    if !data.parent().is_some_and(Path::is_dir) {
        return Ok(());
    }
    for kind in ["fmu", "ssp"] {
        let dir = data.join(kind);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let mine: Vec<&PathBuf> = written
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == kind))
            .collect();
        for src in &mine {
            let bytes = std::fs::read(src).with_context(|| format!("reading {}", src.display()))?;
            let out = dir.join(src.file_name().expect("a packaged file"));
            write_if_changed(&out, &bytes)?;
            // Readable by all, as installed package files are (a temporary file is 0600).
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o644))?;
            }
        }
        for entry in std::fs::read_dir(&dir)? {
            let path = entry?.path();
            if !mine.iter().any(|p| p.file_name() == path.file_name()) {
                std::fs::remove_file(&path)
                    .with_context(|| format!("removing {}", path.display()))?;
            }
        }
    }
    Ok(())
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
            package_fmus(false, &selected_platforms()?)?;
            Ok(())
        };
        lock().map_err(|e| format!("{e:#}"))
    })
    .clone()
    .map_err(|e| anyhow::anyhow!("packaging the FMUs for the tests failed: {e}"))
}

/// The binary of an FMU crate as cargo wrote it for `platform`.
pub fn built_binary(fmu: &FmuEntry, platform: Platform, debug: bool) -> PathBuf {
    binary_dir(platform, debug).join(platform.cargo_file(fmu.crate_name))
}

/// Builds the FMU binaries and writes every .fmu and shipped .ssp. The host platform's
/// binaries are built even when `platforms` leaves them out: the reference results are
/// runs of them (they are shipped only for the platforms asked for).
fn package_fmus(debug: bool, platforms: &[Platform]) -> Result<Vec<PathBuf>> {
    if platforms.is_empty() {
        bail!("no platform to build");
    }
    let host = Platform::host().context(
        "this host is no FMI 2.0 platform (linux64, win64, darwin64): the reference \
         results need a run of the FMUs here",
    )?;
    let mut build = platforms.to_vec();
    if !build.contains(&host) {
        build.push(host);
    }
    for &platform in &build {
        let t = std::time::Instant::now();
        build_binaries(platform, debug)?;
        eprintln!(
            "package: built the {} binaries ({:.1} s)",
            platform.name(),
            t.elapsed().as_secs_f64()
        );
    }
    std::fs::create_dir_all(fmu_dir())?;
    let mut written = Vec::new();
    let t = std::time::Instant::now();
    for fmu in ALL {
        let binaries: Vec<(Platform, PathBuf)> = platforms
            .iter()
            .map(|&p| (p, built_binary(fmu, p, debug)))
            .collect();
        let out = fmu_path((fmu.info)().model_name);
        write_fmu(fmu, &binaries, &built_binary(fmu, host, debug), &out)?;
        written.push(out);
    }
    eprintln!(
        "package: wrote the FMUs with their reference results ({:.2} s)",
        t.elapsed().as_secs_f64()
    );
    for ssp in write_shipped_systems()? {
        written.push(ssp);
    }
    Ok(written)
}

pub fn ssp_dir() -> PathBuf {
    target_dir().join("ssp")
}

/// The folder of the parameter sets (`.ssv`) the shipped systems share: in each archive it
/// is `resources/parameters/`, where their bindings' `source=` names them.
pub const SHARED_PARAMETERS: &str = "parameters";

/// A folder laid out as an archive's root with the shared parameter sets under
/// `resources/parameters/`, so a shipped SSD's `source=` references resolve (and are read
/// and checked) as they will inside its `.ssp`.
struct SharedParameters {
    stage: tempfile::TempDir,
    /// `systems/parameters`, the name messages give instead of the staged copy.
    origin: PathBuf,
}

impl SharedParameters {
    fn stage(systems: &Path) -> Result<SharedParameters> {
        let stage = tempfile::tempdir()?;
        copy_shared_parameters(stage.path())?;
        Ok(SharedParameters {
            stage,
            origin: systems.join(SHARED_PARAMETERS),
        })
    }

    /// The SSD at `ssd_path` read with its parameter files.
    fn parse(&self, xml: &str, ssd_path: &Path) -> Result<crate::ssp::SystemDesc> {
        let within = crate::ssp::Within::folder(self.stage.path().to_path_buf(), false);
        crate::ssp::SystemDesc::parse_in(xml, ssd_path, &within).map_err(|e| {
            let staged = self.stage.path().join("resources").join(SHARED_PARAMETERS);
            anyhow::anyhow!(e.replace(
                &staged.display().to_string(),
                &self.origin.display().to_string()
            ))
        })
    }

    /// The archive entries (`resources/parameters/x.ssv`) of the parameter files `desc`
    /// read, each once, with their bytes.
    fn entries(&self, desc: &crate::ssp::SystemDesc) -> Result<Vec<(String, Vec<u8>)>> {
        let mut files = desc.parameter_files.clone();
        files.sort();
        files.dedup();
        files
            .iter()
            .map(|f| {
                let rel = f.strip_prefix(self.stage.path())?;
                let name: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                Ok((name.join("/"), std::fs::read(f)?))
            })
            .collect()
    }
}

/// Copies the shared parameter sets (`systems/parameters/*.ssv`) into `dir/resources/
/// parameters/`, where a shipped SSD written into `dir` beside its FMUs finds them.
pub fn copy_shared_parameters(dir: &Path) -> Result<()> {
    let origin = workspace_root().join("systems").join(SHARED_PARAMETERS);
    let into = dir.join("resources").join(SHARED_PARAMETERS);
    std::fs::create_dir_all(&into).with_context(|| format!("creating {}", into.display()))?;
    for entry in
        std::fs::read_dir(&origin).with_context(|| format!("reading {}", origin.display()))?
    {
        let path = entry?.path();
        if path.is_file() {
            std::fs::copy(&path, into.join(path.file_name().unwrap()))
                .with_context(|| format!("copying {}", path.display()))?;
        }
    }
    Ok(())
}

/// Every `systems/<name>/SystemStructure.ssd` as `target/ssp/<name>.ssp`, with the FMUs
/// its components name (from `target/fmu`) and the shared parameter files its bindings
/// name (from `systems/parameters/`) under `resources/`.
pub fn write_shipped_systems() -> Result<Vec<PathBuf>> {
    let systems = workspace_root().join("systems");
    let mut written = Vec::new();
    std::fs::create_dir_all(ssp_dir())?;
    let shared = SharedParameters::stage(&systems)?;
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&systems)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("SystemStructure.ssd").is_file())
        .collect();
    dirs.sort();
    for dir in dirs {
        let ssd_path = dir.join("SystemStructure.ssd");
        let xml = std::fs::read_to_string(&ssd_path)?;
        let desc = shared.parse(&xml, &ssd_path)?;
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let out = ssp_dir().join(format!("{name}.ssp"));
        let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default());
        zip.start_file("SystemStructure.ssd", options)?;
        zip.write_all(xml.as_bytes())?;
        for (entry, bytes) in shared.entries(&desc)? {
            zip.start_file(entry, options)?;
            zip.write_all(&bytes)?;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn platforms_parse_as_the_option_takes_them() {
        assert_eq!(
            parse_platforms("linux64,win64").unwrap(),
            [Platform::Linux64, Platform::Win64]
        );
        assert_eq!(
            parse_platforms(" win64 ,win64,").unwrap(),
            [Platform::Win64]
        );
        assert!(parse_platforms("linux32").unwrap_err().contains("linux32"));
        assert!(parse_platforms("").is_err());
    }

    #[test]
    fn each_platform_has_its_place_in_the_fmu() {
        assert_eq!(
            Platform::Linux64.fmu_entry("Robot"),
            "binaries/linux64/Robot.so"
        );
        assert_eq!(
            Platform::Win64.fmu_entry("Robot"),
            "binaries/win64/Robot.dll"
        );
        assert_eq!(
            Platform::Darwin64.fmu_entry("Robot"),
            "binaries/darwin64/Robot.dylib"
        );
        assert_eq!(Platform::Win64.cargo_file("wheel_drive"), "wheel_drive.dll");
        assert_eq!(
            Platform::Linux64.cargo_file("wheel_drive"),
            "libwheel_drive.so"
        );
        assert!(Platform::Darwin64.availability().is_err() || cfg!(target_os = "macos"));
    }
}
