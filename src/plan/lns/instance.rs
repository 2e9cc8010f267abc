//! The search's view of a scenario: dense shortest-path lengths between key points (vehicle
//! starts, then waypoints), per-vehicle speeds, who may serve what, and the limits. Times are
//! lengths over the vehicle's speed, so route lengths can be reasoned about in metres and scaled
//! once per vehicle.

use crate::plan::schedule::timing::TimingRow;
use crate::plan::Times;
use crate::scenario::{PlannerConfig, WaitMode};

/// "No next key": the end of an open path (the vehicle stays at its last waypoint).
pub const END: usize = usize::MAX;

pub struct Instance<'a> {
    pub nv: usize,
    pub nw: usize,
    nk: usize,
    /// `len[a * nk + b]`: shortest path length between keys a and b.
    len: Vec<f64>,
    pub inv_speed: Vec<f64>,
    /// `can[v * nw + w]`: vehicle v may serve w, reaches it, and can visit it alone within t_max.
    can: Vec<bool>,
    /// Vehicles that may serve each waypoint.
    pub capable: Vec<Vec<usize>>,
    pub ret: bool,
    pub alpha: f64,
    pub n_max: usize,
    /// Largest travel time of one route (`f64::INFINITY` without t_max).
    pub t_max: f64,
    pub every_vehicle_used: bool,
    pub rows: &'a [TimingRow],
    pub wait: WaitMode,
    /// For each waypoint, the other waypoints nearest first (related removals).
    pub near: Vec<Vec<u32>>,
    /// What one unplaced waypoint or broken constraint costs in the search's score: more than
    /// any complete allocation's J.
    pub penalty: f64,
    /// Exponent of the score's tie-breaking power mean (`Settings::tie_power`).
    pub tie_q: f64,
}

impl<'a> Instance<'a> {
    pub fn new(times: &Times, rows: &'a [TimingRow], planner: &PlannerConfig, tie_q: f64) -> Self {
        let (nv, nw) = (times.vehicles(), times.waypoints());
        let nk = nv + nw;
        let mut len = vec![0.0; nk * nk];
        for a in 0..nk {
            for b in 0..nk {
                len[a * nk + b] = times.table.length(a, b);
            }
        }
        let inv_speed: Vec<f64> = (0..nv).map(|v| 1.0 / times.speed(v)).collect();
        let t_max = planner.t_max.unwrap_or(f64::INFINITY);
        let ret = times.return_to_start;
        let mut can = vec![false; nv * nw];
        let mut capable = vec![Vec::new(); nw];
        for v in 0..nv {
            for (w, list) in capable.iter_mut().enumerate() {
                let go = len[v * nk + nv + w] * inv_speed[v];
                let back = if ret {
                    len[(nv + w) * nk + v] * inv_speed[v]
                } else {
                    0.0
                };
                if times.can_serve(v, w) && go.is_finite() && go + back <= t_max {
                    can[v * nw + w] = true;
                    list.push(v);
                }
            }
        }
        let near = (0..nw)
            .map(|a| {
                let mut others: Vec<u32> = (0..nw).filter(|&b| b != a).map(|b| b as u32).collect();
                others.sort_by(|&x, &y| {
                    len[(nv + a) * nk + nv + x as usize]
                        .total_cmp(&len[(nv + a) * nk + nv + y as usize])
                });
                others
            })
            .collect();
        // Any complete allocation costs less than everything flown one by one and back.
        let worst: f64 = (0..nw)
            .map(|w| {
                capable[w]
                    .iter()
                    .map(|&v| (len[v * nk + nv + w] + len[(nv + w) * nk + v]) * inv_speed[v])
                    .fold(0.0, f64::max)
            })
            .sum();
        let gaps: f64 = rows
            .iter()
            .map(|r| r.gap.abs() + r.max_gap.map_or(0.0, f64::abs))
            .sum();
        Self {
            nv,
            nw,
            nk,
            len,
            inv_speed,
            can,
            capable,
            ret,
            alpha: planner.alpha,
            n_max: planner.n_max.unwrap_or(nw).max(1),
            t_max,
            every_vehicle_used: planner.every_vehicle_used,
            rows,
            wait: planner.wait,
            near,
            penalty: 10.0 * (1.0 + planner.alpha) * (worst + gaps + 1.0),
            tie_q,
        }
    }

    /// The key of waypoint w.
    pub fn key(&self, w: usize) -> usize {
        self.nv + w
    }

    /// Where vehicle v's path ends after its last waypoint.
    pub fn end(&self, v: usize) -> usize {
        if self.ret {
            v
        } else {
            END
        }
    }

    /// Length between keys; 0 into [`END`].
    pub fn d(&self, a: usize, b: usize) -> f64 {
        if b == END || a == END {
            0.0
        } else {
            self.len[a * self.nk + b]
        }
    }

    pub fn can(&self, v: usize, w: usize) -> bool {
        self.can[v * self.nw + w]
    }

    /// Length of vehicle v's path over `route` (with the way back when returning).
    pub fn route_length(&self, v: usize, route: &[usize]) -> f64 {
        let Some(&last) = route.last() else {
            return 0.0;
        };
        let mut prev = v;
        let mut total = 0.0;
        for &w in route {
            total += self.d(prev, self.key(w));
            prev = self.key(w);
        }
        total + self.d(self.key(last), self.end(v))
    }

    /// Travel time of vehicle v over `route`.
    pub fn travel(&self, v: usize, route: &[usize]) -> f64 {
        self.route_length(v, route) * self.inv_speed[v]
    }

    /// The key before position `i` of vehicle v's route (its start at 0).
    pub fn before(&self, v: usize, route: &[usize], i: usize) -> usize {
        if i == 0 {
            v
        } else {
            self.key(route[i - 1])
        }
    }

    /// The key at position `i` of vehicle v's route, or where it ends after the last one.
    pub fn at(&self, v: usize, route: &[usize], i: usize) -> usize {
        if i == route.len() {
            self.end(v)
        } else {
            self.key(route[i])
        }
    }

    /// The cheapest place to insert w into vehicle v's route (extra length, position), within
    /// n_max and t_max; `None` when v may not take it.
    pub fn best_insertion(
        &self,
        v: usize,
        route: &[usize],
        travel: f64,
        w: usize,
    ) -> Option<(f64, usize)> {
        if !self.can(v, w) || route.len() >= self.n_max {
            return None;
        }
        let k = self.key(w);
        let mut best: Option<(f64, usize)> = None;
        for i in 0..=route.len() {
            let (a, b) = (self.before(v, route, i), self.at(v, route, i));
            let extra = self.d(a, k) + self.d(k, b) - self.d(a, b);
            if best.is_none_or(|(e, _)| extra < e) {
                best = Some((extra, i));
            }
        }
        best.filter(|&(extra, _)| travel + extra * self.inv_speed[v] <= self.t_max * (1.0 + 1e-12))
    }

    /// What removing position i of vehicle v's route saves in length.
    pub fn removal_saving(&self, v: usize, route: &[usize], i: usize) -> f64 {
        let (a, b) = (self.before(v, route, i), self.at(v, route, i + 1));
        let k = self.key(route[i]);
        self.d(a, k) + self.d(k, b) - self.d(a, b)
    }

    /// J = max + alpha / N_V * sum of `finish`.
    pub fn objective(&self, finish: &[f64]) -> f64 {
        crate::plan::objective(finish, self.alpha)
    }
}
