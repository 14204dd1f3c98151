//! Recursive-descent parser for Spot's infix LTL syntax (DESIGN.md §4).
//!
//! Grammar, loosest to tightest binding:
//!
//! ```text
//! imp    := or  (("->" | "=>" | "<->" | "<=>") imp)?        right-associative
//! or     := xor (("|" | "||" | "\/") xor)*                   left-associative
//! xor    := and (("xor" | "^") and)*                         left-associative
//! and    := bin (("&" | "&&" | "/\") bin)*                   left-associative
//! bin    := unary (("U" | "R" | "W" | "M" | "S" | "T") bin)? right-associative
//! unary  := ("!" | "~" | "X" | "X[!]" | "F" | "G" | "<>" | "[]"
//!           | "Y" | "Z" | "O" | "H"
//!           | ("F" | "G" | "O" | "H") interval | "X[" bound "!"? "]") unary
//!         | primary
//! interval := "[" bound ("," | "..") bound "!"? "]"   ("!" only after "..", for F and G)
//! bound  := digits ("." digits)? ("s" | "ms")?
//! primary:= atom ("#" digits)? | "true" | "false" | "1" | "0" | "(" imp ")"
//! ```
//!
//! Atoms are `[a-z_][a-z0-9_]*`, so upper-case operator letters can touch their operand
//! (`GFa`, `!Xa`, `aUb`, `O[0,3s]a`). Interval rules, each refused with its column:
//! a bound without a unit takes the other bound's unit when that one has one (`[0,3s]`, as
//! rtamt reads it), a lower bound in seconds with an upper bound in steps is refused;
//! `a <= b`; at most 9 decimals of a second; `!` (Spot's strong variant) only in Spot's `a..b`
//! form of `F` and `G`; past operators (`Y Z O H S T`) take past formulas only (no future
//! operator inside them: the compiler keeps their values in a finite memory of the past).

use crate::formula::{Amount, Atom, Bound, Formula, Interval, Strength};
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
    Yesterday,
    WeakYesterday,
    Once,
    Historically,
    Since,
    Trigger,
    /// `[a,b]`, `[a..b]`, `[a..b!]` or `[n]`, `[n!]`, right after an operator letter.
    Bracket(Bracket),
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
            Tok::Yesterday => "'Y'".into(),
            Tok::WeakYesterday => "'Z'".into(),
            Tok::Once => "'O'".into(),
            Tok::Historically => "'H'".into(),
            Tok::Since => "'S'".into(),
            Tok::Trigger => "'T'".into(),
            Tok::Bracket(_) => "a bound in brackets".into(),
            Tok::Const(b) => format!("constant '{b}'"),
            Tok::Atom(a) => format!("atom '{a}'"),
            Tok::End => "end of formula".into(),
        }
    }
}

const OPERAND: &str = "an operand (atom, constant, unary operator or '(')";

/// A unary operator's constructor, its bracket already read.
type Unary = Box<dyn FnOnce(Box<Formula>) -> Formula>;

/// A binary operator's constructor.
type Binary = fn(Box<Formula>, Box<Formula>) -> Formula;

/// A bracketed bound as lexed: `[lo,hi]`, `[lo..hi]`, `[lo..hi!]`, `[n]` or `[n!]`.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Bracket {
    lo: Bound,
    /// `None` for `[n]`.
    hi: Option<Bound>,
    /// Spot's `..` form.
    dots: bool,
    /// A `!` before `]`.
    bang: bool,
    /// Column of the `[`.
    column: usize,
}

/// A number as written in a bracket, before units are reconciled.
struct Number {
    /// The text, for messages.
    text: String,
    /// Its value in nanoseconds if read as seconds (`s`, or no unit) or as milliseconds
    /// (`ms`); `None` when it does not fit.
    nanos: Option<u64>,
    /// Its value as a step count: a whole number without unit that fits a `u32`.
    steps: Option<u32>,
    /// Written with `s` or `ms`.
    timed: bool,
    column: usize,
}

/// Lexes one number with an optional unit starting at `chars[*i]` (whitespace skipped).
fn lex_number(chars: &[char], i: &mut usize) -> Result<Number, ParseError> {
    while *i < chars.len() && chars[*i].is_whitespace() {
        *i += 1;
    }
    let column = *i + 1;
    let start = *i;
    while *i < chars.len() && chars[*i].is_ascii_digit() {
        *i += 1;
    }
    let whole: String = chars[start..*i].iter().collect();
    if whole.is_empty() {
        let found = chars
            .get(*i)
            .map_or("end of formula".to_string(), |c| format!("'{c}'"));
        return Err(err(
            column,
            "a bound: a number of steps (15) or of seconds (3s, 0.5s, 500ms)",
            found,
        ));
    }
    // a '.' followed by a digit is a decimal point; '..' separates the bounds
    let mut frac = String::new();
    let mut fractional = false;
    if *i + 1 < chars.len() && chars[*i] == '.' && chars[*i + 1].is_ascii_digit() {
        fractional = true;
        *i += 1;
        let fs = *i;
        while *i < chars.len() && chars[*i].is_ascii_digit() {
            *i += 1;
        }
        frac = chars[fs..*i].iter().collect();
    }
    let us = *i;
    while *i < chars.len() && chars[*i].is_ascii_alphabetic() {
        *i += 1;
    }
    let unit: String = chars[us..*i].iter().collect();
    let text: String = chars[start..*i].iter().collect();
    let scale_digits = match unit.as_str() {
        "" | "s" => 9,
        "ms" => 6,
        other => {
            return Err(err(
                us + 1,
                "a unit 's' or 'ms' after the number (or none, for steps)",
                format!("'{other}'"),
            ));
        }
    };
    if frac.len() > scale_digits {
        return Err(err(
            column,
            "a duration to the nanosecond (at most 9 decimals of a second)",
            text,
        ));
    }
    let mut digits = whole.clone();
    digits.push_str(&frac);
    digits.extend(std::iter::repeat_n('0', scale_digits - frac.len()));
    Ok(Number {
        nanos: digits.parse().ok(),
        steps: if fractional { None } else { whole.parse().ok() },
        timed: !unit.is_empty(),
        text,
        column,
    })
}

/// The bound `n` stands for, in seconds when `timed` (the unit of its interval).
fn bound_of(n: &Number, timed: bool) -> Result<Bound, ParseError> {
    let amount = if timed {
        Amount::Nanos(n.nanos.ok_or_else(|| {
            err(
                n.column,
                "a duration of at most 18446744073 s",
                n.text.clone(),
            )
        })?)
    } else {
        Amount::Steps(n.steps.ok_or_else(|| {
            err(
                n.column,
                "a whole number of steps below 2^32 (or a duration: 0.5s)",
                n.text.clone(),
            )
        })?)
    };
    Ok(Bound {
        amount,
        column: n.column,
    })
}

/// Lexes a bracket `[...]` starting at `chars[*i] == '['`.
fn lex_bracket(chars: &[char], i: &mut usize) -> Result<Bracket, ParseError> {
    let column = *i + 1;
    *i += 1;
    let first = lex_number(chars, i)?;
    let skip_ws = |i: &mut usize| {
        while *i < chars.len() && chars[*i].is_whitespace() {
            *i += 1;
        }
    };
    skip_ws(i);
    let mut dots = false;
    let mut second = None;
    if *i < chars.len() && chars[*i] == ',' {
        *i += 1;
        second = Some(lex_number(chars, i)?);
    } else if *i + 1 < chars.len() && chars[*i] == '.' && chars[*i + 1] == '.' {
        *i += 2;
        dots = true;
        second = Some(lex_number(chars, i)?);
    }
    skip_ws(i);
    let mut bang = false;
    if *i < chars.len() && chars[*i] == '!' {
        bang = true;
        *i += 1;
        skip_ws(i);
    }
    if *i >= chars.len() || chars[*i] != ']' {
        let found = chars
            .get(*i)
            .map_or("end of formula".to_string(), |c| format!("'{c}'"));
        let expected = if second.is_none() && !bang {
            format!("',', '..', '!' or ']' in the bracket opened at column {column}")
        } else {
            format!("']' closing the bracket opened at column {column}")
        };
        return Err(err(*i + 1, expected, found));
    }
    *i += 1;
    let (lo, hi) = match &second {
        None => (bound_of(&first, first.timed)?, None),
        Some(second) => {
            if first.timed && !second.timed {
                return Err(err(
                    second.column,
                    "an upper bound in seconds (the lower bound is in seconds)",
                    format!("'{}' (steps)", second.text),
                ));
            }
            // a lower bound without a unit takes the upper bound's (rtamt reads `[0,3s]` so)
            let timed = second.timed;
            let (lo, hi) = (bound_of(&first, timed)?, bound_of(second, timed)?);
            if lo.amount > hi.amount {
                return Err(err(
                    second.column,
                    format!("an upper bound at least the lower bound {lo}"),
                    format!("{hi}"),
                ));
            }
            (lo, Some(hi))
        }
    };
    Ok(Bracket {
        lo,
        hi,
        dots,
        bang,
        column,
    })
}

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
            'X' | 'F' | 'G' | 'U' | 'R' | 'W' | 'M' | 'Y' | 'Z' | 'O' | 'H' | 'S' | 'T' => {
                let t = match c {
                    'X' => Tok::Next,
                    'F' => Tok::Finally,
                    'G' => Tok::Globally,
                    'U' => Tok::Until,
                    'R' => Tok::Release,
                    'W' => Tok::WeakUntil,
                    'M' => Tok::StrongRelease,
                    'Y' => Tok::Yesterday,
                    'Z' => Tok::WeakYesterday,
                    'O' => Tok::Once,
                    'H' => Tok::Historically,
                    'S' => Tok::Since,
                    _ => Tok::Trigger,
                };
                out.push((t, col));
                i += 1;
                // a bracket right after an operator that takes one (`[]` is `G`, not a bound)
                if matches!(c, 'X' | 'F' | 'G' | 'O' | 'H') {
                    let mut j = i;
                    while j < chars.len() && chars[j].is_whitespace() {
                        j += 1;
                    }
                    if j + 1 < chars.len() && chars[j] == '[' && chars[j + 1] != ']' {
                        let bcol = j + 1;
                        let b = lex_bracket(&chars, &mut j)?;
                        out.push((Tok::Bracket(b), bcol));
                        i = j;
                    }
                }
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
        let start = self.pos;
        let lhs = self.unary()?;
        let (ctor, past): (Binary, bool) = match self.peek() {
            Tok::Until => (Formula::Until, false),
            Tok::Release => (Formula::Release, false),
            Tok::WeakUntil => (Formula::WeakUntil, false),
            Tok::StrongRelease => (Formula::StrongRelease, false),
            Tok::Since => (Formula::Since, true),
            Tok::Trigger => (Formula::Trigger, true),
            _ => return Ok(lhs),
        };
        let op = self.pos;
        self.bump();
        self.enter()?;
        let rhs = self.bin()?;
        self.depth -= 1;
        if past {
            self.pure_past(start, op)?;
            self.pure_past(op + 1, self.pos)?;
        }
        Ok(ctor(Box::new(lhs), Box::new(rhs)))
    }

    /// Refuses a future operator among the tokens `from..to` (an operand of a past operator,
    /// whose column it names).
    fn pure_past(&self, from: usize, to: usize) -> Result<(), ParseError> {
        let future = self.toks[from..to].iter().find(|(t, _)| {
            matches!(
                t,
                Tok::Next
                    | Tok::StrongNext
                    | Tok::Finally
                    | Tok::Globally
                    | Tok::Until
                    | Tok::Release
                    | Tok::WeakUntil
                    | Tok::StrongRelease
            )
        });
        match future {
            Some((t, col)) => Err(err(
                *col,
                "a past formula inside a past operator (no future operator: X F G U R W M)",
                t.describe(),
            )),
            None => Ok(()),
        }
    }

    /// The bracket after an operator, if any.
    fn bracket(&mut self) -> Option<Bracket> {
        match self.peek() {
            Tok::Bracket(b) => {
                let b = b.clone();
                self.bump();
                Some(b)
            }
            _ => None,
        }
    }

    fn unary(&mut self) -> Result<Formula, ParseError> {
        let tok = self.peek().clone();
        let bracketed = matches!(
            tok,
            Tok::Next | Tok::Finally | Tok::Globally | Tok::Once | Tok::Historically
        );
        if !bracketed
            && !matches!(
                tok,
                Tok::Not | Tok::StrongNext | Tok::Yesterday | Tok::WeakYesterday
            )
        {
            return self.primary();
        }
        self.bump();
        let build: Unary = match tok {
            Tok::Not => Box::new(Formula::Not),
            Tok::StrongNext => Box::new(Formula::StrongNext),
            Tok::Yesterday => Box::new(Formula::Yesterday),
            Tok::WeakYesterday => Box::new(Formula::WeakYesterday),
            _ => {
                let bracket = self.bracket();
                self.bounded(&tok, bracket)?
            }
        };
        let past = matches!(
            tok,
            Tok::Yesterday | Tok::WeakYesterday | Tok::Once | Tok::Historically
        );
        self.enter()?;
        let start = self.pos;
        let operand = self.unary()?;
        self.depth -= 1;
        if past {
            self.pure_past(start, self.pos)?;
        }
        Ok(build(Box::new(operand)))
    }

    /// The constructor of operator `tok` with its optional bracket, checked.
    fn bounded(&self, tok: &Tok, bracket: Option<Bracket>) -> Result<Unary, ParseError> {
        let Some(b) = bracket else {
            return Ok(match tok {
                Tok::Next => Box::new(Formula::Next),
                Tok::Finally => Box::new(Formula::Finally),
                Tok::Globally => Box::new(Formula::Globally),
                Tok::Once => Box::new(|x| Formula::Once(None, x)),
                _ => Box::new(|x| Formula::Historically(None, x)),
            });
        };
        let name = match tok {
            Tok::Next => 'X',
            Tok::Finally => 'F',
            Tok::Globally => 'G',
            Tok::Once => 'O',
            _ => 'H',
        };
        if name == 'X' {
            if b.hi.is_some() {
                return Err(err(
                    b.column,
                    "one bound after X: X[n] or X[n!] (an interval needs F or G)",
                    "an interval",
                ));
            }
            let s = if b.bang {
                Strength::Strong
            } else {
                Strength::Weak
            };
            let n = b.lo;
            return Ok(Box::new(move |x| Formula::NextN(n, s, x)));
        }
        let Some(hi) = b.hi else {
            return Err(err(
                b.column,
                format!("an interval after {name}: {name}[a,b]"),
                format!("one bound [{}]", b.lo),
            ));
        };
        if b.bang && !(b.dots && matches!(name, 'F' | 'G')) {
            return Err(err(
                b.column,
                format!(
                    "no '!' in {name}'s interval ('!' marks Spot's strong F[a..b!] and G[a..b!])"
                ),
                "'!'",
            ));
        }
        let iv = Interval { lo: b.lo, hi };
        let strong = |default: Strength| {
            if !b.dots {
                default
            } else if b.bang {
                Strength::Strong
            } else {
                Strength::Weak
            }
        };
        Ok(match name {
            // F[a,b] is strong (rtamt's eventually), Spot's F[a..b] weak
            'F' => {
                let s = strong(Strength::Strong);
                Box::new(move |x| Formula::FinallyIn(iv, s, x))
            }
            // G[a,b] is weak (rtamt's always), as Spot's G[a..b]
            'G' => {
                let s = strong(Strength::Weak);
                Box::new(move |x| Formula::GloballyIn(iv, s, x))
            }
            'O' => Box::new(move |x| Formula::Once(Some(iv), x)),
            _ => Box::new(move |x| Formula::Historically(Some(iv), x)),
        })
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

    fn iv(a: u32, b: u32) -> Interval {
        Interval::steps(a, b)
    }

    #[test]
    fn bounded_future_operators_in_both_spellings() {
        use Strength::*;
        assert_eq!(p("F[0,3]a"), F::FinallyIn(iv(0, 3), Strong, a("a")));
        assert_eq!(p("F [0, 3] a"), p("F[0,3]a"));
        assert_eq!(p("F[0..3!]a"), p("F[0,3]a"), "Spot's strong form is ours");
        assert_eq!(p("F[0..3]a"), F::FinallyIn(iv(0, 3), Weak, a("a")));
        assert_eq!(p("G[1,2]a"), F::GloballyIn(iv(1, 2), Weak, a("a")));
        assert_eq!(p("G[1..2]a"), p("G[1,2]a"), "Spot's weak G is ours");
        assert_eq!(p("G[1..2!]a"), F::GloballyIn(iv(1, 2), Strong, a("a")));
        assert_eq!(p("X[3]a"), F::NextN(Bound::steps(3), Weak, a("a")));
        assert_eq!(p("X[3!]a"), F::NextN(Bound::steps(3), Strong, a("a")));
        // the old spellings are untouched: `X[!]`, `[]` as G, `G[]` as G G
        assert_eq!(p("X[!]a"), F::StrongNext(a("a")));
        assert_eq!(p("G[]a"), F::Globally(Box::new(F::Globally(a("a")))));
        assert_eq!(p("[]F[0,1]a"), F::Globally(Box::new(p("F[0,1]a"))));
    }

    #[test]
    fn bounds_in_seconds() {
        let s = |ns: u64| Bound::nanos(ns);
        let f = p("F[0,3s]a");
        assert_eq!(
            f,
            F::FinallyIn(
                Interval {
                    lo: s(0),
                    hi: s(3_000_000_000)
                },
                Strength::Strong,
                a("a")
            )
        );
        assert_eq!(p("F[0s, 3s] a"), f);
        assert_eq!(p("F[0, 3000ms] a"), f);
        assert_eq!(p("F[0,3.0s]a"), f);
        assert_eq!(
            p("O[0, 0.5s] a"),
            F::Once(
                Some(Interval {
                    lo: s(0),
                    hi: s(500_000_000)
                }),
                a("a")
            )
        );
        // a lower bound without a unit takes the upper bound's, as rtamt reads it
        assert_eq!(p("H[1,2s]a"), p("H[1s,2s]a"));
        assert_eq!(
            p("X[2s]a"),
            F::NextN(s(2_000_000_000), Strength::Weak, a("a"))
        );
        assert_eq!(p("F[0,0.000000001s]a").to_string(), "F[0,0.000000001s]a");
        // bounds keep their columns for the compiler's messages
        let Formula::FinallyIn(i, _, _) = p("F[1, 22s] a") else {
            unreachable!()
        };
        assert_eq!((i.lo.column, i.hi.column), (3, 6));
    }

    #[test]
    fn past_operators() {
        assert_eq!(p("Y a"), F::Yesterday(a("a")));
        assert_eq!(p("Za"), F::WeakYesterday(a("a")));
        assert_eq!(p("O a"), F::Once(None, a("a")));
        assert_eq!(p("H a"), F::Historically(None, a("a")));
        assert_eq!(p("O[1,3] a"), F::Once(Some(iv(1, 3)), a("a")));
        assert_eq!(p("H[0..2] a"), F::Historically(Some(iv(0, 2)), a("a")));
        assert_eq!(p("a S b"), F::Since(a("a"), a("b")));
        assert_eq!(p("a T b"), F::Trigger(a("a"), a("b")));
        // S and T bind as U and are right-associative with it
        assert_eq!(
            p("a S b S c"),
            F::Since(a("a"), Box::new(F::Since(a("b"), a("c"))))
        );
        assert_eq!(
            p("a U b S c"),
            F::Until(a("a"), Box::new(F::Since(a("b"), a("c"))))
        );
        assert_eq!(
            p("!O[0,3](c & Z !c)"),
            F::Not(Box::new(F::Once(
                Some(iv(0, 3)),
                Box::new(F::And(
                    a("c"),
                    Box::new(F::WeakYesterday(Box::new(F::Not(a("c")))))
                ))
            )))
        );
        // future over past is fine
        assert!(parse("G(p -> !O[0,3s](c & Z !c))").is_ok());
        assert!(parse("F(a S b)").is_ok());
    }

    #[test]
    fn bound_and_past_errors_name_the_column() {
        let cases: [(&str, usize, &str); 16] = [
            ("F[3,1]a", 5, "at least the lower bound 3"),
            (
                "F[0,3s,4]a",
                7,
                "']' closing the bracket opened at column 2",
            ),
            ("F[0,3x]a", 6, "a unit 's' or 'ms'"),
            ("F[0,1.5]a", 5, "a whole number of steps"),
            ("F[1s,3]a", 6, "an upper bound in seconds"),
            ("F[0,]a", 5, "a bound: a number of steps"),
            ("F[3]a", 2, "an interval after F"),
            ("X[1,2]a", 2, "one bound after X"),
            ("O[0..2!]a", 2, "no '!' in O's interval"),
            ("F[0,2!]a", 2, "no '!' in F's interval"),
            ("F[0,0.0000000001s]a", 5, "to the nanosecond"),
            ("F[0,99999999999]a", 5, "below 2^32"),
            ("O(F a)", 3, "a past formula inside a past operator"),
            ("Y X a", 3, "a past formula inside a past operator"),
            ("(a U b) S c", 4, "a past formula inside a past operator"),
            ("a S (b R c)", 8, "a past formula inside a past operator"),
        ];
        for (text, column, expected) in cases {
            let e = parse(text).unwrap_err();
            assert_eq!(e.column, column, "{text}: {e}");
            assert!(e.expected.contains(expected), "{text}: {e}");
        }
        let e = parse("F[0,2").unwrap_err();
        assert_eq!(e.found, "end of formula");
        assert_eq!(
            parse("H[0,3s] (a U b)").unwrap_err().to_string(),
            "column 12: expected a past formula inside a past operator (no future operator: X F G U R W M), found 'U'"
        );
    }
}
