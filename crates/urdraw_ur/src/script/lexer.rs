//! URScript's tokens. Line breaks and indentation carry no meaning (the controller accepts
//! `x = # comment⏎0`, and several statements on one line), so the text becomes one stream of
//! tokens, each with its place; `#` starts a comment to the end of its line.

use super::ScriptError;

/// A token's kind.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Tok {
    Num(f64),
    Str(String),
    Name(String),
    Op(&'static str),
}

/// A token and where it starts (1-based line and column).
#[derive(Clone, Debug)]
pub(super) struct Token {
    pub(super) tok: Tok,
    pub(super) line: usize,
    pub(super) column: usize,
    /// The column just after it.
    pub(super) end_column: usize,
}

const TWO_CHAR_OPS: [&str; 4] = ["==", "!=", "<=", ">="];
const ONE_CHAR_OPS: [&str; 14] = [
    "(", ")", "[", "]", ",", ":", "=", "+", "-", "*", "/", "%", "<", ">",
];

/// The tokens of `text`.
pub(super) fn tokenize(text: &str) -> Result<Vec<Token>, ScriptError> {
    let mut out = Vec::new();
    for (line_index, line) in text.lines().enumerate() {
        tokenize_line(line, line_index + 1, &mut out)?;
    }
    Ok(out)
}

fn tokenize_line(line: &str, line_no: usize, out: &mut Vec<Token>) -> Result<(), ScriptError> {
    let chars: Vec<char> = line.chars().collect();
    let mut i = 0;
    let err = |col: usize, message: String| ScriptError {
        line: line_no,
        column: col + 1,
        message,
    };
    let mut push = |tok: Tok, start: usize, end: usize| {
        out.push(Token {
            tok,
            line: line_no,
            column: start + 1,
            end_column: end + 1,
        });
    };
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c == '#' {
            break;
        } else if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit))
        {
            let start = i;
            while i < chars.len()
                && (chars[i].is_ascii_digit()
                    || chars[i] == '.'
                    || chars[i] == 'e'
                    || chars[i] == 'E'
                    || ((chars[i] == '-' || chars[i] == '+') && matches!(chars[i - 1], 'e' | 'E')))
            {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            let n = text
                .parse::<f64>()
                .map_err(|_| err(start, format!("bad number `{text}`")))?;
            push(Tok::Num(n), start, i);
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            push(Tok::Name(chars[start..i].iter().collect()), start, i);
        } else if c == '"' || c == '\'' {
            let start = i;
            i += 1;
            let mut s = String::new();
            while i < chars.len() && chars[i] != c {
                s.push(chars[i]);
                i += 1;
            }
            if i >= chars.len() {
                return Err(err(start, "unterminated string".into()));
            }
            i += 1;
            push(Tok::Str(s), start, i);
        } else {
            let two: String = chars[i..(i + 2).min(chars.len())].iter().collect();
            if let Some(op) = TWO_CHAR_OPS.into_iter().find(|o| *o == two) {
                push(Tok::Op(op), i, i + 2);
                i += 2;
            } else {
                let op = ONE_CHAR_OPS
                    .into_iter()
                    .find(|o| o.starts_with(c))
                    .ok_or_else(|| err(i, format!("unexpected character `{c}`")))?;
                push(Tok::Op(op), i, i + 1);
                i += 1;
            }
        }
    }
    Ok(())
}
