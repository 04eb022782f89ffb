//! ZIP archives (.fmu, .ssp) read within bounds: the entries a run needs extracted and
//! nothing else, each counted by the bytes it really holds (not by its header), symbolic
//! links and names that leave the archive refused. The `zip` crate reads the format; what
//! it leaves to its callers (which entries, how much, links) is decided here.
//!
//! The bounds, each raised by an environment variable:
//!
//! | bound                                  | default   | variable                     |
//! |----------------------------------------|-----------|------------------------------|
//! | entries in one archive                 | 10,000    | `DIFFDRIVE_MAX_ENTRIES`      |
//! | bytes of one entry, uncompressed       | 512 MiB   | `DIFFDRIVE_MAX_ENTRY_MB`     |
//! | bytes taken from one archive in total  | 2,048 MiB | `DIFFDRIVE_MAX_UNPACKED_MB`  |

use std::collections::HashMap;
use std::io::{Read, Seek, Write};
use std::path::{Component, Path, PathBuf};

/// The bounds of one archive (see the module's table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    pub entries: usize,
    pub entry_bytes: u64,
    pub total_bytes: u64,
}

const MIB: u64 = 1 << 20;

impl Default for Limits {
    fn default() -> Self {
        Limits {
            entries: 10_000,
            entry_bytes: 512 * MIB,
            total_bytes: 2048 * MIB,
        }
    }
}

impl Limits {
    /// The defaults, each replaced by its environment variable where that is set.
    pub fn from_env() -> Result<Limits, String> {
        let mut limits = Limits::default();
        if let Some(n) = env_number("DIFFDRIVE_MAX_ENTRIES")? {
            limits.entries = usize::try_from(n).unwrap_or(usize::MAX);
        }
        if let Some(n) = env_number("DIFFDRIVE_MAX_ENTRY_MB")? {
            limits.entry_bytes = n.saturating_mul(MIB);
        }
        if let Some(n) = env_number("DIFFDRIVE_MAX_UNPACKED_MB")? {
            limits.total_bytes = n.saturating_mul(MIB);
        }
        Ok(limits)
    }
}

fn env_number(name: &str) -> Result<Option<u64>, String> {
    match std::env::var(name) {
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(_)) => Err(format!("{name} is not a whole number")),
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(n) if n > 0 => Ok(Some(n)),
            _ => Err(format!("{name}=\"{v}\" is not a whole number above 0")),
        },
    }
}

/// An open archive: its entries by their names (normalized: `./a//b` is `a/b`), and the
/// bytes taken from it so far.
pub struct Archive<R> {
    zip: zip::ZipArchive<R>,
    /// What errors call it: the file, or `outer.ssp!inner.fmu`.
    name: PathBuf,
    entries: HashMap<String, usize>,
    limits: Limits,
    taken: u64,
}

impl Archive<std::fs::File> {
    /// Opens the ZIP archive at `path`, with the bounds of the environment.
    pub fn open(path: &Path) -> Result<Self, String> {
        let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        if !file.metadata().is_ok_and(|m| m.is_file()) {
            return Err(format!("{}: not a regular file", path.display()));
        }
        Archive::new(file, path, Limits::from_env()?)
    }
}

impl<R: Read + Seek> Archive<R> {
    /// Reads the archive's directory; `name` is what errors call it.
    pub fn new(reader: R, name: &Path, limits: Limits) -> Result<Self, String> {
        let zip = zip::ZipArchive::new(reader)
            .map_err(|e| format!("{}: not a ZIP archive: {e}", name.display()))?;
        if zip.len() > limits.entries {
            return Err(format!(
                "{}: {} entries, more than the bound of {} (DIFFDRIVE_MAX_ENTRIES raises it)",
                name.display(),
                zip.len(),
                limits.entries
            ));
        }
        let mut entries = HashMap::with_capacity(zip.len());
        for (i, raw) in zip.file_names().enumerate() {
            // A name that leaves the archive is refused when it is asked for, not here:
            // an archive may carry entries a run never reads.
            if let Some(key) = normalize(raw) {
                entries.entry(key).or_insert(i);
            }
        }
        Ok(Archive {
            zip,
            name: name.to_path_buf(),
            entries,
            limits,
            taken: 0,
        })
    }

    pub fn name(&self) -> &Path {
        &self.name
    }

    /// Whether the archive has a file entry of this (normalized) name.
    pub fn has(&self, name: &str) -> bool {
        normalize(name).is_some_and(|n| self.entries.contains_key(&n))
    }

    /// The bytes of one entry (a description, an FMU inside an SSP), within the bounds.
    pub fn read(&mut self, name: &str) -> Result<Vec<u8>, String> {
        let index = self.index_of(name)?;
        let mut bytes = Vec::new();
        self.copy(index, &mut bytes)?;
        Ok(bytes)
    }

    /// Extracts into `dir` every entry whose normalized name `want` accepts, keeping the
    /// archive's folders; returns how many files it wrote.
    pub fn extract_where(
        &mut self,
        dir: &Path,
        want: impl Fn(&str) -> bool,
    ) -> Result<usize, String> {
        let mut chosen: Vec<(String, usize)> = self
            .entries
            .iter()
            .filter(|(name, _)| want(name))
            .map(|(name, &i)| (name.clone(), i))
            .collect();
        chosen.sort_unstable_by_key(|&(_, i)| i);
        let mut written = 0;
        for (name, index) in chosen {
            if name.ends_with('/') {
                continue; // folders are made for the files in them
            }
            let path = dir.join(&name);
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent)
                    .map_err(|e| format!("{}: cannot unpack {name}: {e}", self.name.display()))?;
            }
            let mut file = std::fs::File::create(&path)
                .map_err(|e| format!("{}: cannot unpack {name}: {e}", self.name.display()))?;
            self.copy(index, &mut file)?;
            written += 1;
        }
        Ok(written)
    }

    fn index_of(&self, name: &str) -> Result<usize, String> {
        normalize(name)
            .and_then(|n| self.entries.get(&n).copied())
            .ok_or_else(|| format!("{}: no entry {name}", self.name.display()))
    }

    /// Copies entry `index` to `out`, counting the bytes it yields against the bounds.
    fn copy(&mut self, index: usize, out: &mut impl Write) -> Result<(), String> {
        let archive = self.name.display().to_string();
        let limits = self.limits;
        let taken = self.taken;
        let mut entry = self
            .zip
            .by_index(index)
            .map_err(|e| format!("{archive}: entry {index}: {e}"))?;
        let name = entry.name().to_string();
        if entry.is_symlink() {
            return Err(format!(
                "{archive}: {name} is a symbolic link, which is refused (it could name any \
                 file of this machine)"
            ));
        }
        if entry.encrypted() {
            return Err(format!("{archive}: {name} is encrypted"));
        }
        let allowed = limits
            .entry_bytes
            .min(limits.total_bytes.saturating_sub(taken));
        let mut count = 0u64;
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            let n = entry
                .read(&mut buf)
                .map_err(|e| format!("{archive}: cannot unpack {name}: {e}"))?;
            if n == 0 {
                break;
            }
            count += n as u64;
            if count > allowed {
                return Err(over_bound(&archive, &name, limits, taken));
            }
            out.write_all(&buf[..n])
                .map_err(|e| format!("{archive}: cannot unpack {name}: {e}"))?;
            if crate::interrupt::interrupted() {
                return Err(format!("{archive}: interrupted while unpacking {name}"));
            }
        }
        if count != entry.size() {
            return Err(format!(
                "{archive}: {name} holds {count} bytes where its header says {}",
                entry.size()
            ));
        }
        self.taken += count;
        Ok(())
    }
}

fn over_bound(archive: &str, name: &str, limits: Limits, taken: u64) -> String {
    if limits.total_bytes.saturating_sub(taken) < limits.entry_bytes {
        format!(
            "{archive}: unpacking {name} takes the archive past the bound of {} MiB in all \
             (DIFFDRIVE_MAX_UNPACKED_MB raises it)",
            limits.total_bytes / MIB
        )
    } else {
        format!(
            "{archive}: {name} is larger than the bound of {} MiB for one entry \
             (DIFFDRIVE_MAX_ENTRY_MB raises it)",
            limits.entry_bytes / MIB
        )
    }
}

/// The name of an entry or a relative reference with `.` and empty parts dropped and `..`
/// applied (`a/./b//c` is `a/b/c`, a folder keeps its trailing `/`); `None` when it is
/// absolute or climbs out of the archive's root.
pub fn normalize(name: &str) -> Option<String> {
    let slashed = name.replace('\\', "/");
    if slashed.starts_with('/') || Path::new(&slashed).has_root() {
        return None;
    }
    let mut parts: Vec<&str> = Vec::new();
    for part in slashed.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                parts.pop()?;
            }
            p if p.contains(':') => return None, // a Windows drive: `C:x`
            p => parts.push(p),
        }
    }
    if parts.is_empty() {
        return None;
    }
    let mut out = parts.join("/");
    if slashed.ends_with('/') {
        out.push('/');
    }
    Some(out)
}

/// `relative` (a reference in a file of `root`) resolved inside `root` lexically: `None`
/// when it leaves it (absolute, or `..` above it). No file is read.
pub fn inside(root: &Path, relative: &str) -> Option<PathBuf> {
    let name = normalize(relative)?;
    let mut path = root.to_path_buf();
    for c in Path::new(&name).components() {
        match c {
            Component::Normal(p) => path.push(p),
            _ => return None,
        }
    }
    Some(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn zip_of(entries: &[(&str, &[u8])]) -> Vec<u8> {
        let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let opts = zip::write::SimpleFileOptions::default();
        for (name, bytes) in entries {
            w.start_file(*name, opts).unwrap();
            w.write_all(bytes).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    #[test]
    fn names_are_normalized_and_those_leaving_the_archive_are_none() {
        assert_eq!(normalize("./a//b/../c").as_deref(), Some("a/c"));
        assert_eq!(normalize("resources/").as_deref(), Some("resources/"));
        assert_eq!(normalize("../a"), None);
        assert_eq!(normalize("a/../../b"), None);
        assert_eq!(normalize("/etc/passwd"), None);
        assert_eq!(normalize("C:/x"), None);
        assert_eq!(normalize("."), None);
    }

    #[test]
    fn only_the_chosen_entries_are_extracted_and_bytes_are_bounded() {
        let big = vec![7u8; 3000];
        let bytes = zip_of(&[("keep/a.txt", b"abc"), ("skip/big.bin", &big)]);
        let limits = Limits {
            entries: 10,
            entry_bytes: 2000,
            total_bytes: 10_000,
        };
        let dir = tempfile::tempdir().unwrap();
        let mut a = Archive::new(Cursor::new(bytes.clone()), Path::new("t.zip"), limits).unwrap();
        let n = a
            .extract_where(dir.path(), |n| n.starts_with("keep/"))
            .unwrap();
        assert_eq!(n, 1);
        assert_eq!(
            std::fs::read(dir.path().join("keep/a.txt")).unwrap(),
            b"abc"
        );
        assert!(!dir.path().join("skip").exists());
        let err = a.read("skip/big.bin").unwrap_err();
        assert!(err.contains("bound of 0 MiB for one entry"), "{err}");

        let few = Limits {
            entries: 1,
            ..limits
        };
        let err = Archive::new(Cursor::new(bytes), Path::new("t.zip"), few)
            .err()
            .unwrap();
        assert!(err.contains("2 entries, more than the bound of 1"), "{err}");
    }
}
