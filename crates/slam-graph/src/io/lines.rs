//! The tokenizer shared by the graph readers: lines read one at a time with a length cap,
//! split into whitespace-separated fields, and field parsers whose errors carry
//! `FILE:LINE` and a [`ParseErrorKind`].

use std::io::{BufRead, Read};
use std::ops::ControlFlow;

use crate::error::{GraphError, ParseErrorKind, Result};

/// The longest line the readers accept, in bytes (1 MiB). A graph record is well under a
/// kilobyte; the cap keeps a corrupt or hostile file (a gigabyte without a newline) from
/// being buffered whole.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// One record line: its file, 1-based number and whitespace-separated fields (the tag
/// first).
pub(crate) struct Line<'a> {
    pub(crate) file: &'a str,
    pub(crate) number: usize,
    pub(crate) fields: Vec<&'a str>,
}

impl Line<'_> {
    /// The record's tag (the first field; lines without fields are never yielded).
    pub(crate) fn tag(&self) -> &str {
        self.fields.first().copied().unwrap_or("")
    }

    /// A parse error at this line.
    pub(crate) fn error(&self, kind: ParseErrorKind) -> GraphError {
        GraphError::Parse {
            file: self.file.to_string(),
            line: self.number,
            kind,
        }
    }

    /// Require exactly `n` fields after the tag.
    pub(crate) fn expect_len(&self, n: usize) -> Result<()> {
        let found = self.fields.len().saturating_sub(1);
        if found == n {
            Ok(())
        } else {
            Err(self.error(ParseErrorKind::FieldCount {
                tag: self.tag().to_string(),
                expected: n,
                found,
            }))
        }
    }

    fn field(&self, i: usize) -> Result<&str> {
        self.fields.get(i).copied().ok_or_else(|| {
            self.error(ParseErrorKind::FieldCount {
                tag: self.tag().to_string(),
                expected: i,
                found: self.fields.len().saturating_sub(1),
            })
        })
    }

    /// Field `i` (1-based after the tag) as a finite number.
    pub(crate) fn number(&self, i: usize) -> Result<f64> {
        let text = self.field(i)?;
        let v: f64 = text.parse().map_err(|_| {
            self.error(ParseErrorKind::NotANumber {
                field: i,
                text: text.to_string(),
            })
        })?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.error(ParseErrorKind::NotFinite {
                field: i,
                text: text.to_string(),
            }))
        }
    }

    /// `N` consecutive number fields starting at field `first`.
    pub(crate) fn numbers<const N: usize>(&self, first: usize) -> Result<[f64; N]> {
        let mut out = [0.0; N];
        for (k, v) in out.iter_mut().enumerate() {
            *v = self.number(first + k)?;
        }
        Ok(out)
    }

    /// Field `i` as a vertex id (a non-negative integer below 2^64; ids only name map
    /// entries, so a large id costs nothing).
    pub(crate) fn id(&self, i: usize) -> Result<u64> {
        let text = self.field(i)?;
        text.parse().map_err(|_| {
            self.error(ParseErrorKind::NotAnId {
                field: i,
                text: text.to_string(),
            })
        })
    }
}

/// Read one line of at most [`MAX_LINE_BYTES`] bytes (plus its newline) into `buf`;
/// `Ok(false)` at the end of the input. A longer line is an error: no more than the cap
/// is ever buffered.
fn read_bounded_line<R: BufRead>(reader: &mut R, buf: &mut Vec<u8>) -> std::io::Result<ReadLine> {
    buf.clear();
    let cap = MAX_LINE_BYTES as u64 + 1;
    let n = reader.by_ref().take(cap).read_until(b'\n', buf)?;
    if n == 0 {
        return Ok(ReadLine::End);
    }
    if buf.last() == Some(&b'\n') {
        buf.pop();
        if buf.last() == Some(&b'\r') {
            buf.pop();
        }
        Ok(ReadLine::Line)
    } else if buf.len() > MAX_LINE_BYTES {
        Ok(ReadLine::TooLong)
    } else {
        Ok(ReadLine::Line)
    }
}

enum ReadLine {
    Line,
    TooLong,
    End,
}

/// Call `each` on every record line of `reader` (blank lines and `#` comments skipped),
/// in order; `file` names the input in errors. Returns the number of lines read.
pub(crate) fn for_each_line<R: BufRead>(
    reader: R,
    file: &str,
    mut each: impl FnMut(&Line<'_>) -> Result<()>,
) -> Result<usize> {
    scan_lines(reader, file, |line| {
        each(line).map(|()| ControlFlow::<(), ()>::Continue(()))
    })
    .map(|(n, _)| n)
}

/// [`for_each_line`] that stops at the first line for which `each` breaks: returns the
/// lines read and the break value, if any.
pub(crate) fn scan_lines<R: BufRead, T>(
    mut reader: R,
    file: &str,
    mut each: impl FnMut(&Line<'_>) -> Result<ControlFlow<T>>,
) -> Result<(usize, Option<T>)> {
    let mut buf = Vec::new();
    let mut number = 0;
    loop {
        let status = read_bounded_line(&mut reader, &mut buf).map_err(|e| GraphError::Io {
            path: file.to_string(),
            reason: e.to_string(),
        })?;
        number += 1;
        let at = |kind| GraphError::Parse {
            file: file.to_string(),
            line: number,
            kind,
        };
        match status {
            ReadLine::End => return Ok((number - 1, None)),
            ReadLine::TooLong => return Err(at(ParseErrorKind::LineTooLong { limit: MAX_LINE_BYTES })),
            ReadLine::Line => {}
        }
        let text = std::str::from_utf8(&buf).map_err(|_| at(ParseErrorKind::NotUtf8))?;
        // A UTF-8 byte-order mark (editors on Windows write one) is not part of the data.
        let text = if number == 1 {
            text.strip_prefix('\u{feff}').unwrap_or(text)
        } else {
            text
        };
        let fields: Vec<&str> = text.split_whitespace().collect();
        if fields.first().is_some_and(|tag| !tag.starts_with('#'))
            && let ControlFlow::Break(found) = each(&Line { file, number, fields })?
        {
            return Ok((number, Some(found)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tags(text: &[u8]) -> Result<Vec<(usize, String)>> {
        let mut out = Vec::new();
        for_each_line(text, "t", |l| {
            out.push((l.number, l.tag().to_string()));
            Ok(())
        })?;
        Ok(out)
    }

    #[test]
    fn numbers_lines_and_skips_comments_and_blanks() {
        let got = tags(b"# c\n\nA 1\r\n  B\nC").unwrap();
        assert_eq!(got, vec![(3, "A".into()), (4, "B".into()), (5, "C".into())]);
        // A byte-order mark starts the first line; tabs and trailing blanks separate fields.
        let got = tags(b"\xef\xbb\xbfA\t1 \t\r\nB 2  \n").unwrap();
        assert_eq!(got, vec![(1, "A".into()), (2, "B".into())]);
    }

    #[test]
    fn a_line_at_the_cap_passes_and_one_byte_more_is_rejected() {
        let mut at_cap = vec![b'x'; MAX_LINE_BYTES];
        at_cap.push(b'\n');
        assert_eq!(tags(&at_cap).unwrap().len(), 1);
        let mut over = b"A\n".to_vec();
        over.extend(std::iter::repeat_n(b'x', MAX_LINE_BYTES + 1));
        let err = tags(&over).unwrap_err();
        assert_eq!(
            err,
            GraphError::Parse {
                file: "t".into(),
                line: 2,
                kind: ParseErrorKind::LineTooLong { limit: MAX_LINE_BYTES }
            }
        );
    }
}
