//! A valid lower bound of J for any allocation, cheap enough for every plan, so that the
//! large-scale search can say how far from optimal it might be (and stop when it meets it).
//!
//! With f_p the finish times, J = m + alpha / N_V * s for m = max f_p and s = sum f_p, and:
//! - m >= L1 = max over waypoints of the fastest capable vehicle's time to it (and back with
//!   `return_to_start`): someone has to fly there;
//! - s >= S = the minimum spanning tree over the waypoints plus one root for all starts (legs
//!   between key points, shortest-path lengths) divided by the fastest speed: the legs flown
//!   connect every waypoint to some start, so their total length is at least that tree;
//! - m >= s / N_V and s >= m.
//!
//! Hence m >= m0 = max(L1, S / N_V), s >= max(S, m0) and J >= m0 + alpha / N_V * max(S, m0).
//! Waiting (timing), n_max, t_max and every_vehicle_used only raise the optimum. The pooled
//! MMKP's LP is not a bound (its columns are a sample), so it is never reported as one.

use crate::plan::Times;

/// The bound above for `times`' scenario with weight `alpha`.
pub fn lower_bound(times: &Times, alpha: f64) -> f64 {
    let nv = times.vehicles();
    let nw = times.waypoints();
    if nw == 0 || nv == 0 {
        return 0.0;
    }
    let longest_single = (0..nw).map(|w| times.fastest_trip(w)).fold(0.0, f64::max);
    let fastest = (0..nv).map(|v| times.speed(v)).fold(0.0, f64::max);
    let spanning = spanning_length(times) / fastest;
    if !(longest_single.is_finite() && spanning.is_finite()) {
        return 0.0;
    }
    let m0 = longest_single.max(spanning / nv as f64);
    m0 + alpha / nv as f64 * spanning.max(m0)
}

/// Prim's tree over the waypoints and one root standing for every start (lengths, not times).
fn spanning_length(times: &Times) -> f64 {
    let nv = times.vehicles();
    let nw = times.waypoints();
    let length = |a: usize, b: usize| times.table.length(times.wkey(a), times.wkey(b));
    // Distance of each waypoint to the tree, which starts as the root alone.
    let mut to_tree: Vec<f64> = (0..nw)
        .map(|w| {
            (0..nv)
                .map(|v| times.table.length(v, times.wkey(w)))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mut in_tree = vec![false; nw];
    let mut total = 0.0;
    for _ in 0..nw {
        let Some(next) = (0..nw)
            .filter(|&w| !in_tree[w])
            .min_by(|&a, &b| to_tree[a].total_cmp(&to_tree[b]))
        else {
            break;
        };
        in_tree[next] = true;
        total += to_tree[next];
        for w in 0..nw {
            if !in_tree[w] {
                to_tree[w] = to_tree[w].min(length(next, w));
            }
        }
    }
    total
}
