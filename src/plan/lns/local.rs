//! Local search moves. Within a route: 2-opt (reverse a stretch) and or-opt (move a string of
//! up to three waypoints elsewhere in the route, either way round), on lengths, which is what
//! any objective growing with finish times wants of one route. Between routes, around the
//! longest one (only it decides the max term): cross-exchange (swap a string of up to three of
//! the longest route with a string of up to three, possibly none, of another, in place: a
//! relocation when one string is empty) and 2-opt* (swap the tails of two routes), each judged
//! by the exact change of the score. Moves between routes are used without timing constraints
//! (with them, waits couple the routes and the ruin-and-recreate step alone moves waypoints).

use super::instance::Instance;
use super::solution::{power_mean, Solution, TIE_WEIGHT};
use crate::plan::schedule::timing::First;

/// Smallest length change counted as an improvement (metres; round-off guard).
const EPS: f64 = 1e-9;
/// Longest string moved by or-opt and cross-exchange.
const STRING: usize = 3;

/// 2-opt and or-opt on route v until neither improves; true when the route changed.
pub fn intra(inst: &Instance, sol: &mut Solution, v: usize) -> bool {
    let mut changed = false;
    while two_opt(inst, v, &mut sol.routes[v]) || or_opt(inst, v, &mut sol.routes[v]) {
        changed = true;
    }
    if changed {
        sol.refresh(inst, v);
    }
    changed
}

/// First improving reversal of route[i..=j].
fn two_opt(inst: &Instance, v: usize, route: &mut [usize]) -> bool {
    let n = route.len();
    for i in 0..n {
        let a = inst.before(v, route, i);
        let b = inst.key(route[i]);
        let ab = inst.d(a, b);
        for j in i + 1..n {
            let c = inst.key(route[j]);
            let e = inst.at(v, route, j + 1);
            let delta = inst.d(a, c) + inst.d(b, e) - ab - inst.d(c, e);
            if delta < -EPS {
                route[i..=j].reverse();
                return true;
            }
        }
    }
    false
}

/// First improving move of a string of 1..=3 waypoints to another gap of the same route.
fn or_opt(inst: &Instance, v: usize, route: &mut Vec<usize>) -> bool {
    let n = route.len();
    for len in 1..=STRING.min(n.saturating_sub(1)) {
        for i in 0..=n - len {
            let (first, last) = (inst.key(route[i]), inst.key(route[i + len - 1]));
            let (a, e) = (inst.before(v, route, i), inst.at(v, route, i + len));
            let removed = inst.d(a, first) + inst.d(last, e) - inst.d(a, e);
            // Gaps of the route without the string, by position in that shorter route.
            let kept = |k: usize| if k < i { route[k] } else { route[k + len] };
            let m = n - len;
            for p in 0..=m {
                if p == i {
                    continue;
                }
                let x = if p == 0 { v } else { inst.key(kept(p - 1)) };
                let y = if p == m {
                    inst.end(v)
                } else {
                    inst.key(kept(p))
                };
                let base = inst.d(x, y);
                let forward = inst.d(x, first) + inst.d(last, y) - base;
                let backward = inst.d(x, last) + inst.d(first, y) - base;
                let (added, reversed) = if backward < forward {
                    (backward, true)
                } else {
                    (forward, false)
                };
                if added - removed < -EPS {
                    let mut string: Vec<usize> = route.drain(i..i + len).collect();
                    if reversed {
                        string.reverse();
                    }
                    route.splice(p..p, string);
                    return true;
                }
            }
        }
    }
    false
}

/// Puts the later end of every timing constraint with a positive gap after its earlier end
/// when one vehicle serves both (waiting cannot mend the other order); true when anything
/// moved. Moves that ignore timing (insertions, 2-opt, or-opt) may reverse such a pair.
pub fn respect_timing_order(inst: &Instance, sol: &mut Solution) -> bool {
    let mut moved = false;
    // A chain of constraints may need several passes; each pass fixes at least one pair.
    for _ in 0..=inst.rows.len() {
        let mut changed = false;
        for row in inst.rows {
            let First::Waypoint(a) = row.first else {
                continue;
            };
            if row.gap <= 0.0 {
                continue;
            }
            let Some(v) = (0..inst.nv).find(|&v| sol.routes[v].contains(&a)) else {
                continue;
            };
            let route = &mut sol.routes[v];
            let (Some(pa), Some(pb)) = (
                route.iter().position(|&w| w == a),
                route.iter().position(|&w| w == row.then),
            ) else {
                continue;
            };
            if pb < pa {
                let b = route.remove(pb);
                route.insert(pa, b);
                sol.refresh(inst, v);
                changed = true;
            }
        }
        moved |= changed;
        if !changed {
            break;
        }
    }
    moved
}

/// The three largest finish times (value, route), largest first.
fn top3(finish: &[f64]) -> [(f64, usize); 3] {
    let mut top = [(f64::NEG_INFINITY, usize::MAX); 3];
    for (v, &f) in finish.iter().enumerate() {
        if f > top[0].0 {
            top = [(f, v), top[0], top[1]];
        } else if f > top[1].0 {
            top = [top[0], (f, v), top[1]];
        } else if f > top[2].0 {
            top[2] = (f, v);
        }
    }
    top
}

/// The score of the solution if routes a and b had finish times fa and fb (no timing).
struct Scorer {
    top: [(f64, usize); 3],
    sum: f64,
    sum_q: f64,
    q: f64,
    n: usize,
    weight: f64,
}

impl Scorer {
    fn new(inst: &Instance, sol: &Solution) -> Self {
        Self {
            top: top3(&sol.finish),
            sum: sol.finish.iter().sum(),
            sum_q: sol.finish.iter().map(|f| f.powf(inst.tie_q)).sum(),
            q: inst.tie_q,
            n: inst.nv,
            weight: inst.alpha / inst.nv as f64,
        }
    }

    fn score(&self, sol: &Solution, a: usize, fa: f64, b: usize, fb: f64) -> f64 {
        let rest = self
            .top
            .iter()
            .find(|(_, v)| *v != a && *v != b)
            .map_or(0.0, |t| t.0.max(0.0));
        let (oa, ob) = (sol.finish[a], sol.finish[b]);
        let sum = self.sum - oa - ob + fa + fb;
        let q = self.q;
        let sum_q = if a == b {
            self.sum_q
        } else {
            (self.sum_q - oa.powf(q) - ob.powf(q) + fa.powf(q) + fb.powf(q)).max(0.0)
        };
        rest.max(fa).max(fb) + self.weight * sum + TIE_WEIGHT * power_mean(sum_q, self.n, q)
    }
}

/// Improves the longest route by moves to and from the others, until none helps or `rounds`
/// moves were made; true when anything changed. Without timing constraints only.
pub fn critical_descent(inst: &Instance, sol: &mut Solution, rounds: usize) -> bool {
    if !inst.rows.is_empty() || !sol.unassigned.is_empty() {
        return false;
    }
    let mut changed = false;
    for _ in 0..rounds {
        let c = sol.critical();
        if sol.routes[c].is_empty() {
            break;
        }
        let current = Scorer::new(inst, sol).score(sol, c, sol.finish[c], c, sol.finish[c]);
        let moved = (0..inst.nv)
            .filter(|&b| b != c)
            .any(|b| cross(inst, sol, c, b, current) || tails(inst, sol, c, b, current));
        if !moved {
            break;
        }
        changed = true;
    }
    changed
}

/// Prefix lengths: `p[i]` from the start through the first i waypoints.
fn prefix(inst: &Instance, v: usize, route: &[usize]) -> Vec<f64> {
    let mut p = Vec::with_capacity(route.len() + 1);
    p.push(0.0);
    let mut prev = v;
    for &w in route {
        let last = p[p.len() - 1];
        p.push(last + inst.d(prev, inst.key(w)));
        prev = inst.key(w);
    }
    p
}

/// Length of a string's legs (between its own waypoints).
fn inner(inst: &Instance, s: &[usize]) -> f64 {
    s.windows(2)
        .map(|p| inst.d(inst.key(p[0]), inst.key(p[1])))
        .sum()
}

/// Length of the gap from key a to key e with string s flown in between.
fn gap(inst: &Instance, a: usize, s: &[usize], e: usize) -> f64 {
    match (s.first(), s.last()) {
        (Some(&f), Some(&l)) => inst.d(a, inst.key(f)) + inner(inst, s) + inst.d(inst.key(l), e),
        _ => inst.d(a, e),
    }
}

/// Applies the first improving cross-exchange between the critical route c and route b.
fn cross(inst: &Instance, sol: &mut Solution, c: usize, b: usize, current: f64) -> bool {
    let scorer = Scorer::new(inst, sol);
    let (rc, rb) = (&sol.routes[c], &sol.routes[b]);
    let (lc, lb) = (
        sol.travel[c] / inst.inv_speed[c],
        sol.travel[b] / inst.inv_speed[b],
    );
    for l1 in 1..=STRING.min(rc.len()) {
        for l2 in 0..=STRING.min(rb.len()) {
            if rb.len() - l2 + l1 > inst.n_max || rc.len() - l1 + l2 > inst.n_max {
                continue;
            }
            for i in 0..=rc.len() - l1 {
                let s1 = &rc[i..i + l1];
                if !s1.iter().all(|&w| inst.can(b, w)) {
                    continue;
                }
                let (a1, e1) = (inst.before(c, rc, i), inst.at(c, rc, i + l1));
                let out1 = gap(inst, a1, s1, e1);
                for j in 0..=rb.len() - l2 {
                    let s2 = &rb[j..j + l2];
                    if !s2.iter().all(|&w| inst.can(c, w)) {
                        continue;
                    }
                    let (a2, e2) = (inst.before(b, rb, j), inst.at(b, rb, j + l2));
                    let empty_c = rc.len() == l1 && l2 == 0;
                    let empty_b = false;
                    let mut nc = lc - out1 + gap(inst, a1, s2, e1);
                    let nb = lb - gap(inst, a2, s2, e2) + gap(inst, a2, s1, e2);
                    if empty_c {
                        nc = 0.0;
                    }
                    let (fc, fb) = (nc * inst.inv_speed[c], nb * inst.inv_speed[b]);
                    if fc > inst.t_max || fb > inst.t_max || empty_b {
                        continue;
                    }
                    if empty_c && inst.every_vehicle_used {
                        continue;
                    }
                    if scorer.score(sol, c, fc, b, fb) < current - EPS {
                        let s1v = s1.to_vec();
                        let s2v = s2.to_vec();
                        sol.routes[c].splice(i..i + l1, s2v);
                        sol.routes[b].splice(j..j + l2, s1v);
                        commit(inst, sol, c, b);
                        return true;
                    }
                }
            }
        }
    }
    false
}

/// Applies the first improving 2-opt* (tail swap) between routes c and b.
fn tails(inst: &Instance, sol: &mut Solution, c: usize, b: usize, current: f64) -> bool {
    let scorer = Scorer::new(inst, sol);
    let (rc, rb) = (&sol.routes[c], &sol.routes[b]);
    let (pc, pb) = (prefix(inst, c, rc), prefix(inst, b, rb));
    // ok_c[i]: every waypoint of rc[i..] may go to b; ok_b[j] likewise for c.
    let suffix_ok = |r: &[usize], v: usize| {
        let mut ok = vec![true; r.len() + 1];
        for k in (0..r.len()).rev() {
            ok[k] = ok[k + 1] && inst.can(v, r[k]);
        }
        ok
    };
    let (ok_c, ok_b) = (suffix_ok(rc, b), suffix_ok(rb, c));
    // Length of vehicle v's route: its first i waypoints of `own`, then `tail` to its end.
    let joined = |v: usize, own: &[usize], p: &[f64], i: usize, tail: &[usize]| match (
        tail.first(),
        tail.last(),
    ) {
        (Some(&f), Some(&l)) => {
            p[i] + inst.d(inst.before(v, own, i), inst.key(f))
                + inner(inst, tail)
                + inst.d(inst.key(l), inst.end(v))
        }
        _ if i == 0 => 0.0,
        _ => p[i] + inst.d(inst.key(own[i - 1]), inst.end(v)),
    };
    for i in 0..=rc.len() {
        if !ok_c[i] {
            continue;
        }
        for j in 0..=rb.len() {
            if !ok_b[j] || (i == rc.len() && j == rb.len()) {
                continue;
            }
            let (nc_len, nb_len) = (i + rb.len() - j, j + rc.len() - i);
            if nc_len > inst.n_max || nb_len > inst.n_max {
                continue;
            }
            if inst.every_vehicle_used && (nc_len == 0 || nb_len == 0) {
                continue;
            }
            let fc = joined(c, rc, &pc, i, &rb[j..]) * inst.inv_speed[c];
            let fb = joined(b, rb, &pb, j, &rc[i..]) * inst.inv_speed[b];
            if fc > inst.t_max || fb > inst.t_max {
                continue;
            }
            if scorer.score(sol, c, fc, b, fb) < current - EPS {
                let tail_c: Vec<usize> = sol.routes[c].split_off(i);
                let tail_b: Vec<usize> = sol.routes[b].split_off(j);
                sol.routes[c].extend(tail_b);
                sol.routes[b].extend(tail_c);
                commit(inst, sol, c, b);
                return true;
            }
        }
    }
    false
}

/// After a move between routes: new travel and finish times (no timing: finish = travel).
fn commit(inst: &Instance, sol: &mut Solution, c: usize, b: usize) {
    for v in [c, b] {
        sol.refresh(inst, v);
        sol.finish[v] = sol.travel[v];
    }
    sol.evaluate(inst);
}
