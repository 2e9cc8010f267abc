//! The route pool and the set-partitioning polish: every distinct route of every candidate the
//! search accepts is kept (one per vehicle and waypoint set, the fastest order met; with timing
//! constraints one per order, since the order decides the timing), and the allocation MILP of
//! `alloc` (the seed's own model: one column per route, each vehicle picks one, each waypoint
//! covered once, t̄ rows, timing) is solved over the pool, warm-started with the best allocation,
//! so it can combine routes met in different solutions. Its result is a valid allocation no
//! worse than the incumbent; its LP bound says nothing about the whole problem.

use std::collections::HashMap;

use super::instance::Instance;
use super::solution::{column, Solution};
use crate::plan::exact::costs::Column;
use crate::plan::exact::milp::{self, AllocationModel, Incumbent};
use crate::plan::schedule::timing;

pub struct Pool {
    pub columns: Vec<Column>,
    index: HashMap<(usize, Vec<usize>), usize>,
    capacity: usize,
    /// Columns added since the last polish.
    pub fresh: usize,
    keep_orders: bool,
}

impl Pool {
    pub fn new(inst: &Instance, capacity: usize) -> Self {
        Self {
            columns: Vec::new(),
            index: HashMap::new(),
            capacity: capacity.max(2 * inst.nv),
            fresh: 0,
            keep_orders: !inst.rows.is_empty(),
        }
    }

    fn key(&self, v: usize, route: &[usize]) -> (usize, Vec<usize>) {
        let mut k = route.to_vec();
        if !self.keep_orders {
            k.sort_unstable();
        }
        (v, k)
    }

    /// Adds vehicle v's route (or a faster order of the same set); returns its index.
    pub fn add(&mut self, inst: &Instance, v: usize, route: &[usize], travel: f64) -> usize {
        let key = self.key(v, route);
        if let Some(&j) = self.index.get(&key) {
            if travel < self.columns[j].cost - 1e-9 {
                self.columns[j] = column(inst, v, route);
            }
            return j;
        }
        self.columns.push(column(inst, v, route));
        self.fresh += 1;
        let j = self.columns.len() - 1;
        self.index.insert(key, j);
        j
    }

    /// Adds the routes of `sol` no longer than `longest` (only those it changed unless `all`);
    /// `keep` survives an eviction.
    pub fn add_solution(
        &mut self,
        inst: &Instance,
        sol: &Solution,
        all: bool,
        longest: f64,
        keep: &Solution,
    ) {
        for v in 0..inst.nv {
            if !sol.routes[v].is_empty() && (all || sol.touched[v]) && sol.travel[v] <= longest {
                self.add(inst, v, &sol.routes[v], sol.travel[v]);
            }
        }
        if self.columns.len() > self.capacity {
            self.evict(inst, keep);
        }
    }

    /// Drops the older half of the pool, keeping `keep`'s routes.
    fn evict(&mut self, inst: &Instance, keep: &Solution) {
        let from = self.columns.len() - self.capacity / 2;
        let mut kept: Vec<Column> = self.columns.split_off(from);
        self.columns.clear();
        self.index.clear();
        self.columns.append(&mut kept);
        for (j, c) in self.columns.iter().enumerate() {
            let key = self.key(c.vehicle, &c.waypoints);
            self.index.insert(key, j);
        }
        for v in 0..inst.nv {
            if !keep.routes[v].is_empty() {
                self.add(inst, v, &keep.routes[v], keep.travel[v]);
            }
        }
    }

    /// The MILP over (part of) the pool, starting from `best`: the routes of the allocation it
    /// finds (no worse than `best`), or `None` when HiGHS returns nothing usable in time.
    pub fn polish(
        &mut self,
        inst: &Instance,
        best: &Solution,
        focus: Focus,
        time_limit_s: f64,
        mip_gap: f64,
    ) -> Option<Vec<Vec<usize>>> {
        if !best.feasible {
            return None;
        }
        let incumbent: Vec<Option<usize>> = (0..inst.nv)
            .map(|v| {
                (!best.routes[v].is_empty())
                    .then(|| self.add(inst, v, &best.routes[v], best.travel[v]))
            })
            .collect();
        self.fresh = 0;
        // With timing constraints the waits couple every route: only the whole problem.
        let vehicles = match focus {
            Focus::Around(center) if inst.rows.is_empty() => neighbourhood(inst, best, center),
            _ => (0..inst.nv).collect(),
        };
        let sub = SubProblem::new(inst, best, &vehicles);
        let mut chosen: Vec<usize> = sub.vehicles.iter().filter_map(|&v| incumbent[v]).collect();
        let mut nonzeros: usize = chosen
            .iter()
            .map(|&j| self.columns[j].waypoints.len())
            .sum();
        // The newest columns first (they come from the search's latest, best region), within
        // the size HiGHS handles in its time limit.
        for j in (0..self.columns.len()).rev() {
            let c = &self.columns[j];
            if nonzeros >= POLISH_NONZEROS {
                break;
            }
            if incumbent.contains(&Some(j)) || !sub.admits(c) {
                continue;
            }
            nonzeros += c.waypoints.len();
            chosen.push(j);
        }
        let local: Vec<Column> = chosen
            .iter()
            .map(|&j| sub.localise(&self.columns[j]))
            .collect();
        let routes = sub.solve(
            inst,
            best,
            &local,
            &incumbent,
            &chosen,
            time_limit_s,
            mip_gap,
        )?;
        Some(drop_duplicates(inst, routes))
    }
}

/// Which part of the problem a polish re-solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Focus {
    /// Every vehicle and waypoint.
    Full,
    /// The routes around this vehicle's (the longest) route.
    Around(usize),
}

/// Most matrix entries (waypoints over the columns) handed to HiGHS in one polish: beyond
/// this its root node alone overran a one-second limit on the mTSPLib cases.
const POLISH_NONZEROS: usize = 15_000;
/// Most branch-and-bound nodes of one polish (with the time limit as a second bound): it
/// keeps an iteration-bounded search reproducible and short.
const POLISH_NODES: u64 = 200;
/// Routes in a focused polish besides the centre.
const NEIGHBOUR_ROUTES: usize = 4;
/// Nearest waypoints looked at per waypoint of the centre route when ranking neighbours.
const NEIGHBOUR_SCAN: usize = 8;

/// The centre route and the routes holding most of its waypoints' nearest neighbours.
fn neighbourhood(inst: &Instance, best: &Solution, center: usize) -> Vec<usize> {
    let mut owner = vec![usize::MAX; inst.nw];
    for (v, r) in best.routes.iter().enumerate() {
        for &w in r {
            owner[w] = v;
        }
    }
    let mut votes = vec![0usize; inst.nv];
    for &w in &best.routes[center] {
        for &n in inst.near[w].iter().take(NEIGHBOUR_SCAN) {
            let v = owner[n as usize];
            if v != usize::MAX && v != center {
                votes[v] += 1;
            }
        }
    }
    let mut others: Vec<usize> = (0..inst.nv)
        .filter(|&v| v != center && votes[v] > 0)
        .collect();
    others.sort_by_key(|&v| (std::cmp::Reverse(votes[v]), v));
    let mut chosen = vec![center];
    chosen.extend(others.into_iter().take(NEIGHBOUR_ROUTES));
    chosen.sort_unstable();
    chosen
}

/// A set of vehicles and their waypoints, re-indexed for the MILP, with what the rest of the
/// best solution contributes to J.
struct SubProblem {
    vehicles: Vec<usize>,
    /// Vehicle -> local index.
    vehicle_at: Vec<Option<usize>>,
    /// Waypoint -> local index.
    waypoint_at: Vec<Option<usize>>,
    waypoints: Vec<usize>,
    rest_max: f64,
}

impl SubProblem {
    fn new(inst: &Instance, best: &Solution, vehicles: &[usize]) -> Self {
        let mut vehicle_at = vec![None; inst.nv];
        let mut waypoint_at = vec![None; inst.nw];
        let mut waypoints = Vec::new();
        for (k, &v) in vehicles.iter().enumerate() {
            vehicle_at[v] = Some(k);
            for &w in &best.routes[v] {
                waypoint_at[w] = Some(waypoints.len());
                waypoints.push(w);
            }
        }
        let rest_max = (0..inst.nv)
            .filter(|&v| vehicle_at[v].is_none())
            .map(|v| best.finish[v])
            .fold(0.0, f64::max);
        Self {
            vehicles: vehicles.to_vec(),
            vehicle_at,
            waypoint_at,
            waypoints,
            rest_max,
        }
    }

    /// A column of one of the sub-problem's vehicles over its waypoints only.
    fn admits(&self, c: &Column) -> bool {
        self.vehicle_at[c.vehicle].is_some()
            && c.waypoints.iter().all(|&w| self.waypoint_at[w].is_some())
    }

    fn localise(&self, c: &Column) -> Column {
        Column {
            vehicle: self.vehicle_at[c.vehicle].unwrap_or(0),
            waypoints: c
                .waypoints
                .iter()
                .map(|&w| self.waypoint_at[w].unwrap_or(0))
                .collect(),
            arrivals: c.arrivals.clone(),
            cost: c.cost,
        }
    }

    /// Solves the sub-problem's MILP over `local` (pool indices `chosen`), warm-started with
    /// the incumbent; the whole solution's routes with the sub-problem's replaced.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &self,
        inst: &Instance,
        best: &Solution,
        local: &[Column],
        incumbent: &[Option<usize>],
        chosen: &[usize],
        time_limit_s: f64,
        mip_gap: f64,
    ) -> Option<Vec<Vec<usize>>> {
        let at = |j: usize| chosen.iter().position(|&x| x == j);
        let choice: Vec<Option<usize>> = self
            .vehicles
            .iter()
            .map(|&v| incumbent[v].and_then(at))
            .collect();
        let routes: Vec<Column> = choice
            .iter()
            .enumerate()
            .map(|(k, c)| match c {
                Some(j) => local[*j].clone(),
                None => Column {
                    vehicle: k,
                    waypoints: Vec::new(),
                    arrivals: Vec::new(),
                    cost: 0.0,
                },
            })
            .collect();
        // Timing rows are global: only the full problem carries them (its indices are global).
        let rows: &[timing::TimingRow] = if self.vehicles.len() == inst.nv {
            inst.rows
        } else {
            &[]
        };
        let schedule = timing::schedule(&routes, rows, inst.wait, &[]).ok()?;
        let nv = inst.nv as f64;
        let sum: f64 = schedule.finish.iter().sum();
        let max = schedule
            .finish
            .iter()
            .copied()
            .fold(self.rest_max, f64::max);
        let model = AllocationModel {
            columns: local,
            vehicles: self.vehicles.len(),
            waypoints: self.waypoints.len(),
            // The weight of the sum stays alpha / N_V of the whole fleet.
            alpha: inst.alpha * self.vehicles.len() as f64 / nv,
            every_vehicle_used: inst.every_vehicle_used,
            mip_gap,
            time_limit_s,
            incumbent: Some(Incumbent {
                objective: max + inst.alpha / nv * sum,
                choice,
                schedule,
            }),
            timing: rows,
            wait: inst.wait,
            min_start: &[],
            exclude: &[],
            covering: rows.is_empty(),
            tbar_floor: self.rest_max,
            max_nodes: Some(POLISH_NODES),
        };
        let allocation = milp::solve(&model).ok()?;
        let mut out = best.routes.clone();
        for (k, c) in allocation.chosen.iter().enumerate() {
            out[self.vehicles[k]] = c.map_or_else(Vec::new, |j| {
                local[j]
                    .waypoints
                    .iter()
                    .map(|&w| self.waypoints[w])
                    .collect()
            });
        }
        Some(out)
    }
}

/// Keeps each waypoint of a covering in one route: where keeping it leaves the longest of the
/// routes involved shortest (dropping a waypoint never lengthens a route, by the triangle
/// inequality of shortest paths). A route's last waypoint is kept with every_vehicle_used.
fn drop_duplicates(inst: &Instance, mut routes: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    let mut holders: Vec<Vec<usize>> = vec![Vec::new(); inst.nw];
    for (v, r) in routes.iter().enumerate() {
        for &w in r {
            holders[w].push(v);
        }
    }
    for (w, hs) in holders.iter().enumerate().filter(|(_, hs)| hs.len() > 1) {
        let without = |routes: &[Vec<usize>], v: usize| {
            let r: Vec<usize> = routes[v].iter().copied().filter(|&x| x != w).collect();
            r
        };
        let mut best: Option<(f64, usize)> = None;
        for &keeper in hs {
            let mut worst = inst.travel(keeper, &routes[keeper]);
            let mut empties = false;
            for &v in hs.iter().filter(|&&v| v != keeper) {
                let r = without(&routes, v);
                empties |= r.is_empty() && inst.every_vehicle_used;
                worst = worst.max(inst.travel(v, &r));
            }
            if !empties && best.is_none_or(|(b, _)| worst < b) {
                best = Some((worst, keeper));
            }
        }
        let keeper = best.map_or(hs[0], |(_, k)| k);
        for &v in hs.iter().filter(|&&v| v != keeper) {
            routes[v] = without(&routes, v);
        }
    }
    routes
}
