//! LTLf formulas: the abstract syntax, Spot-syntax printing and atom bookkeeping.
//!
//! Parsing lives in [`crate::parse`]; [`Formula::parse`] is the entry point.

use std::fmt;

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
            Formula::Const(_) => {}
            Formula::Atom(a) => out.push(a.clone()),
            Formula::Not(a)
            | Formula::Next(a)
            | Formula::StrongNext(a)
            | Formula::Finally(a)
            | Formula::Globally(a) => a.collect_atoms(out),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Xor(a, b)
            | Formula::Implies(a, b)
            | Formula::Equiv(a, b)
            | Formula::Until(a, b)
            | Formula::Release(a, b)
            | Formula::WeakUntil(a, b)
            | Formula::StrongRelease(a, b) => {
                a.collect_atoms(out);
                b.collect_atoms(out);
            }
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
            | Formula::StrongRelease(..) => 5,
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
        }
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
    }
}
