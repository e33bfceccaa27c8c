//! Numeric CSV tables, as the CLI reads and writes them.
//!
//! Rows of comma-separated numbers; blank lines and `#` comment lines are skipped. The first
//! row may be a header: every field a name, the expected column names in order (case aside,
//! e.g. `x,y,z,u,v`). Any other row that is not all numbers is an error naming its line and
//! field — a typo in the first data row is never taken for a header. Every row must have one
//! of the allowed column counts, and there must be at least one; errors name the file and
//! line.

use std::path::Path;

use crate::error::{read_text, Error, Result};

/// Reads a numeric CSV file whose rows have between `min_cols` and `max_cols` columns, named
/// `columns` (at least `max_cols` names) for its optional header.
pub fn read_table(
    path: &Path,
    min_cols: usize,
    max_cols: usize,
    columns: &[&str],
) -> Result<Vec<Vec<f64>>> {
    let text = read_text(path)?;
    parse_table(&text, path, min_cols, max_cols, columns)
}

/// Parses CSV text (see the module docs); `path` names it in errors.
pub fn parse_table(
    text: &str,
    path: &Path,
    min_cols: usize,
    max_cols: usize,
    columns: &[&str],
) -> Result<Vec<Vec<f64>>> {
    let mut rows = Vec::new();
    let mut seen_first = false;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = t.split(',').map(str::trim).collect();
        let parsed: std::result::Result<Vec<f64>, _> =
            fields.iter().map(|f| f.parse::<f64>()).collect();
        let first = !seen_first;
        seen_first = true;
        let is_header = || {
            (min_cols..=max_cols).contains(&fields.len())
                && fields.len() <= columns.len()
                && fields
                    .iter()
                    .zip(columns)
                    .all(|(f, c)| f.eq_ignore_ascii_case(c))
        };
        let values = match parsed {
            Ok(v) => v,
            Err(_) if first && is_header() => continue,
            Err(_) => {
                let bad = fields
                    .iter()
                    .find(|f| f.parse::<f64>().is_err())
                    .unwrap_or(&"");
                let hint = if first {
                    format!(
                        " (a header would be `{}`)",
                        columns[..max_cols.min(columns.len())].join(",")
                    )
                } else {
                    String::new()
                };
                let bad = if bad.is_empty() {
                    "an empty field (a trailing comma?)".to_string()
                } else {
                    format!("`{bad}`")
                };
                return Err(Error::Parse {
                    path: path.to_path_buf(),
                    line: i + 1,
                    message: format!("{bad} is not a number; fields are separated by commas{hint}"),
                });
            }
        };
        if values.len() < min_cols || values.len() > max_cols {
            let want = if min_cols == max_cols {
                format!("{min_cols}")
            } else {
                format!("{min_cols} to {max_cols}")
            };
            return Err(Error::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                message: format!("expected {want} columns, found {}", values.len()),
            });
        }
        if let Some(k) = values.iter().position(|x| !x.is_finite()) {
            return Err(Error::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                message: format!("column {} is not finite ({})", k + 1, values[k]),
            });
        }
        rows.push(values);
    }
    if rows.is_empty() {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 0,
            message: "no data rows (only blank lines, comments or a header)".into(),
        });
    }
    Ok(rows)
}
