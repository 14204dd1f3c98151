//! Single-agent MCTS with vector rewards, generic over the model it plans in, as the
//! reference search (`klemense1/lexmamcts`, `ThresUCTStatistic`) computes it.
//!
//! The tree is an arena: nodes, their states and their statistics live in vectors that are
//! reused from one search to the next, so a search allocates nothing once the arena has grown to
//! its budget. One iteration:
//! - **selection** from the root: at a node with unexpanded actions, one of them is picked
//!   uniformly at random and expanded (its state is the parent's state copied and stepped by the
//!   action; the edge's reward vector is stored, it is computed once). At a fully expanded node
//!   every action gets a UCB vector, element `i`: the mean return normalised by the bounds,
//!   `(Q_i - low_i) / (high_i - low_i)`, plus `c sqrt(2 ln N / n)` (N the node's visits, n the
//!   action's). The last element's upper bound is the largest mean of that element among the
//!   node's actions (the reference's choice), the others' the configured ones. Nothing is
//!   clamped: a return of -20 on a rule element normalises below one of -2. The vectors are
//!   compared by the thresholded lexicographic order with thresholds normalised by the same
//!   bounds (the last element's is +infinity); ties go to the lowest action index. Then, with
//!   probability ε, a uniformly random *other* action is taken instead (ε-greedy, fixed ε);
//! - **final rewards** (the rules' final transits, [`Model::final_reward`]) where a path of the
//!   search ends, as the reference: a tree edge into a terminal state or to the horizon's depth
//!   adds them to its own reward (`stage_node.h`), a rollout adds them undiscounted after its
//!   last step, whatever ended it (`random_heuristic.h`);
//! - **rollout** with uniformly random actions from the new leaf to the horizon (or a terminal
//!   state), discounted from γ¹ on as the reference's random heuristic does; a leaf that is
//!   terminal or at the horizon gets no rollout;
//! - **backup** of the discounted return vector up the path: `G = r_edge + γ G_child`, each
//!   node keeping the running sum of its returns.
//!
//! The final action is the TLO-best root action by **raw** mean return with the **raw**
//! thresholds (unexpanded actions count as worst), ties to the lowest index. Randomness comes
//! from one `ChaCha8` stream seeded per search.

// Reward vectors are fixed arrays of which the first `k` entries are used: index loops over
// `0..k` say that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use crate::tlo::tlo_cmp;

/// The most reward elements a model may have.
pub const MAX_ELEMENTS: usize = rulesim_schemas::variant::MAX_ELEMENTS;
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
    /// Adds the reward of a state where a path of the search ends (terminal, or at the
    /// horizon) to `r`.
    fn final_reward(&mut self, s: &Self::State, r: &mut Rewards);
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
    /// UCT exploration constant `c` (per element, on normalised values): the bonus is
    /// `c sqrt(2 ln N / n)`.
    pub exploration: f64,
    /// Probability of taking a uniformly random other action at a fully expanded node.
    pub epsilon: f64,
    /// Return bounds per element `(low, high)` for normalisation (the last element's `high` is
    /// replaced by the largest mean at each node).
    pub bounds: Vec<(f64, f64)>,
    /// TLO thresholds per element on raw returns (the last one should be +infinity).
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

/// Per action, a root child's visits and sum of returns ([`Search::root_totals`]).
pub type RootTotals = [(u32, Rewards); MAX_ACTIONS];

/// The iterations of thread `t` of `n` when a budget of `total` is split: `total / n` each,
/// the first `total % n` threads one more (the shares add up to the budget).
pub fn split_iterations(total: u32, n: u32, t: u32) -> u32 {
    total / n + u32::from(t < total % n)
}

/// The seed of thread `t`'s tree in a root-parallel search seeded with `seed` (SplitMix64 of
/// the seed offset by the thread index): independent streams, fixed by `seed` and `t`.
pub fn thread_seed(seed: u64, t: u32) -> u64 {
    let mut z = seed.wrapping_add(
        u64::from(t)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15),
    );
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The final choice of a root-parallel search: the root statistics of the trees summed per
/// action in the order given (visits, and returns element by element: a fixed order of float
/// additions), then the TLO-best action by raw mean return with the raw thresholds as a single
/// search chooses ([`Search::run`]); actions no tree expanded count as worst, ties go to the
/// lowest index.
pub fn merged_choice(trees: &[RootTotals], p: &SearchParams, k: usize, na: usize) -> usize {
    let mut best: Option<(usize, Rewards)> = None;
    for a in 0..na {
        let mut visits = 0u32;
        let mut sum = [0.0; MAX_ELEMENTS];
        for t in trees {
            let (v, s) = &t[a];
            if *v == 0 {
                continue;
            }
            visits += v;
            for i in 0..k {
                sum[i] += s[i];
            }
        }
        if visits == 0 {
            continue;
        }
        let mut mean = [0.0; MAX_ELEMENTS];
        for i in 0..k {
            mean[i] = sum[i] / f64::from(visits);
        }
        let better = match &best {
            None => true,
            Some((_, b)) => tlo_cmp(&mean[..k], &b[..k], &p.thresholds[..k]).is_gt(),
        };
        if better {
            best = Some((a, mean));
        }
    }
    best.map_or(0, |b| b.0)
}

/// The choices a node's statistics make, with their scratch: the UCB vectors under the TLO at
/// selection and the raw means at the final choice (one definition for the single-agent and
/// the joint search).
#[derive(Debug, Default)]
pub(crate) struct Ucb {
    norm: Vec<f64>,
    best: Vec<f64>,
    /// Thresholds normalised by the bounds (selection).
    tau: Vec<f64>,
}

impl Ucb {
    /// Prepares for `k` elements: the thresholds normalised by the bounds, the last +∞.
    pub(crate) fn prepare(&mut self, p: &SearchParams, k: usize) {
        self.norm.resize(k, 0.0);
        self.best.resize(k, 0.0);
        self.tau.clear();
        for i in 0..k {
            let (lo, hi) = p.bounds[i];
            self.tau.push(if i + 1 == k {
                f64::INFINITY
            } else {
                (p.thresholds[i] - lo) / (hi - lo)
            });
        }
    }

    /// UCB selection under the TLO among `na` actions that were all tried, `stat(a)` their
    /// visits and return sums, `visits` the node's (module docs), then ε-greedy.
    pub(crate) fn select(
        &mut self,
        stat: impl Fn(usize) -> (u32, Rewards),
        visits: u32,
        p: &SearchParams,
        k: usize,
        na: usize,
        rng: &mut ChaCha8Rng,
    ) -> usize {
        let last = k - 1;
        // the last element's upper bound: the largest mean among the actions
        let mut upper_last = f64::NEG_INFINITY;
        for a in 0..na {
            let (v, sum) = stat(a);
            upper_last = upper_last.max(sum[last] / f64::from(v.max(1)));
        }
        let ln_n = f64::from(visits.max(1)).ln();
        let mut best_a = 0;
        for a in 0..na {
            let (v, sum) = stat(a);
            let n = f64::from(v.max(1));
            let bonus = p.exploration * (2.0 * ln_n / n).sqrt();
            for i in 0..k {
                let (lo, hi) = p.bounds[i];
                let hi = if i == last { upper_last } else { hi };
                // a zero (or inverted) range would divide by zero or flip the order
                let scale = (hi - lo).max(f64::MIN_POSITIVE);
                self.norm[i] = (sum[i] / n - lo) / scale + bonus;
            }
            if a == 0 || tlo_cmp(&self.norm, &self.best, &self.tau).is_gt() {
                self.best.copy_from_slice(&self.norm);
                best_a = a;
            }
        }
        if na >= 2 && p.epsilon > 0.0 {
            let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            if u < p.epsilon {
                let r = (rng.next_u64() % (na as u64 - 1)) as usize;
                return if r >= best_a { r + 1 } else { r };
            }
        }
        best_a
    }

    /// The TLO-best action by raw mean return with the raw thresholds among those `stat`
    /// gives statistics for (`None`: not tried), ties to the lowest index.
    pub(crate) fn raw_best(
        &mut self,
        stat: impl Fn(usize) -> Option<(u32, Rewards)>,
        p: &SearchParams,
        k: usize,
        na: usize,
    ) -> Option<usize> {
        let mut best: Option<usize> = None;
        for a in 0..na {
            let Some((v, sum)) = stat(a) else {
                continue;
            };
            for i in 0..k {
                self.norm[i] = sum[i] / f64::from(v.max(1));
            }
            if best.is_none() || tlo_cmp(&self.norm, &self.best, &p.thresholds[..k]).is_gt() {
                self.best.copy_from_slice(&self.norm);
                best = Some(a);
            }
        }
        best
    }
}

/// The search and its reused arena.
pub struct Search<M: Model> {
    nodes: Vec<Node>,
    states: Vec<M::State>,
    rollout: Option<M::State>,
    path: Vec<u32>,
    ucb: Ucb,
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
            ucb: Ucb::default(),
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

    /// Per action, the root child's visits and sum of returns after the last search (visits 0:
    /// not expanded), for merging the roots of several trees ([`merged_choice`]).
    pub fn root_totals(&self) -> RootTotals {
        let mut t = [(0u32, [0.0; MAX_ELEMENTS]); MAX_ACTIONS];
        if let Some(root) = self.nodes.first() {
            for (a, &c) in root.children.iter().enumerate() {
                if c != NONE {
                    let n = &self.nodes[c as usize];
                    t[a] = (n.visits, n.sum);
                }
            }
        }
        t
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

    /// Runs a search from `root` and returns the chosen action (see the module docs).
    pub fn run(&mut self, model: &mut M, root: &M::State, p: &SearchParams, seed: u64) -> usize {
        let k = model.elements();
        let na = model.num_actions();
        assert!(k <= MAX_ELEMENTS && na <= MAX_ACTIONS && na > 0 && k > 0);
        assert!(p.bounds.len() >= k && p.thresholds.len() >= k);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.nodes.clear();
        // a search adds at most one node per iteration: the arena's index grows once
        self.nodes.reserve(p.iterations as usize + 1);
        self.states
            .reserve((p.iterations as usize + 1).saturating_sub(self.states.len()));
        self.counts = SearchCounts::default();
        if self.states.is_empty() {
            self.states.push(model.blank(root));
        }
        model.copy_state(&mut self.states[0], root);
        self.nodes.push(Node::new(0));
        if self.rollout.is_none() {
            self.rollout = Some(model.blank(root));
        }
        self.ucb.prepare(p, k);
        for _ in 0..p.iterations {
            // selection
            self.path.clear();
            let mut at = 0usize;
            self.path.push(0);
            let leaf_terminal;
            loop {
                let node = self.nodes[at];
                if node.terminal || node.depth >= p.horizon {
                    leaf_terminal = node.terminal;
                    break;
                }
                // an unexpanded action, uniformly at random
                let unexpanded = node.children[..na].iter().filter(|&&c| c == NONE).count();
                if unexpanded > 0 {
                    let pick = (rng.next_u64() % unexpanded as u64) as usize;
                    let a = (0..na)
                        .filter(|&a| node.children[a] == NONE)
                        .nth(pick)
                        .expect("counted above");
                    let child = self.alloc(model, node.depth + 1, at);
                    self.nodes[at].children[a] = child as u32;
                    let mut r = [0.0; MAX_ELEMENTS];
                    let term = model.step(&mut self.states[child], a, &mut r);
                    if term || node.depth + 1 >= p.horizon {
                        // the path ends on this edge: its final reward is the edge's
                        model.final_reward(&self.states[child], &mut r);
                    }
                    self.counts.steps += 1;
                    self.nodes[child].edge = r;
                    self.nodes[child].terminal = term;
                    self.counts.max_depth = self.counts.max_depth.max(node.depth + 1);
                    self.path.push(child as u32);
                    at = child;
                    leaf_terminal = term;
                    break;
                }
                let a = self.select(&node, p, k, na, &mut rng);
                at = node.children[a] as usize;
                self.path.push(at as u32);
            }
            // rollout from the leaf to the horizon
            let mut ret = [0.0; MAX_ELEMENTS];
            let leaf = &self.nodes[at];
            if !leaf_terminal && leaf.depth < p.horizon {
                let depth0 = leaf.depth;
                let rs = self.rollout.as_mut().expect("allocated above");
                model.copy_state(rs, &self.states[at]);
                // the reference's random heuristic discounts from γ¹ on
                let mut discount = p.discount;
                for _ in depth0..p.horizon {
                    let a = (rng.next_u64() % na as u64) as usize;
                    let mut r = [0.0; MAX_ELEMENTS];
                    let terminal = model.step(rs, a, &mut r);
                    self.counts.steps += 1;
                    for i in 0..k {
                        ret[i] += discount * r[i];
                    }
                    discount *= p.discount;
                    if terminal {
                        break;
                    }
                }
                // the final reward where the rollout ended (terminal or at the horizon),
                // undiscounted as in the reference
                let mut r = [0.0; MAX_ELEMENTS];
                model.final_reward(rs, &mut r);
                for i in 0..k {
                    ret[i] += r[i];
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
        self.final_choice(p, k, na)
    }

    /// UCB selection at a fully expanded node under the TLO, then ε-greedy.
    fn select(
        &mut self,
        node: &Node,
        p: &SearchParams,
        k: usize,
        na: usize,
        rng: &mut ChaCha8Rng,
    ) -> usize {
        let nodes = &self.nodes;
        let stat = |a: usize| {
            let c = &nodes[node.children[a] as usize];
            (c.visits, c.sum)
        };
        self.ucb.select(stat, node.visits, p, k, na, rng)
    }

    /// The TLO-best root action by raw mean return and raw thresholds; unexpanded actions
    /// count as worst; ties to the lowest index.
    fn final_choice(&mut self, p: &SearchParams, k: usize, na: usize) -> usize {
        let nodes = &self.nodes;
        let root = nodes[0];
        let stat = |a: usize| {
            let c = root.children[a];
            (c != NONE).then(|| {
                let c = &nodes[c as usize];
                (c.visits, c.sum)
            })
        };
        self.ucb.raw_best(stat, p, k, na).unwrap_or(0)
    }
}
