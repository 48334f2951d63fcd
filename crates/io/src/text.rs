//! Helpers for text settings files (RON): a byte-order mark is accepted (as in CSV),
//! bytes that are not UTF-8 are refused at their line and column, and a parser's
//! message is put in the file's own terms where it speaks of something else (a
//! number of the wrong kind, the parser's recursion limit, the program's type names).
//!
//! The estimator crate, which has no dependency on this one, keeps the same rules in
//! `gyrowheel_estimator::text` for model files; a test of the workspace checks that the
//! two give the same messages.

/// How deep brackets may nest in a settings file (the RON parser's limit).
pub const NESTING_LIMIT: usize = 128;

/// The text without a leading UTF-8 byte-order mark.
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Bytes that are not UTF-8 text: where (1-based line, column in characters) and the
/// first bad byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NotUtf8 {
    /// Line of the bad byte, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub column: usize,
    /// The first byte that is not UTF-8.
    pub byte: u8,
}

impl std::fmt::Display for NotUtf8 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "not UTF-8 text (byte 0x{:02x}); save the file as UTF-8",
            self.byte
        )
    }
}

/// The bytes of a text file as `&str` without a leading byte-order mark, or where the
/// first byte that is not UTF-8 is.
pub fn decode(bytes: &[u8]) -> Result<&str, NotUtf8> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    std::str::from_utf8(bytes).map_err(|e| {
        let good = &bytes[..e.valid_up_to()];
        // the prefix is valid UTF-8 by construction
        let before = std::str::from_utf8(good).unwrap_or("");
        let (line, column) = line_column(before);
        NotUtf8 {
            line,
            column,
            byte: bytes[e.valid_up_to()],
        }
    })
}

/// The (line, column) just after `before` (1-based, the column in characters).
pub fn line_column(before: &str) -> (usize, usize) {
    let line = 1 + before.matches('\n').count();
    let column = 1 + before.rsplit('\n').next().unwrap_or("").chars().count();
    (line, column)
}

/// A parser message for the error at `line`:`column` (1-based, in characters), in the
/// file's own terms:
/// * a fractional or exponent number where a whole number is expected (RON says
///   "Expected comma" or "Invalid digit"): "expected an integer"; a negative or too
///   large integer ("out of bounds"): said so;
/// * the parser's recursion limit: "nested too deeply";
/// * "Unexpected field named `x` in `SomeType`": the program's type name left out.
pub fn explain_syntax(text: &str, line: usize, column: usize, message: &str) -> String {
    if message.starts_with("Exceeded recursion limit") {
        return format!(
            "nested too deeply: more than {NESTING_LIMIT} levels of brackets (no file of this project needs as many)"
        );
    }
    let message = without_type_names(message);
    let Some(l) = text.lines().nth(line.saturating_sub(1)) else {
        return message;
    };
    let chars: Vec<char> = l.chars().collect();
    let at = column.saturating_sub(1).min(chars.len());
    let is_num = |c: char| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-' | '_');
    let mut a = at;
    while a > 0 && is_num(chars[a - 1]) {
        a -= 1;
    }
    let mut b = at;
    while b < chars.len() && is_num(chars[b]) {
        b += 1;
    }
    let token: String = chars[a..b].iter().collect();
    let number = token.replace('_', "").parse::<f64>().ok();
    let wrong_kind = message.starts_with("Expected comma")
        || message.starts_with("Invalid digit")
        || message.contains("out of bounds");
    match number {
        Some(_)
            if wrong_kind
                && (token.contains(['.', 'e', 'E']) || message.contains("Invalid digit")) =>
        {
            format!("expected an integer (a whole number), found `{token}`")
        }
        Some(_) if message.contains("out of bounds") => format!(
            "expected a non-negative integer within range, found `{token}` (negative or too large)"
        ),
        _ => message,
    }
}

/// The parser's message without the program's type names: "Unexpected field named
/// `x` in `PipelineFile`, expected …" → "unknown field `x`, expected …"; the same for
/// missing and duplicated fields.
fn without_type_names(message: &str) -> String {
    for (lead, say) in [
        ("Unexpected field named ", "unknown field "),
        ("Unexpected missing field named ", "missing field "),
        ("Unexpected duplicate field named ", "field given twice: "),
    ] {
        if let Some(rest) = message.strip_prefix(lead) {
            // rest: "`x` in `Type`, expected …" or "`x`, expected …" or "`x` in `Type`"
            let Some(end) = rest.get(1..).and_then(|r| r.find('`')) else {
                break;
            };
            let field = &rest[..end + 2];
            let mut tail = &rest[end + 2..];
            if let Some(t) = tail.strip_prefix(" in `") {
                tail = t.find('`').map_or("", |k| &t[k + 1..]);
            }
            return format!("{say}{field}{tail}");
        }
    }
    message.to_string()
}

/// A RON settings file that did not parse: where (1-based line, column in
/// characters) and what, in the file's terms ([`explain_syntax`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Syntax {
    /// Line of the error, from 1.
    pub line: usize,
    /// Column of the error in characters, from 1.
    pub column: usize,
    /// What is wrong, in the file's terms.
    pub message: String,
}

impl std::fmt::Display for Syntax {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Syntax {}

/// The one RON reader of the project's settings files: `text` parsed as `T`, a
/// leading byte-order mark accepted, a syntax error at its line and column with the
/// parser's message in the file's terms ([`explain_syntax`]). Each crate wraps the
/// [`Syntax`] into its own error, naming the file.
///
/// ```
/// use gyrowheel_io::text::from_ron;
/// #[derive(Debug, serde::Deserialize)]
/// struct S { n: u32 }
/// assert_eq!(from_ron::<S>("\u{feff}(n: 3)").unwrap().n, 3);
/// let e = from_ron::<S>("(\n n: 2.5)").unwrap_err();
/// assert_eq!((e.line, e.message.as_str()), (2, "expected an integer (a whole number), found `2.5`"));
/// ```
pub fn from_ron<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, Syntax> {
    let text = strip_bom(text);
    ron::from_str(text).map_err(|e| {
        let (line, column) = (e.span.start.line, e.span.start.col);
        Syntax {
            line,
            column,
            message: explain_syntax(text, line, column, &e.code.to_string()),
        }
    })
}

/// [`from_ron`] of a file's bytes: bytes that are not UTF-8 are a [`Syntax`] error at
/// the first bad byte ([`decode`]).
pub fn from_ron_bytes<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, Syntax> {
    let text = decode(bytes).map_err(|e| Syntax {
        line: e.line,
        column: e.column,
        message: e.to_string(),
    })?;
    from_ron(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_kinds_are_named() {
        let m = explain_syntax("(n: 4.5)", 1, 6, "Expected comma");
        assert!(
            m.contains("expected an integer") && m.contains("`4.5`"),
            "{m}"
        );
        let m = explain_syntax(
            "(\n  n: 1e20,\n)",
            2,
            6,
            "Invalid digit 'e' for base 10 integers",
        );
        assert!(
            m.contains("expected an integer") && m.contains("`1e20`"),
            "{m}"
        );
        let m = explain_syntax("(n: -3)", 1, 5, "Integer is out of bounds");
        assert!(
            m.contains("negative or too large") && m.contains("`-3`"),
            "{m}"
        );
        assert_eq!(
            explain_syntax("(n: x)", 1, 5, "Expected comma"),
            "Expected comma"
        );
        assert_eq!(strip_bom("\u{feff}(a)"), "(a)");
    }

    #[test]
    fn no_library_option_or_type_name_in_messages() {
        let m = explain_syntax(
            "[[[",
            1,
            3,
            "Exceeded recursion limit, try increasing `ron::Options::recursion_limit` and using `serde_stacker` to protect against a stack overflow",
        );
        assert!(
            m.contains("nested too deeply") && !m.contains("ron::"),
            "{m}"
        );
        assert_eq!(
            explain_syntax(
                "(colour: 3)",
                1,
                2,
                "Unexpected field named `colour` in `PipelineFile`, expected one of `unit` or `grid` instead"
            ),
            "unknown field `colour`, expected one of `unit` or `grid` instead"
        );
        assert_eq!(
            explain_syntax(
                "()",
                1,
                2,
                "Unexpected missing field named `seed` in `PipelineFile`"
            ),
            "missing field `seed`"
        );
        assert_eq!(
            explain_syntax("()", 1, 2, "Unexpected duplicate field named `a`"),
            "field given twice: `a`"
        );
    }

    #[test]
    fn bytes_that_are_not_utf8_are_placed_by_line_and_column() {
        assert_eq!(decode(b"\xef\xbb\xbf(a: 1)").unwrap(), "(a: 1)");
        let e = decode(b"(\n  a: \"\xc3\xa9t\xff\",\n)").unwrap_err();
        assert_eq!(
            e,
            NotUtf8 {
                line: 2,
                column: 9,
                byte: 0xff
            }
        );
        assert!(e.to_string().contains("0xff"), "{e}");
        let e = decode(b"\xef\xbb\xbf\xfe").unwrap_err();
        assert_eq!((e.line, e.column), (1, 1));
        assert_eq!(line_column("ab\ncé"), (2, 3));
    }
}
