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
//! This is the only module that names the `highs` crate.

use std::time::Instant;

use highs::{HighsModelStatus, RowProblem, Sense};

use super::costs::Column;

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
    pub incumbent: Option<Vec<Option<usize>>>,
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

/// J of a choice of columns.
fn objective_of(model: &AllocationModel, choice: &[Option<usize>]) -> f64 {
    let costs: Vec<f64> = choice
        .iter()
        .map(|c| c.map_or(0.0, |j| model.columns[j].cost))
        .collect();
    super::objective(&costs, model.alpha)
}

/// Builds the MILP and solves it with HiGHS.
pub fn solve(model: &AllocationModel) -> Result<Allocation, AllocError> {
    let started = Instant::now();
    let nv = model.vehicles as f64;
    let weight = model.alpha / nv;
    let upper = model.incumbent.as_ref().map(|inc| objective_of(model, inc));
    // Relative slack so rounding never prunes a column of an optimal allocation.
    let keep = |c: &Column| upper.is_none_or(|u| c.cost * (1.0 + weight) <= u * (1.0 + 1e-9));
    let kept: Vec<usize> = (0..model.columns.len())
        .filter(|&j| keep(&model.columns[j]))
        .collect();

    let mut pb = RowProblem::default();
    let tbar = pb.add_column(1.0, 0.0..);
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
        let mut choose_one: Vec<(highs::Col, f64)> = row.iter().map(|&(x, _)| (x, 1.0)).collect();
        if let Some(e) = empties[v] {
            choose_one.push((e, 1.0));
        }
        pb.add_row(1.0..=1.0, choose_one);
    }
    for row in &per_waypoint {
        pb.add_row(1.0..=1.0, row.iter().map(|&(x, _)| (x, 1.0)));
    }
    for row in per_vehicle.iter().chain(&per_waypoint) {
        let bound = std::iter::once((tbar, 1.0)).chain(row.iter().map(|&(x, cost)| (x, -cost)));
        pb.add_row(0.0.., bound);
    }

    let n_cols = pb.num_cols();
    let mut m = pb.optimise(Sense::Minimise);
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
    if let Some(inc) = &model.incumbent {
        let mut start = vec![0.0; n_cols];
        let mut max = 0.0f64;
        for (v, choice) in inc.iter().enumerate() {
            match choice {
                Some(j) => {
                    if let Ok(k) = kept.binary_search(j) {
                        start[xs[k].index()] = 1.0;
                    }
                    max = max.max(model.columns[*j].cost);
                }
                None => {
                    if let Some(e) = empties[v] {
                        start[e.index()] = 1.0;
                    }
                }
            }
        }
        start[tbar.index()] = max;
        // A rejected start only costs the head start; the solve itself is unaffected.
        let _ = m.try_set_solution(Some(&start), None, None, None);
    }
    let solved = m
        .try_solve()
        .map_err(|s| AllocError::Solver(format!("{s:?}")))?;
    let status = match solved.status() {
        HighsModelStatus::Optimal => SolveStatus::Optimal,
        HighsModelStatus::Infeasible => return Err(AllocError::Infeasible),
        HighsModelStatus::ReachedTimeLimit => SolveStatus::TimeLimit,
        other => return Err(AllocError::Solver(format!("{other:?}"))),
    };
    let solution = solved.get_solution();
    let values = solution.columns();
    let mut chosen = vec![None; model.vehicles];
    for (&j, x) in kept.iter().zip(&xs) {
        if values[x.index()] > 0.5 {
            chosen[model.columns[j].vehicle] = Some(j);
        }
    }
    // A time-limited solve without an incumbent has no integral solution to read.
    let covered = chosen
        .iter()
        .flatten()
        .map(|&j| model.columns[j].waypoints.len())
        .sum::<usize>();
    if covered != model.waypoints {
        return Err(AllocError::Solver(
            "time limit reached before any allocation was found".into(),
        ));
    }
    Ok(Allocation {
        objective: objective_of(model, &chosen),
        chosen,
        status,
        gap: solved.mip_gap(),
        columns_in_model: kept.len(),
        solve_ms: started.elapsed().as_secs_f64() * 1e3,
    })
}
