//! Training data of the inverse model: a CSV log of one wheel's voltage and speed.
//!
//! The same format serves data generated in simulation (`diffdrive train generate`) and a
//! log recorded on a real robot, so the training does not care where the data came from:
//!
//! ```text
//! # comment lines start with '#' (anywhere; blank lines are ignored too)
//! time,u,omega
//! 0,2.1,0
//! 0.005,2.1,0.53
//! ```
//!
//! - the header is exactly `time,u,omega` (spaces around names are allowed);
//! - `time` \[s\]: uniform sampling at dt, taken from the first two rows; every later step
//!   must be within 0.1 % of dt;
//! - `u` \[V\]: the motor voltage commanded at `time` and held until the next row;
//! - `omega` \[rad/s\]: the wheel's angular velocity measured at `time`;
//! - every value a finite decimal number; at least [`MIN_ROWS`] rows;
//! - a UTF-8 byte order mark at the start (a CSV saved by a spreadsheet) is skipped.
//!
//! A malformed file is refused with its name, the line and the column of the problem.

use std::path::Path;

use crate::models::inverse_model::regressor;

/// The header, in order.
pub const COLUMNS: [&str; 3] = ["time", "u", "omega"];
/// Fewer rows than this cannot fill three sets with a useful number of samples each.
pub const MIN_ROWS: usize = 100;
/// How far a time step may stray from dt, relative to dt.
pub const DT_TOLERANCE: f64 = 1e-3;

/// The format, for the command line's help.
pub const FORMAT_HELP: &str = "\
Dataset format (CSV): optional '#' comment lines, then the header line `time,u,omega`, \
then one row per sample: time [s] sampled uniformly at dt (from the first two rows; every \
step within 0.1 % of dt), u [V] the motor voltage commanded at that time and held until \
the next row, omega [rad/s] the wheel speed measured at that time. Finite numbers only, \
at least 100 rows. The same format takes a log recorded on a real robot.";

/// A refused dataset: the file, the 1-based line and column, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetError {
    pub file: String,
    pub line: usize,
    /// 1-based column, when the problem is in one field.
    pub column: Option<usize>,
    pub message: String,
}

impl std::fmt::Display for DatasetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: line {}", self.file, self.line)?;
        if let Some(c) = self.column {
            write!(
                f,
                ", column {c} ({})",
                COLUMNS.get(c - 1).unwrap_or(&"extra")
            )?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DatasetError {}

/// A uniformly sampled log of `u` and `omega`.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The name it was read from or will be written as (a file name, for the metadata).
    pub name: String,
    /// The `#` lines, without the `#` and surrounding spaces.
    pub comments: Vec<String>,
    pub dt: f64,
    pub time: Vec<f64>,
    pub u: Vec<f64>,
    pub omega: Vec<f64>,
}

impl Dataset {
    pub fn len(&self) -> usize {
        self.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Parses the text of a dataset; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Dataset, DatasetError> {
        let err = |line: usize, column: Option<usize>, message: String| DatasetError {
            file: file.to_string(),
            line,
            column,
            message,
        };
        let mut comments = Vec::new();
        let mut header_seen = false;
        let (mut time, mut u, mut omega) = (Vec::new(), Vec::new(), Vec::new());
        let mut dt = f64::NAN;
        let mut last_line = 0;
        // Spreadsheets save CSV with a byte order mark: it is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (i, raw) in text.lines().enumerate() {
            let n = i + 1;
            last_line = n;
            let line = raw.trim();
            if let Some(c) = line.strip_prefix('#') {
                comments.push(c.trim().to_string());
                continue;
            }
            if line.is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if !header_seen {
                for (c, want) in COLUMNS.iter().enumerate() {
                    match fields.get(c) {
                        Some(got) if got == want => {}
                        Some(got) => {
                            return Err(err(
                                n,
                                Some(c + 1),
                                format!(
                                    "the header has '{got}' where '{want}' belongs; expected \
                                     the header '{}'",
                                    COLUMNS.join(",")
                                ),
                            ));
                        }
                        None => {
                            return Err(err(
                                n,
                                Some(c + 1),
                                format!(
                                    "the header lacks '{want}'; expected '{}'",
                                    COLUMNS.join(",")
                                ),
                            ));
                        }
                    }
                }
                if fields.len() > COLUMNS.len() {
                    return Err(err(
                        n,
                        Some(COLUMNS.len() + 1),
                        format!(
                            "the header has {} columns; expected '{}'",
                            fields.len(),
                            COLUMNS.join(",")
                        ),
                    ));
                }
                header_seen = true;
                continue;
            }
            if fields.len() > COLUMNS.len() {
                return Err(err(
                    n,
                    Some(COLUMNS.len() + 1),
                    format!("{} fields; the header has 3", fields.len()),
                ));
            }
            let mut values = [0.0; 3];
            for (c, v) in values.iter_mut().enumerate() {
                let Some(field) = fields.get(c) else {
                    return Err(err(n, Some(c + 1), "the value is missing".into()));
                };
                if field.is_empty() {
                    return Err(err(n, Some(c + 1), "the value is empty".into()));
                }
                let x: f64 = field
                    .parse()
                    .map_err(|_| err(n, Some(c + 1), format!("'{field}' is not a number")))?;
                if !x.is_finite() {
                    return Err(err(
                        n,
                        Some(c + 1),
                        format!("'{field}' is not a finite number"),
                    ));
                }
                *v = x;
            }
            let [t, uk, wk] = values;
            if let Some(&prev) = time.last() {
                let step = t - prev;
                if time.len() == 1 {
                    if step <= 0.0 {
                        return Err(err(
                            n,
                            Some(1),
                            format!("time {t} s does not increase (previous row: {prev} s)"),
                        ));
                    }
                    dt = step;
                } else if (step - dt).abs() > DT_TOLERANCE * dt {
                    return Err(err(
                        n,
                        Some(1),
                        format!(
                            "time step {step} s (from {prev} s) differs from dt = {dt} s of the \
                             first rows: the sampling must be uniform"
                        ),
                    ));
                }
            }
            time.push(t);
            u.push(uk);
            omega.push(wk);
        }
        if !header_seen {
            return Err(err(
                last_line.max(1),
                None,
                format!("no header line '{}'", COLUMNS.join(",")),
            ));
        }
        if time.len() < MIN_ROWS {
            return Err(err(
                last_line,
                None,
                format!(
                    "the data ends after {} rows; at least {MIN_ROWS} are needed",
                    time.len()
                ),
            ));
        }
        Ok(Dataset {
            name: file.to_string(),
            comments,
            dt,
            time,
            u,
            omega,
        })
    }

    /// Reads a dataset file; errors name it as given.
    pub fn load(path: &Path) -> Result<Dataset, DatasetError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DatasetError {
            file: file.clone(),
            line: 0,
            column: None,
            message: format!("cannot read: {e}"),
        })?;
        let mut data = Dataset::parse(&text, &file)?;
        data.name = path
            .file_name()
            .map_or(file, |n| n.to_string_lossy().into_owned());
        Ok(data)
    }

    /// Writes the CSV text: comments, header, rows (shortest round-trip decimal form).
    pub fn write_csv(&self, w: &mut impl std::io::Write) -> std::io::Result<()> {
        for c in &self.comments {
            writeln!(w, "# {c}")?;
        }
        writeln!(w, "{}", COLUMNS.join(","))?;
        for k in 0..self.len() {
            writeln!(w, "{},{},{}", self.time[k], self.u[k], self.omega[k])?;
        }
        Ok(())
    }

    /// The CSV text of [`Dataset::write_csv`].
    pub fn to_csv(&self) -> String {
        let mut bytes = Vec::new();
        self.write_csv(&mut bytes).expect("writing to memory");
        String::from_utf8(bytes).expect("the CSV text is UTF-8")
    }

    /// Writes the dataset to `path` (creating its folder), through a temporary file that
    /// replaces `path` only once it is complete.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        use anyhow::Context;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut file = std::io::BufWriter::new(crate::output::OutputFile::create(path)?);
        self.write_csv(&mut file)
            .with_context(|| format!("writing {}", path.display()))?;
        let file = file
            .into_inner()
            .map_err(|e| anyhow::anyhow!("writing {}: {}", path.display(), e.error()))?;
        file.commit()
    }

    /// The regressors of eq. (23) with `w(k+1) = omega(k+1)` and their targets `u(k)`,
    /// for every k with a full history: k = 2 .. len-2, in time order.
    pub fn regressors(&self) -> (Vec<[f64; 5]>, Vec<f64>) {
        let n = self.len();
        let ks = 2..n.saturating_sub(1);
        let x = ks
            .clone()
            .map(|k| {
                let w = &self.omega;
                regressor(w[k + 1], w[k], w[k - 1], w[k - 2], self.u[k - 1])
            })
            .collect();
        let y = ks.map(|k| self.u[k]).collect();
        (x, y)
    }

    /// `[min, max]` of a column.
    pub fn range(values: &[f64]) -> [f64; 2] {
        values
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[a, b], &v| {
                [a.min(v), b.max(v)]
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good(rows: usize) -> String {
        let mut s = String::from("# made by a test\ntime,u,omega\n");
        for k in 0..rows {
            s.push_str(&format!("{},{},{}\n", k as f64 * 0.005, 1.0, k as f64));
        }
        s
    }

    fn refused(text: &str) -> DatasetError {
        Dataset::parse(text, "d.csv").unwrap_err()
    }

    #[test]
    fn reads_what_it_writes() {
        let d = Dataset::parse(&good(120), "d.csv").unwrap();
        assert_eq!(d.len(), 120);
        assert_eq!(d.comments, vec!["made by a test"]);
        assert!((d.dt - 0.005).abs() < 1e-15);
        assert_eq!(Dataset::parse(&d.to_csv(), "d.csv").unwrap(), d);
        let (x, y) = d.regressors();
        assert_eq!(x.len(), 117);
        assert_eq!(
            x[0],
            [3.0, 2.0, 1.0, 0.0, 1.0],
            "w(k+1), omega(k..k-2), u(k-1)"
        );
        assert_eq!(y.len(), 117);
    }

    #[test]
    fn a_byte_order_mark_is_skipped() {
        let plain = Dataset::parse(&good(120), "d.csv").unwrap();
        let text = format!("\u{feff}{}", good(120));
        assert_eq!(Dataset::parse(&text, "d.csv").unwrap(), plain);
        let bare = good(120).replacen("# made by a test\n", "", 1);
        let with_bom = Dataset::parse(&format!("\u{feff}{bare}"), "d.csv").unwrap();
        assert_eq!(with_bom.time, plain.time);
    }

    #[test]
    fn each_problem_names_the_line_and_column() {
        let text = good(120);
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let mut with = |n: usize, row: &str| {
            let saved = std::mem::replace(&mut lines[n - 1], row.to_string());
            let e = refused(&lines.join("\n"));
            lines[n - 1] = saved;
            e
        };
        let e = with(2, "time,omega,u");
        assert_eq!((e.line, e.column), (2, Some(2)), "{e}");
        assert!(e.to_string().contains("header"), "{e}");
        let e = with(10, "0.035,abc,7");
        assert_eq!((e.line, e.column), (10, Some(2)), "{e}");
        assert!(
            e.to_string()
                .starts_with("d.csv: line 10, column 2 (u): 'abc'")
        );
        let e = with(10, "0.035,1");
        assert_eq!((e.line, e.column), (10, Some(3)), "{e}");
        assert!(e.message.contains("missing"));
        let e = with(10, "0.035,1,NaN");
        assert_eq!((e.line, e.column), (10, Some(3)), "{e}");
        assert!(e.message.contains("not a finite number"));
        let e = with(10, "0.036,1,7");
        assert_eq!((e.line, e.column), (10, Some(1)), "{e}");
        assert!(e.message.contains("uniform"));
        let e = refused(&good(50));
        assert_eq!((e.line, e.column), (52, None), "{e}");
        assert!(e.message.contains("at least 100"));
        assert!(refused("").message.contains("no header"));
    }
}
