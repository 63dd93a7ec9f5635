//! The validator accepts ordinary reward code and names line, column and remedy for the rest;
//! extraction finds the right block in LLM replies; terms record and sum by name.

use stride_reward::{FailureClass, Terms, extract_reward, validate, violations};

const OK: &str =
    "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    BODY\n}\n";

fn body(code: &str) -> String {
    OK.replace("BODY", code)
}

#[test]
fn ordinary_reward_code_is_accepted() {
    for code in [
        "let v: f64 = s.joint_vel.iter().take(s.num_joints as usize).map(|x| x * x).sum(); -v",
        "let mut total = 0.0; for f in 0..NUM_FEET { if s.foot_contact[f] { total += 1.0; } } total",
        "let k = |x: f64| (-x * x).exp(); t.add(\"k\", k(s.base_lin_vel[0] - s.command[0]))",
        "let a = [0.0f64; MAX_JOINTS]; a[L_KNEE] + std::f64::consts::PI * 0.0 + f64::EPSILON",
        "let v: Vec<f64> = (0..4).map(|i| i as f64).collect(); v.iter().copied().fold(0.0, f64::max)",
        "if p.fraction > 0.5 { clamp(s.base_lin_vel_world[0], 0.0, 2.0) } else { exp_kernel(s.base_height - 0.7, 0.1) }",
    ] {
        let src = body(code);
        assert!(validate(&src).is_ok(), "{code}: {:?}", violations(&src));
    }
}

#[test]
fn violations_name_line_column_and_remedy() {
    let src = "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    let x = 1.0;\n    std::fs::remove_file(\"a\");\n    x\n}\n";
    let v = violations(src);
    assert_eq!(v.len(), 1, "{v:?}");
    assert_eq!((v[0].line, v[0].column), (3, 5));
    assert!(v[0].message.contains("std::fs::remove_file") && v[0].message.contains("may use only"));
    let f = validate(src).unwrap_err();
    assert_eq!(f.class, FailureClass::Validate);
    assert!(f.message.starts_with("line 3, column 5:"), "{}", f.message);
    // Many problems: all are listed, in order, up to ten.
    let many = body(&"unsafe { 0.0 }; ".repeat(12));
    let m = validate(&many).unwrap_err().message;
    assert!(m.contains("… and 2 more"), "{m}");
}

#[test]
fn replies_are_searched_for_the_reward_block() {
    let code =
        "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    0.0\n}\n";
    let reply = format!(
        "Analysis: speed matters.\n```rust\nfn helper() {{}}\n```\nFinal:\n```rust\n{code}```\nDone."
    );
    assert_eq!(extract_reward(&reply, false).unwrap(), code);
    assert_eq!(
        extract_reward(code, false).unwrap(),
        code.trim(),
        "unfenced code"
    );
    let wrong = "```rust\npub fn reward(s: &State) -> f64 { 0.0 }\n```";
    assert!(
        extract_reward(wrong, false)
            .unwrap_err()
            .message
            .contains("name the function exactly")
    );
    let prose = extract_reward("I think you should reward speed.", false).unwrap_err();
    assert_eq!(prose.class, FailureClass::Extract);
    let truncated = extract_reward(
        "```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    let x = 1.0;\n",
        false,
    );
    assert!(truncated.unwrap_err().message.contains("truncated"));
    let unbalanced = extract_reward(
        "```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    if x {\n```",
        false,
    );
    assert!(unbalanced.unwrap_err().message.contains("truncated"));
}

#[test]
fn terms_record_and_sum_by_name() {
    let mut t = Terms::EMPTY;
    assert_eq!(t.add("speed", 1.5), 1.5);
    t.add("height", -0.25);
    t.add("speed", 0.5);
    assert_eq!(t.len(), 2);
    assert_eq!((t.name(0), t.value(0)), ("speed", 2.0));
    assert_eq!((t.name(1), t.value(1)), ("height", -0.25));
    let long = "x".repeat(100);
    t.add(&long, 1.0);
    assert_eq!(t.name(2).len(), stride_reward::MAX_TERM_NAME);
    for i in 0..40 {
        t.add(&format!("t{i}"), 1.0);
    }
    assert_eq!(
        t.len(),
        stride_reward::MAX_TERMS,
        "extra terms fold into the last slot"
    );
    t.clear();
    assert!(t.is_empty());
}

#[test]
fn what_models_write_is_accepted_where_it_is_harmless() {
    for src in [
        // Doc comments of every kind, inner and outer, and the attributes that change nothing.
        "//! A sprint reward.\n/// Forward speed.\n#[inline]\nfn speed(s: &State) -> f64 { s.base_lin_vel_world[0] }\n/** block doc */\n#[inline(always)]\n#[must_use]\nfn two() -> f64 { 2.0 }\n#[allow(dead_code, clippy::too_many_lines)]\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 { let _ = p; t.add(\"v\", two() * speed(s)) }",
        "#![allow(unused_variables)]\n#[cold]\nfn never() -> f64 { 0.0 }\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 { never() }",
        // `pub` is optional on the entry point.
        "fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 { 0.0 }",
        // The f64 method set, Option and slice methods.
        &body(
            "let (sy, cy) = s.rpy[2].sin_cos(); let h = sy.hypot(cy).atan2(1.0).to_radians().signum().rem_euclid(2.0); let mut v = [0.0; 4]; v.iter_mut().for_each(|x| *x += h); v.first().copied().unwrap_or(0.0) + s.joint_pos.get(L_KNEE).map_or(0.0, |q| *q) + v.last().copied().unwrap_or_default()",
        ),
        // Lengths from the robot's constants or the reward's own consts.
        "const LEGS: usize = 2;\nconst IDX: [usize; LEGS * 2] = [L_KNEE, R_KNEE, L_HIP_PITCH, R_HIP_PITCH];\ntype Pair = (f64, f64);\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 { let z: Pair = (0.0, 1.0); let a = [0.0f64; 2 * NUM_FEET]; a[0] + z.1 + s.joint_pos[IDX[0]] }",
    ] {
        assert!(validate(src).is_ok(), "{src}: {:?}", violations(src));
    }
}

#[test]
fn attributes_and_items_that_change_what_code_does_stay_refused_with_a_remedy() {
    for (src, needle) in [
        (
            "#[derive(Clone)]\nfn f() {}",
            "only doc comments, #[inline]",
        ),
        (
            "#[doc = include_str!(\"/etc/passwd\")]\nfn f() {}",
            "only doc comments",
        ),
        ("#[allow(unsafe_code)]\nfn f() {}", "only doc comments"),
        ("#![allow(unsafe_code)]\nfn f() {}", "only doc comments"),
        ("#[no_mangle]\nfn f() {}", "remove it"),
        (
            "#[export_name = \"stride_reward_v1\"]\nfn f() {}",
            "remove it",
        ),
        ("#[inline(sometimes)]\nfn f() {}", "remove it"),
        ("struct W { a: f64 }", "local variables, tuples or arrays"),
        ("impl Terms { fn f() {} }", "plain functions"),
    ] {
        let src = format!(
            "{src}\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {{ 0.0 }}"
        );
        let v = violations(&src);
        assert!(
            v.iter().any(|v| v.line == 1 && v.message.contains(needle)),
            "{src}: {v:?}"
        );
    }
    // A small top-level const cannot be shadowed by a large one inside the body.
    let shadow = format!(
        "const N: usize = 4;\n{}",
        body("const N: usize = 100000; let b = [0u8; N]; b[0] as f64")
    );
    let v = violations(&shadow);
    assert!(
        v.iter()
            .any(|v| v.message.contains("array lengths must be constant")),
        "{v:?}"
    );
    for (code, needle) in [
        ("let x: Option<f64> = None; x.unwrap()", "unwrap_or(0.0)"),
        (
            "let n = 3.0f64; n.to_string(); 0.0",
            "term names are string literals",
        ),
        (
            "let b = [0u8; 1 << 31]; b[0] as f64",
            "array lengths must be constant",
        ),
        (
            "const BIG: usize = 100000; let b = [0u8; BIG]; b[0] as f64",
            "at most 1024",
        ),
        // A trusted name cannot be redefined by the candidate.
        (
            "const NUM_JOINTS: usize = 100000; let b = [0u8; NUM_JOINTS]; b[0] as f64",
            "robot's constants",
        ),
    ] {
        let v = violations(&body(code));
        assert!(
            v.iter().any(|v| v.message.contains(needle)),
            "{code}: {v:?}"
        );
    }
}

#[test]
fn pathological_nesting_and_chains_are_refused_without_overflowing_the_stack() {
    let deep = body(&format!("{}1.0{}", "(".repeat(20_000), ")".repeat(20_000)));
    let v = violations(&deep);
    assert!(v[0].message.contains("nested deeper"), "{v:?}");
    // 20 000 binary operators: syn recurses per operator; the large-stack parse survives it.
    let chain = body(&format!("1.0{}", " + 1.0".repeat(20_000)));
    assert!(chain.len() < stride_reward::MAX_SOURCE_BYTES);
    let _ = violations(&chain);
    let huge = body(&"0.0 + ".repeat(60_000));
    assert!(violations(&huge)[0].message.contains("keep it under"));
}

const ENTRY: &str =
    "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    0.0\n}\n";

#[test]
fn braces_in_comments_strings_and_chars_do_not_count() {
    let code = "// a { in a comment\n/* and } { in /* nested */ block } */\nfn k() -> char { '{' }\nfn esc() -> char { '\\'' }\nfn s() -> f64 { let _ = \"}}\"; let _ = r#\"{\"#; 0.0 }\nfn l<'a>(x: &'a f64) -> &'a f64 { x }\n"
        .to_string()
        + ENTRY;
    let reply = format!("```rust\n{code}```\n");
    assert_eq!(extract_reward(&reply, false).unwrap(), code);
}

#[test]
fn tilde_fences_and_longer_fences_are_code_blocks() {
    let reply = format!("Analysis.\n~~~rust\n{ENTRY}~~~\nThat is all.");
    assert_eq!(extract_reward(&reply, false).unwrap(), ENTRY);
    // A four-backtick fence holds a three-backtick line without closing.
    let inner = format!("// ```\n{ENTRY}");
    let reply = format!("````rust\n{inner}````\n");
    assert_eq!(extract_reward(&reply, false).unwrap(), inner);
}

#[test]
fn a_whole_function_missing_only_its_closing_fence_is_taken() {
    // As real models end a reply: the function complete, the closing fence forgotten.
    let code =
        format!("fn fin(x: f64) -> f64 {{ if x.is_finite() {{ x }} else {{ 0.0 }} }}\n{ENTRY}");
    let reply = format!("Analysis: reward speed.\n```rust\n{code}");
    assert_eq!(extract_reward(&reply, false).unwrap(), code);
    // Even after a quoted earlier reward, the open block is the one taken.
    let old = ENTRY.replace("0.0", "1.0");
    let reply = format!("Before:\n```rust\n{old}```\nNow:\n```rust\n{code}");
    assert_eq!(extract_reward(&reply, false).unwrap(), code);
    // But not when the backend says the reply hit the token limit.
    let e = extract_reward(&reply, true).unwrap_err();
    assert!(e.message.contains("token limit"), "{}", e.message);
    // Nor when the open block holds only helpers, or its last line is not a closing brace.
    for open in [
        "```rust\nfn fin(x: f64) -> f64 { x }\n".to_string(),
        format!("```rust\n{ENTRY}let x = 1;\n"),
        format!("```rust\n{ENTRY}// and a helper:\n"),
    ] {
        let e = extract_reward(&open, false).unwrap_err();
        assert!(e.message.contains("never closed"), "{open}: {}", e.message);
    }
}

#[test]
fn a_truncated_reply_never_falls_back_to_an_earlier_block() {
    // The model quotes the previous reward, then its new one is cut off mid-fence.
    let old = ENTRY.replace("0.0", "1.0");
    let cut = format!(
        "The previous reward was:\n```rust\n{old}```\nHere is the improved one:\n```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {{\n    let v = s.base_lin_vel_world[0];\n"
    );
    let e = extract_reward(&cut, false).unwrap_err();
    assert_eq!(e.class, FailureClass::Extract);
    assert!(
        e.message.contains("never closed") && e.message.contains("truncated"),
        "{}",
        e.message
    );
    // Cut off at the token limit although every fence closed: still refused, the reason named.
    let closed = format!("```rust\n{old}```\n");
    let e = extract_reward(&closed, true).unwrap_err();
    assert!(e.message.contains("token limit"), "{}", e.message);
    // Half a function inside a closed block.
    let half = "```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    if true {\n```\n";
    let e = extract_reward(half, false).unwrap_err();
    assert!(e.message.contains("2 `{` but 0 `}`"), "{}", e.message);
}
