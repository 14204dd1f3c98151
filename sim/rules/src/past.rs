//! The finite memory of a formula's past sub-formulas (the compiler's part for `Y Z O H S T`).
//!
//! Every maximal sub-formula whose top operator is a past operator becomes one extra letter
//! bit of the future construction (a *past bit*). Its value at a position depends on the
//! current letter and on a finite summary of the letters before it, the *memory*: a vector of
//! small integers, one group of fields per past temporal node of a hash-consed DAG:
//!
//! | node | fields (initial value) | value at position i | update |
//! | --- | --- | --- | --- |
//! | `Y φ` | `φ` at i-1 (0) | the field | `φ(i)` |
//! | `Z φ` | `φ` at i-1 (1) | the field | `φ(i)` |
//! | `φ S ψ` | the value at i-1 (0) | `ψ ∨ (φ ∧ field)` | the value |
//! | `φ T ψ` | the value at i-1 (1) | `ψ ∧ (φ ∨ field)` | the value |
//! | `O φ` / `H φ` | the value at i-1 (0 / 1) | `φ ∨ field` / `φ ∧ field` | the value |
//! | `O[a,b] φ` | `a-1` bits: `φ` held `d = 1..a-1` steps ago; a counter: the smallest `d` in `max(a,1)..=b` where `φ` held, 0 if none (all 0) | `(a = 0 ∧ φ) ∨ counter ≠ 0` | bits shift by one (`φ(i)` enters at `d = 1`); the counter is the least of its old value + 1, the bit leaving `d = a-1`, and `φ(i)` for `a <= 1`, dropped past `b` |
//! | `H[a,b] φ` | as `O[a,b] !φ` | `!(O[a,b] !φ)` | as `O[a,b] !φ` |
//!
//! The bounded memory is canonical (so the product with the future residuals stays small): of
//! the positions in `max(a,1)..=b` steps back where `φ` held only the most recent one matters
//! for the present and every later position (it stays in the window longest), so `O[0,b]` is a
//! counter of `b + 2` values, `O[a,b]` `2^(a-1) (b - a + 2)` values at most. Positions before
//! the first do not exist: `Y` is false and `Z` true there, `O[a,b]` finds nothing and
//! `H[a,b]` holds.

use crate::bounds;
use crate::compile::{CompileError, CompileOptions};
use crate::formula::{Atom, Formula};
use std::collections::BTreeMap;

type P = u32;

#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum PNode {
    Const(bool),
    Atom(u32),
    Not(P),
    And(P, P),
    Or(P, P),
    Xor(P, P),
    Y(P),
    Z(P),
    S(P, P),
    T(P, P),
    O(P),
    H(P),
    /// `O[a,b]` (`neg = false`) or `H[a,b]` as `!O[a,b]!` (`neg = true`), `b >= 1`.
    Window {
        a: u32,
        b: u32,
        neg: bool,
        arg: P,
    },
}

/// The past sub-formulas of one formula and their memory layout.
#[derive(Clone, Debug, Default)]
pub(crate) struct Past {
    nodes: Vec<PNode>,
    index: BTreeMap<PNode, P>,
    /// Past bit `k` is the value of node `roots[k]`.
    roots: Vec<P>,
    root_of: BTreeMap<P, u32>,
    /// Per node: the offset of its memory fields.
    offset: Vec<usize>,
    init: Vec<u32>,
}

impl Past {
    /// Number of past bits.
    pub(crate) fn len(&self) -> usize {
        self.roots.len()
    }

    /// The past bit of `f` (a formula whose top operator is a past operator; the same bit for
    /// the same sub-formula).
    pub(crate) fn bit(
        &mut self,
        f: &Formula,
        atoms: &[Atom],
        options: &CompileOptions,
    ) -> Result<u32, CompileError> {
        let node = self.node(f, atoms, options)?;
        if let Some(&k) = self.root_of.get(&node) {
            return Ok(k);
        }
        let k = self.roots.len() as u32;
        self.roots.push(node);
        self.root_of.insert(node, k);
        Ok(k)
    }

    fn mk(&mut self, n: PNode) -> P {
        if let Some(&id) = self.index.get(&n) {
            return id;
        }
        let id = self.nodes.len() as P;
        let fields = match n {
            PNode::Y(_) | PNode::S(..) | PNode::O(_) => vec![0],
            PNode::Z(_) | PNode::T(..) | PNode::H(_) => vec![1],
            PNode::Window { a, .. } => vec![0; a.max(1) as usize],
            _ => Vec::new(),
        };
        self.offset.push(self.init.len());
        self.init.extend(fields);
        self.nodes.push(n.clone());
        self.index.insert(n, id);
        id
    }

    fn node(
        &mut self,
        f: &Formula,
        atoms: &[Atom],
        options: &CompileOptions,
    ) -> Result<P, CompileError> {
        use Formula as Fo;
        let go = |g: &Formula, s: &mut Self| s.node(g, atoms, options);
        Ok(match f {
            Fo::Const(b) => self.mk(PNode::Const(*b)),
            Fo::Atom(a) => {
                let i = atoms.binary_search(a).expect("atom collected") as u32;
                self.mk(PNode::Atom(i))
            }
            Fo::Not(g) => {
                let x = go(g, self)?;
                self.mk(PNode::Not(x))
            }
            Fo::And(g, h) | Fo::Or(g, h) | Fo::Xor(g, h) | Fo::Implies(g, h) | Fo::Equiv(g, h) => {
                let x = go(g, self)?;
                let y = go(h, self)?;
                match f {
                    Fo::And(..) => self.mk(PNode::And(x, y)),
                    Fo::Or(..) => self.mk(PNode::Or(x, y)),
                    Fo::Xor(..) => self.mk(PNode::Xor(x, y)),
                    Fo::Implies(..) => {
                        let nx = self.mk(PNode::Not(x));
                        self.mk(PNode::Or(nx, y))
                    }
                    _ => {
                        let z = self.mk(PNode::Xor(x, y));
                        self.mk(PNode::Not(z))
                    }
                }
            }
            Fo::Yesterday(g) => {
                let x = go(g, self)?;
                self.mk(PNode::Y(x))
            }
            Fo::WeakYesterday(g) => {
                let x = go(g, self)?;
                self.mk(PNode::Z(x))
            }
            Fo::Since(g, h) | Fo::Trigger(g, h) => {
                let x = go(g, self)?;
                let y = go(h, self)?;
                if matches!(f, Fo::Since(..)) {
                    self.mk(PNode::S(x, y))
                } else {
                    self.mk(PNode::T(x, y))
                }
            }
            Fo::Once(iv, g) | Fo::Historically(iv, g) => {
                let x = go(g, self)?;
                let once = matches!(f, Fo::Once(..));
                match iv {
                    None if once => self.mk(PNode::O(x)),
                    None => self.mk(PNode::H(x)),
                    Some(iv) => {
                        let (a, b) = bounds::interval(iv, options)?;
                        if b == 0 {
                            x // O[0,0] φ = H[0,0] φ = φ
                        } else {
                            self.mk(PNode::Window {
                                a,
                                b,
                                neg: !once,
                                arg: x,
                            })
                        }
                    }
                }
            }
            _ => return Err(CompileError::FutureInPast { op: f.to_string() }),
        })
    }

    /// The memory before the first position.
    pub(crate) fn initial(&self) -> Vec<u32> {
        self.init.clone()
    }

    /// Reads `letter` (bits over the formula's atoms) with memory `mem`: returns the past bits
    /// at this position (bit `k` = past bit `k`) and writes the memory for the next one.
    /// `vals` is scratch space.
    pub(crate) fn step(
        &self,
        mem: &[u32],
        letter: u64,
        vals: &mut Vec<bool>,
        next: &mut Vec<u32>,
    ) -> u64 {
        vals.clear();
        next.clear();
        next.extend_from_slice(mem);
        for (id, n) in self.nodes.iter().enumerate() {
            let o = self.offset[id];
            let v = |p: &P| vals[*p as usize];
            let value = match n {
                PNode::Const(b) => *b,
                PNode::Atom(i) => letter >> i & 1 == 1,
                PNode::Not(x) => !v(x),
                PNode::And(x, y) => v(x) && v(y),
                PNode::Or(x, y) => v(x) || v(y),
                PNode::Xor(x, y) => v(x) != v(y),
                PNode::Y(x) | PNode::Z(x) => {
                    next[o] = u32::from(v(x));
                    mem[o] == 1
                }
                PNode::S(x, y) => {
                    let s = v(y) || (v(x) && mem[o] == 1);
                    next[o] = u32::from(s);
                    s
                }
                PNode::T(x, y) => {
                    let t = v(y) && (v(x) || mem[o] == 1);
                    next[o] = u32::from(t);
                    t
                }
                PNode::O(x) => {
                    let r = v(x) || mem[o] == 1;
                    next[o] = u32::from(r);
                    r
                }
                PNode::H(x) => {
                    let r = v(x) && mem[o] == 1;
                    next[o] = u32::from(r);
                    r
                }
                PNode::Window { a, b, neg, arg } => {
                    let (a, b) = (*a as usize, *b);
                    // the tracked condition: φ for O, !φ for H
                    let p = v(arg) != *neg;
                    let nb = a.saturating_sub(1);
                    let counter = mem[o + nb];
                    let found = (a == 0 && p) || counter != 0;
                    // bits: distance d at o + d - 1, d = 1..a-1
                    let mut best = u32::MAX;
                    if counter != 0 && counter < b {
                        best = counter + 1;
                    }
                    if nb >= 1 && mem[o + nb - 1] == 1 {
                        best = best.min(a as u32);
                    }
                    if a <= 1 && p {
                        best = 1;
                    }
                    for d in (1..nb).rev() {
                        next[o + d] = mem[o + d - 1];
                    }
                    if nb >= 1 {
                        next[o] = u32::from(p);
                    }
                    next[o + nb] = if best == u32::MAX { 0 } else { best };
                    found != *neg
                }
            };
            vals.push(value);
        }
        self.roots
            .iter()
            .enumerate()
            .map(|(k, &r)| u64::from(vals[r as usize]) << k)
            .fold(0, |acc, b| acc | b)
    }
}
