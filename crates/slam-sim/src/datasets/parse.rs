//! Line-oriented text parsing with `FILE:LINE: reason` errors.

use std::path::{Path, PathBuf};

use crate::error::{Result, SimError};
use crate::export::read_text;

/// One non-empty, non-comment line of a data file.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Line<'a> {
    pub path: &'a Path,
    /// 1-based line number.
    pub number: usize,
    pub text: &'a str,
}

impl Line<'_> {
    /// A parse error at this line.
    pub fn error(&self, reason: impl Into<String>) -> SimError {
        SimError::Parse {
            path: self.path.to_path_buf(),
            line: self.number,
            reason: reason.into(),
        }
    }

    /// The whitespace-separated fields after skipping `skip` of them, as exactly `n` finite
    /// numbers.
    pub fn numbers(&self, skip: usize, n: usize) -> Result<Vec<f64>> {
        let fields: Vec<&str> = self.text.split_whitespace().skip(skip).collect();
        if fields.len() != n {
            return Err(self.error(format!("expected {n} numbers, found {} fields", fields.len())));
        }
        fields
            .iter()
            .map(|f| {
                f.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| self.error(format!("`{f}` is not a finite number")))
            })
            .collect()
    }

    /// The `k`-th field (0-based) as a non-negative integer id.
    pub fn id(&self, k: usize) -> Result<usize> {
        let f = self
            .text
            .split_whitespace()
            .nth(k)
            .ok_or_else(|| self.error(format!("missing field {}", k + 1)))?;
        f.parse::<usize>()
            .map_err(|_| self.error(format!("`{f}` is not a non-negative integer id")))
    }

    /// The first field.
    pub fn tag(&self) -> &str {
        self.text.split_whitespace().next().unwrap_or("")
    }
}

/// A whole text file, to be iterated as [`Line`]s.
pub(crate) struct TextFile {
    pub path: PathBuf,
    pub text: String,
}

impl TextFile {
    /// Read `path`.
    pub fn read(path: &Path) -> Result<Self> {
        Ok(Self {
            path: path.to_path_buf(),
            text: read_text(path)?,
        })
    }

    /// The data lines: blank lines and lines starting with `#` are skipped.
    pub fn lines(&self) -> impl Iterator<Item = Line<'_>> {
        self.text.lines().enumerate().filter_map(|(i, l)| {
            let t = l.trim();
            (!t.is_empty() && !t.starts_with('#')).then_some(Line {
                path: &self.path,
                number: i + 1,
                text: t,
            })
        })
    }
}
