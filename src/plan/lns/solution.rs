//! One allocation as the search holds it: an order per vehicle, its travel and finish times,
//! the waypoints not placed yet, and its score.
//!
//! J = max f_p + alpha / N_V * sum f_p is flat wherever a change misses the longest route,
//! so the search compares by `score` = J + TIE_WEIGHT * (mean of f_p^q)^(1/q) (which also
//! shortens the other routes, the longer ones most, making room for the longest one's
//! waypoints) plus a penalty per unplaced waypoint, unused vehicle (with every_vehicle_used)
//! or unmet timing constraint.
//! Finish times are the travel times, or with timing constraints the earliest schedule of
//! `timing::schedule` (the same function that times the final plan).

use super::instance::Instance;
use crate::plan::exact::costs::Column;
use crate::plan::schedule::timing;

/// Weight of the tie-breaking term in the score: breaks J's ties without trading J away.
pub const TIE_WEIGHT: f64 = 1e-3;

/// The power mean (sum f^q / N)^(1/q) from the sum of powers: with q above 1 it weighs the
/// longer routes more (towards the max), so shortening the second-longest route counts when
/// the longest cannot move.
pub fn power_mean(sum_q: f64, n: usize, q: f64) -> f64 {
    (sum_q / n.max(1) as f64).powf(1.0 / q)
}

#[derive(Debug, Clone)]
pub struct Solution {
    pub routes: Vec<Vec<usize>>,
    pub travel: Vec<f64>,
    pub finish: Vec<f64>,
    /// Waypoints in no route (only while repairing, or when nothing could take them).
    pub unassigned: Vec<usize>,
    /// J of the finish times (meaningful when `feasible`).
    pub objective: f64,
    pub score: f64,
    pub feasible: bool,
    /// Routes changed since the last evaluation (for the pool and local search).
    pub touched: Vec<bool>,
}

impl Solution {
    pub fn empty(inst: &Instance) -> Self {
        Self {
            routes: vec![Vec::new(); inst.nv],
            travel: vec![0.0; inst.nv],
            finish: vec![0.0; inst.nv],
            unassigned: Vec::new(),
            objective: 0.0,
            score: 0.0,
            feasible: false,
            touched: vec![true; inst.nv],
        }
    }

    pub fn from_routes(inst: &Instance, routes: Vec<Vec<usize>>) -> Self {
        let mut s = Self::empty(inst);
        s.routes = routes;
        for v in 0..inst.nv {
            s.refresh(inst, v);
        }
        s.evaluate(inst);
        s
    }

    /// Recomputes route v's travel time after a change.
    pub fn refresh(&mut self, inst: &Instance, v: usize) {
        self.travel[v] = inst.travel(v, &self.routes[v]);
        self.touched[v] = true;
    }

    /// The route with the largest finish time.
    pub fn critical(&self) -> usize {
        (0..self.finish.len())
            .max_by(|&a, &b| self.finish[a].total_cmp(&self.finish[b]))
            .unwrap_or(0)
    }

    /// Finish times, J and score from the current travel times.
    pub fn evaluate(&mut self, inst: &Instance) {
        let mut broken = 0usize;
        if inst.rows.is_empty() {
            self.finish.clone_from(&self.travel);
        } else {
            match timing::schedule(&self.columns(inst), inst.rows, inst.wait, &[]) {
                Ok(s) => self.finish = s.finish,
                Err(u) => {
                    self.finish.clone_from(&self.travel);
                    broken = u.constraints.len().max(1);
                }
            }
        }
        let unused = if inst.every_vehicle_used {
            self.routes.iter().filter(|r| r.is_empty()).count()
        } else {
            0
        };
        let faults = self.unassigned.len() + unused + broken;
        self.objective = inst.objective(&self.finish);
        let q = inst.tie_q;
        let sum_q: f64 = self.finish.iter().map(|f| f.powf(q)).sum();
        let tie = power_mean(sum_q, inst.nv, q);
        self.score = self.objective + TIE_WEIGHT * tie + inst.penalty * faults as f64;
        self.feasible = faults == 0;
    }

    /// Each route as a column (order, arrivals without waiting, travel time).
    pub fn columns(&self, inst: &Instance) -> Vec<Column> {
        (0..inst.nv)
            .map(|v| column(inst, v, &self.routes[v]))
            .collect()
    }

    /// Is `self` better than `other` (score first, then J, by more than round-off)?
    pub fn better_than(&self, other: &Solution) -> bool {
        self.score < other.score - 1e-9 * other.score.abs().max(1.0)
    }
}

/// The column of vehicle v flying `route`.
pub fn column(inst: &Instance, v: usize, route: &[usize]) -> Column {
    let mut t = 0.0;
    let mut prev = v;
    let mut arrivals = Vec::with_capacity(route.len());
    for &w in route {
        t += inst.d(prev, inst.key(w)) * inst.inv_speed[v];
        arrivals.push(t);
        prev = inst.key(w);
    }
    Column {
        vehicle: v,
        waypoints: route.to_vec(),
        arrivals,
        cost: inst.travel(v, route),
    }
}
