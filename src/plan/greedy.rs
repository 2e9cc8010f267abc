//! The paper's comparison heuristic: repeatedly give the (vehicle, waypoint) pair with the
//! smallest increase of J to that vehicle, which then sits at that waypoint; stop when every
//! waypoint is taken. Respects capabilities, reachability, `n_max` and `t_max`.
//!
//! With `every_vehicle_used` (not in the paper) a pair is only taken when the vehicles still
//! without a waypoint can afterwards each be given a distinct open waypoint they may serve (a
//! bipartite matching, `plan::matching`). So a vehicle that serves one type only keeps a
//! waypoint of that type, and the constraint holds whenever capabilities allow it (n_max and
//! t_max on the later, longer routes can still make greedy fail; the exact and large-scale
//! engines do not have that limit).

use crate::plan::exact::costs::Column;
use crate::plan::matching;
use crate::plan::Times;

/// The greedy allocation: one order per vehicle (empty when unused), or the waypoints it
/// could not place.
pub fn allocate(
    times: &Times,
    n_max: usize,
    t_max: Option<f64>,
    alpha: f64,
    every_vehicle_used: bool,
) -> Result<Vec<Column>, Vec<usize>> {
    let nv = times.vehicles();
    let nw = times.waypoints();
    let mut orders: Vec<Vec<usize>> = vec![Vec::new(); nv];
    let mut clock = vec![0.0; nv];
    let mut open: Vec<usize> = (0..nw).collect();
    let j_of = |finish: &[f64]| {
        let max = finish.iter().copied().fold(0.0, f64::max);
        max + alpha / nv as f64 * finish.iter().sum::<f64>()
    };
    let finish_of = |v: usize, order: &[usize], clock: f64| match order.last() {
        Some(&last) if times.return_to_start => clock + times.back(v, last),
        _ => clock,
    };
    while !open.is_empty() {
        let reserve = every_vehicle_used.then(|| Reserve::new(times, t_max, &orders, &open));
        let finish: Vec<f64> = (0..nv)
            .map(|v| finish_of(v, &orders[v], clock[v]))
            .collect();
        let current = j_of(&finish);
        let mut best: Option<(f64, usize, usize, f64)> = None;
        for v in 0..nv {
            if orders[v].len() >= n_max {
                continue;
            }
            for (oi, &w) in open.iter().enumerate() {
                let leg = match orders[v].last() {
                    None => times.from_start(v, w),
                    Some(&last) => times.between(v, last, w),
                };
                if !leg.is_finite() || !times.can_serve(v, w) {
                    continue;
                }
                let arrive = clock[v] + leg;
                let mut f = finish.clone();
                f[v] = if times.return_to_start {
                    arrive + times.back(v, w)
                } else {
                    arrive
                };
                if t_max.is_some_and(|limit| f[v] > limit) {
                    continue;
                }
                let increase = j_of(&f) - current;
                if best.is_some_and(|(b, ..)| increase >= b) {
                    continue;
                }
                if reserve.as_ref().is_some_and(|r| !r.allows(v, w)) {
                    continue;
                }
                best = Some((increase, v, oi, arrive));
            }
        }
        let Some((_, v, oi, arrive)) = best else {
            return Err(open);
        };
        orders[v].push(open.remove(oi));
        clock[v] = arrive;
    }
    Ok(orders
        .iter()
        .enumerate()
        .map(|(v, o)| times.column(v, o))
        .collect())
}

/// The vehicles still without a waypoint and the open waypoints each may take alone.
struct Reserve {
    unused: Vec<usize>,
    /// Per unused vehicle (same order), the open waypoints it may serve within t_max.
    options: Vec<Vec<usize>>,
    /// Waypoint index -> the unused vehicle (position in `unused`) it is matched to now.
    matched_to: Vec<Option<usize>>,
    nw: usize,
}

impl Reserve {
    fn new(times: &Times, t_max: Option<f64>, orders: &[Vec<usize>], open: &[usize]) -> Self {
        let unused: Vec<usize> = (0..orders.len())
            .filter(|&v| orders[v].is_empty())
            .collect();
        let alone = |v: usize, w: usize| {
            let go = times.from_start(v, w);
            let back = if times.return_to_start {
                times.back(v, w)
            } else {
                0.0
            };
            times.can_serve(v, w) && go.is_finite() && t_max.is_none_or(|t| go + back <= t)
        };
        let options: Vec<Vec<usize>> = unused
            .iter()
            .map(|&v| open.iter().copied().filter(|&w| alone(v, w)).collect())
            .collect();
        let nw = times.waypoints();
        let mut matched_to = vec![None; nw];
        for (i, m) in matching::maximum(&options, nw).into_iter().enumerate() {
            if let Some(w) = m {
                matched_to[w] = Some(i);
            }
        }
        Self {
            unused,
            options,
            matched_to,
            nw,
        }
    }

    /// Can the other unused vehicles still each get a distinct open waypoint once v takes w?
    fn allows(&self, v: usize, w: usize) -> bool {
        let me = self.unused.iter().position(|&u| u == v);
        match self.matched_to[w] {
            // Nobody else needs w in the current matching: it still works without it.
            None => true,
            Some(i) if Some(i) == me => true,
            Some(_) => {
                let rest: Vec<Vec<usize>> = self
                    .options
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| Some(i) != me)
                    .map(|(_, o)| o.iter().copied().filter(|&x| x != w).collect())
                    .collect();
                matching::is_perfect(&rest, self.nw)
            }
        }
    }
}
