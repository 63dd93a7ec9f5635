//! Reward code from an LLM reply: fenced or unfenced code, several blocks, prose around it.

use crate::failure::{Failure, FailureClass};

/// The reward source in `reply`: the fenced block that defines `compute_reward` (the last one if
/// several do), else the whole reply if it is bare code defining it. A block whose braces do not
/// balance is a truncated reply.
pub fn extract_reward(reply: &str) -> Result<String, Failure> {
    let blocks = fenced_blocks(reply);
    let chosen = blocks
        .iter()
        .rev()
        .find(|b| b.contains("fn compute_reward"))
        .cloned()
        .or_else(|| {
            let t = reply.trim();
            (t.contains("fn compute_reward") && !t.contains("```")).then(|| t.to_string())
        });
    let Some(code) = chosen else {
        let why = if blocks.is_empty() && reply.contains("```") {
            "the reply has an unterminated code block (truncated reply?)"
        } else if blocks.iter().any(|b| b.contains("fn ")) {
            "no code block defines `fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64`; name the function exactly that"
        } else {
            "no Rust code found: answer with one ```rust block that defines `fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64`"
        };
        return Err(Failure::new(FailureClass::Extract, why));
    };
    let (open, close) = (code.matches('{').count(), code.matches('}').count());
    if open != close {
        return Err(Failure::new(
            FailureClass::Extract,
            format!(
                "the code has {open} `{{` but {close} `}}`: the reply looks truncated; send the complete function"
            ),
        ));
    }
    Ok(code)
}

fn fenced_blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur: Option<String> = None;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("```") {
            match cur.take() {
                Some(block) => out.push(block),
                None => cur = Some(String::new()),
            }
        } else if let Some(b) = cur.as_mut() {
            b.push_str(line);
            b.push('\n');
        }
    }
    out
}
