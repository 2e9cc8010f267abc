//! How many columns the exact engine would enumerate, before enumerating any: per vehicle the
//! sum of C(k, i) for i = 1..=min(n_max, k), where k is the number of waypoints the vehicle
//! can serve and reach. With `t_max`, waypoints that the vehicle cannot visit alone within it
//! are left out of k (any column with them is pruned anyway), so the count stays a safe upper
//! bound of what the enumeration produces; the enumeration itself is also capped
//! (`costs::StateBudget`), so a bound that is loose under t_max costs time, never memory.

use crate::plan::Times;

/// Bytes one column costs on the exact path, from its enumeration to the solved MILP (the DP
/// states, the `Column`, HiGHS's copy of its matrix entries and presolve). Measured with
/// `mavfleet bench --scale` (peak resident memory over columns, ARCHITECTURE.md).
pub const BYTES_PER_COLUMN: f64 = 1000.0;

/// Columns the exact engine enumerates and solves to optimality per second of time limit,
/// roughly (release build, this project's 2-core Xeon: 6,141 columns of a 3-vehicle sub-team
/// took 23 to 79 ms, 12,285 did not finish in 50 ms). A replan's sub-team uses the exact
/// engine only for as many columns as its share of the budget allows; beyond, the search,
/// which keeps its time limit.
pub const EXACT_COLUMNS_PER_S: f64 = 1e5;

/// The estimate for one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnEstimate {
    /// Upper bound of each vehicle's columns (f64: the count can pass any integer type).
    pub per_vehicle: Vec<f64>,
    /// Candidate waypoints per vehicle (capable, reachable, within t_max alone).
    pub candidates: Vec<usize>,
    /// Sum over the vehicles.
    pub total: f64,
}

impl ColumnEstimate {
    /// The memory the exact path would need for these columns.
    pub fn bytes(&self) -> f64 {
        self.total * BYTES_PER_COLUMN
    }

    /// The vehicle with the most candidates, and how many.
    pub fn widest(&self) -> (usize, usize) {
        self.candidates
            .iter()
            .copied()
            .enumerate()
            .max_by_key(|&(v, k)| (k, std::cmp::Reverse(v)))
            .unwrap_or((0, 0))
    }
}

/// Sum of C(k, i) for i = 1..=n, in floating point (saturates at infinity, never overflows).
pub fn subsets_up_to(k: usize, n: usize) -> f64 {
    let mut term = 1.0f64;
    let mut sum = 0.0;
    for i in 1..=n.min(k) {
        term *= (k - i + 1) as f64 / i as f64;
        sum += term;
    }
    sum
}

/// The column-count estimate of the exact engine for `times`' scenario.
pub fn estimate(times: &Times, n_max: usize, t_max: Option<f64>) -> ColumnEstimate {
    let nv = times.vehicles();
    let candidates: Vec<usize> = (0..nv)
        .map(|v| {
            times
                .candidates(v)
                .into_iter()
                .filter(|&w| {
                    let alone = times.from_start(v, w)
                        + if times.return_to_start {
                            times.back(v, w)
                        } else {
                            0.0
                        };
                    t_max.is_none_or(|limit| alone <= limit)
                })
                .count()
        })
        .collect();
    let per_vehicle: Vec<f64> = candidates
        .iter()
        .map(|&k| subsets_up_to(k, n_max))
        .collect();
    ColumnEstimate {
        total: per_vehicle.iter().sum(),
        per_vehicle,
        candidates,
    }
}

/// Graph nodes one zone vertex becomes once the zone is inflated by the margin (the corner's
/// arc points and, for a non-convex zone, its edge rectangles' corners): an upper estimate.
const NODES_PER_VERTEX: f64 = 3.0;
/// Obstacle edges one zone vertex becomes (its edge, the edge rectangle, the corner fan).
const EDGES_PER_VERTEX: f64 = 8.0;
/// Elementary steps per second of the geometry work of [`geometry_steps`], measured with
/// `mavfleet bench --bridge` ("geometry estimate": 2.0e7 to 2.5e7 for star-shaped zones of 50
/// to 400 vertices on the project's 2-core machine) and rounded down, so the estimate errs
/// towards refusing.
pub const GEOMETRY_STEPS_PER_S: f64 = 1.5e7;

/// Elementary steps of the geometry every plan starts with (`plan::geometry`): the visibility
/// test of every pair of graph nodes (the `keys`, vehicle starts and waypoints, and the zones'
/// inflated corners) against the zone edges, then one dense Dijkstra per key.
pub fn geometry_steps(keys: usize, zone_vertices: usize) -> f64 {
    let v = zone_vertices as f64;
    let nodes = keys as f64 + NODES_PER_VERTEX * v;
    let edges = (EDGES_PER_VERTEX * v).max(1.0);
    nodes * nodes / 2.0 * edges + keys as f64 * nodes * nodes
}

/// Estimated seconds of that geometry on the project's machine.
pub fn geometry_seconds(keys: usize, zone_vertices: usize) -> f64 {
    geometry_steps(keys, zone_vertices) / GEOMETRY_STEPS_PER_S
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subset_counts_are_binomial_sums() {
        assert_eq!(subsets_up_to(6, 3), 6.0 + 15.0 + 20.0);
        assert_eq!(subsets_up_to(4, 10), 15.0);
        assert_eq!(subsets_up_to(0, 3), 0.0);
        assert!((subsets_up_to(30, 30) - (2f64.powi(30) - 1.0)).abs() < 1.0);
        assert!(subsets_up_to(200, 200) > 1e59);
        assert!(subsets_up_to(2000, 2000).is_infinite());
    }
}
