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
    assert_eq!(extract_reward(&reply).unwrap(), code);
    assert_eq!(extract_reward(code).unwrap(), code.trim(), "unfenced code");
    let wrong = "```rust\npub fn reward(s: &State) -> f64 { 0.0 }\n```";
    assert!(
        extract_reward(wrong)
            .unwrap_err()
            .message
            .contains("name the function exactly")
    );
    let prose = extract_reward("I think you should reward speed.").unwrap_err();
    assert_eq!(prose.class, FailureClass::Extract);
    let truncated = extract_reward(
        "```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    let x = 1.0;\n",
    );
    assert!(truncated.unwrap_err().message.contains("truncated"));
    let unbalanced = extract_reward(
        "```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    if x {\n```",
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
