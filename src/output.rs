//! The files the tools write: CSV of numbers (each in the shortest form that reads back
//! exactly), CSV of text cells, and plain text, with the path in every error.

use std::path::Path;

use anyhow::{Context, Result};

/// Writes rows of numbers as CSV under `header`, each number in the shortest form that
/// reads back exactly (scientific notation when very small or large).
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    w.write_record(header)
        .with_context(|| format!("writing {}", path.display()))?;
    // Shortest round-trip digits, formatted without an allocation per value.
    let mut digits: Vec<ryu::Buffer> = Vec::new();
    for row in rows {
        digits.resize_with(row.len(), ryu::Buffer::new);
        let fields = row
            .iter()
            .zip(digits.iter_mut())
            .map(|(v, d)| d.format(*v).as_bytes());
        w.write_record(fields)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Writes rows of text cells as CSV under `header` (cells quoted where CSV needs it).
pub fn write_table<R, C>(path: &Path, header: &[&str], rows: R) -> Result<()>
where
    R: IntoIterator,
    R::Item: IntoIterator<Item = C>,
    C: AsRef<[u8]>,
{
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    w.write_record(header)
        .with_context(|| format!("writing {}", path.display()))?;
    for row in rows {
        w.write_record(row)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// A number as a text cell: Rust's round-trip (`{:?}`) form, e.g. `0.5`, `3.0`, `1e-5`.
pub fn real_cell(v: f64) -> String {
    format!("{v:?}")
}

/// Writes `text` to `path`.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
