//! The files the tools write: CSV of numbers (each in the shortest form that reads back
//! exactly), CSV of text cells, and plain text, with the path in every error.
//!
//! Every file is written to a temporary file beside its target and renamed into place
//! once it is complete ([`OutputFile`]): a failure, a full disk or a kill part way leaves
//! the old file whole and no partial one. A target that is not a regular file
//! (`/dev/null`, a pipe) is written directly.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};

use crate::interrupt::Polling;

mod sink;
pub use sink::{Recording, RowSink};

enum Target {
    /// A temporary file beside the target, renamed into place by [`OutputFile::commit`].
    Temp(tempfile::NamedTempFile),
    /// A target that is not a regular file, written directly.
    Direct(File),
}

/// A file being written: a temporary file beside `path` until [`OutputFile::commit`]
/// renames it into place. Dropped uncommitted (an error, an interrupt), it is removed
/// and the old file at `path` stays as it was.
pub struct OutputFile {
    path: PathBuf,
    /// The file the rename replaces: `path`, or where `path` links to.
    target: PathBuf,
    file: Target,
    /// The temporary file listed, so a second signal that ends the process at once
    /// removes it too (dropped after `file`).
    _listed: Option<crate::scratch::Listed>,
    /// A signal while the temporary file exists only sets the interrupt flag, so the file
    /// is removed before the process ends.
    _polling: Polling,
}

/// Refuses, before anything runs, an output the run could not write or that would destroy
/// one of its `inputs`: a directory, a folder that does not exist, or a file that is one of
/// the inputs (compared as files, so a symlink or another spelling of an input is caught).
pub fn check_output(out: &Path, inputs: &[PathBuf]) -> Result<()> {
    if out.is_dir() {
        anyhow::bail!(
            "{} is a directory: the output names the file to write",
            out.display()
        );
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        anyhow::bail!(
            "{}: the folder {} does not exist",
            out.display(),
            dir.display()
        );
    }
    for input in inputs {
        if same_file(out, input) {
            anyhow::bail!(
                "{} is the input {}: writing it would destroy it; choose another output file",
                out.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// Whether two paths name one existing file (through links and other spellings).
fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        matches!(
            (std::fs::canonicalize(a), std::fs::canonicalize(b)),
            (Ok(x), Ok(y)) if x == y
        )
    }
}

impl OutputFile {
    /// Starts writing `path` (its folder must exist).
    pub fn create(path: &Path) -> Result<OutputFile> {
        let polling = Polling::new();
        let meta = std::fs::symlink_metadata(path).ok();
        // Replace what a link points to, not the link.
        let target = match &meta {
            Some(m) if m.file_type().is_symlink() => {
                std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
            }
            _ => path.to_path_buf(),
        };
        let existing = std::fs::metadata(&target).ok();
        if existing
            .as_ref()
            .is_some_and(|m| !m.is_file() && !m.is_dir())
        {
            let file =
                File::create(&target).with_context(|| format!("creating {}", path.display()))?;
            return Ok(OutputFile {
                path: path.to_path_buf(),
                target,
                file: Target::Direct(file),
                _listed: None,
                _polling: polling,
            });
        }
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = target
            .file_name()
            .map(|n| format!(".{}.", n.to_string_lossy()))
            .unwrap_or_else(|| ".output.".into());
        let mut builder = tempfile::Builder::new();
        builder.prefix(&name).suffix(".tmp");
        // The mode a plain File::create would give: 0o666 less the umask for a new file,
        // the old file's for a replaced one.
        #[cfg(unix)]
        let mode = {
            use std::os::unix::fs::PermissionsExt;
            std::fs::Permissions::from_mode(0o666)
        };
        #[cfg(unix)]
        builder.permissions(mode);
        let tmp = builder.tempfile_in(&dir).with_context(|| {
            format!(
                "creating {} (a temporary file in {})",
                path.display(),
                dir.display()
            )
        })?;
        if let Some(m) = existing.filter(|m| m.is_file()) {
            std::fs::set_permissions(tmp.path(), m.permissions())
                .with_context(|| format!("creating {}", path.display()))?;
        }
        Ok(OutputFile {
            path: path.to_path_buf(),
            target,
            _listed: Some(crate::scratch::Listed::file(tmp.path())),
            file: Target::Temp(tmp),
            _polling: polling,
        })
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Syncs the file and renames it into place.
    pub fn commit(self) -> Result<()> {
        let path = &self.path;
        match self.file {
            Target::Direct(mut f) => f
                .flush()
                .with_context(|| format!("writing {}", path.display())),
            Target::Temp(tmp) => {
                tmp.as_file()
                    .sync_all()
                    .with_context(|| format!("writing {}", path.display()))?;
                tmp.persist(&self.target)
                    .map_err(|e| anyhow!(e.error))
                    .with_context(|| format!("replacing {}", path.display()))?;
                Ok(())
            }
        }
    }

    fn file(&mut self) -> &mut File {
        match &mut self.file {
            Target::Temp(t) => t.as_file_mut(),
            Target::Direct(f) => f,
        }
    }
}

impl Write for OutputFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file().write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.file().write_all(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file().flush()
    }
}

/// Writes `bytes` to `path`, replacing it only once they are all written.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = OutputFile::create(path)?;
    f.write_all(bytes)
        .with_context(|| format!("writing {}", path.display()))?;
    f.commit()
}

/// Formats rows of numbers into a CSV writer, each number in the shortest form that reads
/// back exactly, without an allocation per row or value.
struct NumberRows {
    digits: Vec<ryu::Buffer>,
}

impl NumberRows {
    fn new() -> Self {
        NumberRows { digits: Vec::new() }
    }

    fn write<W: Write>(&mut self, w: &mut csv::Writer<W>, row: &[f64]) -> csv::Result<()> {
        self.write_with(w, row, &[])
    }

    /// A row of numbers, then text cells.
    fn write_with<W: Write>(
        &mut self,
        w: &mut csv::Writer<W>,
        row: &[f64],
        cells: &[String],
    ) -> csv::Result<()> {
        if self.digits.len() < row.len() {
            self.digits.resize_with(row.len(), ryu::Buffer::new);
        }
        let fields = row
            .iter()
            .zip(self.digits.iter_mut())
            .map(|(v, d)| d.format(*v).as_bytes())
            .chain(cells.iter().map(|c| c.as_bytes()));
        w.write_record(fields)
    }
}

fn finish_csv(w: csv::Writer<OutputFile>) -> Result<()> {
    let file = w.into_inner().map_err(|e| anyhow!(e.error().to_string()))?;
    file.commit()
}

/// Writes rows of numbers as CSV under `header`, each number in the shortest form that
/// reads back exactly (scientific notation when very small or large).
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<()> {
    let mut w = csv::Writer::from_writer(OutputFile::create(path)?);
    let context = || format!("writing {}", path.display());
    w.write_record(header).with_context(context)?;
    let mut numbers = NumberRows::new();
    for row in rows {
        numbers.write(&mut w, row).with_context(context)?;
    }
    finish_csv(w).with_context(context)
}

/// Writes rows of text cells as CSV under `header` (cells quoted where CSV needs it).
pub fn write_table<R, C>(path: &Path, header: &[&str], rows: R) -> Result<()>
where
    R: IntoIterator,
    R::Item: IntoIterator<Item = C>,
    C: AsRef<[u8]>,
{
    let mut w = csv::Writer::from_writer(OutputFile::create(path)?);
    let context = || format!("writing {}", path.display());
    w.write_record(header).with_context(context)?;
    for row in rows {
        w.write_record(row).with_context(context)?;
    }
    finish_csv(w).with_context(context)
}

/// A number as a text cell: Rust's round-trip (`{:?}`) form, e.g. `0.5`, `3.0`, `1e-5`.
pub fn real_cell(v: f64) -> String {
    format!("{v:?}")
}

/// A number for a message, as a person would type it: `1e-12`, `0.001`, `3600`, `1e12`.
pub fn number(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Writes `text` to `path`.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_bytes(path, text.as_bytes())
}

enum Chunk {
    /// Rows of numbers, and of each row its text cells (none when no column is text).
    Rows(Vec<f64>, Vec<String>),
    /// Everything is sent: flush and rename the file into place.
    Commit,
}

/// Values per chunk handed to the writer thread (64 KiB of numbers).
const CHUNK_VALUES: usize = 8192;
/// Chunks in flight between the run and the writer thread: the memory bound of the stream.
const CHUNKS_IN_FLIGHT: usize = 4;

/// Rows of numbers streamed to a CSV file as they come ([`write_csv`]'s bytes, without
/// holding the rows): the run copies each row into a chunk, a writer thread formats full
/// chunks, so formatting overlaps the run and at most [`CHUNKS_IN_FLIGHT`] chunks are held.
/// The file is renamed into place by [`CsvStream::finish`]; dropped before, it is removed.
/// Text columns (recorded Strings) follow the numbers, quoted as RFC 4180 asks (a cell
/// with a comma, a quote or a line break in quotes, quotes doubled).
pub struct CsvStream {
    path: PathBuf,
    width: usize,
    /// The text columns after the numbers.
    text_width: usize,
    chunk: Vec<f64>,
    text_chunk: Vec<String>,
    chunk_values: usize,
    rows: u64,
    tx: Option<SyncSender<Chunk>>,
    writer: Option<JoinHandle<Result<()>>>,
}

impl CsvStream {
    /// Creates the file (a temporary one beside `path`) and writes the header.
    pub fn create(path: &Path, header: &[&str]) -> Result<CsvStream> {
        Self::create_with_text(path, header, &[])
    }

    /// Like [`CsvStream::create`], with text columns `text_header` after the numbers
    /// (their cells come through [`RowSink::text_row`]).
    pub fn create_with_text(
        path: &Path,
        header: &[&str],
        text_header: &[&str],
    ) -> Result<CsvStream> {
        let mut w = csv::Writer::from_writer(OutputFile::create(path)?);
        w.write_record(header.iter().chain(text_header))
            .with_context(|| format!("writing {}", path.display()))?;
        let width = header.len().max(1);
        let text_width = text_header.len();
        let chunk_values = (CHUNK_VALUES / width).max(1) * width;
        let (tx, rx) = std::sync::mpsc::sync_channel(CHUNKS_IN_FLIGHT);
        let display = path.to_path_buf();
        let writer = std::thread::Builder::new()
            .name("csv writer".into())
            .spawn(move || {
                write_chunks(w, rx, width, text_width)
                    .with_context(|| format!("writing {}", display.display()))
            })
            .context("starting the CSV writer thread")?;
        Ok(CsvStream {
            path: path.to_path_buf(),
            width,
            text_width,
            chunk: Vec::with_capacity(chunk_values),
            text_chunk: Vec::new(),
            chunk_values,
            rows: 0,
            tx: Some(tx),
            writer: Some(writer),
        })
    }

    /// The rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn send(&mut self, chunk: Chunk) -> Result<()> {
        let sent = self.tx.as_ref().map(|tx| tx.send(chunk));
        match sent {
            Some(Ok(())) => Ok(()),
            // The writer stopped: its error says why.
            _ => Err(self
                .join()
                .err()
                .unwrap_or_else(|| anyhow!("writing {}: the writer stopped", self.path.display()))),
        }
    }

    fn join(&mut self) -> Result<()> {
        self.tx = None;
        match self.writer.take() {
            Some(h) => h
                .join()
                .map_err(|_| anyhow!("writing {}: the writer panicked", self.path.display()))?,
            None => Ok(()),
        }
    }

    /// Sends what is left, then renames the file into place; returns the rows written.
    pub fn finish(mut self) -> Result<u64> {
        if !self.chunk.is_empty() {
            let chunk = std::mem::take(&mut self.chunk);
            let texts = std::mem::take(&mut self.text_chunk);
            self.send(Chunk::Rows(chunk, texts))?;
        }
        self.send(Chunk::Commit)?;
        self.join()?;
        Ok(self.rows)
    }
}

impl RowSink for CsvStream {
    #[inline]
    fn row(&mut self, row: &[f64]) -> Result<()> {
        debug_assert_eq!(row.len(), self.width);
        // A full chunk goes before the row is added: the row's texts may still come.
        if self.chunk.len() >= self.chunk_values {
            let next = Vec::with_capacity(self.chunk_values);
            let full = std::mem::replace(&mut self.chunk, next);
            let texts = std::mem::take(&mut self.text_chunk);
            self.send(Chunk::Rows(full, texts))?;
        }
        self.chunk.extend_from_slice(row);
        // Empty cells until text_row fills them (a call skipped for numbers only: the PI
        // loop's cost per point is measured inside this sink).
        if self.text_width > 0 {
            self.text_chunk
                .resize(self.text_chunk.len() + self.text_width, String::new());
        }
        self.rows += 1;
        Ok(())
    }

    fn text_row(&mut self, texts: &[String]) -> Result<()> {
        debug_assert_eq!(texts.len(), self.text_width);
        let start = self.text_chunk.len() - self.text_width;
        for (cell, t) in self.text_chunk[start..].iter_mut().zip(texts) {
            cell.clone_from(t);
        }
        Ok(())
    }
}

impl Drop for CsvStream {
    /// Uncommitted: the writer thread drops the temporary file; wait for it.
    fn drop(&mut self) {
        let _ = self.join();
    }
}

fn write_chunks(
    mut w: csv::Writer<OutputFile>,
    rx: Receiver<Chunk>,
    width: usize,
    text_width: usize,
) -> Result<()> {
    let mut numbers = NumberRows::new();
    // A closed channel without Commit: the run failed; dropping `w` removes the file.
    while let Ok(chunk) = rx.recv() {
        match chunk {
            Chunk::Rows(values, _) if text_width == 0 => {
                for row in values.chunks(width) {
                    numbers.write(&mut w, row)?;
                }
            }
            Chunk::Rows(values, texts) => {
                for (row, cells) in values.chunks(width).zip(texts.chunks(text_width)) {
                    numbers.write_with(&mut w, row, cells)?;
                }
            }
            Chunk::Commit => return finish_csv(w),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_columns_follow_the_numbers_across_chunks_quoted_where_csv_needs_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut csv = CsvStream::create_with_text(&path, &["time", "x"], &["s"]).unwrap();
        // More rows than one chunk holds, so rows and their texts cross chunk boundaries.
        let n = CHUNK_VALUES;
        for k in 0..n {
            csv.row(&[k as f64, 0.5]).unwrap();
            csv.text_row(&[format!("a,\"{k}\"")]).unwrap();
        }
        assert_eq!(csv.finish().unwrap(), n as u64);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("time,x,s"));
        for (k, line) in lines.enumerate() {
            assert_eq!(line, format!("{k}.0,0.5,\"a,\"\"{k}\"\"\""));
        }
        assert_eq!(text.lines().count(), n + 1);
    }
}
