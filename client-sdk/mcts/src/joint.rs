//! Multi-agent MCTS with vector rewards and decoupled selection, as the reference's
//! `klemense1/lexmamcts` (b4fb5a5, `mvmcts/`) computes it: the ego (agent 0) and the other
//! planning agents choose their actions at every node from their own statistics, and the
//! joint action is stepped in the model.
//!
//! - A node (`StageNode`) holds, per agent, a statistic over that agent's own actions (visits
//!   and return sums per action: `IntermediateNode<ThresUCTStatistic>`), and its children keyed
//!   by joint action. Every agent uses the same statistic and parameters (bounds, thresholds,
//!   exploration, ε), as the reference's `Mvmcts<S, Stat, Stat, ...>`.
//! - **Selection**: at a node every agent picks its action on its own: while it has actions
//!   it has not tried at this node, one of them uniformly at random; then the UCB vectors of its
//!   actions under the thresholded lexicographic order, ε-greedy, exactly as [`crate::search`]
//!   does for one agent. The picks form a joint action; its child is descended into, or created
//!   (expanded: the parent's state stepped by the joint action, every agent's edge reward
//!   stored) if the joint action is new here. Joint actions are never enumerated.
//! - **Rollout** with a uniformly random action per agent to the horizon (or a terminal state),
//!   discounted from γ¹ on, the final rewards added undiscounted (`random_heuristic.h`).
//! - **Cooperation**: every reward an agent receives, on an edge and from a rollout, is
//!   `(1 − c) r_i + c Σ_j r_j` (the sum over all planning agents, i included), the reference's
//!   `stage_node.h:168-183` and `random_heuristic.h:79-91`.
//! - **Backup**: each agent's return `G_i = r_edge,i + γ G_i` up the path; at every node of the
//!   path the statistic of each agent's own chosen action gains a visit and the return.
//! - **Final action**: the ego's, TLO-best by raw mean return with raw thresholds among the
//!   actions it tried at the root, ties to the lowest index; the others' are not used.
//!
//! The tree is an arena like [`crate::search`]'s: nodes, per-agent statistics, edge rewards,
//! child links and states live in vectors reused from one search to the next, so a search
//! allocates nothing once they have grown to its budget. One `ChaCha8` stream per search.

// Reward vectors are fixed arrays of which the first `k` entries are used.
#![allow(clippy::needless_range_loop)]

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use crate::search::{
    MAX_ACTIONS, MAX_ELEMENTS, Rewards, RootTotals, SearchCounts, SearchParams, Ucb,
};

/// The most planning agents of a joint search, the ego included.
pub const MAX_AGENTS: usize = 4;

/// What a joint search plans in: agent 0 is the ego, the others plan alongside it.
pub trait JointModel {
    /// A state stored in a tree node.
    type State;
    /// Planning agents, the ego included (1 to [`MAX_AGENTS`]).
    fn agents(&self) -> usize;
    /// Actions of every agent (at most [`MAX_ACTIONS`]).
    fn num_actions(&self) -> usize;
    /// Reward elements of every agent's vector (at most [`MAX_ELEMENTS`]), in priority order.
    fn elements(&self) -> usize;
    /// A fresh state to be overwritten by [`JointModel::copy_state`].
    fn blank(&self, like: &Self::State) -> Self::State;
    /// Copies `src` into `dst`, reusing `dst`'s buffers.
    fn copy_state(&self, dst: &mut Self::State, src: &Self::State);
    /// Applies the joint action (`joint[i]`: agent i's) for one edge; adds each agent's edge
    /// reward to `r[i]`; returns true when the new state is terminal.
    fn step(&mut self, s: &mut Self::State, joint: &[usize], r: &mut [Rewards]) -> bool;
    /// Adds every agent's reward of a state where a path ends (terminal, or at the horizon).
    fn final_reward(&mut self, s: &Self::State, r: &mut [Rewards]);
}

const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Node {
    depth: u32,
    terminal: bool,
    visits: u32,
    /// First child link (index into `links`), `NONE` without children.
    first: u32,
}

/// A child of a node: its joint action (agent i's action in bits `3i..3i+3`) and the next
/// sibling.
#[derive(Debug, Clone, Copy)]
struct Link {
    joint: u32,
    child: u32,
    next: u32,
}

/// One agent's statistic of one action at one node.
#[derive(Debug, Clone, Copy)]
struct Stat {
    visits: u32,
    sum: Rewards,
}

const BLANK: Stat = Stat {
    visits: 0,
    sum: [0.0; MAX_ELEMENTS],
};

/// The multi-agent search and its reused arena.
pub struct JointSearch<M: JointModel> {
    nodes: Vec<Node>,
    links: Vec<Link>,
    /// `[(node * agents + agent) * MAX_ACTIONS + action]`.
    stats: Vec<Stat>,
    /// Per node and agent, the (cooperation-mixed) reward of the edge into the node.
    edges: Vec<Rewards>,
    states: Vec<M::State>,
    rollout: Option<M::State>,
    /// The path: (node, joint action taken from it) pairs, the leaf last with no action.
    path: Vec<(u32, [u8; MAX_AGENTS])>,
    ucb: Ucb,
    counts: SearchCounts,
}

impl<M: JointModel> Default for JointSearch<M> {
    fn default() -> Self {
        Self::new()
    }
}

/// `(1 − c) r_i + c Σ_j r_j` for every agent, element by element, in place.
fn cooperate(r: &mut [Rewards], c: f64, k: usize) {
    if c == 0.0 {
        return;
    }
    let mut total = [0.0; MAX_ELEMENTS];
    for ri in r.iter() {
        for e in 0..k {
            total[e] += ri[e];
        }
    }
    for ri in r.iter_mut() {
        for e in 0..k {
            ri[e] = (1.0 - c) * ri[e] + c * total[e];
        }
    }
}

fn encode(actions: &[u8]) -> u32 {
    actions
        .iter()
        .enumerate()
        .fold(0, |j, (i, &a)| j | (u32::from(a) << (3 * i)))
}

impl<M: JointModel> JointSearch<M> {
    /// An empty search.
    pub fn new() -> Self {
        JointSearch {
            nodes: Vec::new(),
            links: Vec::new(),
            stats: Vec::new(),
            edges: Vec::new(),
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

    /// Number of nodes of the last search.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True before any search.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Agent `agent`'s root statistics after the last search: per action its visits and
    /// return sums (visits 0: not tried), for the final choice and for merging several trees.
    pub fn root_totals(&self, agent: usize) -> RootTotals {
        let mut t = [(0u32, [0.0; MAX_ELEMENTS]); MAX_ACTIONS];
        if !self.nodes.is_empty() {
            for (a, slot) in t.iter_mut().enumerate() {
                let s = self.stats[agent * MAX_ACTIONS + a];
                *slot = (s.visits, s.sum);
            }
        }
        t
    }

    /// The joint actions of the root's children, each agent's action in turn (test helper).
    pub fn root_joint_actions(&self, agents: usize) -> Vec<Vec<usize>> {
        let mut out = Vec::new();
        let Some(root) = self.nodes.first() else {
            return out;
        };
        let mut l = root.first;
        while l != NONE {
            let link = self.links[l as usize];
            out.push(
                (0..agents)
                    .map(|i| ((link.joint >> (3 * i)) & 7) as usize)
                    .collect(),
            );
            l = link.next;
        }
        out.sort();
        out
    }

    /// A new node's entries: the node, its agents' statistics and edge rewards.
    fn push_node(&mut self, depth: u32, agents: usize) -> usize {
        let i = self.nodes.len();
        self.nodes.push(Node {
            depth,
            terminal: false,
            visits: 0,
            first: NONE,
        });
        for _ in 0..agents * MAX_ACTIONS {
            self.stats.push(BLANK);
        }
        for _ in 0..agents {
            self.edges.push([0.0; MAX_ELEMENTS]);
        }
        i
    }

    fn alloc(&mut self, model: &M, depth: u32, src: usize, agents: usize) -> usize {
        let i = self.push_node(depth, agents);
        if self.states.len() <= i {
            let s = model.blank(&self.states[src]);
            self.states.push(s);
        }
        let (head, tail) = self.states.split_at_mut(i);
        model.copy_state(&mut tail[0], &head[src]);
        i
    }

    /// The child of `node` for a joint action, if expanded.
    fn child(&self, node: usize, joint: u32) -> Option<usize> {
        let mut l = self.nodes[node].first;
        while l != NONE {
            let link = self.links[l as usize];
            if link.joint == joint {
                return Some(link.child as usize);
            }
            l = link.next;
        }
        None
    }

    /// Runs a search from `root` with cooperation factor `coop` and returns the ego's action
    /// (see the module docs).
    pub fn run(
        &mut self,
        model: &mut M,
        root: &M::State,
        p: &SearchParams,
        coop: f64,
        seed: u64,
    ) -> usize {
        let k = model.elements();
        let na = model.num_actions();
        let agents = model.agents();
        assert!(k <= MAX_ELEMENTS && na <= MAX_ACTIONS && na > 0 && k > 0);
        assert!((1..=MAX_AGENTS).contains(&agents));
        assert!(p.bounds.len() >= k && p.thresholds.len() >= k);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cap = p.iterations as usize + 1;
        self.nodes.clear();
        self.links.clear();
        self.stats.clear();
        self.edges.clear();
        self.nodes.reserve(cap);
        self.links.reserve(cap);
        self.stats.reserve(cap * agents * MAX_ACTIONS);
        self.edges.reserve(cap * agents);
        self.states.reserve(cap.saturating_sub(self.states.len()));
        self.counts = SearchCounts::default();
        if self.states.is_empty() {
            self.states.push(model.blank(root));
        }
        model.copy_state(&mut self.states[0], root);
        self.push_node(0, agents);
        if self.rollout.is_none() {
            self.rollout = Some(model.blank(root));
        }
        self.ucb.prepare(p, k);
        let mut joint = [0usize; MAX_AGENTS];
        let mut picks = [0u8; MAX_AGENTS];
        let mut r = [[0.0; MAX_ELEMENTS]; MAX_AGENTS];
        let mut ret = [[0.0; MAX_ELEMENTS]; MAX_AGENTS];
        for _ in 0..p.iterations {
            self.path.clear();
            let mut at = 0usize;
            let leaf_terminal;
            loop {
                let node = self.nodes[at];
                if node.terminal || node.depth >= p.horizon {
                    leaf_terminal = node.terminal;
                    self.path.push((at as u32, [0; MAX_AGENTS]));
                    break;
                }
                for i in 0..agents {
                    let a = self.choose(at, i, agents, p, k, na, &mut rng);
                    picks[i] = a as u8;
                    joint[i] = a;
                }
                self.path.push((at as u32, picks));
                let code = encode(&picks[..agents]);
                if let Some(c) = self.child(at, code) {
                    at = c;
                    continue;
                }
                // a joint action new at this node: expand it
                let child = self.alloc(model, node.depth + 1, at, agents);
                let l = self.links.len() as u32;
                self.links.push(Link {
                    joint: code,
                    child: child as u32,
                    next: self.nodes[at].first,
                });
                self.nodes[at].first = l;
                for ri in r[..agents].iter_mut() {
                    *ri = [0.0; MAX_ELEMENTS];
                }
                let term = model.step(&mut self.states[child], &joint[..agents], &mut r[..agents]);
                if term || node.depth + 1 >= p.horizon {
                    model.final_reward(&self.states[child], &mut r[..agents]);
                }
                cooperate(&mut r[..agents], coop, k);
                for i in 0..agents {
                    self.edges[child * agents + i] = r[i];
                }
                self.counts.steps += 1;
                self.nodes[child].terminal = term;
                self.counts.max_depth = self.counts.max_depth.max(node.depth + 1);
                self.path.push((child as u32, [0; MAX_AGENTS]));
                at = child;
                leaf_terminal = term;
                break;
            }
            // rollout from the leaf: every agent a random action
            for ri in ret[..agents].iter_mut() {
                *ri = [0.0; MAX_ELEMENTS];
            }
            let leaf = self.nodes[at];
            if !leaf_terminal && leaf.depth < p.horizon {
                let rs = self.rollout.as_mut().expect("allocated above");
                model.copy_state(rs, &self.states[at]);
                let mut discount = p.discount;
                for _ in leaf.depth..p.horizon {
                    for j in joint[..agents].iter_mut() {
                        *j = (rng.next_u64() % na as u64) as usize;
                    }
                    for ri in r[..agents].iter_mut() {
                        *ri = [0.0; MAX_ELEMENTS];
                    }
                    let terminal = model.step(rs, &joint[..agents], &mut r[..agents]);
                    self.counts.steps += 1;
                    for i in 0..agents {
                        for e in 0..k {
                            ret[i][e] += discount * r[i][e];
                        }
                    }
                    discount *= p.discount;
                    if terminal {
                        break;
                    }
                }
                for ri in r[..agents].iter_mut() {
                    *ri = [0.0; MAX_ELEMENTS];
                }
                model.final_reward(rs, &mut r[..agents]);
                for i in 0..agents {
                    for e in 0..k {
                        ret[i][e] += r[i][e];
                    }
                }
                cooperate(&mut ret[..agents], coop, k);
            }
            // backup: the leaf's visit, then every (node, joint action) of the path upwards
            let n = self.path.len();
            for step in (0..n).rev() {
                let (node, acts) = self.path[step];
                let node = node as usize;
                if step + 1 < n {
                    // the return of this node's chosen child, its edge included
                    let child = self.path[step + 1].0 as usize;
                    for i in 0..agents {
                        let edge = &self.edges[child * agents + i];
                        for e in 0..k {
                            ret[i][e] = edge[e] + p.discount * ret[i][e];
                        }
                        let s = &mut self.stats
                            [(node * agents + i) * MAX_ACTIONS + usize::from(acts[i])];
                        s.visits += 1;
                        for e in 0..k {
                            s.sum[e] += ret[i][e];
                        }
                    }
                }
                self.nodes[node].visits += 1;
            }
        }
        self.counts.nodes = self.nodes.len() as u32;
        self.final_choice(p, k, na)
    }

    /// Agent `i`'s action at node `at`: an untried one uniformly at random, else UCB under the
    /// TLO, then ε-greedy.
    #[allow(clippy::too_many_arguments)]
    fn choose(
        &mut self,
        at: usize,
        i: usize,
        agents: usize,
        p: &SearchParams,
        k: usize,
        na: usize,
        rng: &mut ChaCha8Rng,
    ) -> usize {
        let base = (at * agents + i) * MAX_ACTIONS;
        let untried = (0..na)
            .filter(|&a| self.stats[base + a].visits == 0)
            .count();
        if untried > 0 {
            let pick = (rng.next_u64() % untried as u64) as usize;
            return (0..na)
                .filter(|&a| self.stats[base + a].visits == 0)
                .nth(pick)
                .expect("counted above");
        }
        let stats = &self.stats[base..base + MAX_ACTIONS];
        let total: u32 = stats[..na].iter().map(|s| s.visits).sum();
        self.ucb
            .select(|a| (stats[a].visits, stats[a].sum), total, p, k, na, rng)
    }

    /// The ego's TLO-best root action by raw mean return and raw thresholds.
    fn final_choice(&mut self, p: &SearchParams, k: usize, na: usize) -> usize {
        let stats = &self.stats[..MAX_ACTIONS];
        let stat = |a: usize| (stats[a].visits > 0).then(|| (stats[a].visits, stats[a].sum));
        self.ucb.raw_best(stat, p, k, na).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two agents on a line; each picks 0 (stay) or 1 (advance); the ego gets +1 per advance,
    /// the other −1 when it advances while the ego does (a shared cell) and +1 otherwise.
    struct Duo;

    impl JointModel for Duo {
        type State = (u32, u32);
        fn agents(&self) -> usize {
            2
        }
        fn num_actions(&self) -> usize {
            2
        }
        fn elements(&self) -> usize {
            1
        }
        fn blank(&self, like: &(u32, u32)) -> (u32, u32) {
            *like
        }
        fn copy_state(&self, dst: &mut (u32, u32), src: &(u32, u32)) {
            *dst = *src;
        }
        fn step(&mut self, s: &mut (u32, u32), joint: &[usize], r: &mut [Rewards]) -> bool {
            s.0 += joint[0] as u32;
            s.1 += joint[1] as u32;
            r[0][0] += joint[0] as f64;
            r[1][0] += match (joint[0], joint[1]) {
                (1, 1) => -1.0,
                (_, 1) => 1.0,
                _ => 0.0,
            };
            false
        }
        fn final_reward(&mut self, _: &(u32, u32), _: &mut [Rewards]) {}
    }

    fn params(iterations: u32) -> SearchParams {
        SearchParams {
            iterations,
            horizon: 3,
            discount: 0.9,
            exploration: 0.7,
            epsilon: 0.0,
            bounds: vec![(-3.0, 3.0)],
            thresholds: vec![f64::INFINITY],
        }
    }

    #[test]
    fn the_ego_advances_and_the_other_learns_to_wait_for_it() {
        let mut s = JointSearch::new();
        let a = s.run(&mut Duo, &(0, 0), &params(400), 0.0, 7);
        assert_eq!(a, 1, "the ego advances");
        let other = s.root_totals(1);
        let mean = |a: usize| other[a].1[0] / f64::from(other[a].0);
        assert!(
            mean(0) > mean(1),
            "{other:?}: advancing beside the ego costs"
        );
        // every joint action at the root was tried once every agent had tried each action
        assert_eq!(s.root_joint_actions(2).len(), 4);
        assert!(s.len() <= 401);
    }

    #[test]
    fn the_same_seed_gives_the_same_tree_and_cooperation_changes_the_other() {
        let run = |coop: f64, seed: u64| {
            let mut s = JointSearch::new();
            let a = s.run(&mut Duo, &(0, 0), &params(300), coop, seed);
            (a, s.root_totals(1), s.counts())
        };
        assert_eq!(run(0.0, 3), run(0.0, 3));
        // with full cooperation the other's reward includes the ego's +1: advancing beside
        // the ego nets 0 instead of −1
        let (_, own, _) = run(0.0, 3);
        let (_, coop, _) = run(1.0, 3);
        assert_ne!(own, coop);
    }

    #[test]
    fn cooperation_mixes_element_by_element() {
        let mut r = [[0.0; MAX_ELEMENTS]; 2];
        r[0][0] = 2.0;
        r[1][0] = -4.0;
        r[0][1] = 1.0;
        cooperate(&mut r, 0.25, 2);
        // (1 − c) r_i + c (r_0 + r_1)
        assert_eq!(r[0][0], 0.75 * 2.0 + 0.25 * -2.0);
        assert_eq!(r[1][0], 0.75 * -4.0 + 0.25 * -2.0);
        assert_eq!(r[1][1], 0.25 * 1.0);
    }
}
