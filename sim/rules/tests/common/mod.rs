//! The naive finite-trace semantics, written quantifier by quantifier from the definitions
//! (DESIGN.md §4, `rulesim_rules::eval`), independent of the compiler and of the evaluator's
//! one-pass recursions: the oracle of the property tests and the lint's brute force.

#![allow(dead_code)]

use rulesim_rules::{Amount, Atom, Bound, Dfa, Formula, Interval, Strength};

/// How a test reads a trace: the letter bit of an atom, and the step for bounds in seconds.
pub struct Sem<'a> {
    /// Bit of an atom in a letter.
    pub bit: &'a dyn Fn(&Atom) -> u32,
    /// Nanoseconds per step, for bounds in seconds.
    pub step_ns: u64,
}

impl Sem<'_> {
    fn steps(&self, b: &Bound) -> usize {
        match b.amount {
            Amount::Steps(n) => n as usize,
            Amount::Nanos(ns) => (ns / self.step_ns) as usize,
        }
    }

    fn window(&self, iv: &Interval) -> (usize, usize) {
        (self.steps(&iv.lo), self.steps(&iv.hi))
    }

    /// The truth of `f` at position `i` of the non-empty trace `t`.
    pub fn eval(&self, f: &Formula, t: &[u64], i: usize) -> bool {
        use Formula::*;
        let n = t.len();
        assert!(i < n);
        let e = |g: &Formula, j: usize| self.eval(g, t, j);
        match f {
            Const(b) => *b,
            Atom(a) => t[i] >> (self.bit)(a) & 1 == 1,
            Not(x) => !e(x, i),
            And(x, y) => e(x, i) && e(y, i),
            Or(x, y) => e(x, i) || e(y, i),
            Xor(x, y) => e(x, i) != e(y, i),
            Implies(x, y) => !e(x, i) || e(y, i),
            Equiv(x, y) => e(x, i) == e(y, i),
            Next(x) => i + 1 == n || e(x, i + 1),
            StrongNext(x) => i + 1 < n && e(x, i + 1),
            Finally(x) => (i..n).any(|j| e(x, j)),
            Globally(x) => (i..n).all(|j| e(x, j)),
            Until(x, y) => (i..n).any(|j| e(y, j) && (i..j).all(|k| e(x, k))),
            Release(x, y) => (i..n).all(|j| e(y, j) || (i..j).any(|k| e(x, k))),
            WeakUntil(x, y) => {
                (i..n).any(|j| e(y, j) && (i..j).all(|k| e(x, k))) || (i..n).all(|j| e(x, j))
            }
            StrongRelease(x, y) => (i..n).any(|j| e(x, j) && e(y, j) && (i..j).all(|k| e(y, k))),
            FinallyIn(iv, s, x) => {
                let (a, b) = self.window(iv);
                let found = (i + a..=i + b).any(|j| j < n && e(x, j));
                found || *s == Strength::Weak && i + b >= n
            }
            GloballyIn(iv, s, x) => {
                let (a, b) = self.window(iv);
                let all = (i + a..=i + b).all(|j| j >= n || e(x, j));
                all && (*s == Strength::Weak || i + b < n)
            }
            NextN(k, s, x) => {
                let k = self.steps(k);
                if i + k < n {
                    e(x, i + k)
                } else {
                    *s == Strength::Weak
                }
            }
            Yesterday(x) => i > 0 && e(x, i - 1),
            WeakYesterday(x) => i == 0 || e(x, i - 1),
            Once(None, x) => (0..=i).any(|j| e(x, j)),
            Historically(None, x) => (0..=i).all(|j| e(x, j)),
            Once(Some(iv), x) => {
                let (a, b) = self.window(iv);
                (0..=i).any(|j| i - j >= a && i - j <= b && e(x, j))
            }
            Historically(Some(iv), x) => {
                let (a, b) = self.window(iv);
                (0..=i).all(|j| i - j < a || i - j > b || e(x, j))
            }
            Since(x, y) => (0..=i).any(|j| e(y, j) && (j + 1..=i).all(|k| e(x, k))),
            Trigger(x, y) => (0..=i).all(|j| e(y, j) || (j + 1..=i).any(|k| e(x, k))),
        }
    }

    /// Whether `t` satisfies `f` (the end check for the empty trace).
    pub fn holds(&self, f: &Formula, t: &[u64]) -> bool {
        if t.is_empty() {
            end_check(f, false)
        } else {
            self.eval(f, t, 0)
        }
    }

    /// Whether `t` satisfies `f` read from position `s` (with `t[..s]` as its past); for
    /// `s == t.len()` the end check.
    pub fn holds_from(&self, f: &Formula, t: &[u64], s: usize) -> bool {
        if s == t.len() {
            end_check(f, false)
        } else {
            self.eval(f, t, s)
        }
    }
}

/// DESIGN.md §4 end check of the formula itself (the empty trace), in negation normal form:
/// G W R, weak X and the weak bounded operators hold; F U M, strong X, the strong bounded
/// operators, atoms and past sub-formulas (in either polarity) do not.
pub fn end_check(f: &Formula, neg: bool) -> bool {
    use Formula::*;
    let pair = |x: &Formula, y: &Formula, conj: bool, nx: bool, ny: bool| {
        let (l, r) = (end_check(x, nx), end_check(y, ny));
        if conj { l && r } else { l || r }
    };
    let zero = |iv: &Interval| {
        matches!(iv.lo.amount, Amount::Steps(0) | Amount::Nanos(0))
            && matches!(iv.hi.amount, Amount::Steps(0) | Amount::Nanos(0))
    };
    match f {
        Const(b) => *b != neg,
        Atom(_) => false,
        _ if f.is_past_operator() => false,
        Not(x) => end_check(x, !neg),
        And(x, y) => pair(x, y, !neg, neg, neg),
        Or(x, y) => pair(x, y, neg, neg, neg),
        Implies(x, y) => pair(x, y, neg, !neg, neg),
        Equiv(x, y) | Xor(x, y) => {
            let equiv = matches!(f, Equiv(..)) != neg;
            let (px, nx) = (end_check(x, false), end_check(x, true));
            let (py, ny) = (end_check(y, false), end_check(y, true));
            if equiv {
                (px && py) || (nx && ny)
            } else {
                (px && ny) || (nx && py)
            }
        }
        Next(_) => !neg,
        StrongNext(_) => neg,
        Finally(_) | Until(..) | StrongRelease(..) => neg,
        Globally(_) | Release(..) | WeakUntil(..) => !neg,
        FinallyIn(iv, s, x) | GloballyIn(iv, s, x) => {
            if zero(iv) {
                end_check(x, neg)
            } else {
                (*s == Strength::Weak) != neg
            }
        }
        NextN(k, s, x) => {
            if matches!(k.amount, Amount::Steps(0) | Amount::Nanos(0)) {
                end_check(x, neg)
            } else {
                (*s == Strength::Weak) != neg
            }
        }
        _ => unreachable!("past operators handled above"),
    }
}

/// Every trace of length `len` over `letters` letters.
pub fn traces(letters: u64, len: usize) -> Vec<Vec<u64>> {
    let mut out = vec![Vec::new()];
    for _ in 0..len {
        out = out
            .into_iter()
            .flat_map(|t| (0..letters).map(move |l| [t.clone(), vec![l]].concat()))
            .collect();
    }
    out
}

/// The reference monitor (DESIGN.md §4 with past memory): a segment starts at position `s`
/// (0, or the step after a violation) and is read with the whole trace before it as its
/// past; step `i` is a violation when no continuation of `t[..=i]` of at most `horizon`
/// letters satisfies the formula from `s`, and the next segment starts at `i + 1`. Returns
/// the violation per step and whether the last segment satisfies the formula (the final
/// transit pays when it does not). Exact when every satisfiable segment has a witness of at
/// most `horizon` letters.
pub fn reference_monitor(
    sem: &Sem<'_>,
    f: &Formula,
    t: &[u64],
    letters: u64,
    horizon: usize,
) -> (Vec<bool>, bool) {
    let exts: Vec<Vec<u64>> = (0..=horizon).flat_map(|k| traces(letters, k)).collect();
    let mut s = 0;
    let mut out = Vec::with_capacity(t.len());
    for i in 0..t.len() {
        let alive = exts.iter().any(|w| {
            let u = [&t[..=i], &w[..]].concat();
            sem.eval(f, &u, s)
        });
        out.push(!alive);
        if !alive {
            s = i + 1;
        }
    }
    let ok = sem.holds_from(f, t, s);
    (out, ok)
}

/// The atom bit of the automaton `d` (its letters are over its own atoms).
pub fn dfa_bit(d: &Dfa) -> impl Fn(&Atom) -> u32 + '_ {
    move |a: &Atom| {
        d.atoms()
            .iter()
            .position(|x| x == a)
            .expect("atom of the rule") as u32
    }
}
