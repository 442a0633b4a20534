//! The search over sets of collapsed classes (paper Sec. 4.3, DESIGN.md "Search").
//!
//! - `random`, the paper's: about N_C series (N_C = number of rigid types), each a run
//!   of random legal collapses from the initial graph that stops after every step
//!   with probability 1/N_C (Russian roulette); the best graph seen wins.
//! - `greedy`, the paper's baseline: collapse the class with the most edges, again and
//!   again; the best graph along the way wins.
//! - `anneal`, ours and the default: the greedy path, then simulated annealing over
//!   the set (add or remove one class per step) in chains from the greedy's best and
//!   from the two best single collapses, with the random search's expected number of
//!   evaluations (each far cheaper: no list of legal moves per step), then a local
//!   descent over single-class toggles from the best state found. Every step is checked against
//!   the hard cut constraint, so it holds in every state ever visited.
//!
//! All are deterministic for a given seed; each keeps the best few distinct results.

use std::hash::{Hash, Hasher};
use std::time::Instant;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rustc_hash::FxHasher;
use serde::{Deserialize, Serialize};

use super::{Grammar, Simplified, Simplifier};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SearchKind {
    /// The paper's randomized search (N_C series, Russian roulette 1/N_C).
    Random,
    /// Collapse the class with the most edges, repeatedly.
    Greedy,
    /// Greedy path, then simulated annealing over class sets (ours; the default).
    Anneal,
}

impl SearchKind {
    pub fn name(self) -> &'static str {
        match self {
            SearchKind::Random => "random",
            SearchKind::Greedy => "greedy",
            SearchKind::Anneal => "anneal",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchReport {
    pub kind: SearchKind,
    pub seed: u64,
    /// States evaluated.
    pub evaluations: usize,
    /// Random search: series run.
    pub series: usize,
    /// Classes the operations allowed the search to collapse.
    pub eligible_classes: usize,
    pub seconds: f64,
    /// (seconds since the start, cost) each time the best cost so far fell: how
    /// soon a search reached a given cost.
    pub trajectory: Vec<(f64, f64)>,
}

/// The best few distinct solutions seen.
struct Best {
    keep: usize,
    /// (total cost, signature, solution), best first.
    list: Vec<(f64, u64, Simplified)>,
}

impl Best {
    fn offer(&mut self, s: &Simplified) {
        let total = s.summary.cost.total;
        if self.list.len() >= self.keep
            && self
                .list
                .last()
                .is_some_and(|(worst, _, _)| total >= *worst)
        {
            return;
        }
        let signature = signature(s);
        if self.list.iter().any(|(_, sig, _)| *sig == signature) {
            return;
        }
        // Ties keep the earlier (and, for equal cost, the one with fewer classes).
        let at = self.list.partition_point(|(c, _, other)| {
            *c < total
                || (*c == total && other.collapsed_classes.len() <= s.collapsed_classes.len())
        });
        self.list.insert(at, (total, signature, s.clone()));
        self.list.truncate(self.keep);
    }
}

/// Identifies a decomposition: its pieces and their types.
fn signature(s: &Simplified) -> u64 {
    let mut hasher = FxHasher::default();
    for p in &s.pieces {
        p.members.hash(&mut hasher);
        p.piece_type.hash(&mut hasher);
    }
    hasher.finish()
}

struct Run<'s, 'a> {
    simplifier: &'s Simplifier<'a>,
    best: Best,
    evaluations: usize,
    /// When the search started, and (seconds since then, cost) at every new best.
    started: Instant,
    trajectory: Vec<(f64, f64)>,
}

impl Run<'_, '_> {
    fn evaluate(&mut self, collapsed: &[bool]) -> Simplified {
        self.evaluations += 1;
        let s = self.simplifier.evaluate(collapsed);
        let total = s.summary.cost.total;
        if self.trajectory.last().is_none_or(|&(_, best)| total < best) {
            self.trajectory
                .push((self.started.elapsed().as_secs_f64(), total));
        }
        self.best.offer(&s);
        s
    }

    /// Legal collapses from a state.
    fn legal_moves(&self, collapsed: &mut [bool], n_cuts: usize) -> Vec<u32> {
        let simplifier = self.simplifier;
        let mut sets = simplifier.union_find(collapsed);
        simplifier
            .eligible_classes()
            .iter()
            .copied()
            .filter(|&c| simplifier.legal(collapsed, &mut sets, c, n_cuts))
            .collect()
    }

    /// Greedy path from the initial state; returns the best state on it.
    fn greedy(&mut self) -> Vec<bool> {
        let mut collapsed = vec![false; self.simplifier.classes()];
        let mut n_cuts = self.evaluate(&collapsed).summary.n_cuts;
        let mut best = (f64::INFINITY, collapsed.clone());
        // Eligible classes are already sorted by size, largest first.
        while let Some(&c) = self.legal_moves(&mut collapsed, n_cuts).first() {
            collapsed[c as usize] = true;
            let s = self.evaluate(&collapsed);
            n_cuts = s.summary.n_cuts;
            if s.summary.cost.total < best.0 {
                best = (s.summary.cost.total, collapsed.clone());
            }
        }
        best.1
    }

    fn random(&mut self, rng: &mut StdRng, series: usize, n_c: usize) {
        let initial = vec![false; self.simplifier.classes()];
        let n_cuts0 = self.evaluate(&initial).summary.n_cuts;
        for _ in 0..series {
            let mut collapsed = initial.clone();
            let mut n_cuts = n_cuts0;
            loop {
                let moves = self.legal_moves(&mut collapsed, n_cuts);
                if moves.is_empty() {
                    break;
                }
                let c = moves[rng.random_range(0..moves.len())];
                collapsed[c as usize] = true;
                n_cuts = self.evaluate(&collapsed).summary.n_cuts;
                if rng.random::<f64>() < 1.0 / n_c as f64 {
                    break;
                }
            }
        }
    }

    /// Annealing chains that share the budget: one from the greedy path's best state,
    /// and one from each of the two best single collapses of the initial graph (a
    /// chain that starts by descending from the initial graph falls into whichever
    /// basin its first random move picks; scanning the first move once avoids that).
    fn anneal(&mut self, rng: &mut StdRng, budget: usize) {
        let mut starts = vec![self.greedy()];
        let mut initial = vec![false; self.simplifier.classes()];
        let n_cuts = self.simplifier.n_cuts(&initial);
        let mut singles: Vec<(f64, u32)> = Vec::new();
        for c in self.legal_moves(&mut initial, n_cuts) {
            initial[c as usize] = true;
            let cost = self.evaluate(&initial).summary.cost.total;
            initial[c as usize] = false;
            singles.push((cost, c));
        }
        singles.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, c) in singles.iter().take(2) {
            let mut start = initial.clone();
            start[c as usize] = true;
            if !starts.contains(&start) {
                starts.push(start);
            }
        }
        let remaining = budget.saturating_sub(self.evaluations);
        let share = remaining / starts.len();
        // The chains are independent: run them on every core, each with its own
        // generator seeded from the search's, and merge their best lists in chain
        // order, so the result does not depend on scheduling.
        let seeds: Vec<u64> = starts.iter().map(|_| rng.random()).collect();
        let simplifier = self.simplifier;
        let keep = self.best.keep;
        let started = self.started;
        let chains: Vec<Run> = std::thread::scope(|scope| {
            let handles: Vec<_> = starts
                .into_iter()
                .zip(seeds)
                .map(|(start, seed)| {
                    scope.spawn(move || {
                        let mut run = Run {
                            simplifier,
                            best: Best {
                                keep,
                                list: Vec::new(),
                            },
                            evaluations: 0,
                            started,
                            trajectory: Vec::new(),
                        };
                        run.chain(&mut StdRng::seed_from_u64(seed), start, share);
                        run
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("an annealing chain panicked"))
                .collect()
        });
        for chain in chains {
            self.evaluations += chain.evaluations;
            self.trajectory.extend(chain.trajectory);
            for (_, _, solution) in &chain.best.list {
                self.best.offer(solution);
            }
        }
        // Chains ran side by side: keep only the points that improved on everything
        // found before them.
        self.trajectory.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best = f64::INFINITY;
        self.trajectory.retain(|&(_, cost)| {
            let better = cost < best;
            best = best.min(cost);
            better
        });
        self.polish();
    }

    /// `state` with class `c` collapsed or uncollapsed, when that is legal: a new
    /// collapse must merge something and keep the hard cut constraint, and so must an
    /// undo (which can only revive cuts, but the count is checked all the same).
    fn toggle(&self, state: &[bool], c: u32, n_cuts: usize) -> Option<Vec<bool>> {
        let simplifier = self.simplifier;
        let mut proposal = state.to_vec();
        if proposal[c as usize] {
            proposal[c as usize] = false;
            let floor = n_cuts.min(simplifier.config.cost.n_target);
            (simplifier.n_cuts(&proposal) >= floor).then_some(proposal)
        } else {
            let mut sets = simplifier.union_find(&proposal);
            if !simplifier.legal(&mut proposal, &mut sets, c, n_cuts) {
                return None;
            }
            proposal[c as usize] = true;
            Some(proposal)
        }
    }

    /// Local descent from the best state found: toggle each eligible class in turn
    /// (legal moves only) and keep every change that lowers the cost, until a whole
    /// pass changes nothing (at most a few passes).
    fn polish(&mut self) {
        let Some((_, _, best)) = self.best.list.first() else {
            return;
        };
        let mut current = vec![false; self.simplifier.classes()];
        for &c in &best.collapsed_classes {
            current[c as usize] = true;
        }
        let mut cost = best.summary.cost.total;
        let mut n_cuts = best.summary.n_cuts;
        let eligible = self.simplifier.eligible_classes().to_vec();
        for _pass in 0..4 {
            let mut improved = false;
            for &c in &eligible {
                let Some(proposal) = self.toggle(&current, c, n_cuts) else {
                    continue;
                };
                let s = self.evaluate(&proposal);
                if s.summary.cost.total < cost {
                    cost = s.summary.cost.total;
                    n_cuts = s.summary.n_cuts;
                    current = proposal;
                    improved = true;
                }
            }
            if !improved {
                break;
            }
        }
    }

    fn chain(&mut self, rng: &mut StdRng, start: Vec<bool>, steps: usize) {
        let mut current = start;
        let mut current_cost = self.simplifier.evaluate(&current).summary.cost.total;
        let mut n_cuts = self.simplifier.n_cuts(&current);
        let eligible = self.simplifier.eligible_classes().to_vec();
        if eligible.is_empty() {
            return;
        }
        let (t0, t1) = (0.05f64, 1e-4f64);
        // A chain that has not improved on its best for this many steps has settled:
        // on small graphs that is long before the budget runs out.
        let patience = 2 * eligible.len().max(8);
        let mut chain_best = current_cost;
        let mut since_best = 0;
        for step in 0..steps {
            if since_best >= patience {
                break;
            }
            since_best += 1;
            let temperature = t0 * (t1 / t0).powf(step as f64 / steps.max(1) as f64);
            let c = eligible[rng.random_range(0..eligible.len())];
            let Some(mut proposal) = self.toggle(&current, c, n_cuts) else {
                continue;
            };
            // Now and then a second class in the same step: some pairs of classes
            // only pay together (each alone adds a merged type).
            if rng.random::<f64>() < 1.0 / 3.0 {
                let d = eligible[rng.random_range(0..eligible.len())];
                let between = self.simplifier.n_cuts(&proposal);
                if let Some(both) = self.toggle(&proposal, d, between) {
                    proposal = both;
                }
            }
            let s = self.evaluate(&proposal);
            if s.summary.cost.total < chain_best {
                chain_best = s.summary.cost.total;
                since_best = 0;
            }
            let delta = s.summary.cost.total - current_cost;
            if delta <= 0.0 || rng.random::<f64>() < (-delta / temperature).exp() {
                current = proposal;
                current_cost = s.summary.cost.total;
                n_cuts = s.summary.n_cuts;
            }
        }
    }
}

pub fn run(simplifier: &Simplifier) -> Grammar {
    let started = Instant::now();
    let config = &simplifier.config;
    let n_c = simplifier.initial_rigid_types.max(1);
    let series = config.series.unwrap_or(n_c);
    let mut run = Run {
        simplifier,
        best: Best {
            keep: config.keep.max(1),
            list: Vec::new(),
        },
        evaluations: 0,
        started,
        trajectory: Vec::new(),
    };
    let initial = simplifier.evaluate_initial();
    let mut rng = StdRng::seed_from_u64(config.seed);
    match config.search {
        SearchKind::Greedy => {
            run.greedy();
        }
        SearchKind::Random => run.random(&mut rng, series, n_c),
        SearchKind::Anneal => run.anneal(
            &mut rng,
            (4 * series * n_c).max(10 * simplifier.eligible_classes().len()),
        ),
    }
    let mut list = run.best.list;
    if list.is_empty() {
        list.push((initial.summary.cost.total, 0, initial.clone()));
    }
    let best = list.remove(0).2;
    Grammar {
        config: config.clone(),
        initial,
        best,
        alternatives: list
            .into_iter()
            .map(|(_, _, s)| (s.collapsed_classes, s.summary.cost))
            .collect(),
        search: SearchReport {
            kind: config.search,
            seed: config.seed,
            evaluations: run.evaluations,
            series: if config.search == SearchKind::Random {
                series
            } else {
                0
            },
            eligible_classes: simplifier.eligible_classes().len(),
            seconds: started.elapsed().as_secs_f64(),
            trajectory: run.trajectory,
        },
    }
}
