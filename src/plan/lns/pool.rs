//! The route pool and the set-partitioning polish: every distinct route of every candidate the
//! search accepts is kept (one per vehicle and waypoint set, the fastest order met; with timing
//! constraints one per order, since the order decides the timing), and the allocation MILP of
//! `alloc` (the seed's own model: one column per route, each vehicle picks one, each waypoint
//! covered once, t̄ rows, timing) is solved over the pool, warm-started with the best allocation,
//! so it can combine routes met in different solutions. Its result is a valid allocation no
//! worse than the incumbent; its LP bound says nothing about the whole problem.

use std::collections::HashMap;

use super::super::alloc::{self, AllocationModel, Incumbent};
use super::super::costs::Column;
use super::super::timing;
use super::instance::Instance;
use super::solution::{column, Solution};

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

    /// Adds the routes of `sol` (only those it changed unless `all`).
    pub fn add_solution(&mut self, inst: &Instance, sol: &Solution, all: bool) {
        for v in 0..inst.nv {
            if !sol.routes[v].is_empty() && (all || sol.touched[v]) {
                self.add(inst, v, &sol.routes[v], sol.travel[v]);
            }
        }
        if self.columns.len() > self.capacity {
            self.evict(inst, sol);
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

    /// The MILP over the pool, starting from `best`: the routes of the allocation it finds (no
    /// worse than `best`), or `None` when HiGHS returns nothing usable in time.
    pub fn polish(
        &mut self,
        inst: &Instance,
        best: &Solution,
        time_limit_s: f64,
        mip_gap: f64,
    ) -> Option<Vec<Vec<usize>>> {
        if !best.feasible {
            return None;
        }
        let choice: Vec<Option<usize>> = (0..inst.nv)
            .map(|v| {
                (!best.routes[v].is_empty())
                    .then(|| self.add(inst, v, &best.routes[v], best.travel[v]))
            })
            .collect();
        let routes: Vec<Column> = choice
            .iter()
            .enumerate()
            .map(|(v, c)| match c {
                Some(j) => self.columns[*j].clone(),
                None => column(inst, v, &[]),
            })
            .collect();
        let schedule = timing::schedule(&routes, inst.rows, inst.wait, &[]).ok()?;
        let incumbent = Incumbent {
            objective: inst.objective(&schedule.finish),
            choice,
            schedule,
        };
        let model = AllocationModel {
            columns: &self.columns,
            vehicles: inst.nv,
            waypoints: inst.nw,
            alpha: inst.alpha,
            every_vehicle_used: inst.every_vehicle_used,
            mip_gap,
            time_limit_s,
            incumbent: Some(incumbent),
            timing: inst.rows,
            wait: inst.wait,
            min_start: &[],
            exclude: &[],
        };
        self.fresh = 0;
        let allocation = alloc::solve(&model).ok()?;
        Some(
            allocation
                .chosen
                .iter()
                .map(|c| c.map_or_else(Vec::new, |j| self.columns[j].waypoints.clone()))
                .collect(),
        )
    }
}
