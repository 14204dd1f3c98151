//! LTLf (with bounded and past operators) -> minimal complete DFA, by formula progression
//! with normalisation, then minimisation.
//!
//! # Construction
//!
//! 1. The formula is put in negation normal form (NNF) over the operators
//!    `& | X X[!] F G U R W M`, the bounded `F[a,b]` and `G[a,b]` (each strong or weak at the
//!    end of the trace, [`crate::Strength`]; `X[n]` is `G[n..n]`, `X[n!]` `F[n..n!]`) and
//!    literals, with two extra propositions: `end` (the remaining suffix is empty) and `more`
//!    (it is not). Bounds are converted to steps first ([`crate::bounds`]). Every maximal
//!    sub-formula whose top operator is a past operator (`Y Z O H S T`) becomes a literal of
//!    a *past bit*, an extra letter bit after the atoms (see 6.). Sub-formulas are hash-consed
//!    in an arena.
//! 2. A *residual* (an automaton state) is a positive boolean combination of *elements* (literals,
//!    `end`, `more` and temporal sub-formulas), kept as a canonical DNF: a sorted antichain of
//!    sorted cubes, with absorption, `a & !a` cubes removed and `end & C` reduced to `end` or
//!    `false` by the end check of `C`. Bounded elements of one operand and strength also
//!    absorb by the implication of nested windows (`F[1,2] c` implies `F[0,3] c`, `G[0,3] c`
//!    implies `G[1,2] c`), so pending deadlines of `G(a -> F[0,30] b)` are one element, not a
//!    set. Only existing sub-formulas ever occur, so there are finitely many residuals and the
//!    exploration terminates.
//! 3. Each element has an *expansion*: a list of (guard, next) pairs, where the guard is a cube
//!    of literals over the current letter and `next` is the residual that the rest of the trace
//!    must satisfy. This is the LTLf unfolding (`G φ = φ & X G φ` with `G` true on the empty
//!    suffix, `F φ = φ | X[!] F φ`, weak `X φ` leaves `φ | end`, strong `X[!] φ` leaves
//!    `φ & more`, ...). A bounded element expands by its one-step unfolding:
//!    `F[a,b] φ = X[!] F[a-1,b-1] φ` for `a > 0` and `F[0,b] φ = φ | X[!] F[0,b-1] φ`
//!    (`X` for the weak one), `G[a,b] φ = X G[a-1,b-1] φ` and `G[0,b] φ = φ & X G[0,b-1] φ`
//!    (`X[!]` for the strong one), `F[0,0] φ = G[0,0] φ = φ`. The successor of a residual on
//!    a letter is the disjunction of the nexts of the satisfied pairs; it is computed once per
//!    block of letters that satisfy the same pairs, by splitting on atom bits.
//! 4. A residual accepts the end of the trace when its *end check* holds: `end`, `G`, `W`, `R`,
//!    weak `X` and the weak bounded elements true; `more`, literals (past bits included), `F`,
//!    `U`, `M`, strong `X[!]` and the strong bounded elements false (DESIGN.md §4). For the
//!    initial state that is the end check on the formula itself.
//! 5. Without past bits, the reachable DFA is minimised with Moore's partition refinement,
//!    renumbered in BFS order from the initial state (so the result is canonical), and each
//!    state is labelled dead (no accepting state reachable) and accepting-at-end. A violation
//!    (entering the dead state) restarts the monitor at the initial state.
//! 6. With past bits, a state is a pair (residual, *memory*): the memory is a canonical
//!    finite summary of the letters read so far, enough to give every past bit at the next
//!    position from the letter (bits for `Y Z S T` and unbounded `O H`, a counter of the most
//!    recent hit and bits for the first `a - 1` steps of a bounded window; `crate::past`).
//!    On a letter the past bits are computed from (memory, letter), the residual reads the
//!    letter extended by them, and the memory is updated. The *reset target* of a state is
//!    (initial residual, its memory): a violation restarts the future obligations and keeps
//!    what happened, so `G(p -> O[0,3] q)` counts every step with `p` and no `q` in the last
//!    3 steps, also right after a violation. The product is minimised as the monitor's Mealy
//!    machine over the states the monitor rests in (letter -> violation or not, next resting
//!    state; end acceptance per state), then written as a DFA with one dead *marker* state per
//!    reset class, a sink whose [`Dfa::reset_target`] is that class, renumbered in BFS order
//!    (letters ascending, then a marker's reset target). Without past bits this gives exactly
//!    the automaton of 5., state numbers included (a unit test checks it).
//!
//! # Soundness
//!
//! For every element `e` and non-empty suffix `σ·w`, `e` holds on `σ·w` iff some pair
//! `(g, n)` of its expansion has `σ ⊨ g` and `n` holds on `w`, where "holds on the empty
//! suffix" is the end check. Each expansion is the LTLf unfolding law of its operator (e.g.
//! `G φ` on `σ·w` iff `φ` on `σ·w` and (`w` empty or `G φ` on `w`), and the end check of `G`
//! is true; `F[0,b] φ` strong on `σ·w` iff `φ` there or `w` non-empty and `F[0,b-1] φ` on `w`,
//! which is its definition "`φ` at a position `0..=b` steps ahead that exists"), so by
//! induction on the trace length the DFA accepts a non-empty trace iff it satisfies the
//! formula. The canonicalisation steps are boolean identities, or implications valid at every
//! position and on the empty suffix (nested windows of one operand and strength), that also
//! preserve the end check, so they never change a state's language, and minimisation only
//! merges states with equal languages. Literals only reach the end check guarded by
//! `end`/`more` (from `X` and `X[!]`), except at the top level of the formula, which is
//! exactly DESIGN.md's end check on the formula itself for the empty trace.
//!
//! With past bits: a pure past formula's value at position `i` is a function of the letters
//! `0..=i` only, and the memory after `0..i-1` determines it from the letter at `i` (each
//! memory field is the value, at `i - 1`, of the recursion that defines its operator, e.g.
//! `S` at `i` is `ψ ∨ (φ ∧ S at i-1)`; for a bounded window the dropped hits are exactly those
//! a more recent hit outlives). So the product, read from (initial residual, memory of the
//! positions before `s`), accepts a continuation from `s` iff the formula holds at `s` with
//! the whole trace as its past: the monitor after a violation at `s - 1` judges the formula
//! from `s` (DESIGN.md §4). Minimisation merges resting states only when every continuation
//! gives the same violations (with their restarts) and the same final transit, which is the
//! monitor's counting semantics; a violation, read as a language, is a dead sink, so the
//! automaton also accepts exactly the formula's traces. The property tests check all of this
//! against a direct evaluation of the semantics (`tests/common`: the monitor's violations and
//! final transit after resets included), `tests/spot_crosscheck.py` against Spot and
//! `tests/rtamt_crosscheck.py` against rtamt.
//!
//! # Determinism
//!
//! Interning and memoisation use ordered maps (`BTreeMap`), looked up only, never iterated: state
//! numbers come from the BFS order of the exploration and of the renumbering.

use crate::bounds::{self, StepSize};
use crate::formula::{Atom, Formula, Strength};
use crate::past::Past;
// BTreeMap everywhere: ordered maps, so no iteration order can ever depend on hashing.
use std::collections::BTreeMap;
use std::rc::Rc;
use thiserror::Error;

/// The trace's step (for bounds in seconds) and the limits that guard the compiler against
/// blow-up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CompileOptions {
    /// Largest number of automaton states explored before minimisation.
    pub max_states: usize,
    /// Largest number of distinct atoms (the transition table has `2^atoms` columns).
    pub max_atoms: usize,
    /// Largest number of cubes in one residual or pairs in one expansion.
    pub max_terms: usize,
    /// The duration of one trace step, to convert bounds in seconds (`F[0,3s]`) to steps
    /// (exactly: see [`crate::bounds`]). `None`: a bound in seconds is refused.
    pub step: Option<StepSize>,
    /// Largest bound, in steps (after conversion), of a bounded operator.
    pub max_bound: u32,
}

impl Default for CompileOptions {
    fn default() -> Self {
        CompileOptions {
            max_states: 10_000,
            max_atoms: 16,
            max_terms: 100_000,
            step: None,
            max_bound: 1_000,
        }
    }
}

impl CompileOptions {
    /// These options with the trace step `step`.
    pub fn with_step(self, step: StepSize) -> CompileOptions {
        CompileOptions {
            step: Some(step),
            ..self
        }
    }
}

fn at_column(column: usize, message: &str) -> String {
    if column == 0 {
        message.to_string()
    } else {
        format!("column {column}: {message}")
    }
}

/// Why a formula could not be compiled.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum CompileError {
    /// Exploration reached more states than [`CompileOptions::max_states`].
    #[error(
        "the automaton has more than {limit} states (the state limit); simplify the rule or raise max_states"
    )]
    StateLimit {
        /// The limit that was exceeded.
        limit: usize,
    },
    /// The formula has more atoms than [`CompileOptions::max_atoms`].
    #[error("the formula has {count} distinct atoms, more than the limit of {limit}")]
    TooManyAtoms {
        /// Atoms in the formula.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// A residual formula or an expansion grew beyond [`CompileOptions::max_terms`].
    #[error(
        "a residual formula grew beyond {limit} terms (the term limit); simplify the rule or raise max_terms"
    )]
    TermLimit {
        /// The limit that was exceeded.
        limit: usize,
    },
    /// A bound cannot be converted to steps: in seconds without a step size, not a whole
    /// number of steps, or above [`CompileOptions::max_bound`].
    #[error("{}", at_column(*column, message))]
    Bound {
        /// 1-based column of the bound in the formula text (0 if the formula was built in code).
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A past operator has a future operator in its operand (the parser refuses this with the
    /// column; a formula built in code reaches the compiler).
    #[error(
        "a past operator's operand has the future operator of `{op}`: past operators (Y Z O H S T) take past formulas only"
    )]
    FutureInPast {
        /// The offending sub-formula.
        op: String,
    },
    /// The atoms and the past sub-formulas need more than 64 letter bits.
    #[error(
        "the formula has {atoms} atoms and {past} past sub-formulas, more than the 64 letter bits the compiler has"
    )]
    TooManyPast {
        /// Atoms.
        atoms: usize,
        /// Past sub-formulas (maximal sub-formulas under a past operator).
        past: usize,
    },
}

/// A minimal, complete deterministic automaton over the valuations of a formula's atoms.
///
/// Letters are bit masks: bit `i` is the value of `atoms()[i]`. The initial state is `0` and
/// states are numbered in breadth-first order (letters ascending) from it, so two equivalent
/// formulas over the same atoms compile to identical automata.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dfa {
    atoms: Vec<Atom>,
    n_atoms: u32,
    trans: Vec<u32>,
    accepting: Vec<bool>,
    dead: Vec<bool>,
    /// Per dead state, the state a monitor restarts from (0 for the other states).
    reset: Vec<u32>,
    memory: bool,
    safety: bool,
}

impl Dfa {
    /// Compiles `formula` with Spot's finite-trace semantics and the end acceptance of
    /// DESIGN.md §4.
    pub fn compile(formula: &Formula, options: &CompileOptions) -> Result<Dfa, CompileError> {
        let atoms = formula.atoms();
        if atoms.len() > options.max_atoms || atoms.len() > 63 {
            return Err(CompileError::TooManyAtoms {
                count: atoms.len(),
                limit: options.max_atoms.min(63),
            });
        }
        let mut b = Builder::new(atoms.len() as u32, options.clone());
        let root = b.nnf(formula, false, &atoms)?;
        if b.past.len() == 0 {
            let (trans, accepting) = b.explore(root)?;
            Ok(minimise(atoms, &trans, &accepting))
        } else {
            let (trans, accepting, reset) = b.explore_past(root)?;
            Ok(minimise_monitor(atoms, &trans, &accepting, &reset))
        }
    }

    /// The atoms, in letter-bit order.
    pub fn atoms(&self) -> &[Atom] {
        &self.atoms
    }

    /// Index (letter bit) of the atom `name` with placeholder `placeholder`, if the formula has it.
    pub fn atom_index(&self, name: &str, placeholder: Option<u32>) -> Option<usize> {
        self.atoms
            .iter()
            .position(|a| a.name == name && a.placeholder == placeholder)
    }

    /// Number of atoms `n`; letters are `0..2^n`.
    pub fn num_atoms(&self) -> u32 {
        self.n_atoms
    }

    /// Number of letters, `2^num_atoms()`.
    pub fn num_letters(&self) -> u64 {
        1u64 << self.n_atoms
    }

    /// Number of states.
    pub fn num_states(&self) -> u32 {
        self.accepting.len() as u32
    }

    /// The initial state (always 0).
    pub fn initial(&self) -> u32 {
        0
    }

    /// The successor of `state` on `letter`. Bits of `letter` beyond the atoms are ignored.
    ///
    /// # Panics
    /// If `state` is not a state of this automaton.
    #[inline]
    pub fn step(&self, state: u32, letter: u64) -> u32 {
        let mask = (1u64 << self.n_atoms) - 1;
        self.trans[((state as usize) << self.n_atoms) | (letter & mask) as usize]
    }

    /// The flat transition table, indexed `state * 2^n + letter`.
    pub fn transition_table(&self) -> &[u32] {
        &self.trans
    }

    /// True when no accepting state is reachable from `state` (every continuation violates).
    pub fn is_dead(&self, state: u32) -> bool {
        self.dead[state as usize]
    }

    /// True when the trace read so far (since the start or a reset) satisfies the formula,
    /// i.e. the end of the trace is accepted in `state`.
    pub fn accepts_end(&self, state: u32) -> bool {
        self.accepting[state as usize]
    }

    /// True when every non-dead state accepts the end: the language is prefix-closed, and a
    /// monitor of the rule never pays a final transit (the states reached after a reset, which
    /// carry past memory, included).
    ///
    /// The empty trace counts: a rule whose initial state rejects the end (such as `a`) is not
    /// a safety rule.
    pub fn is_safety(&self) -> bool {
        self.safety
    }

    /// For a dead state `q`: the state a monitor restarts from after a violation that ends in
    /// `q`. That is the initial state for a formula without past operators; with them it is
    /// the initial state of the future obligations *with the past memory of the whole trace
    /// kept* (what `q` remembers), so a violation never erases what happened. 0 for a state
    /// that is not dead.
    pub fn reset_target(&self, q: u32) -> u32 {
        self.reset[q as usize]
    }

    /// Whether the formula has past operators, so that states carry past memory and reset
    /// targets may differ from the initial state. The automaton is then minimal for the
    /// monitor (violations with their resets, and the final transit), which can take more
    /// states than the minimal automaton of the language alone: two dead states differ in
    /// their reset targets.
    pub fn has_memory(&self) -> bool {
        self.memory
    }

    /// The accepting states, ascending.
    pub fn accepting_states(&self) -> Vec<u32> {
        (0..self.num_states())
            .filter(|&q| self.accepting[q as usize])
            .collect()
    }

    /// The dead states, ascending (at most one, as the automaton is minimal, unless the
    /// formula has past memory: then one per distinct reset target).
    pub fn dead_states(&self) -> Vec<u32> {
        (0..self.num_states())
            .filter(|&q| self.dead[q as usize])
            .collect()
    }

    /// The state reached from the initial state by `word`.
    pub fn run(&self, word: &[u64]) -> u32 {
        word.iter().fold(self.initial(), |q, &l| self.step(q, l))
    }

    /// Whether the finite trace `word` satisfies the formula (without resets).
    pub fn accepts(&self, word: &[u64]) -> bool {
        self.accepts_end(self.run(word))
    }
}

type NodeId = u32;
type Cube = Vec<NodeId>;
type Dnf = Vec<Cube>;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct Guard {
    pos: u64,
    neg: u64,
}

const TOP: Guard = Guard { pos: 0, neg: 0 };

type Pairs = Vec<(Guard, Dnf)>;

/// The raw product automaton: transitions, end acceptance and reset target per state.
type Product = (Vec<u32>, Vec<bool>, Vec<u32>);

/// Per letter: the past bits and the next memory.
type MemoryRow = Rc<Vec<(u64, u32)>>;

#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
enum Node {
    True,
    False,
    Lit(u32, bool),
    End,
    More,
    And(Vec<NodeId>),
    Or(Vec<NodeId>),
    X(NodeId),
    Sx(NodeId),
    F(NodeId),
    G(NodeId),
    U(NodeId, NodeId),
    R(NodeId, NodeId),
    W(NodeId, NodeId),
    M(NodeId, NodeId),
    /// Bounded eventually `F[a,b]` (`a + b > 0`), strong or weak at the end of the trace.
    Bf {
        a: u32,
        b: u32,
        strong: bool,
        c: NodeId,
    },
    /// Bounded always `G[a,b]` (`a + b > 0`), strong or weak at the end of the trace.
    Bg {
        a: u32,
        b: u32,
        strong: bool,
        c: NodeId,
    },
}

struct Builder {
    n_atoms: u32,
    opts: CompileOptions,
    /// The past sub-formulas (their values are letter bits from `n_atoms` on).
    past: Past,
    /// Whether a bounded node exists: residuals then also simplify by the implications
    /// between bounded nodes of one operand ([`Builder::elem_implies`]).
    bounded: bool,
    nodes: Vec<Node>,
    index: BTreeMap<Node, NodeId>,
    dnf_memo: BTreeMap<NodeId, Rc<Dnf>>,
    exp_memo: BTreeMap<NodeId, Rc<Pairs>>,
    cube_memo: BTreeMap<Cube, Rc<Pairs>>,
    end_id: NodeId,
    more_id: NodeId,
}

fn dnf_true() -> Dnf {
    vec![Vec::new()]
}

fn is_subset(small: &[NodeId], big: &[NodeId]) -> bool {
    let mut j = 0;
    for &x in small {
        while j < big.len() && big[j] < x {
            j += 1;
        }
        if j == big.len() || big[j] != x {
            return false;
        }
        j += 1;
    }
    true
}

impl Builder {
    fn new(n_atoms: u32, opts: CompileOptions) -> Self {
        let mut b = Builder {
            n_atoms,
            opts,
            past: Past::default(),
            bounded: false,
            nodes: Vec::new(),
            index: BTreeMap::new(),
            dnf_memo: BTreeMap::new(),
            exp_memo: BTreeMap::new(),
            cube_memo: BTreeMap::new(),
            end_id: 0,
            more_id: 0,
        };
        b.end_id = b.mk(Node::End);
        b.more_id = b.mk(Node::More);
        b
    }

    fn mk(&mut self, n: Node) -> NodeId {
        if let Some(&id) = self.index.get(&n) {
            return id;
        }
        let id = self.nodes.len() as NodeId;
        self.nodes.push(n.clone());
        self.index.insert(n, id);
        id
    }

    fn mk_junction(&mut self, conj: bool, parts: Vec<NodeId>) -> NodeId {
        let (unit, zero) = if conj {
            (Node::True, Node::False)
        } else {
            (Node::False, Node::True)
        };
        let mut flat = Vec::new();
        for p in parts {
            match &self.nodes[p as usize] {
                n if *n == unit => {}
                n if *n == zero => return self.mk(zero),
                Node::And(cs) if conj => flat.extend(cs.iter().copied()),
                Node::Or(cs) if !conj => flat.extend(cs.iter().copied()),
                _ => flat.push(p),
            }
        }
        flat.sort_unstable();
        flat.dedup();
        match flat.len() {
            0 => self.mk(unit),
            1 => flat[0],
            _ => self.mk(if conj {
                Node::And(flat)
            } else {
                Node::Or(flat)
            }),
        }
    }

    fn is_const(&self, id: NodeId, value: bool) -> bool {
        self.nodes[id as usize] == if value { Node::True } else { Node::False }
    }

    /// Negation normal form of `f` (negated when `neg`), with sound constant folding only.
    /// Bounded operators become [`Node::Bf`]/[`Node::Bg`] (and `X[n]` the `[n,n]` ones), past
    /// sub-formulas literals of their past bits.
    fn nnf(&mut self, f: &Formula, neg: bool, atoms: &[Atom]) -> Result<NodeId, CompileError> {
        use Formula as Fo;
        Ok(match f {
            Fo::Const(b) => self.mk(if *b != neg { Node::True } else { Node::False }),
            Fo::Atom(a) => {
                let i = atoms.binary_search(a).expect("atom collected") as u32;
                self.mk(Node::Lit(i, !neg))
            }
            Fo::Not(g) => self.nnf(g, !neg, atoms)?,
            Fo::And(a, b) | Fo::Or(a, b) => {
                let conj = matches!(f, Fo::And(..)) != neg;
                let x = self.nnf(a, neg, atoms)?;
                let y = self.nnf(b, neg, atoms)?;
                self.mk_junction(conj, vec![x, y])
            }
            Fo::Implies(a, b) => {
                // a -> b == !a | b ; negated: a & !b
                let x = self.nnf(a, !neg, atoms)?;
                let y = self.nnf(b, neg, atoms)?;
                self.mk_junction(neg, vec![x, y])
            }
            Fo::Equiv(a, b) | Fo::Xor(a, b) => {
                // a <-> b == (a & b) | (!a & !b); a xor b == (a & !b) | (!a & b)
                let equiv = matches!(f, Fo::Equiv(..)) != neg;
                let pa = self.nnf(a, false, atoms)?;
                let na = self.nnf(a, true, atoms)?;
                let pb = self.nnf(b, false, atoms)?;
                let nb = self.nnf(b, true, atoms)?;
                let (l, r) = if equiv {
                    (
                        self.mk_junction(true, vec![pa, pb]),
                        self.mk_junction(true, vec![na, nb]),
                    )
                } else {
                    (
                        self.mk_junction(true, vec![pa, nb]),
                        self.mk_junction(true, vec![na, pb]),
                    )
                };
                self.mk_junction(false, vec![l, r])
            }
            Fo::Next(g) | Fo::StrongNext(g) => {
                let strong = matches!(f, Fo::StrongNext(..)) != neg;
                let c = self.nnf(g, neg, atoms)?;
                if strong {
                    if self.is_const(c, false) {
                        return Ok(c);
                    }
                    self.mk(Node::Sx(c))
                } else {
                    if self.is_const(c, true) {
                        return Ok(c);
                    }
                    self.mk(Node::X(c))
                }
            }
            Fo::Finally(g) | Fo::Globally(g) => {
                let glob = matches!(f, Fo::Globally(..)) != neg;
                let c = self.nnf(g, neg, atoms)?;
                if glob {
                    if self.is_const(c, true) {
                        return Ok(c);
                    }
                    self.mk(Node::G(c))
                } else {
                    if self.is_const(c, false) {
                        return Ok(c);
                    }
                    self.mk(Node::F(c))
                }
            }
            Fo::Until(a, b) | Fo::Release(a, b) | Fo::WeakUntil(a, b) | Fo::StrongRelease(a, b) => {
                let x = self.nnf(a, neg, atoms)?;
                let y = self.nnf(b, neg, atoms)?;
                // Duals: !(a U b) = !a R !b, !(a W b) = !a M !b.
                let kind = match (f, neg) {
                    (Fo::Until(..), false) | (Fo::Release(..), true) => 'U',
                    (Fo::Release(..), false) | (Fo::Until(..), true) => 'R',
                    (Fo::WeakUntil(..), false) | (Fo::StrongRelease(..), true) => 'W',
                    _ => 'M',
                };
                match kind {
                    'U' if self.is_const(y, false) => y,
                    'M' if self.is_const(y, false) => y,
                    'R' if self.is_const(y, true) => y,
                    'W' if self.is_const(y, true) => y,
                    'U' => self.mk(Node::U(x, y)),
                    'R' => self.mk(Node::R(x, y)),
                    'W' => self.mk(Node::W(x, y)),
                    _ => self.mk(Node::M(x, y)),
                }
            }
            Fo::FinallyIn(iv, strength, g) | Fo::GloballyIn(iv, strength, g) => {
                let (a, b) = bounds::interval(iv, &self.opts)?;
                // Duals: !F[a,b] φ (strong) = G[a,b] !φ (weak), and the other way round.
                let finally = matches!(f, Fo::FinallyIn(..)) != neg;
                let strong = (*strength == Strength::Strong) != neg;
                let c = self.nnf(g, neg, atoms)?;
                self.bounded(finally, a, b, strong, c)
            }
            Fo::NextN(n, strength, g) => {
                let n = bounds::steps(n, &self.opts)?;
                let strong = (*strength == Strength::Strong) != neg;
                let c = self.nnf(g, neg, atoms)?;
                // X[n!] φ = F[n..n!] φ, X[n] φ = G[n..n] φ
                self.bounded(strong, n, n, strong, c)
            }
            Fo::Yesterday(_)
            | Fo::WeakYesterday(_)
            | Fo::Once(..)
            | Fo::Historically(..)
            | Fo::Since(..)
            | Fo::Trigger(..) => {
                let k = self.past.bit(f, atoms, &self.opts)?;
                if self.n_atoms as usize + self.past.len() > 64 {
                    return Err(CompileError::TooManyPast {
                        atoms: self.n_atoms as usize,
                        past: self.past.len(),
                    });
                }
                self.mk(Node::Lit(self.n_atoms + k, !neg))
            }
        })
    }

    /// The node of `F[a,b] c` (`finally`) or `G[a,b] c`, strong or weak, with the constant
    /// folding that holds at every position (`F[0,0] c = G[0,0] c = c`).
    fn bounded(&mut self, finally: bool, a: u32, b: u32, strong: bool, c: NodeId) -> NodeId {
        if a == 0 && b == 0 {
            return c;
        }
        // F of false (strong) and G of false (strong) are false; G of true (weak) and F of
        // true (weak) are true. The other two depend on where the trace ends.
        if self.is_const(c, false) && strong || self.is_const(c, true) && !strong {
            return c;
        }
        self.bounded = true;
        if finally {
            self.mk(Node::Bf { a, b, strong, c })
        } else {
            self.mk(Node::Bg { a, b, strong, c })
        }
    }

    /// The one-step unfolding of a bounded node as `X`, `X[!]`, `&` and `|` of bounded nodes:
    /// `F[a,b] c = X[!] F[a-1,b-1] c` for `a > 0`, `F[0,b] c = c | X[!] F[0,b-1] c` (weak: `X`),
    /// `G[a,b] c = X G[a-1,b-1] c`, `G[0,b] c = c & X G[0,b-1] c` (strong: `X[!]`).
    fn unfold(&mut self, id: NodeId) -> NodeId {
        let (finally, a, b, strong, c) = match self.nodes[id as usize] {
            Node::Bf { a, b, strong, c } => (true, a, b, strong, c),
            Node::Bg { a, b, strong, c } => (false, a, b, strong, c),
            _ => return id,
        };
        let rest = self.bounded(finally, a.saturating_sub(1), b - 1, strong, c);
        let next = self.mk(if strong {
            Node::Sx(rest)
        } else {
            Node::X(rest)
        });
        if a > 0 {
            next
        } else {
            self.mk_junction(!finally, vec![c, next])
        }
    }

    /// `x` implies `y` at every position (and on the empty suffix): equal, or bounded nodes of
    /// one operand and strength whose windows nest (`F[1,2] c` implies `F[0,3] c`, `G[0,3] c`
    /// implies `G[1,2] c`). Only what is cheap to see; used to keep residuals small.
    fn elem_implies(&self, x: NodeId, y: NodeId) -> bool {
        if x == y {
            return true;
        }
        match (&self.nodes[x as usize], &self.nodes[y as usize]) {
            (
                Node::Bf {
                    a: a1,
                    b: b1,
                    strong: s1,
                    c: c1,
                },
                Node::Bf {
                    a: a2,
                    b: b2,
                    strong: s2,
                    c: c2,
                },
            ) => c1 == c2 && s1 == s2 && a2 <= a1 && b1 <= b2,
            (
                Node::Bg {
                    a: a1,
                    b: b1,
                    strong: s1,
                    c: c1,
                },
                Node::Bg {
                    a: a2,
                    b: b2,
                    strong: s2,
                    c: c2,
                },
            ) => c1 == c2 && s1 == s2 && a1 <= a2 && b2 <= b1,
            _ => false,
        }
    }

    /// The cube `c` implies the cube `k` (every element of `k` is implied by one of `c`).
    fn cube_implies(&self, c: &[NodeId], k: &[NodeId]) -> bool {
        if !self.bounded {
            return is_subset(k, c);
        }
        k.iter()
            .all(|&e| c.iter().any(|&f| self.elem_implies(f, e)))
    }

    /// End check of an element: its value on the empty suffix.
    fn elem_end(&self, id: NodeId) -> bool {
        matches!(
            self.nodes[id as usize],
            Node::End
                | Node::X(_)
                | Node::G(_)
                | Node::R(..)
                | Node::W(..)
                | Node::True
                | Node::Bf { strong: false, .. }
                | Node::Bg { strong: false, .. }
        )
    }

    fn dnf_end(&self, d: &Dnf) -> bool {
        d.iter().any(|c| c.iter().all(|&e| self.elem_end(e)))
    }

    fn check_terms(&self, n: usize) -> Result<(), CompileError> {
        if n > self.opts.max_terms {
            Err(CompileError::TermLimit {
                limit: self.opts.max_terms,
            })
        } else {
            Ok(())
        }
    }

    /// Canonical form of a DNF: normalised cubes, absorption, sorted.
    fn canon(&self, cubes: Vec<Cube>) -> Result<Dnf, CompileError> {
        let mut out: Vec<Cube> = Vec::with_capacity(cubes.len());
        'cubes: for mut c in cubes {
            c.sort_unstable();
            c.dedup();
            if c.binary_search(&self.end_id).is_ok() {
                // end & C == end when C holds on the empty suffix, false otherwise.
                if c.iter().all(|&e| self.elem_end(e)) {
                    out.push(vec![self.end_id]);
                }
                continue;
            }
            for &e in &c {
                if let Node::Lit(a, true) = self.nodes[e as usize]
                    && let Some(&ne) = self.index.get(&Node::Lit(a, false))
                    && c.binary_search(&ne).is_ok()
                {
                    continue 'cubes;
                }
            }
            if self.bounded {
                // drop the elements another element of the cube implies
                let full = c.clone();
                c.retain(|&e| {
                    !full
                        .iter()
                        .any(|&f| f != e && self.elem_implies(f, e) && !self.elem_implies(e, f))
                });
            }
            out.push(c);
        }
        out.sort_unstable_by(|a, b| a.len().cmp(&b.len()).then_with(|| a.cmp(b)));
        out.dedup();
        let mut kept: Vec<Cube> = Vec::with_capacity(out.len());
        for c in out {
            if !kept.iter().any(|k| self.cube_implies(&c, k)) {
                kept.push(c);
            }
        }
        self.check_terms(kept.len())?;
        Ok(kept)
    }

    fn dnf_and(&self, a: &Dnf, b: &Dnf) -> Result<Dnf, CompileError> {
        if a.is_empty() || b.is_empty() {
            return Ok(Vec::new());
        }
        self.check_terms(a.len() * b.len())?;
        let mut cubes = Vec::with_capacity(a.len() * b.len());
        for x in a {
            for y in b {
                let mut c = x.clone();
                c.extend_from_slice(y);
                cubes.push(c);
            }
        }
        self.canon(cubes)
    }

    fn dnf_or(&self, a: &Dnf, b: &Dnf) -> Result<Dnf, CompileError> {
        let mut cubes = a.clone();
        cubes.extend(b.iter().cloned());
        self.canon(cubes)
    }

    fn dnf(&mut self, id: NodeId) -> Result<Rc<Dnf>, CompileError> {
        if let Some(d) = self.dnf_memo.get(&id) {
            return Ok(d.clone());
        }
        let d = match self.nodes[id as usize].clone() {
            Node::True => dnf_true(),
            Node::False => Vec::new(),
            Node::And(cs) => {
                let mut acc = dnf_true();
                for c in cs {
                    let dc = self.dnf(c)?;
                    acc = self.dnf_and(&acc, &dc)?;
                }
                acc
            }
            Node::Or(cs) => {
                let mut acc = Vec::new();
                for c in cs {
                    let dc = self.dnf(c)?;
                    acc = self.dnf_or(&acc, &dc)?;
                }
                acc
            }
            _ => vec![vec![id]],
        };
        let d = Rc::new(d);
        self.dnf_memo.insert(id, d.clone());
        Ok(d)
    }

    /// Drops false nexts, merges equal guards, removes pairs subsumed by a weaker guard with a
    /// weaker next.
    fn norm_pairs(&self, mut pairs: Pairs) -> Result<Pairs, CompileError> {
        pairs.retain(|(_, n)| !n.is_empty());
        pairs.sort_by_key(|p| p.0);
        let mut merged: Pairs = Vec::with_capacity(pairs.len());
        for (g, n) in pairs {
            match merged.last_mut() {
                Some((lg, ln)) if *lg == g => {
                    let m = self.dnf_or(ln, &n)?;
                    *ln = m;
                }
                _ => merged.push((g, n)),
            }
        }
        if merged.len() <= 512 {
            let implies = |strong: &Dnf, weak: &Dnf| {
                strong
                    .iter()
                    .all(|c| weak.iter().any(|w| self.cube_implies(c, w)))
            };
            let mut keep = vec![true; merged.len()];
            for i in 0..merged.len() {
                for j in 0..merged.len() {
                    if i == j || !keep[j] {
                        continue;
                    }
                    let (gi, ni) = &merged[i];
                    let (gj, nj) = &merged[j];
                    // pair i is redundant when pair j fires whenever i does and covers its next.
                    if gj.pos & !gi.pos == 0 && gj.neg & !gi.neg == 0 && implies(ni, nj) {
                        keep[i] = false;
                        break;
                    }
                }
            }
            let mut k = keep.iter();
            merged.retain(|_| *k.next().expect("same length"));
        }
        self.check_terms(merged.len())?;
        Ok(merged)
    }

    fn prod(&self, a: &Pairs, b: &Pairs) -> Result<Pairs, CompileError> {
        self.check_terms(a.len() * b.len())?;
        let mut out = Vec::with_capacity(a.len() * b.len());
        for (ga, na) in a {
            for (gb, nb) in b {
                let g = Guard {
                    pos: ga.pos | gb.pos,
                    neg: ga.neg | gb.neg,
                };
                if g.pos & g.neg != 0 {
                    continue;
                }
                let n = self.dnf_and(na, nb)?;
                if !n.is_empty() {
                    out.push((g, n));
                }
            }
        }
        self.norm_pairs(out)
    }

    fn union(&self, a: &Pairs, b: &Pairs) -> Result<Pairs, CompileError> {
        let mut out = a.clone();
        out.extend(b.iter().cloned());
        self.norm_pairs(out)
    }

    fn exp_cube(&mut self, cube: &Cube) -> Result<Rc<Pairs>, CompileError> {
        if let Some(p) = self.cube_memo.get(cube) {
            return Ok(p.clone());
        }
        let mut acc: Pairs = vec![(TOP, dnf_true())];
        for &e in cube {
            let pe = self.exp(e)?;
            acc = self.prod(&acc, &pe)?;
            if acc.is_empty() {
                break;
            }
        }
        let acc = Rc::new(acc);
        self.cube_memo.insert(cube.clone(), acc.clone());
        Ok(acc)
    }

    fn exp_dnf(&mut self, d: &Dnf) -> Result<Pairs, CompileError> {
        let mut out = Vec::new();
        for c in d {
            let p = self.exp_cube(c)?;
            out.extend(p.iter().cloned());
        }
        self.norm_pairs(out)
    }

    fn exp_node(&mut self, id: NodeId) -> Result<Pairs, CompileError> {
        let d = self.dnf(id)?;
        self.exp_dnf(&d)
    }

    /// Expansion of an element: (guard on the current letter, residual for the rest).
    fn exp(&mut self, id: NodeId) -> Result<Rc<Pairs>, CompileError> {
        if let Some(p) = self.exp_memo.get(&id) {
            return Ok(p.clone());
        }
        let me: Pairs = vec![(TOP, vec![vec![id]])];
        let p = match self.nodes[id as usize].clone() {
            Node::True => vec![(TOP, dnf_true())],
            Node::False | Node::End => Vec::new(),
            Node::More => vec![(TOP, dnf_true())],
            Node::Lit(a, pos) => {
                let bit = 1u64 << a;
                let g = if pos {
                    Guard { pos: bit, neg: 0 }
                } else {
                    Guard { pos: 0, neg: bit }
                };
                vec![(g, dnf_true())]
            }
            Node::And(_) | Node::Or(_) => self.exp_node(id)?,
            Node::X(c) => {
                let d = self.dnf(c)?;
                let n = self.dnf_or(&d, &vec![vec![self.end_id]])?;
                vec![(TOP, n)]
            }
            Node::Sx(c) => {
                let d = self.dnf(c)?;
                let n = self.dnf_and(&d, &vec![vec![self.more_id]])?;
                self.norm_pairs(vec![(TOP, n)])?
            }
            Node::F(c) => {
                let e = self.exp_node(c)?;
                self.union(&e, &me)?
            }
            Node::G(c) => {
                let e = self.exp_node(c)?;
                self.prod(&e, &me)?
            }
            Node::U(a, b) | Node::W(a, b) => {
                let eb = self.exp_node(b)?;
                let ea = self.exp_node(a)?;
                let stay = self.prod(&ea, &me)?;
                self.union(&eb, &stay)?
            }
            Node::R(a, b) | Node::M(a, b) => {
                let eb = self.exp_node(b)?;
                let ea = self.exp_node(a)?;
                let either = self.union(&ea, &me)?;
                self.prod(&eb, &either)?
            }
            Node::Bf { .. } | Node::Bg { .. } => {
                let u = self.unfold(id);
                self.exp_node(u)?
            }
        };
        let p = Rc::new(p);
        self.exp_memo.insert(id, p.clone());
        Ok(p)
    }

    /// Breadth-first exploration of the residuals reachable from `root`.
    /// Returns the flat transition table and the end acceptance of every state.
    fn explore(&mut self, root: NodeId) -> Result<(Vec<u32>, Vec<bool>), CompileError> {
        let letters = 1usize << self.n_atoms;
        let init = (*self.dnf(root)?).clone();
        let mut states: Vec<Dnf> = vec![init.clone()];
        let mut index: BTreeMap<Dnf, u32> = BTreeMap::new();
        index.insert(init, 0);
        let mut trans: Vec<u32> = Vec::new();
        let mut s = 0;
        while s < states.len() {
            let pairs = self.exp_dnf(&states[s].clone())?;
            let mut row = vec![0u32; letters];
            let mut memo: BTreeMap<Vec<u32>, u32> = BTreeMap::new();
            let all: Vec<u32> = (0..pairs.len() as u32).collect();
            let mut ctx = Fill {
                pairs: &pairs,
                row: &mut row,
                memo: &mut memo,
                states: &mut states,
                index: &mut index,
            };
            self.fill(&mut ctx, all, self.n_atoms as i32 - 1, 0)?;
            trans.extend_from_slice(&row);
            s += 1;
        }
        let accepting = states.iter().map(|d| self.dnf_end(d)).collect();
        Ok((trans, accepting))
    }

    /// Breadth-first exploration of the product of the residuals reachable from `root` with
    /// the past memory: a state is (residual, memory). On a letter the past bits are computed
    /// from the memory and the letter, the residual steps on the letter extended by them, and
    /// the memory is updated. Every state also gets its reset target: the initial residual with
    /// its own memory. Returns the flat transition table, the end acceptance and the reset
    /// target of every state.
    fn explore_past(&mut self, root: NodeId) -> Result<Product, CompileError> {
        let past = std::mem::take(&mut self.past);
        let out = self.explore_product(root, &past);
        self.past = past;
        out
    }

    fn explore_product(&mut self, root: NodeId, past: &Past) -> Result<Product, CompileError> {
        let n = self.n_atoms;
        let letters = 1u64 << n;
        let max_states = self.opts.max_states;
        let mut residuals: Vec<Dnf> = Vec::new();
        let mut rindex: BTreeMap<Dnf, u32> = BTreeMap::new();
        let mut intern_residual = |d: Dnf, residuals: &mut Vec<Dnf>| -> u32 {
            if let Some(&r) = rindex.get(&d) {
                return r;
            }
            let r = residuals.len() as u32;
            residuals.push(d.clone());
            rindex.insert(d, r);
            r
        };
        let r0 = intern_residual((*self.dnf(root)?).clone(), &mut residuals);
        let mut mems: Vec<Vec<u32>> = vec![past.initial()];
        let mut mindex: BTreeMap<Vec<u32>, u32> = BTreeMap::new();
        mindex.insert(past.initial(), 0);
        // per memory: per letter, the past bits and the next memory
        let mut mem_rows: Vec<Option<MemoryRow>> = vec![None];
        // per residual: its expansion and the letter bits its guards read
        let mut expansions: Vec<Option<(Rc<Pairs>, u64)>> = Vec::new();
        let mut next_memo: BTreeMap<(u32, u64), u32> = BTreeMap::new();
        let mut states: Vec<(u32, u32)> = vec![(r0, 0)];
        let mut sindex: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        sindex.insert((r0, 0), 0);
        let mut intern_state = |st: (u32, u32), states: &mut Vec<(u32, u32)>| {
            if let Some(&t) = sindex.get(&st) {
                return Ok(t);
            }
            if states.len() >= max_states {
                return Err(CompileError::StateLimit { limit: max_states });
            }
            let t = states.len() as u32;
            states.push(st);
            sindex.insert(st, t);
            Ok(t)
        };
        let (mut vals, mut next_mem) = (Vec::new(), Vec::new());
        let mut trans: Vec<u32> = Vec::new();
        let mut reset: Vec<u32> = Vec::new();
        let mut s = 0;
        while s < states.len() {
            let (rid, mid) = states[s];
            let row = match &mem_rows[mid as usize] {
                Some(r) => r.clone(),
                None => {
                    let mut row = Vec::with_capacity(letters as usize);
                    for l in 0..letters {
                        let bits = past.step(&mems[mid as usize], l, &mut vals, &mut next_mem);
                        let m = match mindex.get(&next_mem) {
                            Some(&m) => m,
                            None => {
                                let m = mems.len() as u32;
                                mems.push(next_mem.clone());
                                mindex.insert(next_mem.clone(), m);
                                mem_rows.push(None);
                                m
                            }
                        };
                        row.push((bits, m));
                    }
                    let row = Rc::new(row);
                    mem_rows[mid as usize] = Some(row.clone());
                    row
                }
            };
            if expansions.len() <= rid as usize {
                expansions.resize(rid as usize + 1, None);
            }
            let (pairs, mask) = match &expansions[rid as usize] {
                Some(e) => e.clone(),
                None => {
                    let pairs = Rc::new(self.exp_dnf(&residuals[rid as usize].clone())?);
                    let mask = pairs.iter().fold(0, |m, (g, _)| m | g.pos | g.neg);
                    expansions[rid as usize] = Some((pairs.clone(), mask));
                    (pairs, mask)
                }
            };
            for (l, &(bits, m)) in row.iter().enumerate() {
                let ext = l as u64 | bits << n;
                let key = (rid, ext & mask);
                let next = match next_memo.get(&key) {
                    Some(&r) => r,
                    None => {
                        let mut cubes = Vec::new();
                        for (g, nx) in pairs.iter() {
                            if g.pos & !ext == 0 && g.neg & ext == 0 {
                                cubes.extend(nx.iter().cloned());
                            }
                        }
                        let d = self.canon(cubes)?;
                        let r = intern_residual(d, &mut residuals);
                        next_memo.insert(key, r);
                        r
                    }
                };
                trans.push(intern_state((next, m), &mut states)?);
            }
            reset.push(intern_state((r0, mid), &mut states)?);
            s += 1;
        }
        let accepting = states
            .iter()
            .map(|&(r, _)| self.dnf_end(&residuals[r as usize]))
            .collect();
        Ok((trans, accepting, reset))
    }

    /// Fills `row[base .. base + 2^(bit+1)]`, where `live` are the pairs whose guards agree with
    /// the letter bits above `bit` already fixed in `base`.
    fn fill(
        &self,
        ctx: &mut Fill<'_>,
        live: Vec<u32>,
        bit: i32,
        base: usize,
    ) -> Result<(), CompileError> {
        let low: u64 = if bit < 0 { 0 } else { (1u64 << (bit + 1)) - 1 };
        let splits = live.iter().any(|&i| {
            let g = ctx.pairs[i as usize].0;
            (g.pos | g.neg) & low != 0
        });
        if !splits {
            let target = match ctx.memo.get(&live) {
                Some(&t) => t,
                None => {
                    let mut cubes = Vec::new();
                    for &i in &live {
                        cubes.extend(ctx.pairs[i as usize].1.iter().cloned());
                    }
                    let next = self.canon(cubes)?;
                    let t = match ctx.index.get(&next) {
                        Some(&t) => t,
                        None => {
                            if ctx.states.len() >= self.opts.max_states {
                                return Err(CompileError::StateLimit {
                                    limit: self.opts.max_states,
                                });
                            }
                            let t = ctx.states.len() as u32;
                            ctx.states.push(next.clone());
                            ctx.index.insert(next, t);
                            t
                        }
                    };
                    ctx.memo.insert(live, t);
                    t
                }
            };
            let len = (low + 1) as usize;
            ctx.row[base..base + len].fill(target);
            return Ok(());
        }
        let b = 1u64 << bit;
        let one: Vec<u32> = live
            .iter()
            .copied()
            .filter(|&i| ctx.pairs[i as usize].0.neg & b == 0)
            .collect();
        let zero: Vec<u32> = live
            .into_iter()
            .filter(|&i| ctx.pairs[i as usize].0.pos & b == 0)
            .collect();
        self.fill(ctx, one, bit - 1, base | b as usize)?;
        self.fill(ctx, zero, bit - 1, base)
    }
}

struct Fill<'a> {
    pairs: &'a Pairs,
    row: &'a mut Vec<u32>,
    memo: &'a mut BTreeMap<Vec<u32>, u32>,
    states: &'a mut Vec<Dnf>,
    index: &'a mut BTreeMap<Dnf, u32>,
}

/// Moore's partition refinement from the partition `class` (ids `0..`): splits classes until
/// every member of a class has the same `signature` (written by `signature(q, class, out)`
/// after the class itself). Returns the stable partition, its classes numbered in order of
/// first member, and one member (the first) of every class.
fn refine(
    mut class: Vec<u32>,
    mut signature: impl FnMut(usize, &[u32], &mut Vec<u32>),
) -> (Vec<u32>, Vec<usize>) {
    let n = class.len();
    let mut count = usize::MAX;
    let mut sig = Vec::new();
    loop {
        let mut ids: BTreeMap<Vec<u32>, u32> = BTreeMap::new();
        let mut next = vec![0u32; n];
        for q in 0..n {
            sig.clear();
            sig.push(class[q]);
            signature(q, &class, &mut sig);
            let fresh = ids.len() as u32;
            next[q] = *ids.entry(sig.clone()).or_insert(fresh);
        }
        let c = ids.len();
        class = next;
        if c == count {
            break;
        }
        count = c;
    }
    let mut repr: Vec<Option<usize>> = vec![None; count];
    for q in 0..n {
        if repr[class[q] as usize].is_none() {
            repr[class[q] as usize] = Some(q);
        }
    }
    let repr = repr
        .into_iter()
        .map(|r| r.expect("class has a member"))
        .collect();
    (class, repr)
}

/// Moore partition refinement, BFS renumbering from state 0, dead states and safety.
fn minimise(atoms: Vec<Atom>, trans: &[u32], accepting: &[bool]) -> Dfa {
    let n_atoms = atoms.len() as u32;
    let letters = 1usize << n_atoms;
    let init: Vec<u32> = accepting.iter().map(|&a| a as u32).collect();
    let (class, repr) = refine(init, |q, class, sig| {
        sig.extend(
            trans[q * letters..(q + 1) * letters]
                .iter()
                .map(|&t| class[t as usize]),
        );
    });
    let count = repr.len();
    // BFS renumbering from the class of the initial state.
    let mut order: Vec<u32> = Vec::with_capacity(count); // new id -> class
    let mut new_id: Vec<u32> = vec![u32::MAX; count]; // class -> new id
    new_id[class[0] as usize] = 0;
    order.push(class[0]);
    let mut head = 0;
    while head < order.len() {
        let q = repr[order[head] as usize];
        for l in 0..letters {
            let c = class[trans[q * letters + l] as usize] as usize;
            if new_id[c] == u32::MAX {
                new_id[c] = order.len() as u32;
                order.push(c as u32);
            }
        }
        head += 1;
    }
    let m = order.len();
    let mut mtrans = vec![0u32; m * letters];
    let mut macc = vec![false; m];
    for (i, &c) in order.iter().enumerate() {
        let q = repr[c as usize];
        macc[i] = accepting[q];
        for l in 0..letters {
            mtrans[i * letters + l] = new_id[class[trans[q * letters + l] as usize] as usize];
        }
    }
    // Dead states: no accepting state reachable (backward fixpoint).
    let mut alive = macc.clone();
    let succ: Vec<Vec<u32>> = (0..m)
        .map(|q| {
            let mut s = mtrans[q * letters..(q + 1) * letters].to_vec();
            s.sort_unstable();
            s.dedup();
            s
        })
        .collect();
    loop {
        let mut changed = false;
        for q in 0..m {
            if !alive[q] && succ[q].iter().any(|&t| alive[t as usize]) {
                alive[q] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let dead: Vec<bool> = alive.iter().map(|a| !a).collect();
    let safety = (0..m).all(|q| dead[q] || macc[q]);
    Dfa {
        atoms,
        n_atoms,
        trans: mtrans,
        accepting: macc,
        dead,
        reset: vec![0; m],
        memory: false,
        safety,
    }
}

/// The states of `trans` (`letters` columns) from which no accepting state is reachable.
fn dead_states(trans: &[u32], accepting: &[bool], letters: usize) -> Vec<bool> {
    let n = accepting.len();
    let mut preds: Vec<Vec<u32>> = vec![Vec::new(); n];
    for q in 0..n {
        let mut succ = trans[q * letters..(q + 1) * letters].to_vec();
        succ.sort_unstable();
        succ.dedup();
        for t in succ {
            preds[t as usize].push(q as u32);
        }
    }
    let mut alive = accepting.to_vec();
    let mut todo: Vec<u32> = (0..n as u32).filter(|&q| alive[q as usize]).collect();
    while let Some(q) = todo.pop() {
        for &p in &preds[q as usize] {
            if !alive[p as usize] {
                alive[p as usize] = true;
                todo.push(p);
            }
        }
    }
    alive.iter().map(|a| !a).collect()
}

/// Minimisation that keeps the monitor's counting semantics with past memory.
///
/// The monitor rests in *resting* states (the initial state, the non-dead successors and the
/// reset targets) and on a letter either moves to a non-dead successor or, entering a dead
/// state, counts a violation and restarts at that state's reset target. That is a Mealy
/// machine over the resting states, with outputs (violation, next resting state) per letter
/// and the end acceptance per state; it is minimised by Moore's partition refinement (the
/// coarsest partition of equal end acceptance whose members go, per letter, with equal
/// violation outputs to equal classes). The automaton built from it has one state per
/// reachable resting class and one dead *marker* state per reset class a violation restarts
/// at: a sink whose [`Dfa::reset_target`] is that class (a resting class that is dead and
/// restarts every letter at itself is its own marker). A violation, read as a language, is a
/// dead state forever after, so the automaton also accepts exactly the formula's traces.
/// Numbering: breadth first from the initial state over the letters ascending, then a
/// marker's reset target.
fn minimise_monitor(atoms: Vec<Atom>, trans: &[u32], accepting: &[bool], reset: &[u32]) -> Dfa {
    let n_atoms = atoms.len() as u32;
    let letters = 1usize << n_atoms;
    let dead = dead_states(trans, accepting, letters);
    // the monitor's step from raw state q: (violation, next resting raw state)
    let out = |q: usize, l: usize| -> (bool, usize) {
        let t = trans[q * letters + l] as usize;
        if dead[t] {
            (true, reset[t] as usize)
        } else {
            (false, t)
        }
    };
    let init: Vec<u32> = accepting.iter().map(|&a| u32::from(a)).collect();
    let (class, repr) = refine(init, |q, class, sig| {
        sig.extend((0..letters).map(|l| {
            let (v, t) = out(q, l);
            class[t] << 1 | u32::from(v)
        }));
    });
    let rep = |c: u32| repr[c as usize];
    // a dead resting class whose every letter restarts at itself is its own marker
    let own_marker = |c: u32| {
        let q = rep(c);
        dead[q]
            && (0..letters).all(|l| {
                let (v, t) = out(q, l);
                v && class[t] == c
            })
    };
    // automaton states: (class, is_marker), a class's own marker written as the class
    let key = |c: u32, marker: bool| (c, marker && !own_marker(c));
    let mut order: Vec<(u32, bool)> = vec![key(class[0], false)];
    let mut new_id: BTreeMap<(u32, bool), u32> = BTreeMap::new();
    new_id.insert(order[0], 0);
    let mut head = 0;
    while head < order.len() {
        let (c, marker) = order[head];
        let targets: Vec<(u32, bool)> = if marker {
            vec![(c, false)]
        } else {
            let q = rep(c);
            (0..letters)
                .map(|l| {
                    let (v, t) = out(q, l);
                    key(class[t], v)
                })
                .collect()
        };
        for t in targets {
            if let std::collections::btree_map::Entry::Vacant(e) = new_id.entry(t) {
                e.insert(order.len() as u32);
                order.push(t);
            }
        }
        head += 1;
    }
    let m = order.len();
    let mut mtrans = vec![0u32; m * letters];
    let mut macc = vec![false; m];
    let mut mreset = vec![0u32; m];
    for (i, &(c, marker)) in order.iter().enumerate() {
        let row = &mut mtrans[i * letters..(i + 1) * letters];
        if marker {
            row.fill(i as u32);
            mreset[i] = new_id[&(c, false)];
            continue;
        }
        let q = rep(c);
        macc[i] = accepting[q];
        if dead[q] {
            // a dead resting class is a reset target (or the initial state): restarting
            // there is staying
            mreset[i] = i as u32;
        }
        for (l, slot) in row.iter_mut().enumerate() {
            let (v, t) = out(q, l);
            *slot = new_id[&key(class[t], v)];
        }
    }
    let mdead = dead_states(&mtrans, &macc, letters);
    let safety = (0..m).all(|q| mdead[q] || macc[q]);
    Dfa {
        atoms,
        n_atoms,
        trans: mtrans,
        accepting: macc,
        dead: mdead,
        reset: mreset,
        memory: true,
        safety,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dfa(s: &str) -> Dfa {
        Dfa::compile(&Formula::parse(s).unwrap(), &CompileOptions::default()).unwrap()
    }

    #[test]
    fn g_a_has_two_states_and_is_safety() {
        let d = dfa("G a");
        assert_eq!(d.num_states(), 2);
        assert!(d.accepts_end(0));
        assert_eq!(d.step(0, 1), 0);
        assert_eq!(d.step(0, 0), 1);
        assert!(d.is_dead(1));
        assert!(d.is_safety());
    }

    #[test]
    fn f_a_is_not_safety_and_rejects_the_empty_trace() {
        let d = dfa("F a");
        assert_eq!(d.num_states(), 2);
        assert!(!d.accepts_end(0));
        assert!(!d.is_dead(0));
        assert!(d.accepts(&[0, 1]));
        assert!(!d.accepts(&[0, 0]));
        assert!(!d.is_safety());
        assert!(d.dead_states().is_empty());
    }

    #[test]
    fn weak_and_strong_next_at_the_last_position() {
        let weak = dfa("X a");
        assert!(weak.accepts_end(0), "empty trace: weak next holds");
        assert!(weak.accepts(&[0]));
        assert!(weak.accepts(&[0, 1]));
        assert!(!weak.accepts(&[0, 0]));
        let strong = dfa("X[!] a");
        assert!(!strong.accepts_end(0));
        assert!(!strong.accepts(&[0]));
        assert!(strong.accepts(&[0, 1]));
        assert!(dfa("!X a") == dfa("X[!] !a"));
    }

    #[test]
    fn equivalent_formulas_compile_identically() {
        assert_eq!(dfa("G(a -> X b)"), dfa("!F(a & X[!] !b)"));
        assert_eq!(dfa("a U b"), dfa("!(!a R !b)"));
        assert_eq!(dfa("a W b"), dfa("b R (a | b)"));
        assert_eq!(dfa("a M b"), dfa("b U (a & b)"));
    }

    #[test]
    fn limits_give_clear_errors() {
        let f = Formula::parse("G(a -> X X X X X b)").unwrap();
        let tight = CompileOptions {
            max_states: 3,
            ..CompileOptions::default()
        };
        let e = Dfa::compile(&f, &tight).unwrap_err();
        assert_eq!(e, CompileError::StateLimit { limit: 3 });
        assert!(e.to_string().contains("state limit"));
        let atoms = CompileOptions {
            max_atoms: 1,
            ..CompileOptions::default()
        };
        let e = Dfa::compile(&Formula::parse("a & b").unwrap(), &atoms).unwrap_err();
        assert_eq!(e, CompileError::TooManyAtoms { count: 2, limit: 1 });
    }

    #[test]
    fn exponential_formula_hits_the_state_limit_instead_of_exhausting_memory() {
        // F(a & X^16 b) needs more than 2^16 states.
        let f = Formula::parse(&format!("F(a & {}b)", "X ".repeat(16))).unwrap();
        let e = Dfa::compile(&f, &CompileOptions::default()).unwrap_err();
        assert_eq!(e, CompileError::StateLimit { limit: 10_000 });
        // ... while a smaller instance compiles and stays exact.
        let f = Formula::parse(&format!("F(a & {}b)", "X ".repeat(4))).unwrap();
        let d = Dfa::compile(&f, &CompileOptions::default()).unwrap();
        assert!(d.accepts(&[1, 0, 0, 0, 2]));
        assert!(!d.accepts(&[1, 0, 0, 2, 0]));
        assert!(
            d.accepts(&[1, 0, 0, 2]),
            "weak X: position 4 does not exist"
        );
        assert!(d.accepts(&[1, 0, 0, 0]), "weak X at the end");
    }

    /// The product construction with past memory, run on formulas without past operators
    /// (one memory, no past bits), gives exactly the classic automata: the monitor
    /// minimisation reduces to the language one there, state numbers included.
    #[test]
    fn the_product_construction_gives_the_classic_automata_without_past_operators() {
        let zipper_map = "G(((right#1 & behind#1 & near#1 & at_lane_end#1) & in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0))";
        let listed = include_str!("../tests/spot/formulas.txt")
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
        let mut n = 0;
        for f in listed.chain([zipper_map, "F[1,3] a", "G[0..2!] (a | X b)", "X[3] a"]) {
            let formula = Formula::parse(f).unwrap();
            let o = CompileOptions::default();
            let classic = Dfa::compile(&formula, &o).unwrap();
            let atoms = formula.atoms();
            let mut b = Builder::new(atoms.len() as u32, o);
            let root = b.nnf(&formula, false, &atoms).unwrap();
            let (trans, accepting, reset) = b.explore_past(root).unwrap();
            let mut product = minimise_monitor(atoms, &trans, &accepting, &reset);
            product.memory = false;
            assert_eq!(classic, product, "{f}");
            n += 1;
        }
        assert!(n > 40, "{n} formulas");
    }

    #[test]
    fn past_memory_survives_a_violation() {
        // G(p -> O[0,3] q): every step with p and no q in the last 3 steps (this one included)
        // violates, also right after a violation
        let f = Formula::parse("G(p -> O[0,3] q)").unwrap();
        let d = Dfa::compile(&f, &CompileOptions::default()).unwrap();
        assert!(d.has_memory());
        let (p, q) = (
            1 << d.atom_index("p", None).unwrap(),
            1 << d.atom_index("q", None).unwrap(),
        );
        let mut s = d.initial();
        let mut violations = Vec::new();
        for l in [q, 0, p, p, p, p, p, q | p, p] {
            let t = d.step(s, l);
            violations.push(d.is_dead(t));
            s = if d.is_dead(t) { d.reset_target(t) } else { t };
        }
        // q at 0 covers p at 2 and 3 (within 3 steps); 4, 5 and 6 violate; q at 7 covers 7, 8
        assert_eq!(
            violations,
            [false, false, false, false, true, true, true, false, false]
        );
        // without q ever, every p violates, the first one included
        let mut s = d.initial();
        for _ in 0..4 {
            let t = d.step(s, p);
            assert!(d.is_dead(t));
            s = d.reset_target(t);
        }
    }

    #[test]
    fn bounded_future_windows_and_their_limits() {
        let o = CompileOptions::default();
        let d = dfa("G(a -> F[0,30] b)");
        // one pending deadline at a time (the earliest): 31 counting states, the dead one
        // and the idle one, not 2^30 sets of deadlines
        assert!(d.num_states() <= 33, "{} states", d.num_states());
        let d = dfa("G(a -> G[0,20] b)");
        assert!(d.num_states() <= 23, "{} states", d.num_states());
        let e = Dfa::compile(&Formula::parse("F[0,1001] a").unwrap(), &o).unwrap_err();
        assert_eq!(
            e.to_string(),
            "column 5: bound 1001 is 1001 steps, more than the limit of 1000 steps (max_bound)"
        );
        let e = Dfa::compile(&Formula::parse("G(a -> F[2,3s] b)").unwrap(), &o).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("column 10: bound 2s is in seconds"),
            "{e}"
        );
        let at = |s: f64| o.clone().with_step(StepSize::from_seconds(s).unwrap());
        let tenth = Dfa::compile(&Formula::parse("F[0,0.3s] a").unwrap(), &at(0.1)).unwrap();
        assert_eq!(tenth, dfa("F[0,3] a"));
        let e = Dfa::compile(&Formula::parse("F[0,0.3s] a").unwrap(), &at(0.2)).unwrap_err();
        assert!(e.to_string().contains("1.5 steps of 0.2s"), "{e}");
    }

    #[test]
    fn constants() {
        let t = dfa("true");
        assert_eq!(t.num_states(), 1);
        assert!(t.accepts_end(0) && t.is_safety());
        let f = dfa("false");
        assert_eq!(f.num_states(), 1);
        assert!(f.is_dead(0));
        let gf = dfa("G false");
        assert_eq!(gf.num_states(), 2);
        assert!(gf.accepts_end(0) && gf.is_dead(1));
    }
}
