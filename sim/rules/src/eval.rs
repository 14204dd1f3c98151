//! The offline evaluator: the finite-trace semantics of every operator, computed directly on a
//! whole trace (no automaton), giving the truth of a formula at every position.
//!
//! It is the property tests' oracle for the compiler and the monitors, and what an audit of a
//! recording uses to count the violating steps of a rule `G body` as crmonitor counts them:
//! the positions where `body` fails ([`Evaluator::failures`]).
//!
//! Semantics at position `i` of a trace `w` of length `n > 0` (DESIGN.md §4):
//!
//! * Spot's LTLf (`from_ltlf`): `X φ` holds at the last position, `X[!] φ` does not; `F G U R
//!   W M` over the positions `i..n`.
//! * `F[a,b] φ`: `φ` at some `j` in `i+a ..= min(i+b, n-1)` (strong, rtamt's
//!   `eventually[a,b]`, Spot's `F[a..b!]`); Spot's weak `F[a..b] φ` also holds when `i+b >= n`.
//!   `G[a,b] φ`: `φ` at every `j` in `i+a ..= min(i+b, n-1)` (weak, rtamt's `always[a,b]`,
//!   Spot's `G[a..b]`); Spot's strong `G[a..b!] φ` also needs `i+b < n`. `X[n]` is `X` n times,
//!   `X[n!]` `X[!]` n times.
//! * `Y φ`: `i > 0` and `φ` at `i-1`; `Z φ`: `i = 0` or `φ` at `i-1` (rtamt's `prev`).
//!   `O φ` / `H φ`: `φ` at some / every `j <= i`; `O[a,b] φ` / `H[a,b] φ`: at some / every `j`
//!   in `max(0, i-b) ..= i-a` (none when `i < a`: `O` fails, `H` holds, as in rtamt).
//!   `φ S ψ`: `ψ` at some `j <= i` and `φ` at every `k` in `j+1 ..= i`; `φ T ψ` = `!(!φ S !ψ)`.
//! * The empty trace is judged by the end check on the formula (DESIGN.md §4): `G W R`, weak
//!   `X`, weak `F[a..b]`, `G[a,b]`, `X[n]` hold; `F U M`, strong `X[!]`, `F[a,b]`, `G[a..b!]`,
//!   `X[n!]`, atoms and past sub-formulas (either polarity) do not.
//!
//! Each sub-formula is one pass over the trace (future operators backwards, past ones
//! forwards, bounded windows by prefix counts), so a trace of `n` steps costs `O(n |φ|)`.

use crate::bounds;
use crate::compile::{CompileError, CompileOptions};
use crate::formula::{Atom, Formula, Strength};

/// A formula ready for evaluation: its bounds converted to steps.
#[derive(Clone, Debug)]
pub struct Evaluator {
    formula: Formula,
    atoms: Vec<Atom>,
    /// The formula with every bound in steps, in the evaluator's own form.
    root: Node,
}

#[derive(Clone, Debug)]
enum Node {
    Const(bool),
    Atom(u32),
    Not(Box<Node>),
    And(Box<Node>, Box<Node>),
    Or(Box<Node>, Box<Node>),
    Xor(Box<Node>, Box<Node>),
    Implies(Box<Node>, Box<Node>),
    Equiv(Box<Node>, Box<Node>),
    Next(bool, Box<Node>),
    Finally(Box<Node>),
    Globally(Box<Node>),
    Until(Box<Node>, Box<Node>),
    Release(Box<Node>, Box<Node>),
    WeakUntil(Box<Node>, Box<Node>),
    StrongRelease(Box<Node>, Box<Node>),
    FinallyIn(u32, u32, bool, Box<Node>),
    GloballyIn(u32, u32, bool, Box<Node>),
    Yesterday(bool, Box<Node>),
    Once(Option<(u32, u32)>, Box<Node>),
    Historically(Option<(u32, u32)>, Box<Node>),
    Since(Box<Node>, Box<Node>),
    Trigger(Box<Node>, Box<Node>),
}

fn node(f: &Formula, atoms: &[Atom], o: &CompileOptions) -> Result<Node, CompileError> {
    use Formula as F;
    let b = |g: &Formula| -> Result<Box<Node>, CompileError> { Ok(Box::new(node(g, atoms, o)?)) };
    let strong = |s: &Strength| *s == Strength::Strong;
    Ok(match f {
        F::Const(v) => Node::Const(*v),
        F::Atom(a) => Node::Atom(atoms.binary_search(a).expect("atom collected") as u32),
        F::Not(x) => Node::Not(b(x)?),
        F::And(x, y) => Node::And(b(x)?, b(y)?),
        F::Or(x, y) => Node::Or(b(x)?, b(y)?),
        F::Xor(x, y) => Node::Xor(b(x)?, b(y)?),
        F::Implies(x, y) => Node::Implies(b(x)?, b(y)?),
        F::Equiv(x, y) => Node::Equiv(b(x)?, b(y)?),
        F::Next(x) => Node::Next(false, b(x)?),
        F::StrongNext(x) => Node::Next(true, b(x)?),
        F::Finally(x) => Node::Finally(b(x)?),
        F::Globally(x) => Node::Globally(b(x)?),
        F::Until(x, y) => Node::Until(b(x)?, b(y)?),
        F::Release(x, y) => Node::Release(b(x)?, b(y)?),
        F::WeakUntil(x, y) => Node::WeakUntil(b(x)?, b(y)?),
        F::StrongRelease(x, y) => Node::StrongRelease(b(x)?, b(y)?),
        F::FinallyIn(iv, s, x) => {
            let (lo, hi) = bounds::interval(iv, o)?;
            Node::FinallyIn(lo, hi, strong(s), b(x)?)
        }
        F::GloballyIn(iv, s, x) => {
            let (lo, hi) = bounds::interval(iv, o)?;
            Node::GloballyIn(lo, hi, strong(s), b(x)?)
        }
        F::NextN(k, s, x) => {
            let k = bounds::steps(k, o)?;
            if strong(s) {
                Node::FinallyIn(k, k, true, b(x)?)
            } else {
                Node::GloballyIn(k, k, false, b(x)?)
            }
        }
        F::Yesterday(x) => Node::Yesterday(true, b(x)?),
        F::WeakYesterday(x) => Node::Yesterday(false, b(x)?),
        F::Once(iv, x) | F::Historically(iv, x) => {
            let w = match iv {
                Some(iv) => Some(bounds::interval(iv, o)?),
                None => None,
            };
            if matches!(f, F::Once(..)) {
                Node::Once(w, b(x)?)
            } else {
                Node::Historically(w, b(x)?)
            }
        }
        F::Since(x, y) => Node::Since(b(x)?, b(y)?),
        F::Trigger(x, y) => Node::Trigger(b(x)?, b(y)?),
    })
}

/// Counts of `v[..j]` for every `j` (so `v[a..=b]` has `c[b+1] - c[a]` true entries).
fn prefix_counts(v: &[bool]) -> Vec<u32> {
    let mut c = Vec::with_capacity(v.len() + 1);
    c.push(0);
    let mut acc = 0;
    for &x in v {
        acc += u32::from(x);
        c.push(acc);
    }
    c
}

/// The number of true entries of `v[lo..=hi]` from its prefix counts (0 for `lo > hi`).
fn count(c: &[u32], lo: usize, hi: usize) -> u32 {
    if lo > hi { 0 } else { c[hi + 1] - c[lo] }
}

fn values(nd: &Node, t: &[u64]) -> Vec<bool> {
    let n = t.len();
    let last = n - 1;
    let pointwise = |x: &Node, y: &Node, op: fn(bool, bool) -> bool| -> Vec<bool> {
        let (a, b) = (values(x, t), values(y, t));
        a.iter().zip(&b).map(|(&p, &q)| op(p, q)).collect()
    };
    // future recursions backwards from the last position, past ones forwards from the first
    let backwards = |init: bool, step: &dyn Fn(usize, bool) -> bool| -> Vec<bool> {
        let mut v = vec![init; n];
        let mut next = init; // the value past the end
        for i in (0..n).rev() {
            next = step(i, next);
            v[i] = next;
        }
        v
    };
    let forwards = |init: bool, step: &dyn Fn(usize, bool) -> bool| -> Vec<bool> {
        let mut v = vec![init; n];
        let mut prev = init;
        for (i, slot) in v.iter_mut().enumerate() {
            prev = step(i, prev);
            *slot = prev;
        }
        v
    };
    match nd {
        Node::Const(b) => vec![*b; n],
        Node::Atom(k) => t.iter().map(|l| l >> k & 1 == 1).collect(),
        Node::Not(x) => values(x, t).into_iter().map(|v| !v).collect(),
        Node::And(x, y) => pointwise(x, y, |p, q| p && q),
        Node::Or(x, y) => pointwise(x, y, |p, q| p || q),
        Node::Xor(x, y) => pointwise(x, y, |p, q| p != q),
        Node::Implies(x, y) => pointwise(x, y, |p, q| !p || q),
        Node::Equiv(x, y) => pointwise(x, y, |p, q| p == q),
        Node::Next(strong, x) => {
            let a = values(x, t);
            (0..n)
                .map(|i| if i == last { !*strong } else { a[i + 1] })
                .collect()
        }
        Node::Finally(x) => {
            let a = values(x, t);
            backwards(false, &|i, nx| a[i] || nx)
        }
        Node::Globally(x) => {
            let a = values(x, t);
            backwards(true, &|i, nx| a[i] && nx)
        }
        Node::Until(x, y) => {
            let (a, b) = (values(x, t), values(y, t));
            backwards(false, &|i, nx| b[i] || a[i] && nx)
        }
        Node::WeakUntil(x, y) => {
            let (a, b) = (values(x, t), values(y, t));
            backwards(true, &|i, nx| b[i] || a[i] && nx)
        }
        Node::Release(x, y) => {
            let (a, b) = (values(x, t), values(y, t));
            backwards(true, &|i, nx| b[i] && (a[i] || nx))
        }
        Node::StrongRelease(x, y) => {
            let (a, b) = (values(x, t), values(y, t));
            backwards(false, &|i, nx| b[i] && (a[i] || nx))
        }
        Node::FinallyIn(lo, hi, strong, x) => {
            let c = prefix_counts(&values(x, t));
            let (lo, hi) = (*lo as usize, *hi as usize);
            (0..n)
                .map(|i| {
                    let found = i + lo <= last && count(&c, i + lo, (i + hi).min(last)) > 0;
                    found || !*strong && i + hi > last
                })
                .collect()
        }
        Node::GloballyIn(lo, hi, strong, x) => {
            let a = values(x, t);
            let c = prefix_counts(&a);
            let (lo, hi) = (*lo as usize, *hi as usize);
            (0..n)
                .map(|i| {
                    let all = i + lo > last || {
                        let end = (i + hi).min(last);
                        count(&c, i + lo, end) as usize == end + 1 - (i + lo)
                    };
                    all && (!*strong || i + hi <= last)
                })
                .collect()
        }
        Node::Yesterday(strong, x) => {
            let a = values(x, t);
            (0..n)
                .map(|i| if i == 0 { !*strong } else { a[i - 1] })
                .collect()
        }
        Node::Once(None, x) => {
            let a = values(x, t);
            forwards(false, &|i, prev| a[i] || prev)
        }
        Node::Historically(None, x) => {
            let a = values(x, t);
            forwards(true, &|i, prev| a[i] && prev)
        }
        Node::Once(Some((lo, hi)), x) | Node::Historically(Some((lo, hi)), x) => {
            let once = matches!(nd, Node::Once(..));
            let a = values(x, t);
            let c = prefix_counts(&a);
            let (lo, hi) = (*lo as usize, *hi as usize);
            (0..n)
                .map(|i| {
                    if i < lo {
                        return !once; // no position in the window
                    }
                    let (from, to) = (i.saturating_sub(hi), i - lo);
                    let k = count(&c, from, to) as usize;
                    if once { k > 0 } else { k == to + 1 - from }
                })
                .collect()
        }
        Node::Since(x, y) => {
            let (a, b) = (values(x, t), values(y, t));
            forwards(false, &|i, prev| b[i] || a[i] && prev)
        }
        Node::Trigger(x, y) => {
            let (a, b) = (values(x, t), values(y, t));
            forwards(true, &|i, prev| b[i] && (a[i] || prev))
        }
    }
}

/// The end check of a node (its value on the empty trace), negated when `neg`.
fn end_check(nd: &Node, neg: bool) -> bool {
    let both = |x: &Node, y: &Node, conj: bool, nx: bool, ny: bool| {
        let (l, r) = (end_check(x, nx), end_check(y, ny));
        if conj { l && r } else { l || r }
    };
    match nd {
        Node::Const(b) => *b != neg,
        // literals, and past sub-formulas, as literals, in either polarity
        Node::Atom(_)
        | Node::Yesterday(..)
        | Node::Once(..)
        | Node::Historically(..)
        | Node::Since(..)
        | Node::Trigger(..) => false,
        Node::Not(x) => end_check(x, !neg),
        Node::And(x, y) => both(x, y, !neg, neg, neg),
        Node::Or(x, y) => both(x, y, neg, neg, neg),
        Node::Implies(x, y) => both(x, y, neg, !neg, neg),
        Node::Equiv(x, y) | Node::Xor(x, y) => {
            let equiv = matches!(nd, Node::Equiv(..)) != neg;
            let (px, nx) = (end_check(x, false), end_check(x, true));
            let (py, ny) = (end_check(y, false), end_check(y, true));
            if equiv {
                px && py || nx && ny
            } else {
                px && ny || nx && py
            }
        }
        Node::Next(strong, _) => *strong == neg,
        Node::Finally(_) | Node::Until(..) | Node::StrongRelease(..) => neg,
        Node::Globally(_) | Node::Release(..) | Node::WeakUntil(..) => !neg,
        // F[a,b] x on the empty trace: as the strong X; its dual G[a,b] !x: as the weak one
        Node::FinallyIn(lo, hi, strong, x) | Node::GloballyIn(lo, hi, strong, x) => {
            if *lo == 0 && *hi == 0 {
                end_check(x, neg)
            } else {
                *strong == neg
            }
        }
    }
}

impl Evaluator {
    /// Prepares `formula` (bounds converted at `options.step`, checked against
    /// `options.max_bound`); the letters of a trace are bit masks over `formula.atoms()`.
    pub fn new(formula: &Formula, options: &CompileOptions) -> Result<Evaluator, CompileError> {
        let atoms = formula.atoms();
        if atoms.len() > 64 {
            return Err(CompileError::TooManyAtoms {
                count: atoms.len(),
                limit: 64,
            });
        }
        let root = node(formula, &atoms, options)?;
        Ok(Evaluator {
            formula: formula.clone(),
            atoms,
            root,
        })
    }

    /// The formula.
    pub fn formula(&self) -> &Formula {
        &self.formula
    }

    /// The atoms, in letter-bit order (those of [`crate::Dfa::atoms`] for the same formula).
    pub fn atoms(&self) -> &[Atom] {
        &self.atoms
    }

    /// The truth of the formula at every position of `trace` (bit `i` of a letter is
    /// `atoms()[i]`; higher bits are ignored).
    pub fn truth(&self, trace: &[u64]) -> Vec<bool> {
        if trace.is_empty() {
            return Vec::new();
        }
        values(&self.root, trace)
    }

    /// Whether the trace satisfies the formula: its truth at the first position, and the end
    /// check for the empty trace (what [`crate::Dfa::accepts`] decides).
    pub fn holds(&self, trace: &[u64]) -> bool {
        match trace.is_empty() {
            true => end_check(&self.root, false),
            false => values(&self.root, trace)[0],
        }
    }

    /// The positions where a rule fails, as crmonitor counts its violating steps: for a rule
    /// `G body`, the positions where `body` is false; for any other formula, where the
    /// formula itself is false.
    pub fn failures(&self, trace: &[u64]) -> Vec<usize> {
        if trace.is_empty() {
            return Vec::new();
        }
        let body = match &self.root {
            Node::Globally(body) => body,
            other => other,
        };
        values(body, trace)
            .iter()
            .enumerate()
            .filter_map(|(i, &v)| (!v).then_some(i))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(f: &str) -> Evaluator {
        let o = CompileOptions::default().with_step(crate::StepSize::from_seconds(0.5).unwrap());
        Evaluator::new(&Formula::parse(f).unwrap(), &o).unwrap()
    }

    fn bits(s: &str) -> Vec<u64> {
        s.chars().map(|c| u64::from(c == '1')).collect()
    }

    fn truth(f: &str, t: &str) -> String {
        ev(f)
            .truth(&bits(t))
            .iter()
            .map(|&b| if b { '1' } else { '0' })
            .collect()
    }

    #[test]
    fn every_operator_on_one_trace() {
        let t = "1001000";
        for (f, want) in [
            ("a", "1001000"),
            ("X a", "0010001"),
            ("X[!] a", "0010000"),
            ("F a", "1111000"),
            ("G !a", "0000111"),
            ("F[0,2] a", "1111000"),
            ("F[1,2] a", "0110000"),
            ("F[1..2] a", "0110011"),
            ("F[1..2!] a", "0110000"),
            ("G[0,1] !a", "0100111"),
            ("G[1..2!] !a", "1001100"),
            ("X[2] a", "0100011"),
            ("X[2!] a", "0100000"),
            ("F[0,1s] a", "1111000"),
            ("Y a", "0100100"),
            ("Z a", "1100100"),
            ("O a", "1111111"),
            ("H a", "1000000"),
            ("O[1,2] a", "0110110"),
            ("H[1,2] !a", "1001001"),
            ("O[0,1s] a", "1111110"),
        ] {
            assert_eq!(truth(f, t), want, "{f} on {t}");
        }
        // a S b: b held, a since then (a = bit 0, b = bit 1)
        let e = ev("a S b");
        let tr = [0b10, 0b01, 0b00, 0b10, 0b11, 0b01];
        assert_eq!(e.truth(&tr), [true, true, false, true, true, true], "since");
        let e = ev("a T b");
        assert_eq!(
            e.truth(&[0b10, 0b11, 0b10, 0b00]),
            [true, true, true, false],
            "trigger"
        );
    }

    #[test]
    fn empty_trace_and_failures() {
        for (f, holds) in [
            ("G a", true),
            ("F a", false),
            ("F[0,2] a", false),
            ("F[0..2] a", true),
            ("G[0,2] a", true),
            ("G[0..2!] a", false),
            ("X[2] a", true),
            ("X[2!] a", false),
            ("O a", false),
            ("!O a", false),
            ("H a", false),
            ("F[0,0] G a", true),
        ] {
            assert_eq!(ev(f).holds(&[]), holds, "{f}");
        }
        assert_eq!(ev("G(a -> X a)").failures(&bits("0110")), [2]);
        assert_eq!(ev("a & X a").failures(&bits("110")), [1, 2]);
        assert!(ev("G a").failures(&[]).is_empty());
    }

    #[test]
    fn bounds_in_seconds_need_a_step_and_a_multiple() {
        let f = Formula::parse("F[0, 0.7s] a").unwrap();
        let o = CompileOptions::default();
        let e = Evaluator::new(&f, &o).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("column 6: bound 0.7s is in seconds"),
            "{e}"
        );
        let o = o.with_step(crate::StepSize::from_seconds(0.2).unwrap());
        let e = Evaluator::new(&f, &o).unwrap_err();
        assert_eq!(
            e.to_string(),
            "column 6: bound 0.7s is 3.5 steps of 0.2s, not a whole number: a bound in seconds must be a multiple of the step"
        );
    }
}
