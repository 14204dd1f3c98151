//! Single-agent MCTS with vector rewards, generic over the model it plans in.
//!
//! The tree is an arena: nodes, their states and their statistics live in vectors that are
//! reused from one search to the next, so a search allocates nothing once the arena has grown to
//! its budget. One iteration: select from the root by UCT per element under the thresholded
//! lexicographic order (unexpanded actions first, in index order; ties to the lowest action
//! index), expand one child (its state is the parent's state copied and stepped by the action;
//! the edge's reward vector is stored), roll out with uniformly random actions to the horizon
//! (adding the horizon reward, the rules' final transits, when the horizon is reached without a
//! terminal state), and back the discounted return vector up the path.

// Reward vectors are fixed arrays of which the first `k` entries are used: index loops over
// `0..k` say that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use crate::tlo::tlo_cmp;

/// The most reward elements a model may have.
pub const MAX_ELEMENTS: usize = 6;
/// The most actions a model may have.
pub const MAX_ACTIONS: usize = 8;

/// A reward vector (the first `elements()` entries are used).
pub type Rewards = [f64; MAX_ELEMENTS];

/// What the search plans in.
pub trait Model {
    /// A state stored in a tree node.
    type State;
    /// Number of actions (at most [`MAX_ACTIONS`]).
    fn num_actions(&self) -> usize;
    /// Number of reward elements (at most [`MAX_ELEMENTS`]), in priority order.
    fn elements(&self) -> usize;
    /// A fresh state to be overwritten by [`Model::copy_state`] (for arena growth).
    fn blank(&self, like: &Self::State) -> Self::State;
    /// Copies `src` into `dst`, reusing `dst`'s buffers.
    fn copy_state(&self, dst: &mut Self::State, src: &Self::State);
    /// Applies action `a` to `s` for one edge; adds the edge's reward to `r`; returns true when
    /// the new state is terminal.
    fn step(&mut self, s: &mut Self::State, a: usize, r: &mut Rewards) -> bool;
    /// Adds the reward at the horizon (a non-terminal state at the last depth) to `r`.
    fn horizon(&mut self, s: &Self::State, r: &mut Rewards);
}

/// Search parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchParams {
    /// Iterations per search.
    pub iterations: u32,
    /// Edges from the root to the horizon.
    pub horizon: u32,
    /// Discount per edge.
    pub discount: f64,
    /// UCT exploration constant (per element, on normalised values).
    pub exploration: f64,
    /// Return bounds per element `(low, high)` for normalisation to [0, 1].
    pub bounds: Vec<(f64, f64)>,
    /// TLO thresholds per element on normalised values (the last one should be +infinity).
    pub thresholds: Vec<f64>,
}

const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Node {
    children: [u32; MAX_ACTIONS],
    depth: u32,
    terminal: bool,
    visits: u32,
    /// Reward vector of the edge into this node.
    edge: Rewards,
    /// Sum of the returns from this node (edge included) over its visits.
    sum: Rewards,
}

impl Node {
    fn new(depth: u32) -> Self {
        Node {
            children: [NONE; MAX_ACTIONS],
            depth,
            terminal: false,
            visits: 0,
            edge: [0.0; MAX_ELEMENTS],
            sum: [0.0; MAX_ELEMENTS],
        }
    }
}

/// Statistics of one root action after a search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionStats {
    /// The action index.
    pub action: usize,
    /// Visits.
    pub visits: u32,
    /// Mean return per element (raw, not normalised).
    pub mean: Rewards,
}

/// What a search did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SearchCounts {
    /// Model steps taken (tree expansions and rollout steps).
    pub steps: u64,
    /// Nodes in the tree.
    pub nodes: u32,
    /// Deepest node.
    pub max_depth: u32,
}

/// The search and its reused arena.
pub struct Search<M: Model> {
    nodes: Vec<Node>,
    states: Vec<M::State>,
    rollout: Option<M::State>,
    path: Vec<u32>,
    rewards: Vec<Rewards>,
    norm: Vec<f64>,
    best: Vec<f64>,
    counts: SearchCounts,
}

impl<M: Model> Default for Search<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: Model> Search<M> {
    /// An empty search.
    pub fn new() -> Self {
        Search {
            nodes: Vec::new(),
            states: Vec::new(),
            rollout: None,
            path: Vec::new(),
            rewards: Vec::new(),
            norm: Vec::new(),
            best: Vec::new(),
            counts: SearchCounts::default(),
        }
    }

    /// Counts of the last search.
    pub fn counts(&self) -> SearchCounts {
        self.counts
    }

    /// Root action statistics of the last search, for every expanded action.
    pub fn root_stats(&self) -> Vec<ActionStats> {
        let Some(root) = self.nodes.first() else {
            return Vec::new();
        };
        root.children
            .iter()
            .enumerate()
            .filter(|(_, c)| **c != NONE)
            .map(|(a, &c)| {
                let n = &self.nodes[c as usize];
                let mut mean = [0.0; MAX_ELEMENTS];
                for (m, s) in mean.iter_mut().zip(n.sum.iter()) {
                    *m = s / f64::from(n.visits.max(1));
                }
                ActionStats {
                    action: a,
                    visits: n.visits,
                    mean,
                }
            })
            .collect()
    }

    /// The state stored in node `i` (0 = root), for tests of the product state.
    pub fn node_state(&self, i: usize) -> &M::State {
        &self.states[i]
    }

    /// The actions on the path from the root to node `i`.
    pub fn node_path(&self, i: usize) -> Vec<usize> {
        // parents are not stored; walk down from the root searching for i (test helper)
        fn find(nodes: &[Node], at: u32, target: u32, path: &mut Vec<usize>) -> bool {
            if at == target {
                return true;
            }
            for (a, &c) in nodes[at as usize].children.iter().enumerate() {
                if c != NONE {
                    path.push(a);
                    if find(nodes, c, target, path) {
                        return true;
                    }
                    path.pop();
                }
            }
            false
        }
        let mut path = Vec::new();
        find(&self.nodes, 0, i as u32, &mut path);
        path
    }

    /// Number of nodes of the last search.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True before any search.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    fn normalise(p: &SearchParams, v: &Rewards, k: usize, out: &mut [f64]) {
        for i in 0..k {
            let (lo, hi) = p.bounds[i];
            out[i] = ((v[i] - lo) / (hi - lo)).clamp(0.0, 1.0);
        }
    }

    fn alloc(&mut self, model: &M, depth: u32, src: usize) -> usize {
        let i = self.nodes.len();
        self.nodes.push(Node::new(depth));
        if self.states.len() <= i {
            let s = model.blank(&self.states[src]);
            self.states.push(s);
        }
        // copy the parent's state into the new slot
        let (head, tail) = self.states.split_at_mut(i);
        model.copy_state(&mut tail[0], &head[src]);
        i
    }

    /// Runs a search from `root` and returns the chosen action: the TLO-best root action by
    /// normalised mean return (same thresholds), ties to the lowest index.
    pub fn run(&mut self, model: &mut M, root: &M::State, p: &SearchParams, seed: u64) -> usize {
        let k = model.elements();
        let na = model.num_actions();
        assert!(k <= MAX_ELEMENTS && na <= MAX_ACTIONS && na > 0);
        assert!(p.bounds.len() >= k && p.thresholds.len() >= k);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.nodes.clear();
        self.counts = SearchCounts::default();
        if self.states.is_empty() {
            self.states.push(model.blank(root));
        }
        model.copy_state(&mut self.states[0], root);
        self.nodes.push(Node::new(0));
        if self.rollout.is_none() {
            self.rollout = Some(model.blank(root));
        }
        self.norm.resize(k, 0.0);
        self.best.resize(k, 0.0);
        let ln_scale = p.exploration;
        for _ in 0..p.iterations {
            // selection
            self.path.clear();
            self.rewards.clear();
            let mut at = 0usize;
            self.path.push(0);
            let leaf_terminal;
            loop {
                let node = self.nodes[at];
                if node.terminal || node.depth >= p.horizon {
                    leaf_terminal = node.terminal;
                    break;
                }
                // unexpanded actions first, in index order
                if let Some(a) = (0..na).find(|&a| node.children[a] == NONE) {
                    let child = self.alloc(model, node.depth + 1, at);
                    self.nodes[at].children[a] = child as u32;
                    let mut r = [0.0; MAX_ELEMENTS];
                    let term = model.step(&mut self.states[child], a, &mut r);
                    self.counts.steps += 1;
                    self.nodes[child].edge = r;
                    self.nodes[child].terminal = term;
                    self.counts.max_depth = self.counts.max_depth.max(node.depth + 1);
                    self.path.push(child as u32);
                    at = child;
                    leaf_terminal = term;
                    break;
                }
                // UCT per element, compared by the TLO
                let ln_n = f64::from(node.visits.max(1)).ln();
                let mut best_a = 0;
                for a in 0..na {
                    let c = &self.nodes[node.children[a] as usize];
                    let n = f64::from(c.visits.max(1));
                    let mut mean = [0.0; MAX_ELEMENTS];
                    for i in 0..k {
                        mean[i] = c.sum[i] / n;
                    }
                    Self::normalise(p, &mean, k, &mut self.norm);
                    let bonus = ln_scale * (ln_n / n).sqrt();
                    for v in self.norm.iter_mut() {
                        *v += bonus;
                    }
                    if a == 0 || tlo_cmp(&self.norm, &self.best, &p.thresholds).is_gt() {
                        self.best.copy_from_slice(&self.norm);
                        best_a = a;
                    }
                }
                at = node.children[best_a] as usize;
                self.path.push(at as u32);
            }
            // rollout from the leaf to the horizon
            let mut ret = [0.0; MAX_ELEMENTS];
            let leaf = &self.nodes[at];
            if !leaf_terminal {
                let depth0 = leaf.depth;
                let rs = self.rollout.as_mut().expect("allocated above");
                model.copy_state(rs, &self.states[at]);
                let mut discount = 1.0;
                let mut terminal = false;
                for _ in depth0..p.horizon {
                    let a = (rng.next_u64() % na as u64) as usize;
                    let mut r = [0.0; MAX_ELEMENTS];
                    terminal = model.step(rs, a, &mut r);
                    self.counts.steps += 1;
                    for i in 0..k {
                        ret[i] += discount * r[i];
                    }
                    discount *= p.discount;
                    if terminal {
                        break;
                    }
                }
                if !terminal {
                    let mut r = [0.0; MAX_ELEMENTS];
                    model.horizon(rs, &mut r);
                    for i in 0..k {
                        ret[i] += discount * r[i];
                    }
                }
            }
            // backup: G_node = edge_node + γ G_child
            for &n in self.path.iter().rev() {
                let node = &mut self.nodes[n as usize];
                for i in 0..k {
                    ret[i] = node.edge[i] + p.discount * ret[i];
                }
                // the root's edge is zero; its return is discounted once more, which does not
                // change any comparison between its children
                node.visits += 1;
                for i in 0..k {
                    node.sum[i] += ret[i];
                }
            }
        }
        self.counts.nodes = self.nodes.len() as u32;
        // final choice: TLO-best by normalised mean return, ties to the lowest index
        let root = self.nodes[0];
        let mut best: Option<usize> = None;
        for a in 0..na {
            let c = root.children[a];
            if c == NONE {
                continue;
            }
            let c = &self.nodes[c as usize];
            let mut mean = [0.0; MAX_ELEMENTS];
            for i in 0..k {
                mean[i] = c.sum[i] / f64::from(c.visits.max(1));
            }
            Self::normalise(p, &mean, k, &mut self.norm);
            if best.is_none() || tlo_cmp(&self.norm, &self.best, &p.thresholds).is_gt() {
                self.best.copy_from_slice(&self.norm);
                best = Some(a);
            }
        }
        best.unwrap_or(0)
    }
}
