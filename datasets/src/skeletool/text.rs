//! Line-by-line reading of the Skeletool text formats: non-blank lines with their numbers
//! (1-based), and whitespace-separated fields parsed with the expectation named in errors.

use std::path::Path;

use super::error::SkeletoolError;

/// The non-blank lines of a file, consumed in order.
pub struct Lines<'a> {
    file: &'a Path,
    lines: Vec<(usize, &'a str)>,
    at: usize,
}

impl<'a> Lines<'a> {
    pub fn new(file: &'a Path, text: &'a str) -> Lines<'a> {
        let lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty()).collect();
        Lines { file, lines, at: 0 }
    }

    pub fn file(&self) -> &'a Path {
        self.file
    }

    /// Line number just past the last line, for errors at the end of the file.
    fn end_line(&self) -> usize {
        self.lines.last().map_or(1, |(n, _)| n + 1)
    }

    pub fn is_done(&self) -> bool {
        self.at >= self.lines.len()
    }

    pub fn peek(&self) -> Option<&'a str> {
        self.lines.get(self.at).map(|(_, l)| *l)
    }

    /// The next line, or an error saying what was expected instead of the end of the file.
    pub fn next(&mut self, expected: &str) -> Result<Fields<'a>, SkeletoolError> {
        match self.lines.get(self.at) {
            Some(&(number, text)) => {
                self.at += 1;
                Ok(Fields::new(self.file, number, text))
            }
            None => Err(SkeletoolError::syntax(self.file, self.end_line(), expected, "the end of the file")),
        }
    }

    /// The first line must be `header` (compared without regard to case).
    pub fn header(&mut self, header: &str) -> Result<(), SkeletoolError> {
        let line = self.next(&format!("the header `{header}`"))?;
        if !line.text.eq_ignore_ascii_case(header) {
            return Err(SkeletoolError::syntax(self.file, line.line, format!("the header `{header}`"), line.quoted()));
        }
        Ok(())
    }

    /// A line `label N` (the label includes its colon, e.g. `joints:`).
    pub fn count(&mut self, label: &str) -> Result<usize, SkeletoolError> {
        let expected = format!("`{label} <count>`");
        let line = self.next(&expected)?;
        let rest = line.text.strip_prefix(label).map(str::trim);
        match rest.and_then(|r| r.parse::<usize>().ok()) {
            Some(n) => Ok(n),
            None => Err(SkeletoolError::syntax(self.file, line.line, expected, line.quoted())),
        }
    }

    /// The next line must be exactly `label`.
    pub fn label(&mut self, label: &str) -> Result<(), SkeletoolError> {
        let expected = format!("`{label}`");
        let line = self.next(&expected)?;
        if line.text != label {
            return Err(SkeletoolError::syntax(self.file, line.line, expected, line.quoted()));
        }
        Ok(())
    }
}

/// The fields of one line, consumed in order.
pub struct Fields<'a> {
    file: &'a Path,
    pub line: usize,
    pub text: &'a str,
    tokens: Vec<&'a str>,
    at: usize,
}

impl<'a> Fields<'a> {
    fn new(file: &'a Path, line: usize, text: &'a str) -> Fields<'a> {
        Fields { file, line, text, tokens: text.split_whitespace().collect(), at: 0 }
    }

    pub fn quoted(&self) -> String {
        format!("`{}`", self.text)
    }

    pub fn remaining(&self) -> usize {
        self.tokens.len() - self.at
    }

    pub fn word(&mut self, what: &str) -> Result<&'a str, SkeletoolError> {
        match self.tokens.get(self.at) {
            Some(t) => {
                self.at += 1;
                Ok(t)
            }
            None => Err(SkeletoolError::syntax(
                self.file,
                self.line,
                what,
                format!("the end of the line {}", self.quoted()),
            )),
        }
    }

    pub fn parse<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, SkeletoolError> {
        let token = self.word(what)?;
        token.parse().map_err(|_| SkeletoolError::syntax(self.file, self.line, what, format!("`{token}`")))
    }

    /// A finite number.
    pub fn number(&mut self, what: &str) -> Result<f64, SkeletoolError> {
        let value: f64 = self.parse(what)?;
        if !value.is_finite() {
            return Err(SkeletoolError::syntax(self.file, self.line, what, value));
        }
        Ok(value)
    }

    pub fn vec3(&mut self, what: &str) -> Result<[f64; 3], SkeletoolError> {
        Ok([self.number(what)?, self.number(what)?, self.number(what)?])
    }

    /// The line must have no fields left.
    pub fn end(&self) -> Result<(), SkeletoolError> {
        match self.tokens.get(self.at) {
            None => Ok(()),
            Some(t) => Err(SkeletoolError::syntax(self.file, self.line, "the end of the line", format!("`{t}`"))),
        }
    }

    pub fn error(&self, message: impl Into<String>) -> SkeletoolError {
        SkeletoolError::line(self.file, self.line, message)
    }
}
