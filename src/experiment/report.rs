//! The tables of the results: the metrics table, markdown tables with padded columns, and
//! the number formats of the text.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use crate::output;

/// One row of the metrics table.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metric {
    pub group: &'static str,
    pub quantity: String,
    /// `None`: not reached (explained in the note).
    pub value: Option<f64>,
    pub unit: &'static str,
    /// What the paper publishes or the design predicts, as text ("" when nothing).
    pub reference: String,
    pub note: String,
}

/// A number with four significant digits, in scientific notation when very small or large.
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..5).contains(&mag) {
        let decimals = (3 - mag).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// A parameter value for running text: at most six significant digits, no trailing zeros.
pub fn fmt_short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{v:e}");
    }
    let decimals = (5 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

pub fn value_text(m: &Metric) -> String {
    m.value.map(fmt_num).unwrap_or_else(|| "not reached".into())
}

/// The table as GitHub markdown, columns padded so it also reads as plain text.
pub fn metrics_markdown(metrics: &[Metric]) -> String {
    let header = [
        "group",
        "quantity",
        "measured",
        "unit",
        "paper / prediction",
        "note",
    ];
    let rows: Vec<Vec<String>> = metrics
        .iter()
        .map(|m| {
            vec![
                m.group.to_string(),
                m.quantity.clone(),
                value_text(m),
                m.unit.to_string(),
                m.reference.clone(),
                m.note.clone(),
            ]
        })
        .collect();
    markdown_table(&header, &rows)
}

/// The table as CSV, each value in its round-trip form (empty when not reached).
pub fn write_metrics_csv(path: &Path, metrics: &[Metric]) -> Result<()> {
    let rows = metrics.iter().map(|m| {
        [
            m.group.to_string(),
            m.quantity.clone(),
            m.value.map(output::real_cell).unwrap_or_default(),
            m.unit.to_string(),
            m.reference.clone(),
            m.note.clone(),
        ]
    });
    output::write_table(
        path,
        &["group", "quantity", "value", "unit", "reference", "note"],
        rows,
    )
}

/// A markdown table with padded columns.
pub fn markdown_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let esc = |s: &str| s.replace('|', "\\|");
    let header: Vec<String> = header.iter().map(|h| esc(h)).collect();
    let rows: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|c| esc(c)).collect())
        .collect();
    let mut width: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let mut s = String::from("|");
        for (c, w) in cells.iter().zip(&width) {
            write!(s, " {c}{} |", " ".repeat(w - c.chars().count())).unwrap();
        }
        s.push('\n');
        s
    };
    let mut out = line(&header);
    out.push('|');
    for w in &width {
        write!(out, "{}|", "-".repeat(w + 2)).unwrap();
    }
    out.push('\n');
    for r in &rows {
        out.push_str(&line(r));
    }
    out
}

/// A value, or "not reached" for `None`.
pub fn opt(v: Option<f64>) -> String {
    v.map(fmt_num).unwrap_or_else(|| "not reached".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_the_markdown_table() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(0.25), "0.2500");
        assert_eq!(fmt_num(12.2345), "12.23");
        assert_eq!(fmt_num(-2.9529), "-2.953");
        assert_eq!(fmt_num(2.3216e-5), "2.322e-5");
        assert_eq!(fmt_short(1.5), "1.5");
        assert_eq!(fmt_short(3.0), "3");
        assert_eq!(fmt_short(-0.005), "-0.005");
        assert_eq!(fmt_short(5.67), "5.67");
        assert_eq!(fmt_short(0.1), "0.1");
        let rows = vec![
            Metric {
                group: "g",
                quantity: "a".into(),
                value: Some(1.0),
                unit: "m",
                reference: "2".into(),
                note: "n".into(),
            },
            Metric {
                group: "g",
                quantity: "longer quantity".into(),
                value: None,
                unit: "s",
                ..Metric::default()
            },
            Metric {
                group: "g",
                quantity: "peak |i|".into(),
                value: Some(0.5),
                unit: "A",
                note: "a | b".into(),
                ..Metric::default()
            },
        ];
        let md = metrics_markdown(&rows);
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 5);
        assert!(lines[1].starts_with("|--"));
        assert!(lines[3].contains("not reached"));
        // Every line has the same width and six columns.
        assert!(
            lines
                .iter()
                .all(|l| l.chars().count() == lines[0].chars().count())
        );
        // Pipes inside cells are escaped.
        assert!(lines[4].contains("peak \\|i\\|") && lines[4].contains("a \\| b"));
        assert!(
            lines
                .iter()
                .all(|l| l.replace("\\|", "").matches('|').count() == 7)
        );
    }
}
