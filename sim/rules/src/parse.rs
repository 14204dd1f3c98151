//! Recursive-descent parser for Spot's infix LTL syntax (DESIGN.md §4).
//!
//! Grammar, loosest to tightest binding:
//!
//! ```text
//! imp    := or  (("->" | "=>" | "<->" | "<=>") imp)?        right-associative
//! or     := xor (("|" | "||" | "\/") xor)*                   left-associative
//! xor    := and (("xor" | "^") and)*                         left-associative
//! and    := bin (("&" | "&&" | "/\") bin)*                   left-associative
//! bin    := unary (("U" | "R" | "W" | "M") bin)?             right-associative
//! unary  := ("!" | "~" | "X" | "X[!]" | "F" | "G" | "<>" | "[]") unary | primary
//! primary:= atom ("#" digits)? | "true" | "false" | "1" | "0" | "(" imp ")"
//! ```
//!
//! Atoms are `[a-z_][a-z0-9_]*`, so upper-case operator letters can touch their operand
//! (`GFa`, `!Xa`, `aUb`).

use crate::formula::{Atom, Formula};
use thiserror::Error;

/// A syntax error, with the 1-based column (in characters) where it was detected.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("column {column}: expected {expected}, found {found}")]
pub struct ParseError {
    /// 1-based character column of the offending token.
    pub column: usize,
    /// What the parser expected there.
    pub expected: String,
    /// What it found instead.
    pub found: String,
}

#[derive(Clone, Debug, PartialEq, Eq)]
enum Tok {
    LParen,
    RParen,
    Not,
    And,
    Or,
    Xor,
    Implies,
    Equiv,
    Next,
    StrongNext,
    Finally,
    Globally,
    Until,
    Release,
    WeakUntil,
    StrongRelease,
    Const(bool),
    Atom(Atom),
    End,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::LParen => "'('".into(),
            Tok::RParen => "')'".into(),
            Tok::Not => "'!'".into(),
            Tok::And => "'&'".into(),
            Tok::Or => "'|'".into(),
            Tok::Xor => "'xor'".into(),
            Tok::Implies => "'->'".into(),
            Tok::Equiv => "'<->'".into(),
            Tok::Next => "'X'".into(),
            Tok::StrongNext => "'X[!]'".into(),
            Tok::Finally => "'F'".into(),
            Tok::Globally => "'G'".into(),
            Tok::Until => "'U'".into(),
            Tok::Release => "'R'".into(),
            Tok::WeakUntil => "'W'".into(),
            Tok::StrongRelease => "'M'".into(),
            Tok::Const(b) => format!("constant '{b}'"),
            Tok::Atom(a) => format!("atom '{a}'"),
            Tok::End => "end of formula".into(),
        }
    }
}

const OPERAND: &str = "an operand (atom, constant, unary operator or '(')";

/// Longest accepted formula, in tokens (keeps every recursion over the tree shallow).
pub const MAX_TOKENS: usize = 4096;
/// Deepest accepted nesting of parentheses, unary operators and right-associative chains.
pub const MAX_NESTING: usize = 256;

fn err(column: usize, expected: impl Into<String>, found: impl Into<String>) -> ParseError {
    ParseError {
        column,
        expected: expected.into(),
        found: found.into(),
    }
}

/// Splits the input into (token, 1-based column) pairs, ending with `Tok::End`.
fn lex(text: &str) -> Result<Vec<(Tok, usize)>, ParseError> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let starts = |i: usize, s: &str| -> bool {
        let s: Vec<char> = s.chars().collect();
        chars.len() >= i + s.len() && chars[i..i + s.len()] == s[..]
    };
    while i < chars.len() {
        let c = chars[i];
        let col = i + 1;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        // Multi-character symbols first (longest match).
        let symbols: [(&str, Tok); 17] = [
            ("<->", Tok::Equiv),
            ("<=>", Tok::Equiv),
            ("X[!]", Tok::StrongNext),
            ("->", Tok::Implies),
            ("=>", Tok::Implies),
            ("&&", Tok::And),
            ("/\\", Tok::And),
            ("||", Tok::Or),
            ("\\/", Tok::Or),
            ("<>", Tok::Finally),
            ("[]", Tok::Globally),
            ("&", Tok::And),
            ("|", Tok::Or),
            ("^", Tok::Xor),
            ("!", Tok::Not),
            ("~", Tok::Not),
            ("(", Tok::LParen),
        ];
        if let Some((s, t)) = symbols.iter().find(|(s, _)| starts(i, s)) {
            out.push((t.clone(), col));
            i += s.chars().count();
            continue;
        }
        match c {
            ')' => {
                out.push((Tok::RParen, col));
                i += 1;
            }
            'X' | 'F' | 'G' | 'U' | 'R' | 'W' | 'M' => {
                let t = match c {
                    'X' => Tok::Next,
                    'F' => Tok::Finally,
                    'G' => Tok::Globally,
                    'U' => Tok::Until,
                    'R' => Tok::Release,
                    'W' => Tok::WeakUntil,
                    _ => Tok::StrongRelease,
                };
                out.push((t, col));
                i += 1;
            }
            '0'..='9' => {
                let start = i;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
                let digits: String = chars[start..i].iter().collect();
                match digits.as_str() {
                    "1" => out.push((Tok::Const(true), col)),
                    "0" => out.push((Tok::Const(false), col)),
                    _ => return Err(err(col, OPERAND, format!("number '{digits}'"))),
                }
            }
            'a'..='z' | '_' => {
                let start = i;
                while i < chars.len()
                    && (chars[i].is_ascii_lowercase()
                        || chars[i].is_ascii_digit()
                        || chars[i] == '_')
                {
                    i += 1;
                }
                let name: String = chars[start..i].iter().collect();
                let tok = match name.as_str() {
                    "true" => Tok::Const(true),
                    "false" => Tok::Const(false),
                    "xor" => Tok::Xor,
                    _ => {
                        let mut placeholder = None;
                        if i < chars.len() && chars[i] == '#' {
                            let hash_col = i + 1;
                            i += 1;
                            let dstart = i;
                            while i < chars.len() && chars[i].is_ascii_digit() {
                                i += 1;
                            }
                            let digits: String = chars[dstart..i].iter().collect();
                            let k: u32 = digits.parse().map_err(|_| {
                                let found = chars
                                    .get(dstart)
                                    .map_or("end of formula".to_string(), |c| format!("'{c}'"));
                                err(
                                    hash_col + 1,
                                    format!("an agent placeholder index after '{name}#'"),
                                    found,
                                )
                            })?;
                            placeholder = Some(k);
                        }
                        Tok::Atom(Atom { name, placeholder })
                    }
                };
                out.push((tok, col));
            }
            other => {
                return Err(err(
                    col,
                    "an atom, constant, operator or parenthesis",
                    format!("'{other}'"),
                ));
            }
        }
    }
    if out.len() > MAX_TOKENS {
        return Err(err(
            out[MAX_TOKENS].1,
            format!("a formula of at most {MAX_TOKENS} tokens"),
            format!("{} tokens", out.len()),
        ));
    }
    out.push((Tok::End, chars.len() + 1));
    Ok(out)
}

struct Parser {
    toks: Vec<(Tok, usize)>,
    pos: usize,
    depth: usize,
}

impl Parser {
    /// Enters one nesting level; errors past [`MAX_NESTING`].
    fn enter(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return Err(err(
                self.col(),
                format!("at most {MAX_NESTING} levels of nesting"),
                "deeper nesting",
            ));
        }
        Ok(())
    }

    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }
    fn col(&self) -> usize {
        self.toks[self.pos].1
    }
    fn bump(&mut self) -> Tok {
        let t = self.toks[self.pos].0.clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }

    fn imp(&mut self) -> Result<Formula, ParseError> {
        let lhs = self.or()?;
        match self.peek() {
            Tok::Implies | Tok::Equiv => {
                let equiv = *self.peek() == Tok::Equiv;
                self.bump();
                self.enter()?;
                let rhs = self.imp()?;
                self.depth -= 1;
                Ok(if equiv {
                    Formula::Equiv(Box::new(lhs), Box::new(rhs))
                } else {
                    Formula::Implies(Box::new(lhs), Box::new(rhs))
                })
            }
            _ => Ok(lhs),
        }
    }

    fn or(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.xor()?;
        while *self.peek() == Tok::Or {
            self.bump();
            lhs = Formula::Or(Box::new(lhs), Box::new(self.xor()?));
        }
        Ok(lhs)
    }

    fn xor(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.and()?;
        while *self.peek() == Tok::Xor {
            self.bump();
            lhs = Formula::Xor(Box::new(lhs), Box::new(self.and()?));
        }
        Ok(lhs)
    }

    fn and(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.bin()?;
        while *self.peek() == Tok::And {
            self.bump();
            lhs = Formula::And(Box::new(lhs), Box::new(self.bin()?));
        }
        Ok(lhs)
    }

    fn bin(&mut self) -> Result<Formula, ParseError> {
        let lhs = self.unary()?;
        let ctor: fn(Box<Formula>, Box<Formula>) -> Formula = match self.peek() {
            Tok::Until => Formula::Until,
            Tok::Release => Formula::Release,
            Tok::WeakUntil => Formula::WeakUntil,
            Tok::StrongRelease => Formula::StrongRelease,
            _ => return Ok(lhs),
        };
        self.bump();
        self.enter()?;
        let rhs = self.bin()?;
        self.depth -= 1;
        Ok(ctor(Box::new(lhs), Box::new(rhs)))
    }

    fn unary(&mut self) -> Result<Formula, ParseError> {
        let ctor: fn(Box<Formula>) -> Formula = match self.peek() {
            Tok::Not => Formula::Not,
            Tok::Next => Formula::Next,
            Tok::StrongNext => Formula::StrongNext,
            Tok::Finally => Formula::Finally,
            Tok::Globally => Formula::Globally,
            _ => return self.primary(),
        };
        self.bump();
        self.enter()?;
        let operand = self.unary()?;
        self.depth -= 1;
        Ok(ctor(Box::new(operand)))
    }

    fn primary(&mut self) -> Result<Formula, ParseError> {
        let col = self.col();
        match self.bump() {
            Tok::Const(b) => Ok(Formula::Const(b)),
            Tok::Atom(a) => Ok(Formula::Atom(a)),
            Tok::LParen => {
                self.enter()?;
                let inner = self.imp()?;
                self.depth -= 1;
                if *self.peek() == Tok::RParen {
                    self.bump();
                    Ok(inner)
                } else {
                    Err(err(
                        self.col(),
                        format!("')' closing the '(' at column {col}, or a binary operator"),
                        self.peek().describe(),
                    ))
                }
            }
            other => Err(err(col, OPERAND, other.describe())),
        }
    }
}

/// Parses `text`; see the module documentation for the grammar.
pub(crate) fn parse(text: &str) -> Result<Formula, ParseError> {
    let toks = lex(text)?;
    let mut p = Parser {
        toks,
        pos: 0,
        depth: 0,
    };
    let f = p.imp()?;
    if *p.peek() != Tok::End {
        return Err(err(
            p.col(),
            "a binary operator or end of formula",
            p.peek().describe(),
        ));
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use Formula as F;

    fn a(n: &str) -> Box<Formula> {
        Box::new(F::atom(n))
    }
    fn p(s: &str) -> Formula {
        parse(s).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    #[test]
    fn all_spellings_of_boolean_operators() {
        let and = F::And(a("a"), a("b"));
        for s in ["a & b", "a && b", "a /\\ b"] {
            assert_eq!(p(s), and, "{s}");
        }
        let or = F::Or(a("a"), a("b"));
        for s in ["a | b", "a || b", "a \\/ b"] {
            assert_eq!(p(s), or, "{s}");
        }
        for s in ["a -> b", "a => b"] {
            assert_eq!(p(s), F::Implies(a("a"), a("b")), "{s}");
        }
        for s in ["a <-> b", "a <=> b"] {
            assert_eq!(p(s), F::Equiv(a("a"), a("b")), "{s}");
        }
        for s in ["a xor b", "a ^ b"] {
            assert_eq!(p(s), F::Xor(a("a"), a("b")), "{s}");
        }
        for s in ["!a", "~a", "! a"] {
            assert_eq!(p(s), F::Not(a("a")), "{s}");
        }
        for (s, b) in [("true", true), ("1", true), ("false", false), ("0", false)] {
            assert_eq!(p(s), F::Const(b));
        }
    }

    #[test]
    fn temporal_operators_and_touching_unaries() {
        assert_eq!(p("GFa"), F::Globally(Box::new(F::Finally(a("a")))));
        assert_eq!(p("!Xa"), F::Not(Box::new(F::Next(a("a")))));
        assert_eq!(p("X[!]b"), F::StrongNext(a("b")));
        assert_eq!(p("[]<>a"), p("GFa"));
        assert_eq!(p("aUb"), F::Until(a("a"), a("b")));
        assert_eq!(p("a R b"), F::Release(a("a"), a("b")));
        assert_eq!(p("a W b"), F::WeakUntil(a("a"), a("b")));
        assert_eq!(p("a M b"), F::StrongRelease(a("a"), a("b")));
        assert_eq!(
            p("x#12"),
            F::Atom(Atom::with_placeholder("x", 12)),
            "placeholder"
        );
    }

    #[test]
    fn precedence_and_associativity() {
        // `a & b U c` is `a & (b U c)`.
        assert_eq!(
            p("a & b U c"),
            F::And(a("a"), Box::new(F::Until(a("b"), a("c"))))
        );
        // U is right-associative.
        assert_eq!(
            p("a U b U c"),
            F::Until(a("a"), Box::new(F::Until(a("b"), a("c"))))
        );
        // -> and <-> share a level and are right-associative.
        assert_eq!(
            p("a -> b <-> c"),
            F::Implies(a("a"), Box::new(F::Equiv(a("b"), a("c"))))
        );
        // | < xor < &.
        assert_eq!(
            p("a | b xor c & d"),
            F::Or(
                a("a"),
                Box::new(F::Xor(a("b"), Box::new(F::And(a("c"), a("d")))))
            )
        );
        // & is left-associative.
        assert_eq!(
            p("a & b & c"),
            F::And(Box::new(F::And(a("a"), a("b"))), a("c"))
        );
        // unary binds tighter than U.
        assert_eq!(p("!a U b"), F::Until(Box::new(F::Not(a("a"))), a("b")));
        assert_eq!(
            p("G a U b"),
            F::Until(Box::new(F::Globally(a("a"))), a("b"))
        );
        // implication binds loosest.
        assert_eq!(
            p("a & b -> c | d"),
            F::Implies(
                Box::new(F::And(a("a"), a("b"))),
                Box::new(F::Or(a("c"), a("d")))
            )
        );
    }

    #[test]
    fn errors_name_the_column_and_what_was_expected() {
        let e = parse("a & ").unwrap_err();
        assert_eq!(e.column, 5);
        assert!(e.expected.contains("operand"), "{e}");
        assert_eq!(e.found, "end of formula");

        let e = parse("(a | b").unwrap_err();
        assert_eq!(e.column, 7);
        assert!(e.expected.contains("')'"), "{e}");
        assert!(e.expected.contains("column 1"), "{e}");

        let e = parse("a b").unwrap_err();
        assert_eq!(e.column, 3);
        assert!(e.expected.contains("binary operator"), "{e}");

        let e = parse("G $").unwrap_err();
        assert_eq!(e.column, 3);
        assert_eq!(e.found, "'$'");

        let e = parse("x# & y").unwrap_err();
        assert_eq!(e.column, 3);
        assert!(e.expected.contains("placeholder"), "{e}");

        let e = parse("").unwrap_err();
        assert_eq!(e.column, 1);

        let e = parse("a U").unwrap_err();
        assert_eq!(e.column, 4);

        let e = parse("2").unwrap_err();
        assert_eq!(e.column, 1);

        let deep = format!("{}a{}", "(".repeat(300), ")".repeat(300));
        let e = parse(&deep).unwrap_err();
        assert!(e.expected.contains("nesting"), "{e}");
        assert!(parse(&format!("{}a{}", "(".repeat(200), ")".repeat(200))).is_ok());
        let e = parse(&"!".repeat(1000)).unwrap_err();
        assert!(e.expected.contains("nesting"), "{e}");
        let long = vec!["a"; 3000].join(" & ");
        let e = parse(&long).unwrap_err();
        assert!(e.expected.contains("tokens"), "{e}");
        assert!(parse(&vec!["a"; 2000].join(" & ")).is_ok());

        let e = parse("a ) ").unwrap_err();
        assert_eq!(e.column, 3);
        assert_eq!(
            e.to_string(),
            "column 3: expected a binary operator or end of formula, found ')'"
        );
    }
}
