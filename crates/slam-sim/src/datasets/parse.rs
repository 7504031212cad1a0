//! Line-oriented text parsing with `FILE:LINE: reason` errors: lines are streamed one at
//! a time with a length cap ([`MAX_LINE_BYTES`]), fields parsed into fixed-size arrays.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use crate::error::{ParseErrorKind, Result, SimError};

/// The longest line the loaders accept, in bytes (1 MiB). Data rows are well under a
/// kilobyte; the cap keeps a corrupt file (a gigabyte without a newline) from being
/// buffered whole.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// One non-empty, non-comment line of a data file.
#[derive(Debug, Clone)]
pub(crate) struct Line<'a> {
    pub path: &'a Path,
    /// 1-based line number.
    pub number: usize,
    pub text: String,
}

impl Line<'_> {
    /// A parse error at this line.
    pub fn error(&self, kind: ParseErrorKind) -> SimError {
        SimError::Parse {
            path: self.path.to_path_buf(),
            line: self.number,
            kind,
        }
    }

    /// The whitespace-separated fields after skipping `skip` of them, as exactly `N`
    /// finite numbers.
    pub fn numbers<const N: usize>(&self, skip: usize) -> Result<[f64; N]> {
        let found = self.text.split_whitespace().count().saturating_sub(skip);
        if found != N {
            return Err(self.error(ParseErrorKind::FieldCount { expected: N, found }));
        }
        let mut out = [0.0; N];
        for (v, f) in out.iter_mut().zip(self.text.split_whitespace().skip(skip)) {
            *v = f
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| self.error(ParseErrorKind::NotFinite { text: f.to_string() }))?;
        }
        Ok(out)
    }

    /// The `k`-th field (0-based) as a non-negative integer id.
    pub fn id(&self, k: usize) -> Result<usize> {
        let f = self.text.split_whitespace().nth(k).ok_or_else(|| {
            self.error(ParseErrorKind::FieldCount {
                expected: k + 1,
                found: self.text.split_whitespace().count(),
            })
        })?;
        f.parse::<usize>()
            .map_err(|_| self.error(ParseErrorKind::NotAnId { text: f.to_string() }))
    }

    /// The first field.
    pub fn tag(&self) -> &str {
        self.text.split_whitespace().next().unwrap_or("")
    }
}

/// The data lines of a text input, streamed: blank lines and lines starting with `#` are
/// skipped; a line longer than [`MAX_LINE_BYTES`] or not UTF-8 ends the iteration with an
/// error.
pub(crate) struct Lines<'a, R> {
    reader: R,
    path: &'a Path,
    number: usize,
    buf: Vec<u8>,
    failed: bool,
}

impl<'a, R: BufRead> Lines<'a, R> {
    /// The lines of `reader`; `path` names it in errors.
    pub fn new(reader: R, path: &'a Path) -> Self {
        Self {
            reader,
            path,
            number: 0,
            buf: Vec::new(),
            failed: false,
        }
    }

    /// How many lines (of any kind) have been read so far.
    pub fn count_read(&self) -> usize {
        self.number
    }

    fn error(&mut self, kind: ParseErrorKind) -> SimError {
        self.failed = true;
        SimError::Parse {
            path: self.path.to_path_buf(),
            line: self.number,
            kind,
        }
    }

    /// The next line, raw (`None` at the end).
    fn next_raw(&mut self) -> Option<Result<String>> {
        self.buf.clear();
        let cap = MAX_LINE_BYTES as u64 + 1;
        let n = match self.reader.by_ref().take(cap).read_until(b'\n', &mut self.buf) {
            Ok(n) => n,
            Err(source) => {
                self.failed = true;
                return Some(Err(SimError::Io {
                    path: self.path.to_path_buf(),
                    source,
                }));
            }
        };
        if n == 0 {
            return None;
        }
        self.number += 1;
        if self.buf.last() == Some(&b'\n') {
            self.buf.pop();
        } else if self.buf.len() > MAX_LINE_BYTES {
            return Some(Err(self.error(ParseErrorKind::LineTooLong { limit: MAX_LINE_BYTES })));
        }
        match std::str::from_utf8(&self.buf) {
            // A UTF-8 byte-order mark (editors on Windows write one) is not part of the data.
            Ok(t) if self.number == 1 => Some(Ok(t.strip_prefix('\u{feff}').unwrap_or(t).trim().to_string())),
            Ok(t) => Some(Ok(t.trim().to_string())),
            Err(_) => Some(Err(self.error(ParseErrorKind::NotUtf8))),
        }
    }
}

impl<'a, R: BufRead> Iterator for Lines<'a, R> {
    type Item = Result<Line<'a>>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.failed {
            match self.next_raw()? {
                Err(e) => return Some(Err(e)),
                Ok(t) if t.is_empty() || t.starts_with('#') => continue,
                Ok(text) => {
                    return Some(Ok(Line {
                        path: self.path,
                        number: self.number,
                        text,
                    }));
                }
            }
        }
        None
    }
}

/// Open `path` for streaming, the error naming the file.
pub(crate) fn open(path: &Path) -> Result<BufReader<File>> {
    File::open(path).map(BufReader::new).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Parse every data line of `reader` with `row`, in order.
pub(crate) fn rows<T>(
    reader: impl BufRead,
    path: &Path,
    mut row: impl FnMut(&Line<'_>) -> Result<T>,
) -> Result<Vec<T>> {
    Lines::new(reader, path).map(|line| row(&line?)).collect()
}

/// The error for an input with no data rows, at the line after its last.
pub(crate) fn empty(path: &Path, lines_read: usize) -> SimError {
    SimError::Parse {
        path: path.to_path_buf(),
        line: lines_read + 1,
        kind: ParseErrorKind::Empty,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn lines_are_numbered_and_capped() {
        let p = Path::new("t");
        let got: Vec<usize> = Lines::new(&b"# c\n\n1 2\r\n3"[..], p)
            .map(|l| l.unwrap().number)
            .collect();
        assert_eq!(got, vec![3, 4]);
        // A byte-order mark before the first line is not part of it.
        let first = Lines::new(&b"\xef\xbb\xbf1 2\t3 \r\n"[..], p).next().unwrap().unwrap();
        assert_eq!(first.numbers::<3>(0).unwrap(), [1.0, 2.0, 3.0]);
        let mut over = b"1\n".to_vec();
        over.extend(std::iter::repeat_n(b'7', MAX_LINE_BYTES + 1));
        let mut it = Lines::new(&over[..], p);
        assert_eq!(it.next().unwrap().unwrap().number, 1);
        let err = it.next().unwrap().unwrap_err();
        assert!(matches!(
            err,
            SimError::Parse {
                line: 2,
                kind: ParseErrorKind::LineTooLong { .. },
                ..
            }
        ));
        assert!(it.next().is_none());
    }
}
