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

/// Methods a reward may call: f64 arithmetic, iterator adaptors, slices, and `Terms::add`.
pub const ALLOWED_METHODS: &[&str] = &[
    // f64 / integer math
    "abs",
    "sqrt",
    "cbrt",
    "exp",
    "exp2",
    "exp_m1",
    "ln",
    "ln_1p",
    "log",
    "log10",
    "log2",
    "powi",
    "powf",
    "sin",
    "cos",
    "tan",
    "sinh",
    "cosh",
    "tanh",
    "asin",
    "acos",
    "atan",
    "atan2",
    "min",
    "max",
    "clamp",
    "signum",
    "floor",
    "ceil",
    "round",
    "trunc",
    "fract",
    "hypot",
    "mul_add",
    "recip",
    "copysign",
    "rem_euclid",
    "is_finite",
    "is_nan",
    "is_sign_negative",
    "is_sign_positive",
    "to_radians",
    "to_degrees",
    "total_cmp",
    "partial_cmp",
    "saturating_sub",
    "saturating_add",
    "wrapping_add",
    "pow",
    "min_by",
    "max_by",
    // iterators and slices
    "iter",
    "into_iter",
    "map",
    "filter",
    "filter_map",
    "zip",
    "enumerate",
    "take",
    "skip",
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
    "len",
    "is_empty",
    "get",
    "first",
    "last",
    "position",
    "find",
    "max_by_key",
    "min_by_key",
    "reduce",
    "windows",
    "chunks",
    "contains",
    "collect",
    "push",
    "to_vec",
    // Option / Result of the above
    "unwrap_or",
    "unwrap_or_default",
    "is_some",
    "is_none",
    // Terms
    "add",
    "value",
    "name",
];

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
    let mut v = Validator { out: Vec::new() };
    let mut entry = false;
    for item in &file.items {
        if let syn::Item::Fn(f) = item
            && f.sig.ident == "compute_reward"
        {
            entry = true;
            v.check_entry(&f.sig);
        }
    }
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
    v.out
}

struct Validator {
    out: Vec<Violation>,
}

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

    fn check_len(&mut self, e: &syn::Expr) {
        let ok = match e {
            syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Int(i),
                ..
            }) => i.base10_parse::<u64>().is_ok_and(|n| n <= MAX_ARRAY_LEN),
            syn::Expr::Path(p) => p.path.get_ident().is_some_and(|i| {
                [
                    "MAX_JOINTS",
                    "MAX_FEET",
                    "MAX_TERMS",
                    "NUM_JOINTS",
                    "NUM_FEET",
                ]
                .contains(&i.to_string().as_str())
            }),
            _ => false,
        };
        if !ok {
            self.deny(e.span(), format!("array lengths must be a literal of at most {MAX_ARRAY_LEN} (or MAX_JOINTS / MAX_FEET)"));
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
        self.deny(
            a.span(),
            "attributes (`#[...]`, `#![...]`) are not allowed; remove them".into(),
        );
    }

    fn visit_item_fn(&mut self, f: &'ast syn::ItemFn) {
        if f.sig.unsafety.is_some() {
            self.deny(f.sig.span(), "`unsafe fn` is not allowed".into());
        }
        if f.sig.abi.is_some() {
            self.deny(f.sig.span(), "`extern` functions are not allowed".into());
        }
        if f.sig.asyncness.is_some() {
            self.deny(f.sig.span(), "`async fn` is not allowed".into());
        }
        visit::visit_item_fn(self, f);
    }

    fn visit_item(&mut self, i: &'ast syn::Item) {
        // The same rules at the top level and inside function bodies.
        let reason = match i {
            syn::Item::Fn(_) | syn::Item::Const(_) => None,
            syn::Item::Use(_) => Some(
                "`use` is not allowed: State, Progress, Terms, the joint constants and the helpers are already in scope",
            ),
            syn::Item::Mod(_) => Some("`mod` is not allowed: write plain functions"),
            syn::Item::ExternCrate(_) | syn::Item::ForeignMod(_) => {
                Some("`extern` is not allowed: rewards cannot link other code")
            }
            syn::Item::Macro(_) => Some("macros are not allowed: write plain functions"),
            syn::Item::Static(_) => Some("`static` is not allowed: use `const` or local variables"),
            _ => Some("only `fn` and `const` items are allowed"),
        };
        if let Some(r) = reason {
            self.deny(i.span(), r.into());
        }
        visit::visit_item(self, i);
    }

    fn visit_expr_unsafe(&mut self, e: &'ast syn::ExprUnsafe) {
        self.deny(e.span(), "`unsafe` is not allowed".into());
        visit::visit_expr_unsafe(self, e);
    }

    fn visit_macro(&mut self, m: &'ast syn::Macro) {
        let name = m
            .path
            .segments
            .last()
            .map(|s| s.ident.to_string())
            .unwrap_or_default();
        self.deny(m.span(), format!("macros (`{name}!`) are not allowed: write the expression directly (no println!, vec!, include_str!, env!, asm!)"));
    }

    fn visit_expr_method_call(&mut self, e: &'ast syn::ExprMethodCall) {
        let name = e.method.to_string();
        if !ALLOWED_METHODS.contains(&name.as_str()) {
            self.deny(e.method.span(), format!("method `.{name}()` is not allowed: use f64 math (abs, sqrt, exp, min, max, clamp, powi, …), iterator adaptors or the helpers"));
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
