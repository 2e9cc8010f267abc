//! Cost estimation, the paper's Algorithm 1: for one vehicle, every combination of at most
//! `n_max` waypoints it may serve, with the best visiting order, the arrival time at each
//! waypoint and the completion time, pruned by `t_max`.
//!
//! Paper notation: a [`Column`] is one entry of the vehicle's list; its `waypoints` in order
//! are the permutation P, the membership is a column of V, `arrivals` is T and `cost` is c.
//!
//! Two methods give the same costs: [`CostMethod::Dp`] is a Held-Karp dynamic programme over
//! subsets, sharing the best prefix of every order across all combinations that extend it;
//! [`CostMethod::Brute`] enumerates every permutation of every combination as the paper does.

use std::collections::HashMap;

/// How the best order of each combination is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CostMethod {
    Dp,
    Brute,
}

/// One feasible sequence for one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub vehicle: usize,
    /// Waypoint indices in visiting order.
    pub waypoints: Vec<usize>,
    /// Arrival time at each waypoint of `waypoints`, from the start of the mission.
    pub arrivals: Vec<f64>,
    /// Completion time: arrival at the last waypoint, plus the way back when returning to start.
    pub cost: f64,
}

/// Travel times for one vehicle: from its start to candidate i, between candidates, and back.
pub struct VehicleTimes<'a> {
    pub vehicle: usize,
    /// The waypoint index of each candidate.
    pub candidates: &'a [usize],
    /// `from_start[i]`: time from the vehicle's start to candidate i.
    pub from_start: Vec<f64>,
    /// `between[i * m + j]`: time from candidate i to candidate j.
    pub between: Vec<f64>,
    /// `to_start[i]`: time from candidate i back to the start (used when returning).
    pub to_start: Option<Vec<f64>>,
}

/// Limits applied while enumerating.
#[derive(Debug, Clone, Copy)]
pub struct CostLimits {
    pub n_max: usize,
    pub t_max: Option<f64>,
}

/// Most candidates one vehicle may have: combinations are bit sets in a `u64`.
pub const MAX_CANDIDATES: usize = 64;

impl VehicleTimes<'_> {
    fn m(&self) -> usize {
        self.candidates.len()
    }

    fn finish(&self, last: usize, arrival: f64) -> f64 {
        match &self.to_start {
            Some(back) => arrival + back[last],
            None => arrival,
        }
    }

    /// Builds the column for candidate positions visited in `order`.
    pub fn column(&self, order: &[usize]) -> Column {
        let mut t = 0.0;
        let mut arrivals = Vec::with_capacity(order.len());
        let mut prev: Option<usize> = None;
        for &c in order {
            t += match prev {
                None => self.from_start[c],
                Some(p) => self.between[p * self.m() + c],
            };
            arrivals.push(t);
            prev = Some(c);
        }
        let cost = match prev {
            Some(last) => self.finish(last, t),
            None => 0.0,
        };
        Column {
            vehicle: self.vehicle,
            waypoints: order.iter().map(|&c| self.candidates[c]).collect(),
            arrivals,
            cost,
        }
    }
}

/// All non-empty feasible columns for one vehicle.
///
/// # Panics
/// Never: callers guarantee at most [`MAX_CANDIDATES`] candidates (checked in `plan`).
pub fn estimate(times: &VehicleTimes, limits: CostLimits, method: CostMethod) -> Vec<Column> {
    let unlimited = StateBudget::new(usize::MAX);
    // An unlimited budget is never exceeded.
    estimate_within(times, limits, method, &unlimited).unwrap_or_default()
}

/// The enumeration went past its state budget (and stopped there).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BudgetExceeded;

/// How many subsets (DP states, or columns for the brute force) the enumeration of all
/// vehicles together may still create; shared by the vehicles' parallel enumerations so that
/// memory stays bounded whatever the pruning does.
#[derive(Debug)]
pub struct StateBudget {
    used: std::sync::atomic::AtomicUsize,
    max: usize,
}

impl StateBudget {
    pub fn new(max: usize) -> Self {
        Self {
            used: std::sync::atomic::AtomicUsize::new(0),
            max,
        }
    }

    /// Takes `n` more states; false once the total would pass the budget.
    fn take(&self, n: usize) -> bool {
        let before = self.used.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        before.saturating_add(n) <= self.max
    }

    /// States taken so far.
    pub fn used(&self) -> usize {
        self.used.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// [`estimate`], stopping as soon as the shared budget is exhausted.
pub fn estimate_within(
    times: &VehicleTimes,
    limits: CostLimits,
    method: CostMethod,
    budget: &StateBudget,
) -> Result<Vec<Column>, BudgetExceeded> {
    match method {
        CostMethod::Dp => held_karp(times, limits, budget),
        CostMethod::Brute => brute_force(times, limits, budget),
    }
}

fn within(t_max: Option<f64>, t: f64) -> bool {
    t.is_finite() && t_max.is_none_or(|limit| t <= limit)
}

/// DP state table for all subsets of one size: `best[s * k + p]` is the fastest way to visit
/// subset `masks[s]` ending at its p-th member (members in increasing bit order).
struct Level {
    k: usize,
    masks: Vec<u64>,
    index: MaskMap,
    best: Vec<f64>,
    /// Member position (in the previous level's subset) of the waypoint visited before the end.
    pred: Vec<u8>,
}

/// The set bits of `mask`, lowest first.
fn members(mut mask: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let b = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            b
        })
    })
}

/// A multiplicative hasher for the `u64` subset keys: the DP does millions of lookups and
/// needs no protection against adversarial keys.
#[derive(Default, Clone, Copy)]
struct MaskHasher(u64);

impl std::hash::Hasher for MaskHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ u64::from(b)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (x ^ (x >> 29)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

type MaskMap = HashMap<u64, usize, std::hash::BuildHasherDefault<MaskHasher>>;

fn held_karp(
    times: &VehicleTimes,
    limits: CostLimits,
    budget: &StateBudget,
) -> Result<Vec<Column>, BudgetExceeded> {
    let m = times.m();
    let n_max = limits.n_max.min(m);
    let mut levels: Vec<Level> = Vec::new();
    // Level 1: straight from the start.
    let mut first = Level {
        k: 1,
        masks: Vec::new(),
        index: MaskMap::default(),
        best: Vec::new(),
        pred: Vec::new(),
    };
    for i in 0..m {
        let t = times.from_start[i];
        if within(limits.t_max, t) {
            first.index.insert(1u64 << i, first.masks.len());
            first.masks.push(1u64 << i);
            first.best.push(t);
            first.pred.push(u8::MAX);
        }
    }
    if !budget.take(first.masks.len()) {
        return Err(BudgetExceeded);
    }
    levels.push(first);
    while levels.len() < n_max {
        let prev = &levels[levels.len() - 1];
        let k = prev.k + 1;
        // Every (k)-subset that extends a reachable (k-1)-subset by one candidate.
        let mut next = Level {
            k,
            masks: Vec::new(),
            index: MaskMap::default(),
            best: Vec::new(),
            pred: Vec::new(),
        };
        for &mask in &prev.masks {
            for i in 0..m {
                let bit = 1u64 << i;
                if mask & bit == 0 {
                    let grown = mask | bit;
                    if let std::collections::hash_map::Entry::Vacant(e) = next.index.entry(grown) {
                        e.insert(next.masks.len());
                        next.masks.push(grown);
                    }
                }
            }
            // Checked per extended subset, so a level never grows far past the budget.
            if budget.used().saturating_add(next.masks.len()) > budget.max {
                return Err(BudgetExceeded);
            }
        }
        if !budget.take(next.masks.len()) {
            return Err(BudgetExceeded);
        }
        next.best = vec![f64::INFINITY; next.masks.len() * k];
        next.pred = vec![u8::MAX; next.masks.len() * k];
        for (s, &mask) in next.masks.iter().enumerate() {
            for (p, end) in members(mask).enumerate() {
                let rest = mask & !(1u64 << end);
                let Some(&r) = prev.index.get(&rest) else {
                    continue;
                };
                let mut best = f64::INFINITY;
                let mut arg = u8::MAX;
                for (q, j) in members(rest).enumerate() {
                    let t = prev.best[r * prev.k + q] + times.between[j * m + end];
                    if t < best {
                        best = t;
                        arg = q as u8;
                    }
                }
                if within(limits.t_max, best) {
                    next.best[s * k + p] = best;
                    next.pred[s * k + p] = arg;
                }
            }
        }
        // Drop subsets with no state within t_max so they are neither output nor extended.
        let keep: Vec<usize> = (0..next.masks.len())
            .filter(|&s| next.best[s * k..(s + 1) * k].iter().any(|t| t.is_finite()))
            .collect();
        if keep.len() < next.masks.len() {
            let mut pruned = Level {
                k,
                masks: Vec::with_capacity(keep.len()),
                index: MaskMap::with_capacity_and_hasher(keep.len(), Default::default()),
                best: Vec::with_capacity(keep.len() * k),
                pred: Vec::with_capacity(keep.len() * k),
            };
            for s in keep {
                pruned.index.insert(next.masks[s], pruned.masks.len());
                pruned.masks.push(next.masks[s]);
                pruned
                    .best
                    .extend_from_slice(&next.best[s * k..(s + 1) * k]);
                pruned
                    .pred
                    .extend_from_slice(&next.pred[s * k..(s + 1) * k]);
            }
            next = pruned;
        }
        if next.masks.is_empty() {
            break;
        }
        levels.push(next);
    }

    let mut columns = Vec::new();
    for (li, level) in levels.iter().enumerate() {
        for (s, &mask) in level.masks.iter().enumerate() {
            let mem: Vec<usize> = members(mask).collect();
            let mut best = f64::INFINITY;
            let mut best_p = usize::MAX;
            for (p, &end) in mem.iter().enumerate() {
                let t = times.finish(end, level.best[s * level.k + p]);
                if t < best {
                    best = t;
                    best_p = p;
                }
            }
            if best_p == usize::MAX || !within(limits.t_max, best) {
                continue;
            }
            // Walk back through the levels to recover the order.
            let mut order = vec![mem[best_p]];
            let (mut cur_mask, mut cur_p, mut cur_level) = (mask, best_p, li);
            while cur_level > 0 {
                let lv = &levels[cur_level];
                // Every prefix of a kept state is in its level: it was the predecessor that won.
                let si = lv.index[&cur_mask];
                let q = lv.pred[si * lv.k + cur_p] as usize;
                let end = order[order.len() - 1];
                cur_mask &= !(1u64 << end);
                cur_p = q;
                cur_level -= 1;
                // The predecessor is the q-th member of the smaller subset.
                order.push(members(cur_mask).nth(cur_p).unwrap_or(0));
            }
            order.reverse();
            columns.push(times.column(&order));
        }
    }
    Ok(columns)
}

fn brute_force(
    times: &VehicleTimes,
    limits: CostLimits,
    budget: &StateBudget,
) -> Result<Vec<Column>, BudgetExceeded> {
    let m = times.m();
    let n_max = limits.n_max.min(m);
    let mut columns = Vec::new();
    let mut combo: Vec<usize> = Vec::new();
    for k in 1..=n_max {
        // Lexicographic k-combinations of 0..m.
        combo.clear();
        combo.extend(0..k);
        loop {
            let mut perm = combo.clone();
            let mut best = f64::INFINITY;
            let mut best_order = perm.clone();
            loop {
                let t = times.column(&perm).cost;
                if t < best {
                    best = t;
                    best_order.clone_from(&perm);
                }
                if !next_permutation(&mut perm) {
                    break;
                }
            }
            if within(limits.t_max, best) {
                if !budget.take(1) {
                    return Err(BudgetExceeded);
                }
                let col = times.column(&best_order);
                // Arrivals along the way must also stay within t_max (they do: times only grow).
                columns.push(col);
            }
            // Advance the combination.
            let mut i = k;
            while i > 0 && combo[i - 1] == m - k + i - 1 {
                i -= 1;
            }
            if i == 0 {
                break;
            }
            combo[i - 1] += 1;
            for j in i..k {
                combo[j] = combo[j - 1] + 1;
            }
        }
    }
    Ok(columns)
}

/// Rearranges into the next lexicographic permutation; false after the last one.
fn next_permutation(v: &mut [usize]) -> bool {
    if v.len() < 2 {
        return false;
    }
    let mut i = v.len() - 1;
    while i > 0 && v[i - 1] >= v[i] {
        i -= 1;
    }
    if i == 0 {
        return false;
    }
    let mut j = v.len() - 1;
    while v[j] <= v[i - 1] {
        j -= 1;
    }
    v.swap(i - 1, j);
    v[i..].reverse();
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_times(
        seed: u64,
        m: usize,
        ret: bool,
    ) -> (Vec<usize>, Vec<f64>, Vec<f64>, Option<Vec<f64>>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let pts: Vec<(f64, f64)> = (0..=m)
            .map(|_| (rng.gen_range(0.0..10.0), rng.gen_range(0.0..10.0)))
            .collect();
        let d = |a: (f64, f64), b: (f64, f64)| ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
        let from_start = (1..=m).map(|i| d(pts[0], pts[i])).collect::<Vec<_>>();
        let mut between = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                between[i * m + j] = d(pts[i + 1], pts[j + 1]);
            }
        }
        let back = ret.then(|| from_start.clone());
        ((0..m).collect(), from_start, between, back)
    }

    #[test]
    fn dp_and_brute_force_agree_on_every_combination() {
        for seed in 0..20 {
            let m = 3 + (seed as usize % 5);
            let ret = seed % 2 == 0;
            let (cands, from_start, between, to_start) = random_times(seed, m, ret);
            let times = VehicleTimes {
                vehicle: 0,
                candidates: &cands,
                from_start,
                between,
                to_start,
            };
            let t_max = if seed % 3 == 0 { Some(15.0) } else { None };
            let limits = CostLimits {
                n_max: 1 + seed as usize % m,
                t_max,
            };
            let mut dp = estimate(&times, limits, CostMethod::Dp);
            let mut bf = estimate(&times, limits, CostMethod::Brute);
            let key = |c: &Column| {
                let mut w = c.waypoints.clone();
                w.sort();
                w
            };
            dp.sort_by_key(key);
            bf.sort_by_key(key);
            assert_eq!(dp.len(), bf.len(), "seed {seed}");
            for (a, b) in dp.iter().zip(&bf) {
                assert_eq!(key(a), key(b));
                assert!(
                    (a.cost - b.cost).abs() < 1e-9,
                    "seed {seed}: {} vs {}",
                    a.cost,
                    b.cost
                );
                assert!(a.waypoints.len() <= limits.n_max);
                assert!(t_max.is_none_or(|t| a.cost <= t));
                // Arrivals are consistent with the order.
                assert!(
                    (a.arrivals[a.arrivals.len() - 1]
                        - times.column(&a.waypoints).arrivals[a.arrivals.len() - 1])
                        .abs()
                        < 1e-12
                );
            }
        }
    }

    #[test]
    fn counts_all_combinations_without_pruning() {
        let (cands, from_start, between, to_start) = random_times(7, 6, false);
        let times = VehicleTimes {
            vehicle: 0,
            candidates: &cands,
            from_start,
            between,
            to_start,
        };
        let cols = estimate(
            &times,
            CostLimits {
                n_max: 3,
                t_max: None,
            },
            CostMethod::Dp,
        );
        assert_eq!(cols.len(), 6 + 15 + 20);
    }
}
