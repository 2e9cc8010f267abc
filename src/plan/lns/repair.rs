//! Putting unplaced waypoints back: regret-k insertion (the waypoint whose best and k-th best
//! routes differ most goes first, to its best place), and a randomised greedy insertion that
//! skips a few places at random ("blinks", as in slack induction by string removals). Both
//! respect capabilities, n_max and t_max; with every_vehicle_used, empty vehicles are given a
//! waypoint first. The insertion cost is the change of the score's J part: the rise of the
//! longest finish plus alpha / N_V (and the tie weight) times the extra time.

use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::instance::Instance;
use super::solution::{Solution, TIE_WEIGHT};

/// How the removed waypoints are put back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Repair {
    /// Regret-k insertion.
    Regret(usize),
    /// Waypoints in random order, each to its best place, skipping places with a small
    /// probability.
    Blink,
}

/// Probability of skipping a place in [`Repair::Blink`].
const BLINK: f64 = 0.05;
/// Cost given to a missing alternative in the regret sum.
const MISSING: f64 = 1e12;

/// The finish-time estimate used while repairing: travel plus the waits route v had before.
struct Finish {
    wait: Vec<f64>,
    max: f64,
    arg: usize,
    second: f64,
}

impl Finish {
    fn new(sol: &Solution) -> Self {
        let wait = sol
            .finish
            .iter()
            .zip(&sol.travel)
            .map(|(f, t)| (f - t).max(0.0))
            .collect();
        let mut f = Self {
            wait,
            max: 0.0,
            arg: 0,
            second: 0.0,
        };
        f.update(sol);
        f
    }

    fn update(&mut self, sol: &Solution) {
        let (mut max, mut arg, mut second) = (0.0, 0, 0.0);
        for v in 0..sol.travel.len() {
            let f = self.of(sol, v);
            if f > max {
                second = max;
                max = f;
                arg = v;
            } else if f > second {
                second = f;
            }
        }
        (self.max, self.arg, self.second) = (max, arg, second);
    }

    fn of(&self, sol: &Solution, v: usize) -> f64 {
        if sol.routes[v].is_empty() {
            0.0
        } else {
            sol.travel[v] + self.wait[v]
        }
    }

    /// Score change of adding `dt` to route v.
    fn cost(&self, inst: &Instance, sol: &Solution, v: usize, dt: f64) -> f64 {
        let others = if v == self.arg { self.second } else { self.max };
        let grown = self.of(sol, v) + dt;
        let rise = grown.max(others) - self.max;
        rise + (inst.alpha + TIE_WEIGHT) / inst.nv as f64 * dt
    }
}

/// Inserts every unassigned waypoint it can; the rest stay unassigned.
pub fn repair(inst: &Instance, sol: &mut Solution, how: Repair, rng: &mut ChaCha8Rng) {
    if inst.every_vehicle_used {
        fill_empty(inst, sol);
    }
    match how {
        Repair::Regret(k) => regret(inst, sol, k.max(1)),
        Repair::Blink => blink(inst, sol, rng),
    }
}

fn place(inst: &Instance, sol: &mut Solution, v: usize, pos: usize, w: usize) {
    sol.routes[v].insert(pos, w);
    sol.refresh(inst, v);
}

/// Gives each empty vehicle one waypoint: from the unassigned ones, or taken from a route that
/// keeps at least one (vehicles with the fewest choices first).
fn fill_empty(inst: &Instance, sol: &mut Solution) {
    let mut empty: Vec<usize> = (0..inst.nv).filter(|&v| sol.routes[v].is_empty()).collect();
    empty.sort_by_key(|&v| sol.unassigned.iter().filter(|&&w| inst.can(v, w)).count());
    for v in empty {
        let alone = |w: usize| inst.travel(v, &[w]);
        let free = sol
            .unassigned
            .iter()
            .enumerate()
            .filter(|&(_, &w)| inst.can(v, w))
            .min_by(|a, b| alone(*a.1).total_cmp(&alone(*b.1)));
        if let Some((i, &w)) = free {
            sol.unassigned.swap_remove(i);
            place(inst, sol, v, 0, w);
            continue;
        }
        // Take the waypoint whose move costs least (its time alone minus what its route saves).
        let mut best: Option<(f64, usize, usize)> = None;
        for u in (0..inst.nv).filter(|&u| sol.routes[u].len() >= 2) {
            for (i, &w) in sol.routes[u].iter().enumerate() {
                if inst.can(v, w) {
                    let saving = inst.removal_saving(u, &sol.routes[u], i) * inst.inv_speed[u];
                    let c = alone(w) - saving;
                    if best.is_none_or(|(b, ..)| c < b) {
                        best = Some((c, u, i));
                    }
                }
            }
        }
        if let Some((_, u, i)) = best {
            let w = sol.routes[u].remove(i);
            sol.refresh(inst, u);
            place(inst, sol, v, 0, w);
        }
    }
}

/// Regret-k insertion with cached best places per (waypoint, vehicle).
fn regret(inst: &Instance, sol: &mut Solution, k: usize) {
    let nv = inst.nv;
    let mut open = std::mem::take(&mut sol.unassigned);
    let mut cache: Vec<Option<(f64, usize)>> = Vec::with_capacity(open.len() * nv);
    for &w in &open {
        for v in 0..nv {
            cache.push(inst.best_insertion(v, &sol.routes[v], sol.travel[v], w));
        }
    }
    let mut fin = Finish::new(sol);
    let mut stuck = Vec::new();
    while !open.is_empty() {
        // (regret, best cost, index in open, vehicle, position)
        let mut pick: Option<(f64, f64, usize, usize, usize)> = None;
        for i in 0..open.len() {
            let mut top = [MISSING; 3];
            let mut arg = (usize::MAX, 0);
            for v in 0..nv {
                let Some((extra, pos)) = cache[i * nv + v] else {
                    continue;
                };
                let c = fin.cost(inst, sol, v, extra * inst.inv_speed[v]);
                if c < top[0] {
                    arg = (v, pos);
                }
                push_top(&mut top, c);
            }
            if arg.0 == usize::MAX {
                continue;
            }
            let r: f64 = (1..k.min(3)).map(|j| top[j] - top[0]).sum();
            let better =
                pick.is_none_or(|(pr, pc, ..)| r > pr + 1e-12 || (r >= pr - 1e-12 && top[0] < pc));
            if better {
                pick = Some((r, top[0], i, arg.0, arg.1));
            }
        }
        let Some((_, _, i, v, pos)) = pick else {
            stuck.append(&mut open);
            break;
        };
        let w = open.swap_remove(i);
        // Keep the cache rows aligned with `open` (swap_remove moved the last row to i).
        let last = open.len();
        for u in 0..nv {
            cache[i * nv + u] = cache[last * nv + u];
        }
        cache.truncate(last * nv);
        place(inst, sol, v, pos, w);
        fin.update(sol);
        for (j, &x) in open.iter().enumerate() {
            cache[j * nv + v] = inst.best_insertion(v, &sol.routes[v], sol.travel[v], x);
        }
    }
    sol.unassigned = stuck;
}

/// Keeps the three smallest values seen, ascending.
fn push_top(top: &mut [f64; 3], c: f64) {
    if c < top[0] {
        top[2] = top[1];
        top[1] = top[0];
        top[0] = c;
    } else if c < top[1] {
        top[2] = top[1];
        top[1] = c;
    } else if c < top[2] {
        top[2] = c;
    }
}

/// Random order, best place with blinks.
fn blink(inst: &Instance, sol: &mut Solution, rng: &mut ChaCha8Rng) {
    let mut open = std::mem::take(&mut sol.unassigned);
    open.shuffle(rng);
    let mut fin = Finish::new(sol);
    let mut stuck = Vec::new();
    for w in open {
        let mut best: Option<(f64, usize, usize)> = None;
        for v in 0..inst.nv {
            if !inst.can(v, w) || sol.routes[v].len() >= inst.n_max {
                continue;
            }
            let route = &sol.routes[v];
            let k = inst.key(w);
            for pos in 0..=route.len() {
                if rng.gen_bool(BLINK) {
                    continue;
                }
                let (a, b) = (inst.before(v, route, pos), inst.at(v, route, pos));
                let dt = (inst.d(a, k) + inst.d(k, b) - inst.d(a, b)) * inst.inv_speed[v];
                if sol.travel[v] + dt > inst.t_max * (1.0 + 1e-12) {
                    continue;
                }
                let c = fin.cost(inst, sol, v, dt);
                if best.is_none_or(|(bc, ..)| c < bc) {
                    best = Some((c, v, pos));
                }
            }
        }
        if best.is_none() {
            // Every place blinked: fall back to the plain best place.
            for v in 0..inst.nv {
                if let Some((extra, pos)) = inst.best_insertion(v, &sol.routes[v], sol.travel[v], w)
                {
                    let c = fin.cost(inst, sol, v, extra * inst.inv_speed[v]);
                    if best.is_none_or(|(bc, ..)| c < bc) {
                        best = Some((c, v, pos));
                    }
                }
            }
        }
        match best {
            Some((_, v, pos)) => {
                place(inst, sol, v, pos, w);
                fin.update(sol);
            }
            None => stuck.push(w),
        }
    }
    sol.unassigned = stuck;
}
