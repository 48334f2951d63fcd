//! Helpers for text settings files (RON): a byte-order mark is accepted (as in CSV),
//! and a parser's message is made to say the real problem where it does not.

/// The text without a leading UTF-8 byte-order mark.
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// A parser message for the error at `line`:`column` (1-based, in characters),
/// made clearer where the value there is a number of the wrong kind: a fractional or
/// exponent number where a whole number is expected (RON says "Expected comma" or
/// "Invalid digit"), or a negative or too large integer ("out of bounds").
pub fn explain_syntax(text: &str, line: usize, column: usize, message: &str) -> String {
    let Some(l) = text.lines().nth(line.saturating_sub(1)) else {
        return message.to_string();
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
        _ => message.to_string(),
    }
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
}
