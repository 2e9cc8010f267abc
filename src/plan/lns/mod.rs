//! The large-scale engine: an adaptive large-neighbourhood search with a set-partitioning
//! polish, for scenarios whose columns the exact engine cannot enumerate (no limit on the
//! waypoints, memory linear in the scenario plus the bounded pool).
//!
//! 1. Construction: with every_vehicle_used each vehicle first gets a distinct waypoint
//!    (a bipartite matching), then regret-2 insertion places the rest; local search follows.
//! 2. Each iteration removes some waypoints (a destroy operator), puts them back (a repair
//!    operator), improves the changed routes (2-opt, or-opt) and the longest one against the
//!    others (cross-exchange, 2-opt*), and accepts the candidate by simulated annealing.
//!    Operators are drawn by adaptive roulette.
//! 3. Every distinct route met goes into the pool; when enough new ones have come in, and once
//!    at the end, HiGHS solves the allocation MILP over the pool from the best allocation, and
//!    what it finds becomes the search's best and current solution.
//!
//! The objective is J (with return_to_start, n_max, t_max, every_vehicle_used and the timing
//! constraints through `timing::schedule`), compared with a small tie weight on the mean finish
//! time. Everything random comes from one ChaCha generator seeded by `[planner] seed`, so an
//! iteration-bounded search is reproducible; a time-bounded one stops wherever the clock says,
//! and its annealing follows the clock, so its result can vary from run to run.
//!
//! Owns the search's state (routes, the operators' weights, the annealing, the route pool)
//! and its [`Settings`]. May not touch anything outside `plan` and the scenario's planner
//! options (`PlannerConfig`, `WaitMode`), nor the clock but through the plan's [`Budget`]; the
//! pool's polish is `exact::milp`'s model, so HiGHS stays named in `exact` alone.

mod adaptive;
mod destroy;
mod instance;
mod local;
mod pool;
mod repair;
mod solution;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::plan::matching;
use crate::plan::schedule::budget::Budget;
use crate::plan::schedule::timing::TimingRow;
use crate::plan::Times;
use crate::scenario::PlannerConfig;
use adaptive::{Annealing, Outcome, Wheel};
use instance::Instance;
use repair::Repair;
use solution::Solution;

/// The search's fixed parameters (the published defaults of ALNS and SISR where they apply).
#[derive(Debug, Clone)]
pub struct Settings {
    /// Fewest waypoints one iteration removes.
    pub min_remove: usize,
    /// Most waypoints one iteration removes, as a fraction of all and absolutely.
    pub max_remove_fraction: f64,
    pub max_remove: usize,
    /// A candidate this fraction of the initial J worse is accepted half the time at first...
    pub start_temperature: f64,
    /// ... and the temperature ends this many times lower.
    pub end_temperature_ratio: f64,
    /// Iterations per segment of the adaptive weights.
    pub segment: u64,
    /// Iterations without a new best after which the search restarts, alternately from a
    /// fresh randomised construction (diversification: on the mTSPLib cases the basin of the
    /// first construction is often not the best one) and from the best plan: at least
    /// `restart_after`, and `restart_per_waypoint` per waypoint.
    pub restart_after: u64,
    pub restart_per_waypoint: u64,
    /// Exponent of the score's tie-breaking power mean of finish times (`solution`).
    pub tie_power: f64,
    /// Candidates within this fraction of the current score get the moves between routes.
    pub descent_window: f64,
    /// New pool columns that trigger an intermediate polish.
    pub polish_batch: usize,
    /// Share of the remaining time one intermediate polish may take.
    pub polish_share: f64,
    /// Share of the whole budget kept for the final polish.
    pub final_polish_share: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            min_remove: 2,
            max_remove_fraction: 0.35,
            max_remove: 50,
            start_temperature: 0.01,
            end_temperature_ratio: 0.01,
            segment: 100,
            restart_after: 1000,
            restart_per_waypoint: 10,
            tie_power: 8.0,
            descent_window: 0.02,
            polish_batch: 2000,
            polish_share: 0.05,
            final_polish_share: 0.05,
        }
    }
}

/// Share of the time left that a solver call is given (HiGHS overruns its limit by up to a
/// few tenths of a second while it finishes a phase).
const SOLVER_ROOM: f64 = 0.7;

/// What the search needs.
pub struct SearchInput<'a> {
    pub times: &'a Times<'a>,
    pub rows: &'a [TimingRow],
    pub planner: &'a PlannerConfig,
    pub budget: Budget,
    /// A valid lower bound of J: the search stops when it is met.
    pub lower_bound: f64,
    pub settings: Settings,
    /// Routes to start from instead of the construction (a repair): kept as they are, the
    /// waypoints they leave out inserted by regret-2, then the usual search.
    pub start: Option<&'a [Vec<usize>]>,
}

/// Why the search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    TimeLimit,
    Iterations,
    Stall,
    /// The best plan meets the lower bound: it is optimal.
    LowerBound,
}

impl Stop {
    pub fn as_str(self) -> &'static str {
        match self {
            Stop::TimeLimit => "time_limit",
            Stop::Iterations => "iterations",
            Stop::Stall => "stall",
            Stop::LowerBound => "lower_bound",
        }
    }
}

/// The best allocation found and how the search went.
#[derive(Debug, Clone)]
pub struct SearchOutcome {
    /// Waypoint order per vehicle.
    pub routes: Vec<Vec<usize>>,
    pub iterations: u64,
    pub pool_columns: usize,
    pub polishes: usize,
    /// How much the polishes lowered J in all.
    pub polish_gain: f64,
    pub stop: Stop,
}

/// Why the search has no allocation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SearchError {
    #[error("{0}")]
    Infeasible(String),
}

const REPAIRS: [Repair; 4] = [
    Repair::Regret(1),
    Repair::Regret(2),
    Repair::Regret(3),
    Repair::Blink,
];

/// Runs the search; `progress` hears (best J, iterations) now and then.
pub fn search(
    input: &SearchInput,
    progress: &mut dyn FnMut(f64, u64),
) -> Result<SearchOutcome, SearchError> {
    let inst = Instance::new(
        input.times,
        input.rows,
        input.planner,
        input.settings.tie_power,
    );
    if let Some(w) = (0..inst.nw).find(|&w| inst.capable[w].is_empty()) {
        // Capability and reachability were checked before: only t_max can exclude everyone.
        return Err(SearchError::Infeasible(format!(
            "no vehicle can visit waypoint '{}' within t_max = {}",
            input.times.scenario.waypoints[w].id,
            input.planner.t_max.unwrap_or(f64::INFINITY)
        )));
    }
    let mut walk = Walk::start(&inst, input)?;
    let main = walk.main;
    let cfg = &input.planner.search;
    let set = &input.settings;
    let stop = loop {
        if let Some(stop) = walk.state.stop(input, &main, &walk.best) {
            break stop;
        }
        walk.iterate(progress);
    };
    let Walk {
        mut pool,
        mut best,
        mut state,
        ..
    } = walk;
    if cfg.polish && stop != Stop::LowerBound {
        // HiGHS checks its clock between phases: leave it room to overrun a little. The share
        // also bounds it when iterations, not time, bound the search.
        let limit = (input.budget.remaining_s() * SOLVER_ROOM)
            .min(input.budget.limit_s() * set.final_polish_share);
        state.polish(
            &inst,
            &mut pool,
            &mut best,
            Focus::Full,
            limit,
            input.planner.mip_gap,
        );
    }
    if !best.feasible {
        return Err(SearchError::Infeasible(unplaced_reason(
            &inst, input, &best,
        )));
    }
    Ok(SearchOutcome {
        routes: best.routes,
        iterations: state.iterations,
        pool_columns: pool.columns.len(),
        polishes: state.polishes,
        polish_gain: state.polish_gain,
        stop,
    })
}

/// The search's main loop between two iterations: the incumbent and best solutions, the
/// pool, the operator wheels, the annealing and the loop's counters.
struct Walk<'i> {
    inst: &'i Instance<'i>,
    input: &'i SearchInput<'i>,
    /// The budget of the main loop (the final polish has the rest).
    main: Budget,
    restart_after: u64,
    annealing: Annealing,
    rng: ChaCha8Rng,
    current: Solution,
    best: Solution,
    pool: Pool,
    destroys: Wheel,
    repairs: Wheel,
    state: Loop,
}

impl<'i> Walk<'i> {
    /// The search's start: the given routes repaired, or the construction.
    fn start(inst: &'i Instance<'i>, input: &'i SearchInput<'i>) -> Result<Self, SearchError> {
        let cfg = &input.planner.search;
        let set = &input.settings;
        let restart_after = set
            .restart_after
            .max(set.restart_per_waypoint * inst.nw as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(input.planner.seed);
        let names: Vec<&str> = input
            .times
            .scenario
            .vehicles
            .iter()
            .map(|v| v.id.as_str())
            .collect();
        let current = match input.start {
            Some(routes) => start_from(inst, routes, &mut rng),
            None => construct(inst, &names, &mut rng)?,
        };
        let best = current.clone();
        let mut pool = Pool::new(inst, cfg.pool_size);
        pool.add_solution(inst, &best, true, f64::INFINITY, &best);
        let main = if cfg.polish {
            input.budget.share(1.0 - set.final_polish_share)
        } else {
            input.budget
        };
        let annealing = Annealing::new(
            current.objective.max(input.lower_bound),
            set.start_temperature,
            set.end_temperature_ratio,
        );
        let (destroys, repairs) = (Wheel::new(destroy::ALL.len()), Wheel::new(REPAIRS.len()));
        let state = Loop {
            iterations: 0,
            last_best: 0,
            last_restart: 0,
            restarts: 0,
            polishes: 0,
            polish_gain: 0.0,
        };
        Ok(Walk {
            inst,
            input,
            main,
            restart_after,
            annealing,
            rng,
            current,
            best,
            pool,
            destroys,
            repairs,
            state,
        })
    }
}

impl Walk<'_> {
    /// One iteration: destroy and repair a copy of the incumbent, improve it, accept or reject
    /// it, pool its routes, and polish or restart when it is time.
    fn iterate(&mut self, progress: &mut dyn FnMut(f64, u64)) {
        let (inst, input, set) = (self.inst, self.input, &self.input.settings);
        let rng = &mut self.rng;
        self.state.iterations += 1;
        let (d, r) = (self.destroys.pick(rng), self.repairs.pick(rng));
        let mut cand = self.current.clone();
        cand.touched.fill(false);
        let q = removal_size(inst, set, rng);
        destroy::destroy(inst, &mut cand, destroy::ALL[d], q, rng);
        repair::repair(inst, &mut cand, REPAIRS[r], rng);
        improve(
            inst,
            &mut cand,
            self.current.score * (1.0 + set.descent_window),
        );
        let outcome = if cand.better_than(&self.best) && cand.feasible {
            Outcome::NewBest
        } else if cand.better_than(&self.current) {
            Outcome::Better
        } else if self.annealing.accept(
            cand.score - self.current.score,
            self.state.progress(input, &self.main),
            rng,
        ) {
            Outcome::Accepted
        } else {
            Outcome::Rejected
        };
        self.destroys.reward(d, outcome);
        self.repairs.reward(r, outcome);
        // Any route no longer than the best plan's J may be part of a better allocation.
        if cand.unassigned.is_empty() {
            let longest = self.best.objective.min(if cand.feasible {
                cand.objective
            } else {
                f64::INFINITY
            });
            let floor = longest.max(self.best.objective);
            self.pool
                .add_solution(inst, &cand, false, floor, &self.best);
        }
        if outcome != Outcome::Rejected {
            self.current = cand;
        }
        let iterations = self.state.iterations;
        if outcome == Outcome::NewBest {
            self.best = self.current.clone();
            self.state.last_best = iterations;
            progress(self.best.objective, iterations);
        }
        if iterations.is_multiple_of(set.segment) {
            self.destroys.update();
            self.repairs.update();
            progress(self.best.objective, iterations);
        }
        if input.planner.search.polish && self.pool.fresh >= set.polish_batch {
            let limit = self.main.remaining_s() * set.polish_share * SOLVER_ROOM;
            let focus = Focus::Around(self.best.critical());
            let gap = input.planner.mip_gap;
            if self
                .state
                .polish(inst, &mut self.pool, &mut self.best, focus, limit, gap)
            {
                self.current = self.best.clone();
                progress(self.best.objective, iterations);
            }
        }
        let since = self.state.last_best.max(self.state.last_restart);
        if iterations - since > self.restart_after {
            self.state.last_restart = iterations;
            self.state.restarts += 1;
            self.current = if self.state.restarts % 2 == 1 {
                fresh_start(inst, rng)
            } else {
                self.best.clone()
            };
        }
    }
}

/// Counters of the main loop.
struct Loop {
    iterations: u64,
    last_best: u64,
    last_restart: u64,
    restarts: u64,
    polishes: usize,
    polish_gain: f64,
}

impl Loop {
    fn stop(&self, input: &SearchInput, main: &Budget, best: &Solution) -> Option<Stop> {
        let cfg = &input.planner.search;
        if best.feasible && best.objective <= input.lower_bound * (1.0 + 1e-9) {
            return Some(Stop::LowerBound);
        }
        if cfg.iterations.is_some_and(|n| self.iterations >= n) {
            return Some(Stop::Iterations);
        }
        if cfg
            .stall_iterations
            .is_some_and(|n| self.iterations - self.last_best >= n)
        {
            return Some(Stop::Stall);
        }
        main.expired().then_some(Stop::TimeLimit)
    }

    /// Progress for the annealing: by iterations when they are bounded, else by time.
    fn progress(&self, input: &SearchInput, main: &Budget) -> f64 {
        match input.planner.search.iterations {
            Some(n) => self.iterations as f64 / n as f64,
            None => main.progress(),
        }
    }

    /// One polish; true when it improved `best`.
    fn polish(
        &mut self,
        inst: &Instance,
        pool: &mut Pool,
        best: &mut Solution,
        focus: Focus,
        limit_s: f64,
        mip_gap: f64,
    ) -> bool {
        self.polishes += 1;
        let limit = limit_s.max(crate::plan::schedule::budget::MIN_SOLVER_S);
        let Some(routes) = pool.polish(inst, best, focus, limit, mip_gap) else {
            return false;
        };
        let polished = Solution::from_routes(inst, routes);
        if polished.feasible && polished.better_than(best) {
            self.polish_gain += best.objective - polished.objective;
            *best = polished;
            self.last_best = self.iterations;
            return true;
        }
        false
    }
}

/// The initial solution: matched seeds (every_vehicle_used), regret-2 insertion, local search.
fn construct(
    inst: &Instance,
    names: &[&str],
    rng: &mut ChaCha8Rng,
) -> Result<Solution, SearchError> {
    let mut sol = Solution::empty(inst);
    let mut seeded = vec![false; inst.nw];
    if inst.every_vehicle_used {
        let options: Vec<Vec<usize>> = (0..inst.nv)
            .map(|v| {
                let mut ws: Vec<usize> = (0..inst.nw).filter(|&w| inst.can(v, w)).collect();
                ws.sort_by(|&a, &b| inst.travel(v, &[a]).total_cmp(&inst.travel(v, &[b])));
                ws
            })
            .collect();
        let matched = matching::maximum(&options, inst.nw);
        if let Some(v) = matched.iter().position(Option::is_none) {
            return Err(SearchError::Infeasible(format!(
                "every_vehicle_used: vehicle '{}' cannot get a waypoint of its own (the vehicles outnumber the waypoints they can serve and reach)",
                names[v]
            )));
        }
        for (v, w) in matched.into_iter().enumerate() {
            if let Some(w) = w {
                sol.routes[v].push(w);
                seeded[w] = true;
            }
        }
    }
    sol.unassigned = (0..inst.nw).filter(|&w| !seeded[w]).collect();
    for v in 0..inst.nv {
        sol.refresh(inst, v);
    }
    sol.evaluate(inst);
    repair::repair(inst, &mut sol, Repair::Regret(2), rng);
    improve(inst, &mut sol, f64::INFINITY);
    Ok(sol)
}

/// The given routes (waypoints out of range, repeated or not allowed for their vehicle are
/// dropped: the caller checked them), the other waypoints inserted by regret-2, local search.
fn start_from(inst: &Instance, given: &[Vec<usize>], rng: &mut ChaCha8Rng) -> Solution {
    let mut placed = vec![false; inst.nw];
    let mut sol = Solution::empty(inst);
    for (v, route) in given.iter().enumerate().take(inst.nv) {
        for &w in route {
            if w < inst.nw && !placed[w] && inst.can(v, w) {
                placed[w] = true;
                sol.routes[v].push(w);
            }
        }
    }
    sol.unassigned = (0..inst.nw).filter(|&w| !placed[w]).collect();
    for v in 0..inst.nv {
        sol.refresh(inst, v);
    }
    sol.evaluate(inst);
    repair::repair(inst, &mut sol, Repair::Regret(2), rng);
    improve(inst, &mut sol, f64::INFINITY);
    sol
}

/// A randomised construction (random insertion order with blinks) for a restart; with
/// every_vehicle_used, empty vehicles are filled by the repair.
fn fresh_start(inst: &Instance, rng: &mut ChaCha8Rng) -> Solution {
    let mut sol = Solution::empty(inst);
    sol.unassigned = (0..inst.nw).collect();
    sol.evaluate(inst);
    repair::repair(inst, &mut sol, Repair::Blink, rng);
    improve(inst, &mut sol, f64::INFINITY);
    sol
}

/// Local search on the changed routes, then (when the candidate is promising) around the
/// longest route; leaves `sol` evaluated.
fn improve(inst: &Instance, sol: &mut Solution, window: f64) {
    for v in 0..inst.nv {
        if sol.touched[v] {
            local::intra(inst, sol, v);
        }
    }
    if !inst.rows.is_empty() {
        local::respect_timing_order(inst, sol);
    }
    sol.evaluate(inst);
    if sol.feasible && sol.score <= window {
        let rounds = 2 * inst.nw.min(50);
        if local::critical_descent(inst, sol, rounds) {
            for v in 0..inst.nv {
                if sol.touched[v] {
                    local::intra(inst, sol, v);
                }
            }
            sol.evaluate(inst);
        }
    }
}

/// How many waypoints one iteration removes.
fn removal_size(inst: &Instance, set: &Settings, rng: &mut ChaCha8Rng) -> usize {
    let lo = set.min_remove.min(inst.nw).max(1);
    let hi = ((inst.nw as f64 * set.max_remove_fraction).ceil() as usize)
        .min(set.max_remove)
        .max(lo);
    rng.gen_range(lo..=hi)
}

/// Why the best solution still leaves waypoints out, in the user's terms.
fn unplaced_reason(inst: &Instance, input: &SearchInput, best: &Solution) -> String {
    let left = best.unassigned.len();
    let what = if left > 0 {
        format!("{left} waypoint(s) could not be placed")
    } else if inst.every_vehicle_used && best.routes.iter().any(Vec::is_empty) {
        "a vehicle was left without waypoints".to_owned()
    } else {
        "the timing constraints could not be met".to_owned()
    };
    format!(
        "the large-scale search found no allocation: {what} under {}",
        crate::plan::diagnose::limits(input.planner, !input.rows.is_empty())
    )
}

use pool::{Focus, Pool};

/// The search's tables over given routes, for replanning (`plan::replan`): scores, travel
/// times, cheapest insertions, and regret insertion of the open waypoints into routes that
/// otherwise stay as they are.
pub struct RouteTable<'a> {
    inst: Instance<'a>,
    seed: u64,
}

/// J of routes (their earliest schedule under the timing constraints) and whether they place
/// every waypoint and meet every constraint (and every_vehicle_used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteScore {
    pub objective: f64,
    pub complete: bool,
}

impl<'a> RouteTable<'a> {
    pub fn new(times: &Times, rows: &'a [TimingRow], planner: &PlannerConfig) -> Self {
        Self {
            inst: Instance::new(times, rows, planner, Settings::default().tie_power),
            seed: planner.seed,
        }
    }

    /// May vehicle v serve, reach and (alone, within t_max) visit waypoint w?
    pub fn can(&self, v: usize, w: usize) -> bool {
        self.inst.can(v, w)
    }

    /// Travel time of vehicle v over `route`.
    pub fn travel(&self, v: usize, route: &[usize]) -> f64 {
        self.inst.travel(v, route)
    }

    /// The score of `routes`, with the waypoints in none of them counted as unplaced.
    pub fn score(&self, routes: &[Vec<usize>]) -> RouteScore {
        let mut sol = Solution::from_routes(&self.inst, routes.to_vec());
        sol.unassigned = self.open(routes);
        sol.evaluate(&self.inst);
        RouteScore {
            objective: sol.objective,
            complete: sol.feasible,
        }
    }

    /// Finish times of `routes` (travel, or their earliest schedule with timing constraints).
    pub fn finish(&self, routes: &[Vec<usize>]) -> Vec<f64> {
        Solution::from_routes(&self.inst, routes.to_vec()).finish
    }

    /// The waypoints in no route.
    pub fn open(&self, routes: &[Vec<usize>]) -> Vec<usize> {
        let mut placed = vec![false; self.inst.nw];
        for &w in routes.iter().flatten() {
            placed[w] = true;
        }
        (0..self.inst.nw).filter(|&w| !placed[w]).collect()
    }

    /// The vehicles that may serve waypoint w, cheapest extra time of inserting it into their
    /// route first (n_max and t_max aside: a full route may still trade waypoints).
    pub fn cheapest_hosts(&self, routes: &[Vec<usize>], w: usize) -> Vec<usize> {
        let inst = &self.inst;
        let k = inst.key(w);
        let mut hosts: Vec<(f64, usize)> = (0..inst.nv)
            .filter(|&v| inst.can(v, w))
            .map(|v| {
                let route = &routes[v];
                let extra = (0..=route.len())
                    .map(|i| {
                        let (a, b) = (inst.before(v, route, i), inst.at(v, route, i));
                        inst.d(a, k) + inst.d(k, b) - inst.d(a, b)
                    })
                    .fold(f64::INFINITY, f64::min);
                (extra * inst.inv_speed[v], v)
            })
            .collect();
        hosts.sort_by(|a, b| a.0.total_cmp(&b.0));
        hosts.into_iter().map(|(_, v)| v).collect()
    }

    /// Local repair: the open waypoints inserted one by one in regret-2 order, each at its
    /// cheapest place (the rise of J), within n_max and t_max; nothing already placed moves.
    /// Returns the routes and the waypoints that found no place.
    pub fn insert_open(&self, routes: Vec<Vec<usize>>) -> (Vec<Vec<usize>>, Vec<usize>) {
        let open = self.open(&routes);
        let mut sol = Solution::from_routes(&self.inst, routes);
        sol.unassigned = open;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        repair::repair(&self.inst, &mut sol, Repair::Regret(2), &mut rng);
        (sol.routes, sol.unassigned)
    }
}
