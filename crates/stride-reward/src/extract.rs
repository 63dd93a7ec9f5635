//! Reward code from an LLM reply: fenced (```` ``` ```` or `~~~`) or unfenced code, several blocks,
//! prose around it. Extraction fails safe: a reply that looks cut off is refused as truncated,
//! never answered with an earlier complete block (often the previous reward the model quoted).

use crate::failure::{Failure, FailureClass};

/// The reward source in `reply`: the fenced block that defines `compute_reward` (the last one if
/// several do), else the whole reply if it is bare code defining it.
///
/// Refused as truncated: a reply whose last fence is never closed unless that open block is a
/// whole `compute_reward` (below), a chosen block whose braces (counted outside comments, strings
/// and character literals) do not balance, and any reply the backend reported as cut off at the
/// token limit (`truncated`).
///
/// A reply the backend says ended on its own (`truncated` false) whose last block opens a fence
/// and never closes it is taken when that block defines `compute_reward`, its braces balance and
/// its last line closes a brace: real models end a whole function without its closing fence (10
/// of the 393 distinct replies recorded in `bench/real-llm`, all whole functions, among them all
/// three first replies of three runs), and a repair round costs a whole prompt. Anything else in
/// an open block is still refused, and an earlier closed block is never taken instead of it.
pub fn extract_reward(reply: &str, truncated: bool) -> Result<String, Failure> {
    let fail = |m: String| Err(Failure::new(FailureClass::Extract, m));
    if truncated {
        return fail(
            "the reply was cut off at the token limit before it ended: write a shorter analysis and send the complete function in one code block".into(),
        );
    }
    let (mut blocks, open_block) = fenced_blocks(reply);
    if let Some((start_line, code)) = open_block {
        if !ends_as_whole_function(&code) {
            return fail(format!(
                "the code block opened on line {start_line} of the reply is never closed: the reply looks truncated; send the complete function and close the block"
            ));
        }
        blocks.push(code);
    }
    let fenced = !blocks.is_empty() || reply.contains("```") || reply.contains("~~~");
    let chosen = blocks
        .iter()
        .rev()
        .find(|b| b.contains("fn compute_reward"))
        .cloned()
        .or_else(|| {
            let t = reply.trim();
            (t.contains("fn compute_reward") && !fenced).then(|| t.to_string())
        });
    let Some(code) = chosen else {
        let why = if blocks.iter().any(|b| b.contains("fn ")) {
            "no code block defines `fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64`; name the function exactly that"
        } else {
            "no Rust code found: answer with one ```rust block that defines `fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64`"
        };
        return fail(why.into());
    };
    let (open, close) = brace_counts(&code);
    if open != close {
        return fail(format!(
            "the code has {open} `{{` but {close} `}}` outside comments and strings: the reply looks truncated; send the complete function"
        ));
    }
    Ok(code)
}

/// `{` and `}` of `code` outside comments, strings and character literals.
fn brace_counts(code: &str) -> (usize, usize) {
    let (mut open, mut close) = (0usize, 0usize);
    for (c, _, _) in code_chars(code) {
        match c {
            '{' => open += 1,
            '}' => close += 1,
            _ => {}
        }
    }
    (open, close)
}

/// Whether a block left open at the end of a reply is a whole reward function rather than one cut
/// off: it defines `compute_reward`, its braces balance and its last line ends with `}`.
fn ends_as_whole_function(code: &str) -> bool {
    let (open, close) = brace_counts(code);
    let last = code.lines().rev().find(|l| !l.trim().is_empty());
    code.contains("fn compute_reward")
        && open > 0
        && open == close
        && last.is_some_and(|l| l.trim_end().ends_with('}'))
}

/// The closed fenced blocks of `text`, and a last fence left open: its 1-based line and the text
/// after it. A fence is three or more backticks or tildes; it closes with the same character, at
/// least as long.
fn fenced_blocks(text: &str) -> (Vec<String>, Option<(usize, String)>) {
    let mut out = Vec::new();
    // (fence character, fence length, first line, text so far)
    let mut cur: Option<(char, usize, usize, String)> = None;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let fence = ['`', '~']
            .into_iter()
            .map(|ch| (ch, t.chars().take_while(|&c| c == ch).count()))
            .find(|(_, len)| *len >= 3);
        match (&mut cur, fence) {
            (Some((ch, len, _, _)), Some((fch, flen)))
                if fch == *ch && flen >= *len && t[flen..].trim().is_empty() =>
            {
                out.push(cur.take().map(|c| c.3).unwrap_or_default());
            }
            (Some((_, _, _, b)), _) => {
                b.push_str(line);
                b.push('\n');
            }
            (None, Some((ch, len))) => cur = Some((ch, len, n + 1, String::new())),
            (None, None) => {}
        }
    }
    (out, cur.map(|c| (c.2, c.3)))
}

/// The characters of Rust `source` that are code — outside `//` and (nested) `/* */` comments,
/// string, raw string, byte string and character literals — with their 1-based line and column.
///
/// Written by hand because a tokenizer (proc-macro2) only says *that* a text does not lex, while
/// extraction must tell a truncated reply (braces that do not balance) from a syntax error and
/// say how many of each it found.
pub(crate) fn code_chars(source: &str) -> impl Iterator<Item = (char, usize, usize)> + '_ {
    let chars: Vec<char> = source.chars().collect();
    let mut i = 0;
    let (mut line, mut col) = (1usize, 1usize);
    let mut out = Vec::new();
    let advance = |i: &mut usize, line: &mut usize, col: &mut usize, chars: &[char]| {
        if chars[*i] == '\n' {
            *line += 1;
            *col = 1;
        } else {
            *col += 1;
        }
        *i += 1;
    };
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                advance(&mut i, &mut line, &mut col, &chars);
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0usize;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    advance(&mut i, &mut line, &mut col, &chars);
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    advance(&mut i, &mut line, &mut col, &chars);
                    if depth == 0 {
                        advance(&mut i, &mut line, &mut col, &chars);
                        break;
                    }
                }
                advance(&mut i, &mut line, &mut col, &chars);
            }
        } else if let Some(hashes) = raw_string_start(&chars, i) {
            // r"…", r#"…"#, br"…": skip the prefix, then to the quote followed by the hashes.
            while chars[i] != '"' {
                advance(&mut i, &mut line, &mut col, &chars);
            }
            advance(&mut i, &mut line, &mut col, &chars);
            while i < chars.len() {
                let end = chars[i] == '"' && (1..=hashes).all(|k| chars.get(i + k) == Some(&'#'));
                advance(&mut i, &mut line, &mut col, &chars);
                if end {
                    for _ in 0..hashes {
                        advance(&mut i, &mut line, &mut col, &chars);
                    }
                    break;
                }
            }
        } else if c == '"' {
            advance(&mut i, &mut line, &mut col, &chars);
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' && i + 1 < chars.len() {
                    advance(&mut i, &mut line, &mut col, &chars);
                }
                advance(&mut i, &mut line, &mut col, &chars);
            }
            if i < chars.len() {
                advance(&mut i, &mut line, &mut col, &chars);
            }
        } else if c == '\'' && char_literal_len(&chars, i).is_some() {
            for _ in 0..char_literal_len(&chars, i).unwrap_or(1) {
                advance(&mut i, &mut line, &mut col, &chars);
            }
        } else {
            out.push((c, line, col));
            advance(&mut i, &mut line, &mut col, &chars);
        }
    }
    out.into_iter()
}

/// At `i`, the number of `#` of a raw string literal (`r"`, `r#"`, `br"`), if one starts there.
fn raw_string_start(chars: &[char], i: usize) -> Option<usize> {
    let prev_ident = i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
    if prev_ident {
        return None;
    }
    let mut j = i;
    if chars.get(j) == Some(&'b') {
        j += 1;
    }
    if chars.get(j) != Some(&'r') {
        return None;
    }
    j += 1;
    let hashes = chars[j..].iter().take_while(|&&c| c == '#').count();
    (chars.get(j + hashes) == Some(&'"')).then_some(hashes)
}

/// At a `'`, the length of a character literal (`'{'`, `'\n'`, `'\u{7b}'`), or `None` for a
/// lifetime or label (`'a`).
fn char_literal_len(chars: &[char], i: usize) -> Option<usize> {
    match chars.get(i + 1)? {
        '\\' => {
            let close = chars
                .get(i + 3..)?
                .iter()
                .take(12)
                .position(|&c| c == '\'')?;
            Some(close + 4)
        }
        _ => (chars.get(i + 2) == Some(&'\'')).then_some(3),
    }
}
