//! CSV joint logs: header `time` (or `t`, seconds) plus one column per joint (radians).
//! Comma-separated; blank lines and lines starting with `#` are ignored; fields are trimmed.

use super::error::DemoError;
use std::path::Path;

/// A parsed CSV joint log (not yet resampled).
#[derive(Debug, Clone, PartialEq)]
pub struct CsvLog {
    /// Joint column names, in output order.
    pub columns: Vec<String>,
    /// Sample times, s, strictly increasing.
    pub times: Vec<f64>,
    /// `values[k][c]`: joint `c` at `times[k]`, radians.
    pub values: Vec<Vec<f64>>,
}

/// Parse a CSV joint log. `required`: if given, exactly these joint columns in this order
/// (each must be in the header); otherwise every non-time column in header order.
/// A leading UTF-8 byte-order mark (spreadsheet exports) is skipped.
pub fn parse_csv(text: &str, file: &Path, required: Option<&[String]>) -> Result<CsvLog, DemoError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines =
        text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        return Err(DemoError::Syntax {
            file: file.to_path_buf(),
            line: 1,
            expected: "a header line `time,<joint>,...`".into(),
            found: "empty file".into(),
        });
    };
    let header: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
    for (i, h) in header.iter().enumerate() {
        if header[..i].contains(h) {
            return Err(DemoError::Duplicate {
                file: file.to_path_buf(),
                line: hline,
                what: format!("column `{h}` (header field {})", i + 1),
                first_line: hline,
            });
        }
    }
    let tcol = header.iter().position(|h| h.eq_ignore_ascii_case("time") || h.eq_ignore_ascii_case("t"));
    let wanted: Vec<String> = match required {
        Some(r) => r.to_vec(),
        None => header.iter().enumerate().filter(|(i, _)| Some(*i) != tcol).map(|(_, h)| h.clone()).collect(),
    };
    let mut missing: Vec<String> = Vec::new();
    if tcol.is_none() {
        missing.push("time".into());
    }
    let idx: Vec<Option<usize>> = wanted.iter().map(|w| header.iter().position(|h| h == w)).collect();
    for (w, i) in wanted.iter().zip(&idx) {
        if i.is_none() {
            missing.push(w.clone());
        }
    }
    if wanted.is_empty() && missing.is_empty() {
        missing.push("<at least one joint column>".into());
    }
    if !missing.is_empty() {
        return Err(DemoError::MissingColumn {
            file: file.to_path_buf(),
            line: hline,
            missing,
            expected: match required {
                Some(r) => format!("joint columns [{}]", r.join(", ")),
                None => "one column per joint (radians)".into(),
            },
            header,
        });
    }
    let tcol = tcol.unwrap_or(0);
    let idx: Vec<usize> = idx.into_iter().flatten().collect();
    let mut times = Vec::new();
    let mut values = Vec::new();
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != header.len() {
            return Err(DemoError::FieldCount {
                file: file.to_path_buf(),
                line,
                expected: header.len(),
                found: fields.len(),
            });
        }
        let num = |c: usize| -> Result<f64, DemoError> {
            let s = fields[c];
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(DemoError::NonFinite {
                    file: file.to_path_buf(),
                    line,
                    what: format!("column `{}`", header[c]),
                    found: s.into(),
                }),
                Err(_) => Err(DemoError::NotANumber {
                    file: file.to_path_buf(),
                    line,
                    what: format!("column `{}`", header[c]),
                    found: s.into(),
                }),
            }
        };
        let t = num(tcol)?;
        if let Some(&p) = times.last() {
            if t <= p {
                return Err(DemoError::TimeNotIncreasing { file: file.to_path_buf(), line, previous: p, found: t });
            }
        }
        let row = idx.iter().map(|&c| num(c)).collect::<Result<Vec<f64>, _>>()?;
        times.push(t);
        values.push(row);
    }
    if times.len() < 2 {
        return Err(DemoError::TooFewFrames { file: file.to_path_buf(), found: times.len() });
    }
    Ok(CsvLog { columns: wanted, times, values })
}
