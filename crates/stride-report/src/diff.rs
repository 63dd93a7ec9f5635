//! A line diff of two reward sources, as HTML (every line escaped by `maud`).

use maud::{Markup, html};
use similar::{ChangeTag, TextDiff};

/// Lines of context around each change.
const CONTEXT: usize = 3;

/// The unified diff of `old` → `new`: removed lines marked `-`, added `+`, hunks separated.
pub fn diff(old: &str, new: &str) -> Markup {
    let d = TextDiff::from_lines(old, new);
    let groups = d.grouped_ops(CONTEXT);
    html! {
        @if groups.is_empty() {
            p { "The code is the same." }
        } @else {
            pre.diff {
                @for (i, group) in groups.iter().enumerate() {
                    @if i > 0 { span.hunk { "⋯\n" } }
                    @for op in group {
                        @for change in d.iter_changes(op) {
                            @let line = change.to_string_lossy();
                            @let line = line.trim_end_matches('\n');
                            @match change.tag() {
                                ChangeTag::Delete => span.del { "-" (line) "\n" },
                                ChangeTag::Insert => span.ins { "+" (line) "\n" },
                                ChangeTag::Equal => span.eq { " " (line) "\n" },
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changed_lines_are_marked_and_escaped() {
        let old = "a\nb <x>\nc\n";
        let new = "a\nb </script>\nc\nd\n";
        let h = diff(old, new).into_string();
        assert!(h.contains(r#"<span class="del">-b &lt;x&gt;"#), "{h}");
        assert!(h.contains(r#"<span class="ins">+b &lt;/script&gt;"#), "{h}");
        assert!(h.contains(r#"<span class="ins">+d"#), "{h}");
        assert!(h.contains(r#"<span class="eq"> a"#), "{h}");
        assert!(diff(old, old).into_string().contains("the same"));
    }
}
