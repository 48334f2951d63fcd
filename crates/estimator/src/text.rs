//! The text rules of model files (`std` feature): a byte-order mark is accepted, bytes
//! that are not UTF-8 are refused at their line and column, and the RON parser's
//! message is put in the file's own terms (a number of the wrong kind, the parser's
//! recursion limit, the program's type names).
//!
//! The same rules as `gyrowheel_io::text` for every other settings file (this crate
//! depends on neither); a test of the workspace checks that the two give the same
//! messages.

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
    /// Line of the first bad byte, from 1.
    pub line: usize,
    /// Column of the first bad byte, in characters from 1.
    pub column: usize,
    /// The first bad byte.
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
