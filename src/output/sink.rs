//! The observers of a run: each recorded row goes to a [`RowSink`] as it is taken.

use anyhow::Result;

/// Where a run puts each recorded row: time, then the recorded variables
/// (`master::Simulation::header`). A file streams them ([`CsvStream`]); a
/// [`Recording`] keeps them in memory.
pub trait RowSink {
    fn row(&mut self, row: &[f64]) -> Result<()>;
    /// The recorded Strings (`master::Simulation::text_names`) of the row just handed to
    /// [`RowSink::row`]; called only when Strings are recorded. A sink of numbers ignores them.
    fn text_row(&mut self, _texts: &[String]) -> Result<()> {
        Ok(())
    }
}

/// The rows of a run: time, then `record_names`.
#[derive(Clone, Debug)]
pub struct Recording {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl RowSink for Recording {
    fn row(&mut self, row: &[f64]) -> Result<()> {
        self.rows.push(row.to_vec());
        Ok(())
    }
}

impl Recording {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}
