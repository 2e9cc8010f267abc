//! The allocation MILP (a multi-dimensional multiple-choice knapsack) on HiGHS: one binary per
//! (vehicle, combination) column plus each vehicle's empty option, each vehicle picks exactly
//! one, each waypoint is visited exactly once, and the objective is the paper's
//! J3 = t̄ + alpha / N_V * sum_j c_j x_j with t̄ bounding every chosen completion time.
//!
//! The paper writes the bound as one row t̄ >= c_j x_j per column. Because each vehicle picks
//! exactly one column and each waypoint is covered by exactly one, the rows
//! t̄ >= sum_{j of vehicle p} c_j x_j (one per vehicle) and t̄ >= sum_{j covering w} c_j x_j (one
//! per waypoint) have the same integer solutions and a much tighter LP relaxation (on the 6x12
//! scenario the root bound rises from 66% to 99% of the optimum); they are what is built here.
//!
//! Two exact reductions use a known feasible allocation (the greedy one) with objective U:
//! it is handed to HiGHS as a starting incumbent, and every column with
//! c_j * (1 + alpha / N_V) > U is left out, because any allocation using it has J > U.
//!
//! Timing constraints (the paper's Eqs. 5 to 10) add a start delay VT_p per vehicle and an
//! arrival time TOA_i per constrained waypoint (the time it is visited; without loiters the
//! vehicle leaves at once, so it is also the departure time the issue calls WT_i). With `WaitMode::StartDelay` TOA_i is tied to the
//! chosen column by the paper's big-M pair per (vehicle, waypoint):
//! |TOA_i - VT_p - sum_j t_ij x_j| <= M (1 - sum_{j of p visiting i} x_j).
//! With `WaitMode::Loiter` a loiter L_i at each constrained waypoint delays everything after it
//! on the same vehicle, so the tie is written per column (the arrival depends on which earlier
//! waypoints the column visits): |TOA_i - VT_p - sum_{m before i in j} L_m - t_ij| <= M (1 - x_j),
//! and the vehicle's share of the loiters, LP_pi >= L_i - M (1 - y_pi), enters its completion
//! time. The cost is J4 = t̄ + alpha / N_V (sum_j c_j x_j + sum_p VT_p + sum LP), with t̄ above
//! every vehicle's delay + completion + loiters. Every M is computed from the data: no schedule
//! that minimises J needs a time later than D = (K + 1) c_max + sum over constraints of their
//! |gap|, |max_gap| and fixed times (a longest path through at most K constraint edges and K + 1
//! stretches of one vehicle's route), so the variables are bounded by D and M follows from the
//! bounds of the terms it must cancel.
//!
//! This is the only module that names the `highs` crate.

use std::time::Instant;

use highs::{HighsModelStatus, RowProblem, Sense};

use crate::plan::exact::costs::Column;
use crate::plan::schedule::timing::{First, Schedule, TimingRow};
use crate::scenario::WaitMode;

/// Inputs of one solve: the columns and the sizes they index into.
pub struct AllocationModel<'a> {
    pub columns: &'a [Column],
    pub vehicles: usize,
    pub waypoints: usize,
    pub alpha: f64,
    pub every_vehicle_used: bool,
    pub mip_gap: f64,
    pub time_limit_s: f64,
    /// A feasible choice (column index or empty, per vehicle) to start from and prune with.
    pub incumbent: Option<Incumbent>,
    /// Timing constraints and how vehicles may wait for them; empty rows = none.
    pub timing: &'a [TimingRow],
    pub wait: WaitMode,
    /// Earliest start per vehicle (deconfliction delays); empty = 0 for all.
    pub min_start: &'a [f64],
    /// Allocations the solve must not return (loop A asks for the next best ones).
    pub exclude: &'a [Vec<Option<usize>>],
    /// Waypoints covered at least once instead of exactly once, without the per-waypoint t̄
    /// rows (which assume one cover). For the pool's polish without timing constraints: a
    /// waypoint covered twice is then dropped from one route, which never lengthens it.
    pub covering: bool,
    /// t̄ is at least this: the longest route outside the model when the pool's polish solves
    /// a sub-problem (0 otherwise).
    pub tbar_floor: f64,
    /// Most branch-and-bound nodes (a deterministic effort limit; `None` = no limit).
    pub max_nodes: Option<u64>,
}

/// A known feasible allocation with its schedule and objective.
#[derive(Debug, Clone)]
pub struct Incumbent {
    pub choice: Vec<Option<usize>>,
    pub schedule: Schedule,
    pub objective: f64,
}

/// What HiGHS reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveStatus {
    Optimal,
    /// Stopped at the time limit with a feasible (not proven optimal) allocation.
    TimeLimit,
}

/// A solved allocation: the chosen column per vehicle (`None` = empty option).
#[derive(Debug, Clone)]
pub struct Allocation {
    pub chosen: Vec<Option<usize>>,
    pub status: SolveStatus,
    pub objective: f64,
    /// Relative MIP gap at termination.
    pub gap: f64,
    /// Columns handed to HiGHS after pruning.
    pub columns_in_model: usize,
    pub solve_ms: f64,
}

/// Why no allocation came back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AllocError {
    #[error("no allocation satisfies the constraints")]
    Infeasible,
    #[error("HiGHS stopped without a usable solution ({0})")]
    Solver(String),
}

/// HiGHS's share of effort on primal heuristics in the pool's polish (its default is 0.05).
pub const POLISH_HEURISTIC_EFFORT: f64 = 0.3;

/// Builds the MILP and solves it with HiGHS.
pub fn solve(model: &AllocationModel) -> Result<Allocation, AllocError> {
    let started = Instant::now();
    let mut built = Built::new(model);
    let n_cols = built.pb.num_cols();
    let mut m = std::mem::take(&mut built.pb).optimise(Sense::Minimise);
    configure(&mut m, model);
    if let Some(inc) = &model.incumbent {
        // A rejected start only costs the head start; the solve itself is unaffected.
        let _ = m.try_set_solution(Some(&built.start_of(inc, n_cols, model)), None, None, None);
    }
    let solved = m
        .try_solve()
        .map_err(|s| AllocError::Solver(format!("{s:?}")))?;
    let status = match solved.status() {
        HighsModelStatus::Optimal => SolveStatus::Optimal,
        HighsModelStatus::Infeasible => return Err(AllocError::Infeasible),
        HighsModelStatus::ReachedTimeLimit => SolveStatus::TimeLimit,
        // Only the polish sets a node limit (HiGHS reports it as a solution limit); its result
        // is a feasible allocation like a time-limited one.
        HighsModelStatus::ReachedSolutionLimit | HighsModelStatus::ReachedIterationLimit => {
            SolveStatus::TimeLimit
        }
        other => return Err(AllocError::Solver(format!("{other:?}"))),
    };
    let chosen = built.chosen(solved.get_solution().columns(), model)?;
    Ok(Allocation {
        objective: solved.objective_value(),
        chosen,
        status,
        gap: solved.mip_gap(),
        columns_in_model: built.kept.len(),
        solve_ms: started.elapsed().as_secs_f64() * 1e3,
    })
}

/// The HiGHS options of one solve.
fn configure(m: &mut highs::Model, model: &AllocationModel) {
    m.make_quiet();
    m.set_option("mip_rel_gap", model.mip_gap);
    m.set_option("time_limit", model.time_limit_s);
    // One thread keeps results reproducible run to run.
    m.set_option("threads", 1);
    // We hand HiGHS a feasible start (the greedy allocation), so its feasibility-jump heuristic
    // only repeats that work; and distinct column costs leave little symmetry to detect.
    // Together these halve the solve on the 6x12 scenario (measured with `mavfleet bench`).
    if model.incumbent.is_some() {
        m.set_option("mip_heuristic_run_feasibility_jump", false);
    }
    m.set_option("mip_detect_symmetry", false);
    if model.covering {
        // The polish wants better allocations soon, not a proof: more primal heuristics.
        m.set_option("mip_heuristic_effort", POLISH_HEURISTIC_EFFORT);
    }
    if let Some(n) = model.max_nodes {
        m.set_option("mip_max_nodes", i32::try_from(n).unwrap_or(i32::MAX));
    }
}

/// The model as handed to HiGHS, with the variables its solution is read back through.
struct Built {
    pb: RowProblem,
    tbar: highs::Col,
    /// The columns left after pruning (indices into the model's columns), ascending.
    kept: Vec<usize>,
    /// x_j per kept column.
    xs: Vec<highs::Col>,
    /// Each vehicle's empty option (none when every vehicle must be used).
    empties: Vec<Option<highs::Col>>,
    timed: TimedVars,
}

impl Built {
    fn new(model: &AllocationModel) -> Self {
        let nv = model.vehicles as f64;
        let weight = model.alpha / nv;
        let upper = model.incumbent.as_ref().map(|inc| inc.objective);
        // Relative slack so rounding never prunes a column of an optimal allocation.
        let keep = |c: &Column| upper.is_none_or(|u| c.cost * (1.0 + weight) <= u * (1.0 + 1e-9));
        let kept: Vec<usize> = (0..model.columns.len())
            .filter(|&j| keep(&model.columns[j]))
            .collect();

        let mut pb = RowProblem::default();
        let tbar = pb.add_column(1.0, model.tbar_floor.max(0.0)..);
        let xs: Vec<_> = kept
            .iter()
            .map(|&j| pb.add_integer_column(weight * model.columns[j].cost, 0.0..=1.0))
            .collect();
        let empties: Vec<_> = (0..model.vehicles)
            .map(|_| (!model.every_vehicle_used).then(|| pb.add_integer_column(0.0, 0.0..=1.0)))
            .collect();

        let mut per_vehicle: Vec<Vec<(highs::Col, f64)>> = vec![Vec::new(); model.vehicles];
        let mut per_waypoint: Vec<Vec<(highs::Col, f64)>> = vec![Vec::new(); model.waypoints];
        for (&j, &x) in kept.iter().zip(&xs) {
            let c = &model.columns[j];
            per_vehicle[c.vehicle].push((x, c.cost));
            for &w in &c.waypoints {
                per_waypoint[w].push((x, c.cost));
            }
        }
        for (v, row) in per_vehicle.iter().enumerate() {
            let mut choose_one: Vec<(highs::Col, f64)> =
                row.iter().map(|&(x, _)| (x, 1.0)).collect();
            if let Some(e) = empties[v] {
                choose_one.push((e, 1.0));
            }
            pb.add_row(1.0..=1.0, choose_one);
        }
        for row in &per_waypoint {
            let times = if model.covering {
                1.0..=f64::INFINITY
            } else {
                1.0..=1.0
            };
            pb.add_row(times, row.iter().map(|&(x, _)| (x, 1.0)));
        }
        let timed = TimedVars::add(&mut pb, model, &kept, &xs, weight);
        for (v, row) in per_vehicle.iter().enumerate() {
            let bound = std::iter::once((tbar, 1.0))
                .chain(row.iter().map(|&(x, cost)| (x, -cost)))
                .chain(timed.waits_of(v).map(|c| (c, -1.0)));
            pb.add_row(0.0.., bound);
        }
        for row in per_waypoint.iter().filter(|_| !model.covering) {
            let bound = std::iter::once((tbar, 1.0)).chain(row.iter().map(|&(x, cost)| (x, -cost)));
            pb.add_row(0.0.., bound);
        }
        let mut built = Built {
            pb,
            tbar,
            kept,
            xs,
            empties,
            timed,
        };
        for choice in model.exclude {
            built.exclude(choice);
        }
        built
    }

    /// The variable of a vehicle's choice (column index or empty), when the model has it.
    fn var_of(&self, v: usize, choice: Option<usize>) -> Option<highs::Col> {
        match choice {
            Some(j) => self.kept.binary_search(&j).ok().map(|k| self.xs[k]),
            None => self.empties[v],
        }
    }

    /// A row that forbids `choice` (one choice per vehicle) as a whole.
    fn exclude(&mut self, choice: &[Option<usize>]) {
        let vars: Option<Vec<(highs::Col, f64)>> = choice
            .iter()
            .enumerate()
            .map(|(v, &c)| self.var_of(v, c).map(|x| (x, 1.0)))
            .collect();
        // A choice the model cannot express is excluded already.
        if let Some(vars) = vars.filter(|v| !v.is_empty()) {
            let most = vars.len() as f64 - 1.0;
            self.pb.add_row(..=most, vars);
        }
    }

    /// The incumbent as a starting solution of `n_cols` values.
    fn start_of(&self, inc: &Incumbent, n_cols: usize, model: &AllocationModel) -> Vec<f64> {
        let mut start = vec![0.0; n_cols];
        for (v, &choice) in inc.choice.iter().enumerate() {
            if let Some(x) = self.var_of(v, choice) {
                start[x.index()] = 1.0;
            }
        }
        start[self.tbar.index()] = inc.schedule.finish.iter().copied().fold(0.0, f64::max);
        self.timed.fill_start(&mut start, model, inc);
        start
    }

    /// The chosen column per vehicle in a solution, or an error when it covers too little
    /// (a time-limited solve without an incumbent has no integral solution to read).
    fn chosen(
        &self,
        values: &[f64],
        model: &AllocationModel,
    ) -> Result<Vec<Option<usize>>, AllocError> {
        let mut chosen = vec![None; model.vehicles];
        for (&j, x) in self.kept.iter().zip(&self.xs) {
            if values[x.index()] > 0.5 {
                chosen[model.columns[j].vehicle] = Some(j);
            }
        }
        let covered = chosen
            .iter()
            .flatten()
            .map(|&j| model.columns[j].waypoints.len())
            .sum::<usize>();
        if covered < model.waypoints {
            return Err(AllocError::Solver(
                "time limit reached before any allocation was found".into(),
            ));
        }
        Ok(chosen)
    }
}

/// The timing variables of the model (none without constraints).
struct TimedVars {
    /// VT_p per vehicle.
    delay: Vec<Option<highs::Col>>,
    /// TOA_i per constrained waypoint.
    toa: Vec<Option<highs::Col>>,
    /// L_i per constrained waypoint (loiter mode).
    loiter: Vec<Option<highs::Col>>,
    /// LP_pi: vehicle p's share of L_i, per vehicle.
    share: Vec<Vec<(usize, highs::Col)>>,
}

/// What the rows tying a waypoint's arrival time to the chosen column need: the model, its
/// kept columns and their variables, the horizon D, the longest kept column and J's weight.
struct Ties<'m> {
    model: &'m AllocationModel<'m>,
    kept: &'m [usize],
    xs: &'m [highs::Col],
    d: f64,
    c_max: f64,
    weight: f64,
}

impl Ties<'_> {
    /// Where `w` lies in kept column `k`.
    fn position(&self, k: usize, w: usize) -> (&Column, usize) {
        let c = &self.model.columns[self.kept[k]];
        (c, c.waypoints.iter().position(|&x| x == w).unwrap_or(0))
    }

    /// The paper's pair: TOA_w - VT_p - sum t_wj x_j within M (1 - y_pw), for the columns
    /// `ks` of vehicle p that visit `w`.
    fn start_delay(
        &self,
        pb: &mut RowProblem,
        w: usize,
        toa: highs::Col,
        vt: highs::Col,
        ks: &[usize],
    ) {
        let m = self.d + self.c_max;
        let arrival = |k: &usize| {
            let (c, pos) = self.position(*k, w);
            c.arrivals[pos]
        };
        let base = [(toa, 1.0), (vt, -1.0)];
        let up = base
            .iter()
            .copied()
            .chain(ks.iter().map(|k| (self.xs[*k], m - arrival(k))));
        pb.add_row(..=m, up);
        let down = base
            .iter()
            .copied()
            .chain(ks.iter().map(|k| (self.xs[*k], -m - arrival(k))));
        pb.add_row(-m.., down);
    }

    /// Per column: |TOA_w - VT_p - sum_{m before w in j} L_m - t_wj| <= M (1 - x_j).
    fn loiter(
        &self,
        pb: &mut RowProblem,
        w: usize,
        toa: highs::Col,
        vt: highs::Col,
        ks: &[usize],
        loiters: &[Option<highs::Col>],
    ) {
        for &k in ks {
            let (c, pos) = self.position(k, w);
            let earlier: Vec<highs::Col> = c.waypoints[..pos]
                .iter()
                .filter_map(|&e| loiters[e])
                .collect();
            let m = (earlier.len() as f64 + 1.0) * self.d + self.c_max;
            let t = c.arrivals[pos];
            let terms = |sign: f64| {
                [(toa, 1.0), (vt, -1.0)]
                    .into_iter()
                    .chain(earlier.iter().map(|&l| (l, -1.0)))
                    .chain(std::iter::once((self.xs[k], sign * m)))
            };
            pb.add_row(..=t + m, terms(1.0));
            pb.add_row(t - m.., terms(-1.0));
        }
    }

    /// Vehicle p's share of loiter `l`: LP_pw >= L_w - D (1 - y_pw), for its columns `ks`.
    fn share(&self, pb: &mut RowProblem, l: highs::Col, ks: &[usize]) -> highs::Col {
        let d = self.d;
        let lp = pb.add_column(self.weight, 0.0..=d);
        let row = [(lp, 1.0), (l, -1.0)]
            .into_iter()
            .chain(ks.iter().map(|k| (self.xs[*k], -d)));
        pb.add_row(-d.., row);
        lp
    }
}

impl TimedVars {
    fn add(
        pb: &mut RowProblem,
        model: &AllocationModel,
        kept: &[usize],
        xs: &[highs::Col],
        weight: f64,
    ) -> Self {
        let (nv, nw) = (model.vehicles, model.waypoints);
        let mut vars = TimedVars {
            delay: vec![None; nv],
            toa: vec![None; nw],
            loiter: vec![None; nw],
            share: vec![Vec::new(); nv],
        };
        let delayed = model.min_start.iter().any(|&m| m > 0.0);
        if model.timing.is_empty() && !delayed {
            return vars;
        }
        let c_max = kept
            .iter()
            .map(|&j| model.columns[j].cost)
            .fold(0.0, f64::max);
        let d = horizon(model.timing, model.min_start, c_max);
        for (p, slot) in vars.delay.iter_mut().enumerate() {
            let lo = model.min_start.get(p).copied().unwrap_or(0.0).max(0.0);
            *slot = Some(pb.add_column(weight, lo..=d.max(lo)));
        }
        let mut constrained = vec![false; nw];
        for r in model.timing {
            for w in r.waypoints() {
                constrained[w] = true;
            }
        }
        for w in (0..nw).filter(|&w| constrained[w]) {
            vars.toa[w] = Some(pb.add_column(0.0, 0.0..=d + c_max));
            if model.wait == WaitMode::Loiter {
                vars.loiter[w] = Some(pb.add_column(0.0, 0.0..=d));
            }
        }
        // Columns of each vehicle that visit each constrained waypoint.
        let mut visiting: Vec<Vec<Vec<usize>>> = vec![vec![Vec::new(); nw]; nv];
        for (k, &j) in kept.iter().enumerate() {
            let c = &model.columns[j];
            for &w in c.waypoints.iter().filter(|&&w| constrained[w]) {
                visiting[c.vehicle][w].push(k);
            }
        }
        let ties = Ties {
            model,
            kept,
            xs,
            d,
            c_max,
            weight,
        };
        for (p, columns_of_p) in visiting.iter().enumerate() {
            let Some(vt) = vars.delay[p] else { continue };
            for (w, ks) in columns_of_p.iter().enumerate() {
                let Some(toa) = vars.toa[w] else {
                    continue;
                };
                if ks.is_empty() {
                    continue;
                }
                match model.wait {
                    WaitMode::StartDelay => ties.start_delay(pb, w, toa, vt, ks),
                    WaitMode::Loiter => {
                        ties.loiter(pb, w, toa, vt, ks, &vars.loiter);
                        if let Some(l) = vars.loiter[w] {
                            vars.share[p].push((w, ties.share(pb, l, ks)));
                        }
                    }
                }
            }
        }
        vars.add_gaps(pb, model.timing);
        vars
    }

    /// The timing constraints' gaps between arrival times (and fixed times).
    fn add_gaps(&self, pb: &mut RowProblem, timing: &[TimingRow]) {
        for r in timing {
            let Some(b) = self.toa[r.then] else { continue };
            let max = r.max_gap.unwrap_or(f64::INFINITY);
            match r.first {
                First::Waypoint(a) => {
                    if let Some(a) = self.toa[a] {
                        pb.add_row(r.gap..=max, [(b, 1.0), (a, -1.0)]);
                    }
                }
                First::At(t) => pb.add_row(t + r.gap..=t + max, [(b, 1.0)]),
            }
        }
    }

    /// The delay and loiter variables that add to vehicle p's completion time.
    fn waits_of(&self, p: usize) -> impl Iterator<Item = highs::Col> + '_ {
        self.delay[p]
            .into_iter()
            .chain(self.share[p].iter().map(|&(_, c)| c))
    }

    /// The incumbent's timing values, so HiGHS starts from a complete feasible point.
    fn fill_start(&self, start: &mut [f64], model: &AllocationModel, inc: &Incumbent) {
        let s = &inc.schedule;
        for (p, choice) in inc.choice.iter().enumerate() {
            if let Some(vt) = self.delay[p] {
                start[vt.index()] = s.start_delay[p];
            }
            let Some(j) = choice else { continue };
            let c = &model.columns[*j];
            for (k, &w) in c.waypoints.iter().enumerate() {
                if let Some(toa) = self.toa[w] {
                    start[toa.index()] = s.arrivals[p][k];
                }
                if let Some(l) = self.loiter[w] {
                    start[l.index()] = s.loiter[p][k];
                }
                if let Some(&(_, lp)) = self.share[p].iter().find(|(x, _)| *x == w) {
                    start[lp.index()] = s.loiter[p][k];
                }
            }
        }
    }
}

/// D: no time of an optimal schedule exceeds it (see the module doc).
fn horizon(rows: &[TimingRow], min_start: &[f64], c_max: f64) -> f64 {
    let constants: f64 = rows
        .iter()
        .map(|r| {
            let fixed = match r.first {
                First::At(t) => t.abs(),
                First::Waypoint(_) => 0.0,
            };
            r.gap.abs() + r.max_gap.map_or(0.0, f64::abs) + fixed
        })
        .sum();
    let start = min_start.iter().copied().fold(0.0, f64::max);
    (rows.len() as f64 + 1.0) * c_max + constants + start
}
