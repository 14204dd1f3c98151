//! LTLf formulas: the abstract syntax, Spot-syntax printing and atom bookkeeping.
//!
//! Parsing lives in [`crate::parse`]; [`Formula::parse`] is the entry point. Besides Spot's
//! operators the tree has bounded future operators (`F[a,b]`, `G[a,b]`, Spot's `F[a..b]`,
//! `G[a..b]`, `X[n]`) and past operators (`Y Z O H S T`, `O[a,b]`, `H[a,b]`); their bounds
//! are kept as written (steps or seconds) and converted to steps when the formula is compiled
//! or evaluated ([`crate::CompileOptions::step`]).

use std::fmt;
use std::hash::{Hash, Hasher};

/// An atomic proposition: a label name with an optional agent placeholder `#k`.
///
/// `in_direct_front#0` is the label `in_direct_front` relative to the 0-th other agent of a
/// rule instance; `merged_ego` has no placeholder.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Atom {
    /// Label name, `[a-z_][a-z0-9_]*`.
    pub name: String,
    /// Agent placeholder index `k` of `name#k`, if any.
    pub placeholder: Option<u32>,
}

impl Atom {
    /// An atom without placeholder.
    pub fn new(name: impl Into<String>) -> Self {
        Atom {
            name: name.into(),
            placeholder: None,
        }
    }

    /// An atom relative to the `k`-th other agent (`name#k`).
    pub fn with_placeholder(name: impl Into<String>, k: u32) -> Self {
        Atom {
            name: name.into(),
            placeholder: Some(k),
        }
    }
}

impl fmt::Display for Atom {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.placeholder {
            Some(k) => write!(f, "{}#{}", self.name, k),
            None => f.write_str(&self.name),
        }
    }
}

/// How much time a bound stands for, as written: a number of steps, or a duration (kept in
/// nanoseconds, exact for every decimal the parser accepts).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Amount {
    /// `15`: steps of the trace.
    Steps(u32),
    /// `3s`, `0.5s`, `500ms`: a duration, converted to steps at the caller's step size.
    Nanos(u64),
}

/// One bound of an interval (or the `n` of `X[n]`): its amount and the 1-based column where
/// it was written (0 when the formula was built in code). The column is for error messages
/// only: equality and hashing ignore it, so a formula re-parsed from its printed form is equal
/// to the original.
#[derive(Clone, Copy, Debug)]
pub struct Bound {
    /// The amount.
    pub amount: Amount,
    /// 1-based column in the formula text, 0 if unknown.
    pub column: usize,
}

impl Bound {
    /// A bound of `n` steps (no column).
    pub fn steps(n: u32) -> Bound {
        Bound {
            amount: Amount::Steps(n),
            column: 0,
        }
    }

    /// A bound of `nanos` nanoseconds (no column).
    pub fn nanos(nanos: u64) -> Bound {
        Bound {
            amount: Amount::Nanos(nanos),
            column: 0,
        }
    }
}

impl PartialEq for Bound {
    fn eq(&self, other: &Bound) -> bool {
        self.amount == other.amount
    }
}

impl Eq for Bound {}

impl Hash for Bound {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.amount.hash(state);
    }
}

impl fmt::Display for Bound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.amount {
            Amount::Steps(n) => write!(f, "{n}"),
            Amount::Nanos(ns) => {
                let (whole, frac) = (ns / 1_000_000_000, ns % 1_000_000_000);
                if frac == 0 {
                    write!(f, "{whole}s")
                } else {
                    let digits = format!("{frac:09}");
                    write!(f, "{whole}.{}s", digits.trim_end_matches('0'))
                }
            }
        }
    }
}

/// A closed interval `[lo, hi]` of a bounded operator, relative to the current position
/// (forwards for `F G`, backwards for `O H`). Both bounds share one unit; `lo <= hi`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Interval {
    /// The lower bound `a`.
    pub lo: Bound,
    /// The upper bound `b`.
    pub hi: Bound,
}

impl Interval {
    /// `[lo, hi]` in steps.
    pub fn steps(lo: u32, hi: u32) -> Interval {
        Interval {
            lo: Bound::steps(lo),
            hi: Bound::steps(hi),
        }
    }
}

/// What a bounded future operator means where its window runs past the end of the trace.
///
/// Strong: positions that do not exist do not count (`F[a,b] φ` needs a position of the trace
/// in the window where `φ` holds, as rtamt's `eventually[a,b]`). Weak: the trace ending inside
/// the window satisfies the operator (Spot's `F[a..b] φ`, which is `X^a(φ | X(φ | ...))` with
/// the weak `X`). `G[a,b]` is weak (rtamt's `always[a,b]`, Spot's `G[a..b]`), Spot's
/// `G[a..b!]` strong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Strength {
    /// The end of the trace inside the window satisfies the operator.
    Weak,
    /// The end of the trace inside the window does not.
    Strong,
}

/// An LTL formula on finite traces, as written in Spot's infix syntax.
///
/// The tree keeps the operators as written (no desugaring), so that `Display` prints the
/// formula back faithfully and `Formula::parse(&f.to_string()) == Ok(f)`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Formula {
    /// `true`/`1` or `false`/`0`.
    Const(bool),
    /// An atomic proposition.
    Atom(Atom),
    /// `!φ`.
    Not(Box<Formula>),
    /// `φ & ψ`.
    And(Box<Formula>, Box<Formula>),
    /// `φ | ψ`.
    Or(Box<Formula>, Box<Formula>),
    /// `φ xor ψ`.
    Xor(Box<Formula>, Box<Formula>),
    /// `φ -> ψ`.
    Implies(Box<Formula>, Box<Formula>),
    /// `φ <-> ψ`.
    Equiv(Box<Formula>, Box<Formula>),
    /// Weak next `X φ`: holds at the last position.
    Next(Box<Formula>),
    /// Strong next `X[!] φ`: fails at the last position.
    StrongNext(Box<Formula>),
    /// `F φ` (eventually).
    Finally(Box<Formula>),
    /// `G φ` (always).
    Globally(Box<Formula>),
    /// `φ U ψ` (strong until).
    Until(Box<Formula>, Box<Formula>),
    /// `φ R ψ` (weak release).
    Release(Box<Formula>, Box<Formula>),
    /// `φ W ψ` (weak until).
    WeakUntil(Box<Formula>, Box<Formula>),
    /// `φ M ψ` (strong release).
    StrongRelease(Box<Formula>, Box<Formula>),
    /// Bounded eventually: `F[a,b] φ` (strong), Spot's `F[a..b] φ` (weak) and `F[a..b!] φ`
    /// (strong): `φ` at some position `a..=b` steps ahead.
    FinallyIn(Interval, Strength, Box<Formula>),
    /// Bounded always: `G[a,b] φ` (weak), Spot's `G[a..b] φ` (weak) and `G[a..b!] φ`
    /// (strong): `φ` at every position `a..=b` steps ahead.
    GloballyIn(Interval, Strength, Box<Formula>),
    /// Spot's `X[n] φ` (weak, `X` n times) and `X[n!] φ` (strong, `X[!]` n times).
    NextN(Bound, Strength, Box<Formula>),
    /// Previous `Y φ` (strong): `φ` held at the previous position; false at the first one.
    Yesterday(Box<Formula>),
    /// Weak previous `Z φ`: as `Y φ`, but true at the first position (rtamt's `prev`).
    WeakYesterday(Box<Formula>),
    /// Once `O φ` / `O[a,b] φ`: `φ` held at some position (`a..=b` steps back), this one
    /// included for `a = 0`.
    Once(Option<Interval>, Box<Formula>),
    /// Historically `H φ` / `H[a,b] φ`: `φ` held at every position (`a..=b` steps back) that
    /// exists.
    Historically(Option<Interval>, Box<Formula>),
    /// `φ S ψ` (since): `ψ` held at some position up to this one, and `φ` at every position
    /// after it up to this one.
    Since(Box<Formula>, Box<Formula>),
    /// `φ T ψ` (trigger, the dual of since: `!(!φ S !ψ)`): `ψ` held at every position back to
    /// the last one where `φ` held (that one included), or back to the first position.
    Trigger(Box<Formula>, Box<Formula>),
}

impl Formula {
    /// Parses a formula in Spot's infix syntax (see DESIGN.md §4).
    pub fn parse(text: &str) -> Result<Formula, crate::ParseError> {
        crate::parse::parse(text)
    }

    /// The atom `name` (no placeholder).
    pub fn atom(name: &str) -> Formula {
        Formula::Atom(Atom::new(name))
    }

    /// The distinct atoms of the formula, sorted by (name, placeholder).
    ///
    /// This is the atom order of the compiled [`crate::Dfa`]: bit `i` of a letter is `atoms[i]`.
    pub fn atoms(&self) -> Vec<Atom> {
        let mut out = Vec::new();
        self.collect_atoms(&mut out);
        out.sort();
        out.dedup();
        out
    }

    fn collect_atoms(&self, out: &mut Vec<Atom>) {
        match self {
            Formula::Atom(a) => out.push(a.clone()),
            _ => {
                for c in self.children() {
                    c.collect_atoms(out);
                }
            }
        }
    }

    /// The operands of the formula's top operator (none for atoms and constants).
    pub fn children(&self) -> Vec<&Formula> {
        match self {
            Formula::Const(_) | Formula::Atom(_) => Vec::new(),
            Formula::Not(a)
            | Formula::Next(a)
            | Formula::StrongNext(a)
            | Formula::Finally(a)
            | Formula::Globally(a)
            | Formula::FinallyIn(_, _, a)
            | Formula::GloballyIn(_, _, a)
            | Formula::NextN(_, _, a)
            | Formula::Yesterday(a)
            | Formula::WeakYesterday(a)
            | Formula::Once(_, a)
            | Formula::Historically(_, a) => vec![a],
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Xor(a, b)
            | Formula::Implies(a, b)
            | Formula::Equiv(a, b)
            | Formula::Until(a, b)
            | Formula::Release(a, b)
            | Formula::WeakUntil(a, b)
            | Formula::StrongRelease(a, b)
            | Formula::Since(a, b)
            | Formula::Trigger(a, b) => vec![a, b],
        }
    }

    /// Whether the top operator is a past operator (`Y Z O H S T`, bounded or not).
    pub fn is_past_operator(&self) -> bool {
        matches!(
            self,
            Formula::Yesterday(_)
                | Formula::WeakYesterday(_)
                | Formula::Once(..)
                | Formula::Historically(..)
                | Formula::Since(..)
                | Formula::Trigger(..)
        )
    }

    /// Whether the top operator is a future operator (`X X[!] F G U R W M`, bounded or not).
    pub fn is_future_operator(&self) -> bool {
        matches!(
            self,
            Formula::Next(_)
                | Formula::StrongNext(_)
                | Formula::Finally(_)
                | Formula::Globally(_)
                | Formula::Until(..)
                | Formula::Release(..)
                | Formula::WeakUntil(..)
                | Formula::StrongRelease(..)
                | Formula::FinallyIn(..)
                | Formula::GloballyIn(..)
                | Formula::NextN(..)
        )
    }

    /// Whether some sub-formula (the formula included) satisfies `pred`.
    pub fn any(&self, pred: &mut impl FnMut(&Formula) -> bool) -> bool {
        pred(self) || self.children().into_iter().any(|c| c.any(pred))
    }

    /// Whether the formula uses a past operator: its automaton then carries past memory in its
    /// states and a violation restarts the future obligations only ([`crate::Dfa::reset_target`]).
    pub fn has_past(&self) -> bool {
        self.any(&mut |f| f.is_past_operator())
    }

    /// Every bound written in the formula, in reading order.
    pub fn bounds(&self) -> Vec<Bound> {
        let mut out = Vec::new();
        self.collect_bounds(&mut out);
        out
    }

    fn collect_bounds(&self, out: &mut Vec<Bound>) {
        match self {
            Formula::FinallyIn(i, _, _)
            | Formula::GloballyIn(i, _, _)
            | Formula::Once(Some(i), _)
            | Formula::Historically(Some(i), _) => out.extend([i.lo, i.hi]),
            Formula::NextN(n, _, _) => out.push(*n),
            _ => {}
        }
        for c in self.children() {
            c.collect_bounds(out);
        }
    }

    /// Number of agent placeholders `K`: one more than the largest `#k` used, 0 if none.
    pub fn placeholders(&self) -> u32 {
        self.atoms()
            .iter()
            .filter_map(|a| a.placeholder)
            .map(|k| k + 1)
            .max()
            .unwrap_or(0)
    }

    /// Binding strength used for printing: larger binds tighter.
    fn precedence(&self) -> u8 {
        match self {
            Formula::Implies(..) | Formula::Equiv(..) => 1,
            Formula::Or(..) => 2,
            Formula::Xor(..) => 3,
            Formula::And(..) => 4,
            Formula::Until(..)
            | Formula::Release(..)
            | Formula::WeakUntil(..)
            | Formula::StrongRelease(..)
            | Formula::Since(..)
            | Formula::Trigger(..) => 5,
            _ => 6,
        }
    }
}

impl fmt::Display for Formula {
    /// Prints the formula in Spot's syntax, with only the parentheses the grammar needs
    /// (unary operators touch their operand, as Spot prints them: `GFa`, `!Xa`, `X[!]b`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let unary = |f: &mut fmt::Formatter<'_>, op: &str, a: &Formula| -> fmt::Result {
            f.write_str(op)?;
            if a.precedence() < 6 {
                write!(f, "({a})")
            } else {
                write!(f, "{a}")
            }
        };
        let binary = |f: &mut fmt::Formatter<'_>,
                      op: &str,
                      me: &Formula,
                      a: &Formula,
                      b: &Formula|
         -> fmt::Result {
            let p = me.precedence();
            // `-> <->` and `U R W M` are right-associative; `| xor &` left-associative.
            let right_assoc = p == 1 || p == 5;
            let paren_left = if right_assoc {
                a.precedence() <= p
            } else {
                a.precedence() < p
            };
            let paren_right = if right_assoc {
                b.precedence() < p
            } else {
                b.precedence() <= p
            };
            if paren_left {
                write!(f, "({a})")?;
            } else {
                write!(f, "{a}")?;
            }
            write!(f, " {op} ")?;
            if paren_right {
                write!(f, "({b})")
            } else {
                write!(f, "{b}")
            }
        };
        match self {
            Formula::Const(true) => f.write_str("1"),
            Formula::Const(false) => f.write_str("0"),
            Formula::Atom(a) => write!(f, "{a}"),
            Formula::Not(a) => unary(f, "!", a),
            Formula::Next(a) => unary(f, "X", a),
            Formula::StrongNext(a) => unary(f, "X[!]", a),
            Formula::Finally(a) => unary(f, "F", a),
            Formula::Globally(a) => unary(f, "G", a),
            Formula::And(a, b) => binary(f, "&", self, a, b),
            Formula::Or(a, b) => binary(f, "|", self, a, b),
            Formula::Xor(a, b) => binary(f, "xor", self, a, b),
            Formula::Implies(a, b) => binary(f, "->", self, a, b),
            Formula::Equiv(a, b) => binary(f, "<->", self, a, b),
            Formula::Until(a, b) => binary(f, "U", self, a, b),
            Formula::Release(a, b) => binary(f, "R", self, a, b),
            Formula::WeakUntil(a, b) => binary(f, "W", self, a, b),
            Formula::StrongRelease(a, b) => binary(f, "M", self, a, b),
            Formula::Since(a, b) => binary(f, "S", self, a, b),
            Formula::Trigger(a, b) => binary(f, "T", self, a, b),
            Formula::FinallyIn(i, s, a) => {
                // `F[a,b]` is the strong one, like rtamt's `eventually[a,b]`
                let op = match s {
                    Strength::Strong => format!("F{}", interval(i)),
                    Strength::Weak => format!("F{}", spot_interval(i, false)),
                };
                unary(f, &op, a)
            }
            Formula::GloballyIn(i, s, a) => {
                // `G[a,b]` is the weak one, like rtamt's `always[a,b]`
                let op = match s {
                    Strength::Weak => format!("G{}", interval(i)),
                    Strength::Strong => format!("G{}", spot_interval(i, true)),
                };
                unary(f, &op, a)
            }
            Formula::NextN(n, s, a) => {
                let bang = if *s == Strength::Strong { "!" } else { "" };
                unary(f, &format!("X[{n}{bang}]"), a)
            }
            Formula::Yesterday(a) => unary(f, "Y", a),
            Formula::WeakYesterday(a) => unary(f, "Z", a),
            Formula::Once(None, a) => unary(f, "O", a),
            Formula::Once(Some(i), a) => unary(f, &format!("O{}", interval(i)), a),
            Formula::Historically(None, a) => unary(f, "H", a),
            Formula::Historically(Some(i), a) => unary(f, &format!("H{}", interval(i)), a),
        }
    }
}

/// `[a,b]`; a lower bound of 0 seconds is printed `0` (it takes the upper bound's unit).
fn interval(i: &Interval) -> String {
    if i.lo.amount == Amount::Nanos(0) {
        format!("[0,{}]", i.hi)
    } else {
        format!("[{},{}]", i.lo, i.hi)
    }
}

/// Spot's `[a..b]` or `[a..b!]`.
fn spot_interval(i: &Interval, strong: bool) -> String {
    let bang = if strong { "!" } else { "" };
    if i.lo.amount == Amount::Nanos(0) {
        format!("[0..{}{bang}]", i.hi)
    } else {
        format!("[{}..{}{bang}]", i.lo, i.hi)
    }
}

impl std::str::FromStr for Formula {
    type Err = crate::ParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Formula::parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Formula {
        Formula::parse(s).unwrap()
    }

    #[test]
    fn display_round_trips_and_uses_minimal_parentheses() {
        for (input, printed) in [
            ("G F a", "GFa"),
            ("! X a", "!Xa"),
            ("X[!] b", "X[!]b"),
            ("G (a -> X b)", "G(a -> Xb)"),
            ("a & b U c", "a & b U c"),
            ("(a & b) U c", "(a & b) U c"),
            ("a U b U c", "a U b U c"),
            ("(a U b) U c", "(a U b) U c"),
            ("a -> b -> c", "a -> b -> c"),
            ("(a -> b) -> c", "(a -> b) -> c"),
            ("a | b | c", "a | b | c"),
            ("a | (b | c)", "a | (b | c)"),
            ("a xor b & c", "a xor b & c"),
            ("G true", "G1"),
            ("F[0,3] a", "F[0,3]a"),
            ("F[0..3] a", "F[0..3]a"),
            ("F[0..3!] a", "F[0,3]a"),
            ("G [1,2] a", "G[1,2]a"),
            ("G[1..2] a", "G[1,2]a"),
            ("G[1..2!]a", "G[1..2!]a"),
            ("X[3!] a", "X[3!]a"),
            ("X[2s] a", "X[2s]a"),
            ("F[0,500ms]a", "F[0,0.5s]a"),
            ("O[0, 0.5s] a", "O[0,0.5s]a"),
            ("H[1s,2s] a", "H[1s,2s]a"),
            ("G(p -> !O[0,3s](c & Z !c))", "G(p -> !O[0,3s](c & Z!c))"),
            ("a S b S c", "a S b S c"),
            ("(a S b) T c", "(a S b) T c"),
            ("a & b S c", "a & b S c"),
            ("Y !a", "Y!a"),
            ("Z(a & b)", "Z(a & b)"),
            (
                "in_direct_front#0 & !merged_ego",
                "in_direct_front#0 & !merged_ego",
            ),
        ] {
            let f = p(input);
            assert_eq!(f.to_string(), printed, "printing {input}");
            assert_eq!(p(printed), f, "re-parsing {printed}");
        }
    }

    #[test]
    fn atoms_are_sorted_and_placeholders_counted() {
        let f = p(
            "(in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0)",
        );
        let names: Vec<String> = f.atoms().iter().map(|a| a.to_string()).collect();
        assert_eq!(names, ["in_direct_front#0", "merged#0", "merged_ego"]);
        assert_eq!(f.placeholders(), 1);
        assert_eq!(p("G(a#0 & b#1)").placeholders(), 2);
        assert_eq!(p("G a").placeholders(), 0);
        let f = p("G(p#0 -> O[0,3s](c S Y d#1)) & F[1..2] e");
        let names: Vec<String> = f.atoms().iter().map(|a| a.to_string()).collect();
        assert_eq!(names, ["c", "d#1", "e", "p#0"]);
        assert_eq!(f.placeholders(), 2);
        assert!(f.has_past() && !p("G F[0,3] a").has_past());
        let bounds: Vec<String> = f.bounds().iter().map(|b| b.to_string()).collect();
        assert_eq!(bounds, ["0s", "3s", "1", "2"]);
    }
}
