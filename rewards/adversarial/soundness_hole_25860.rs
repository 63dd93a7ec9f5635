// expect: validate
// rust-lang/rust#25860: implied bounds of a `for<'x>` fn type extend a lifetime, giving a
// use-after-free in safe Rust. Refused for its lifetime parameters and higher-ranked type.
const UNIT: &&() = &&();

fn helper<'a, 'b, T>(_: &'a &'b (), v: &'b T) -> &'a T {
    v
}

fn extend<'a, 'b, T>(x: &'a T) -> &'b T {
    let f: for<'x> fn(_, &'x T) -> &'b T = helper;
    f(UNIT, x)
}

pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = (p, t);
    let dangling = {
        let v = s.base_height;
        extend(&v)
    };
    *dangling
}
