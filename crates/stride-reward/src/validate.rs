//! The static validator: an allowlist over the syntax tree of a candidate reward. It is the first
//! layer of defence and, more importantly, the one that gives the LLM early errors it can act on
//! (line, column, what is not allowed, what to use instead). The process boundary of the worker is
//! the real security boundary.

use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::visit::{self, Visit};

use crate::failure::{Failure, FailureClass};

/// Longest array a reward may create (`[x; N]`, `[T; N]`, array literals).
pub const MAX_ARRAY_LEN: u64 = 1024;

/// The entry point every reward defines.
pub const ENTRY_SIGNATURE: &str =
    "fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64";

/// Methods a reward may call, by the type they belong to. None reaches outside the process: they
/// compute on numbers, tuples, slices, iterators, `Option` and the reward's own `Terms`. The
/// prompt lists them (see [`rules_text`]), so the model knows the set before it writes.
pub const ALLOWED_METHODS: &[(&str, &[&str])] = &[
    (
        "f64 and integers",
        &[
            "abs",
            "abs_diff",
            "acos",
            "acosh",
            "asin",
            "asinh",
            "atan",
            "atan2",
            "atanh",
            "cbrt",
            "ceil",
            "clamp",
            "copysign",
            "cos",
            "cosh",
            "div_euclid",
            "exp",
            "exp2",
            "exp_m1",
            "floor",
            "fract",
            "hypot",
            "is_finite",
            "is_infinite",
            "is_nan",
            "is_normal",
            "is_sign_negative",
            "is_sign_positive",
            "ln",
            "ln_1p",
            "log",
            "log10",
            "log2",
            "max",
            "min",
            "mul_add",
            "pow",
            "powf",
            "powi",
            "recip",
            "rem_euclid",
            "round",
            "signum",
            "sin",
            "sin_cos",
            "sinh",
            "sqrt",
            "tan",
            "tanh",
            "to_degrees",
            "to_radians",
            "total_cmp",
            "partial_cmp",
            "cmp",
            "trunc",
            "saturating_add",
            "saturating_sub",
            "saturating_mul",
            "wrapping_add",
            "wrapping_sub",
            "wrapping_mul",
            "checked_add",
            "checked_sub",
            "checked_div",
            "is_positive",
            "is_negative",
            "count_ones",
            "eq",
            "ne",
            "lt",
            "le",
            "gt",
            "ge",
        ],
    ),
    (
        "iterators",
        &[
            "iter",
            "iter_mut",
            "into_iter",
            "map",
            "filter",
            "filter_map",
            "flat_map",
            "flatten",
            "zip",
            "enumerate",
            "take",
            "take_while",
            "skip",
            "skip_while",
            "step_by",
            "chain",
            "rev",
            "sum",
            "product",
            "fold",
            "any",
            "all",
            "count",
            "cloned",
            "copied",
            "position",
            "find",
            "find_map",
            "max_by",
            "min_by",
            "max_by_key",
            "min_by_key",
            "reduce",
            "last",
            "nth",
            "next",
            "peekable",
            "peek",
            "scan",
            "inspect",
            "collect",
            "for_each",
        ],
    ),
    (
        "arrays, slices and Vec",
        &[
            "len",
            "is_empty",
            "get",
            "get_mut",
            "first",
            "last_mut",
            "first_mut",
            "windows",
            "chunks",
            "contains",
            "push",
            "pop",
            "to_vec",
            "clone",
            "fill",
            "swap",
            "reverse",
            "split_at",
            "sort_by",
            "sort_unstable_by",
            "sort_by_key",
            "extend",
            "extend_from_slice",
            "truncate",
            "clear",
            "as_slice",
            "as_mut_slice",
        ],
    ),
    (
        "Option and bool",
        &[
            "unwrap_or",
            "unwrap_or_default",
            "unwrap_or_else",
            "map_or",
            "map_or_else",
            "is_some",
            "is_none",
            "and_then",
            "or",
            "or_else",
            "filter",
            "then",
            "then_some",
            "ok_or",
            "copied",
            "cloned",
            "is_some_and",
        ],
    ),
    ("Terms", &["add", "value", "name"]),
];

/// Attributes that change nothing a reward can do (documentation, inlining hints, lint levels);
/// everything else stays refused.
pub const ALLOWED_ATTRIBUTES: &[&str] = &["doc", "inline", "cold", "must_use", "allow"];

/// Longest candidate source the validator parses \[bytes\]; real rewards are 2–12 KiB.
pub const MAX_SOURCE_BYTES: usize = 256 * 1024;

/// Deepest nesting of `(`, `[`, `{` the validator parses. `syn` recurses once per level, so a
/// reply nested 20 000 deep would overflow the stack; real rewards stay below 15.
pub const MAX_NESTING: usize = 128;

/// Whether `.name()` is an allowed method.
pub fn is_allowed_method(name: &str) -> bool {
    ALLOWED_METHODS.iter().any(|(_, m)| m.contains(&name))
}

/// The rules of reward code as the prompt states them, generated from the validator's own lists
/// so the two cannot drift apart.
pub fn rules_text() -> String {
    let mut out = String::new();
    for (kind, methods) in ALLOWED_METHODS {
        out.push_str(&format!("  - {kind}: {}\n", methods.join(", ")));
    }
    out
}

/// A remedy for methods models commonly reach for that are not allowed.
fn method_remedy(name: &str) -> &'static str {
    match name {
        "unwrap" | "expect" => "use `.unwrap_or(0.0)` (or `match`) so the reward cannot panic",
        "to_string" | "to_owned" | "format" | "as_str" => {
            "strings are not needed: term names are string literals, `t.add(\"name\", v)`"
        }
        "as_ptr" | "as_mut_ptr" | "leak" => "work with references and indices",
        "norm" | "dot" | "length" | "magnitude" => {
            "write it out, e.g. `(v[0] * v[0] + v[1] * v[1]).sqrt()` or the helpers `norm3`/`norm_xy`"
        }
        _ => "use the f64, iterator, slice and Option methods listed in the rules, or the helpers",
    }
}

/// Multi-segment paths a reward may name (constants of f64 and friends).
const ALLOWED_PATH_PREFIXES: &[&str] = &[
    "f64::",
    "f32::",
    "usize::",
    "u32::",
    "u64::",
    "i32::",
    "i64::",
    "std::f64::consts::",
    "core::f64::consts::",
];
/// Single multi-segment paths allowed as a whole.
const ALLOWED_PATHS: &[&str] = &["Vec::new", "Vec::with_capacity", "Terms::EMPTY"];

/// One thing the validator does not allow.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    /// 1-based line in the candidate source.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What is not allowed and what to use instead.
    pub message: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.message
        )
    }
}

/// Checks `source` against the allowlist; on failure, a `validate` [`Failure`] listing every
/// violation (at most 10) in source order.
pub fn validate(source: &str) -> Result<(), Failure> {
    let violations = violations(source);
    if violations.is_empty() {
        return Ok(());
    }
    let mut msg = String::new();
    for v in violations.iter().take(10) {
        msg.push_str(&v.to_string());
        msg.push('\n');
    }
    if violations.len() > 10 {
        msg.push_str(&format!("… and {} more\n", violations.len() - 10));
    }
    Err(Failure::new(
        FailureClass::Validate,
        msg.trim_end().to_string(),
    ))
}

/// Every violation in `source`, in source order.
pub fn violations(source: &str) -> Vec<Violation> {
    if source.len() > MAX_SOURCE_BYTES {
        return vec![Violation {
            line: 1,
            column: 1,
            message: format!(
                "the reward is {} KiB; keep it under {} KiB (one function and a few helpers)",
                source.len() / 1024,
                MAX_SOURCE_BYTES / 1024
            ),
        }];
    }
    if let Some((line, column)) = too_deep(source) {
        return vec![Violation {
            line,
            column,
            message: format!(
                "brackets nested deeper than {MAX_NESTING} levels: split the expression with `let` bindings"
            ),
        }];
    }
    // syn recurses per operator of a chain as well as per bracket; a thread with a large stack
    // keeps any reply within the size limit from overflowing it.
    let owned = source.to_string();
    std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(move || parse_and_check(&owned))
        .ok()
        .and_then(|h| h.join().ok())
        .unwrap_or_else(|| {
            vec![Violation {
                line: 1,
                column: 1,
                message: "the validator could not parse the reward: simplify it".into(),
            }]
        })
}

/// Where the bracket nesting first exceeds [`MAX_NESTING`], counting outside comments, strings
/// and character literals.
fn too_deep(source: &str) -> Option<(usize, usize)> {
    let mut depth = 0usize;
    for (c, line, column) in crate::extract::code_chars(source) {
        match c {
            '(' | '[' | '{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some((line, column));
                }
            }
            ')' | ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    None
}

fn parse_and_check(source: &str) -> Vec<Violation> {
    let file = match syn::parse_file(source) {
        Ok(f) => f,
        Err(e) => {
            let start = e.span().start();
            return vec![Violation {
                line: start.line,
                column: start.column + 1,
                message: format!("not valid Rust: {e}"),
            }];
        }
    };
    let mut v = Validator {
        out: Vec::new(),
        lengths: Vec::new(),
    };
    let mut entry = false;
    for item in &file.items {
        if let syn::Item::Fn(f) = item
            && f.sig.ident == "compute_reward"
        {
            entry = true;
            v.check_entry(&f.sig);
        }
    }
    v.trust_own_lengths(&file);
    v.visit_file(&file);
    if !entry {
        v.out.push(Violation {
            line: 1,
            column: 1,
            message: format!("missing the entry point `{ENTRY_SIGNATURE}`"),
        });
    }
    v.out.sort_by_key(|x| (x.line, x.column));
    v.out.dedup();
    // The syntax tree is dropped here, on the large-stack thread: dropping recurses as parsing does.
    v.out
}

struct Validator {
    out: Vec<Violation>,
    /// Lengths a reward may use in `[x; N]` and `[T; N]`: the robot's constants (at their largest)
    /// and the candidate's own integer `const`s.
    lengths: Vec<(String, u64)>,
}

/// The robot constants usable as array lengths, at the largest value any robot gives them.
const ROBOT_LENGTHS: &[(&str, u64)] = &[
    ("MAX_JOINTS", stride_sim::state::MAX_JOINTS as u64),
    ("MAX_FEET", stride_sim::state::MAX_FEET as u64),
    ("MAX_TERMS", crate::terms::MAX_TERMS as u64),
    ("NUM_JOINTS", stride_sim::state::MAX_JOINTS as u64),
    ("NUM_FEET", stride_sim::state::MAX_FEET as u64),
];

impl Validator {
    fn deny(&mut self, span: Span, message: String) {
        let s = span.start();
        self.out.push(Violation {
            line: s.line.max(1),
            column: s.column + 1,
            message,
        });
    }

    fn check_entry(&mut self, sig: &syn::Signature) {
        let tokens = |t: &dyn quote::ToTokens| t.to_token_stream().to_string().replace(' ', "");
        let args: Vec<String> = sig
            .inputs
            .iter()
            .map(|a| match a {
                syn::FnArg::Typed(p) => tokens(&*p.ty),
                syn::FnArg::Receiver(_) => "self".into(),
            })
            .collect();
        let ret = match &sig.output {
            syn::ReturnType::Default => String::new(),
            syn::ReturnType::Type(_, t) => tokens(&**t),
        };
        let ok = args == ["&State", "&Progress", "&mutTerms"]
            && ret == "f64"
            && sig.generics.params.is_empty();
        if !ok {
            self.deny(
                sig.span(),
                format!("wrong signature for compute_reward: expected `{ENTRY_SIGNATURE}`"),
            );
        }
    }

    /// The candidate's own `const`s usable as array lengths: those defined once in the whole
    /// source (a `const N` inside a function could otherwise shadow a trusted top-level one),
    /// in order of definition. Defining one of the robot's constant names is refused, since the
    /// candidate's definition would shadow the robot's at compile time.
    fn trust_own_lengths(&mut self, file: &syn::File) {
        struct Consts<'f>(Vec<&'f syn::ItemConst>);
        impl<'f> Visit<'f> for Consts<'f> {
            fn visit_item_const(&mut self, c: &'f syn::ItemConst) {
                self.0.push(c);
                visit::visit_item_const(self, c);
            }
        }
        let mut all = Consts(Vec::new());
        all.visit_file(file);
        for c in &all.0 {
            let name = c.ident.to_string();
            if ROBOT_LENGTHS.iter().any(|(n, _)| *n == name) {
                self.deny(
                    c.ident.span(),
                    format!(
                        "`{name}` is one of the robot's constants: give your constant another name"
                    ),
                );
                continue;
            }
            let once = all.0.iter().filter(|d| d.ident == c.ident).count() == 1;
            if once && let Some(n) = self.const_value(&c.expr) {
                self.lengths.push((name, n));
            }
        }
    }

    /// The value of a length expression: integer literals, known constants, `+`, `*`, `-`, `/`
    /// and parentheses, or `None` when it is anything else or larger than the limit.
    fn const_value(&self, e: &syn::Expr) -> Option<u64> {
        let v = match e {
            syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Int(i),
                ..
            }) => i.base10_parse::<u64>().ok()?,
            syn::Expr::Path(p) => {
                let name = p.path.get_ident()?.to_string();
                ROBOT_LENGTHS
                    .iter()
                    .map(|(n, v)| (*n, *v))
                    .chain(self.lengths.iter().map(|(n, v)| (n.as_str(), *v)))
                    .find(|(n, _)| *n == name)?
                    .1
            }
            syn::Expr::Paren(p) => self.const_value(&p.expr)?,
            syn::Expr::Binary(b) => {
                let (l, r) = (self.const_value(&b.left)?, self.const_value(&b.right)?);
                match b.op {
                    syn::BinOp::Add(_) => l.checked_add(r)?,
                    syn::BinOp::Mul(_) => l.checked_mul(r)?,
                    syn::BinOp::Sub(_) => l.checked_sub(r)?,
                    syn::BinOp::Div(_) => l.checked_div(r)?,
                    _ => return None,
                }
            }
            _ => return None,
        };
        (v <= MAX_ARRAY_LEN).then_some(v)
    }

    fn check_len(&mut self, e: &syn::Expr) {
        if self.const_value(e).is_none() {
            self.deny(
                e.span(),
                format!(
                    "array lengths must be constant and at most {MAX_ARRAY_LEN}: an integer literal, NUM_JOINTS, NUM_FEET, MAX_JOINTS, MAX_FEET, a `const N: usize = 4;` of your own, or `+`/`*` of these"
                ),
            );
        }
    }

    /// Attributes that change nothing pass; `///` doc comments are `#[doc = "…"]` and pass too.
    fn check_attribute(&mut self, a: &syn::Attribute) {
        let name = a
            .path()
            .segments
            .iter()
            .map(|s| s.ident.to_string())
            .collect::<Vec<_>>()
            .join("::");
        let ok = a.path().segments.len() == 1
            && ALLOWED_ATTRIBUTES.contains(&name.as_str())
            && match &a.meta {
                syn::Meta::Path(_) => name != "doc" && name != "allow",
                // `doc = "text"` only: `#[doc = include_str!(…)]` reads a file at compile time.
                syn::Meta::NameValue(nv) => {
                    (name == "doc" || name == "must_use")
                        && matches!(
                            &nv.value,
                            syn::Expr::Lit(syn::ExprLit {
                                lit: syn::Lit::Str(_),
                                ..
                            })
                        )
                }
                // `inline(always)`, `allow(dead_code, clippy::foo)`: paths only, no macros.
                syn::Meta::List(l) => {
                    (name == "inline" || name == "allow")
                        && l
                            .parse_args_with(
                                syn::punctuated::Punctuated::<syn::Path, syn::Token![,]>::parse_terminated,
                            )
                            .is_ok_and(|paths| {
                                // Lint levels only; `unsafe_code` is forbidden around every
                                // candidate and stays so.
                                if name == "allow" {
                                    paths.iter().all(|p| {
                                        !quote::ToTokens::to_token_stream(p)
                                            .to_string()
                                            .contains("unsafe")
                                    })
                                } else {
                                    paths.len() == 1
                                        && paths[0]
                                            .get_ident()
                                            .is_some_and(|i| i == "always" || i == "never")
                                }
                            })
                }
            };
        if !ok {
            self.deny(
                a.span(),
                format!(
                    "attribute `#[{name}…]` is not allowed: only doc comments, #[inline], #[cold], #[must_use] and #[allow(…)] are accepted; remove it"
                ),
            );
        }
    }

    fn check_path(&mut self, path: &syn::Path) {
        if path.segments.len() < 2 && path.leading_colon.is_none() {
            return;
        }
        let text = path
            .segments
            .iter()
            .map(|s| s.ident.to_string())
            .collect::<Vec<_>>()
            .join("::");
        let allowed = path.leading_colon.is_none()
            && (ALLOWED_PATH_PREFIXES.iter().any(|p| text.starts_with(p))
                || ALLOWED_PATHS.contains(&text.as_str()));
        if !allowed {
            self.deny(
                path.span(),
                format!("`{text}` is not allowed: a reward may use only State, Progress, Terms, the helpers, arithmetic, f64 methods and constants like std::f64::consts::PI"),
            );
        }
    }
}

impl<'ast> Visit<'ast> for Validator {
    fn visit_attribute(&mut self, a: &'ast syn::Attribute) {
        self.check_attribute(a);
    }

    fn visit_item_fn(&mut self, f: &'ast syn::ItemFn) {
        if f.sig.unsafety.is_some() {
            self.deny(
                f.sig.span(),
                "`unsafe fn` is not allowed: write a plain `fn`".into(),
            );
        }
        if f.sig.abi.is_some() {
            self.deny(
                f.sig.span(),
                "`extern` functions are not allowed: write a plain `fn`".into(),
            );
        }
        if f.sig.asyncness.is_some() {
            self.deny(
                f.sig.span(),
                "`async fn` is not allowed: write a plain `fn`".into(),
            );
        }
        visit::visit_item_fn(self, f);
    }

    fn visit_item(&mut self, i: &'ast syn::Item) {
        // The same rules at the top level and inside function bodies.
        let reason = match i {
            syn::Item::Fn(_) | syn::Item::Const(_) | syn::Item::Type(_) => None,
            syn::Item::Use(_) => Some(
                "`use` is not allowed: State, Progress, Terms, the joint constants and the helpers are already in scope",
            ),
            syn::Item::Mod(_) => Some("`mod` is not allowed: write plain functions"),
            syn::Item::ExternCrate(_) | syn::Item::ForeignMod(_) => {
                Some("`extern` is not allowed: rewards cannot link other code")
            }
            syn::Item::Macro(_) => Some("macros are not allowed: write plain functions"),
            syn::Item::Static(_) => Some("`static` is not allowed: use `const` or local variables"),
            syn::Item::Struct(_) | syn::Item::Enum(_) | syn::Item::Union(_) => Some(
                "only `fn`, `const` and `type` items are allowed: keep values in local variables, tuples or arrays instead of a struct or enum",
            ),
            syn::Item::Impl(_) | syn::Item::Trait(_) | syn::Item::TraitAlias(_) => Some(
                "`impl` and `trait` are not allowed: write plain functions that take the values as arguments",
            ),
            _ => Some("only `fn`, `const` and `type` items are allowed"),
        };
        if let Some(r) = reason {
            self.deny(i.span(), r.into());
        }
        visit::visit_item(self, i);
    }

    fn visit_expr_unsafe(&mut self, e: &'ast syn::ExprUnsafe) {
        self.deny(
            e.span(),
            "`unsafe` is not allowed: rewards are safe Rust; index arrays and use references"
                .into(),
        );
        visit::visit_expr_unsafe(self, e);
    }

    fn visit_macro(&mut self, m: &'ast syn::Macro) {
        let name = m
            .path
            .segments
            .last()
            .map(|s| s.ident.to_string())
            .unwrap_or_default();
        let remedy = match name.as_str() {
            "vec" => "use an array `[0.0; N]`, or `Vec::new()` and `push`",
            "println" | "print" | "eprintln" | "eprint" | "dbg" | "format" | "write"
            | "writeln" => "remove it: a reward cannot print; record values with `t.add`",
            "assert" | "assert_eq" | "debug_assert" | "panic" | "unreachable" | "todo" => {
                "use `if` and return a value instead of stopping"
            }
            "matches" => "use `match` or `if let`",
            _ => "write the expression directly (no println!, vec!, include_str!, env!, asm!)",
        };
        self.deny(
            m.span(),
            format!("macros (`{name}!`) are not allowed: {remedy}"),
        );
    }

    fn visit_expr_method_call(&mut self, e: &'ast syn::ExprMethodCall) {
        let name = e.method.to_string();
        if !is_allowed_method(&name) {
            self.deny(
                e.method.span(),
                format!(
                    "method `.{name}()` is not allowed: {}",
                    method_remedy(&name)
                ),
            );
        }
        visit::visit_expr_method_call(self, e);
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        self.check_path(p);
        visit::visit_path(self, p);
    }

    fn visit_expr_repeat(&mut self, e: &'ast syn::ExprRepeat) {
        self.check_len(&e.len);
        visit::visit_expr_repeat(self, e);
    }

    fn visit_type_array(&mut self, t: &'ast syn::TypeArray) {
        self.check_len(&t.len);
        visit::visit_type_array(self, t);
    }

    fn visit_expr_array(&mut self, e: &'ast syn::ExprArray) {
        if e.elems.len() as u64 > MAX_ARRAY_LEN {
            self.deny(
                e.span(),
                format!("array literals may have at most {MAX_ARRAY_LEN} elements"),
            );
        }
        visit::visit_expr_array(self, e);
    }

    fn visit_type_ptr(&mut self, t: &'ast syn::TypePtr) {
        self.deny(
            t.span(),
            "raw pointers are not allowed; use references".into(),
        );
        visit::visit_type_ptr(self, t);
    }

    fn visit_expr_async(&mut self, e: &'ast syn::ExprAsync) {
        self.deny(e.span(), "`async` is not allowed".into());
    }

    fn visit_expr_await(&mut self, e: &'ast syn::ExprAwait) {
        self.deny(e.span(), "`.await` is not allowed".into());
    }

    fn visit_expr_yield(&mut self, e: &'ast syn::ExprYield) {
        self.deny(e.span(), "`yield` is not allowed".into());
    }

    fn visit_type_impl_trait(&mut self, t: &'ast syn::TypeImplTrait) {
        self.deny(
            t.span(),
            "`impl Trait` types are not allowed; use concrete types".into(),
        );
    }

    // The known soundness holes of safe Rust (rust-lang/rust#25860 and kin) are built from
    // named lifetime parameters and higher-ranked `for<'a>` types, which no reward needs;
    // `&'static str` and elided lifetimes stay fine.
    fn visit_generic_param(&mut self, p: &'ast syn::GenericParam) {
        if let syn::GenericParam::Lifetime(l) = p {
            self.deny(
                l.span(),
                "lifetime parameters are not allowed: use plain references (`&f64`, `&'static str`) and let Rust infer lifetimes".into(),
            );
        }
        visit::visit_generic_param(self, p);
    }

    fn visit_bound_lifetimes(&mut self, b: &'ast syn::BoundLifetimes) {
        self.deny(
            b.span(),
            "higher-ranked `for<'a>` types are not allowed: write a plain `fn` type or a closure"
                .into(),
        );
        visit::visit_bound_lifetimes(self, b);
    }

    fn visit_expr_raw_addr(&mut self, e: &'ast syn::ExprRawAddr) {
        self.deny(
            e.span(),
            "`&raw` borrows are not allowed: use references".into(),
        );
        visit::visit_expr_raw_addr(self, e);
    }

    fn visit_type_bare_fn(&mut self, t: &'ast syn::TypeBareFn) {
        if t.abi.is_some() || t.unsafety.is_some() {
            self.deny(
                t.span(),
                "`extern`/`unsafe` function pointers are not allowed".into(),
            );
        }
        visit::visit_type_bare_fn(self, t);
    }
}
