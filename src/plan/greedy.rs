//! The paper's comparison heuristic: repeatedly give the (vehicle, waypoint) pair with the
//! smallest increase of J to that vehicle, which then sits at that waypoint; stop when every
//! waypoint is taken. Respects capabilities, reachability, `n_max` and `t_max`.
//!
//! With `every_vehicle_used` (not in the paper), once as many waypoints remain as vehicles
//! without one, only those vehicles are considered, so the constraint holds when it can.

use super::costs::Column;
use super::Times;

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
        let unused: Vec<usize> = (0..nv).filter(|&v| orders[v].is_empty()).collect();
        let restrict = every_vehicle_used && open.len() <= unused.len();
        let finish: Vec<f64> = (0..nv)
            .map(|v| finish_of(v, &orders[v], clock[v]))
            .collect();
        let current = j_of(&finish);
        let mut best: Option<(f64, usize, usize, f64)> = None;
        for v in 0..nv {
            if orders[v].len() >= n_max || (restrict && !orders[v].is_empty()) {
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
                if best.is_none_or(|(b, ..)| increase < b) {
                    best = Some((increase, v, oi, arrive));
                }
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
