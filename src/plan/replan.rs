//! Replanning from the routes being flown, in the method's three tiers:
//!
//! - *local repair*: the open waypoints (new, or a lost vehicle's) are inserted one by one in
//!   regret order at the cheapest place of a capable vehicle's route; nothing else moves (with
//!   every_vehicle_used an empty vehicle may first take one waypoint). No MILP.
//! - *sub-team re-allocation*: only the vehicles the change influences re-plan, among
//!   themselves (never worse than local repair: when the engine's answer within its share of
//!   the budget is, local repair's routes stand), the others keep their routes: for open
//!   waypoints the `subteam_size` cheapest
//!   hosts of each; for a zone change the vehicles whose route costs differ with and without it
//!   (the method's cost estimates with and without the obstacle); for vehicles new to the team,
//!   they and the `subteam_size` vehicles that finish last.
//! - *full re-allocation* of every open and routed waypoint among all vehicles.
//!
//! `auto` runs the cheapest tier first and upgrades while the latency budget lasts; an
//! upgrade replaces the plan in hand only when it lowers J by more than `min_gain` (so
//! vehicles are not re-uploaded for nothing). A named tier runs alone, and the next larger
//! one only when it cannot place every waypoint (a target is never dropped). Every tier is
//! judged by the same J: the earliest schedule of its routes on the shortest-path times.

use std::time::Instant;

use crate::geometry::leg_lengths;
use crate::plan::lns::{RouteScore, RouteTable};
use crate::plan::{timing, Geometry, PlanError, PlanOptions};
use crate::scenario::{Method, Scenario, TimingFirst, Zone};

/// One of the method's replanning levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Tier {
    Local,
    SubTeam,
    Full,
}

impl Tier {
    pub fn as_str(self) -> &'static str {
        match self {
            Tier::Local => "local",
            Tier::SubTeam => "subteam",
            Tier::Full => "full",
        }
    }
}

/// Which tiers a replan may use (`[bridge] replan`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TierPolicy {
    /// The cheapest tier first, upgraded while the budget lasts.
    Auto,
    /// This tier (the next larger ones only when it cannot place every waypoint).
    Only(Tier),
    /// The tiers above local repair, while the budget lasts: the second half of `Auto`, run
    /// after local repair's routes went out (the bridge's anytime replan).
    Upgrade,
}

/// How replans are made (`[bridge] replan`, `replan_budget_s`, `replan_min_gain`,
/// `replan_subteam`, `replan_subteam_share`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplanConfig {
    pub policy: TierPolicy,
    /// Wall-clock budget of one replan's tiers (seconds). Default 1.0.
    pub budget_s: f64,
    /// Relative improvement of J an upgrade needs to replace the plan in hand. Default 0.01.
    pub min_gain: f64,
    /// Cheapest hosts per open waypoint (and vehicles finishing last beside a newcomer) that
    /// form a sub-team. Default 3.
    pub subteam_size: usize,
    /// Share of `budget_s` the sub-team tier may use, and the least a tier that must run to
    /// place every waypoint gets. Default 0.05 (50 ms of the default budget: the sub-team is
    /// the quick upgrade, and at 20 vehicles x 60 targets its search has converged by then).
    pub subteam_share: f64,
}

impl Default for ReplanConfig {
    fn default() -> Self {
        Self {
            policy: TierPolicy::Auto,
            budget_s: 1.0,
            min_gain: 0.01,
            subteam_size: 3,
            subteam_share: 0.05,
        }
    }
}

/// What changed since the routes being flown were planned (open waypoints are implicit: those
/// in no current route).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Change {
    /// The zones the current routes were planned with, when the zones changed since.
    pub previous_zones: Option<Vec<Zone>>,
    /// Vehicles new to the team (scenario indices): joined, or returned after a loss.
    pub joined: Vec<usize>,
}

/// One tier tried: its J, or why it gave nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    pub tier: Tier,
    pub outcome: Result<f64, PlanError>,
    pub ms: f64,
}

/// The routes a replan chose, and how it got there.
#[derive(Debug, Clone, PartialEq)]
pub struct Replanned {
    /// One route per scenario vehicle (waypoint indices in visiting order).
    pub routes: Vec<Vec<usize>>,
    pub tier: Tier,
    /// J of the current routes on the new problem (its open waypoints unserved).
    pub objective_before: f64,
    /// J of the chosen routes.
    pub objective: f64,
    /// Scenario vehicles whose route differs from their current one.
    pub touched: Vec<usize>,
    pub attempts: Vec<Attempt>,
}

/// Replans `scenario` (the live vehicles at their positions, the unvisited waypoints) from
/// `current` (one route per scenario vehicle; waypoints a vehicle may no longer serve are
/// dropped from it and become open), on `geometry` built for it (`plan::geometry`). Returns
/// routes, not a plan: `plan::plan` with `Request::given(..).on(geometry)` times them and draws their
/// paths.
pub fn replan(
    scenario: &Scenario,
    geometry: &Geometry,
    current: &[Vec<usize>],
    change: &Change,
    config: &ReplanConfig,
    options: &PlanOptions,
) -> Result<Replanned, PlanError> {
    let started = Instant::now();
    let deadline = started + std::time::Duration::from_secs_f64(config.budget_s.max(0.0));
    let rows = timing::rows(scenario)?;
    let table = RouteTable::new(&geometry.times, &rows, &scenario.planner);
    let current = sanitized(&table, scenario, current);
    let before = table.score(&current).objective;
    let order: &[Tier] = match config.policy {
        TierPolicy::Auto | TierPolicy::Only(Tier::Local) => {
            &[Tier::Local, Tier::SubTeam, Tier::Full]
        }
        TierPolicy::Only(Tier::SubTeam) | TierPolicy::Upgrade => &[Tier::SubTeam, Tier::Full],
        TierPolicy::Only(Tier::Full) => &[Tier::Full],
    };
    let upgrades = matches!(config.policy, TierPolicy::Auto | TierPolicy::Upgrade);
    let mut best: Option<(Tier, Vec<Vec<usize>>, f64)> = None;
    let mut attempts = Vec::new();
    for &tier in order {
        let now = Instant::now();
        if best.is_some() && (!upgrades || now >= deadline) {
            break;
        }
        // A tier that must run to place every waypoint gets at least the sub-team's share of
        // the budget; the sub-team, meant as the quick upgrade, at most that share.
        let share = config.budget_s * config.subteam_share;
        let mut left = deadline
            .saturating_duration_since(now)
            .as_secs_f64()
            .max(share)
            .max(1e-3);
        if tier == Tier::SubTeam {
            left = left.min(share);
        }
        let input = TierInput {
            scenario,
            table: &table,
            current: &current,
            change,
            config,
            options,
            time_limit_s: left,
        };
        let outcome = run_tier(tier, &input).and_then(|routes| complete(&table, tier, routes));
        let ms = now.elapsed().as_secs_f64() * 1e3;
        match outcome {
            Ok((routes, j)) => {
                attempts.push(Attempt {
                    tier,
                    outcome: Ok(j),
                    ms,
                });
                let better = best
                    .as_ref()
                    .is_none_or(|(_, _, b)| j < b * (1.0 - config.min_gain));
                if better {
                    best = Some((tier, routes, j));
                }
            }
            Err(e) => attempts.push(Attempt {
                tier,
                outcome: Err(e),
                ms,
            }),
        }
    }
    let Some((tier, routes, objective)) = best else {
        // Every tier failed: the last (largest) one's reason is the most telling.
        return Err(attempts.pop().and_then(|a| a.outcome.err()).unwrap_or(
            PlanError::Infeasible {
                reason: "no replanning tier ran".into(),
            },
        ));
    };
    // A route kept in order is still flown differently when the zones changed its paths.
    let repathed = match &change.previous_zones {
        Some(previous) => rerouted(scenario, &table, &routes, previous),
        None => Vec::new(),
    };
    let touched = (0..routes.len())
        .filter(|v| current.get(*v) != Some(&routes[*v]) || repathed.contains(v))
        .collect();
    Ok(Replanned {
        routes,
        tier,
        objective_before: before,
        objective,
        touched,
        attempts,
    })
}

/// Routes found elsewhere (`candidate`, one per scenario vehicle: a longer search that
/// started from an earlier state, by `tier`) judged against the routes being flown
/// (`current`) on `scenario` as it is now: they replace them only when they place every
/// waypoint and lower J by more than `min_gain` (or the current routes leave some
/// unplaced); else the current routes stand and nothing is touched.
pub fn adopt(
    scenario: &Scenario,
    geometry: &Geometry,
    current: &[Vec<usize>],
    candidate: &[Vec<usize>],
    tier: Tier,
    min_gain: f64,
) -> Result<Replanned, PlanError> {
    let started = Instant::now();
    let rows = timing::rows(scenario)?;
    let table = RouteTable::new(&geometry.times, &rows, &scenario.planner);
    let current = sanitized(&table, scenario, current);
    let now = table.score(&current);
    let outcome = complete(&table, tier, sanitized(&table, scenario, candidate));
    let ms = started.elapsed().as_secs_f64() * 1e3;
    let (routes, objective) = match &outcome {
        Ok((routes, j)) if !now.complete || *j < now.objective * (1.0 - min_gain) => {
            (routes.clone(), *j)
        }
        _ => (current.clone(), now.objective),
    };
    let touched = (0..routes.len())
        .filter(|&v| current[v] != routes[v])
        .collect();
    Ok(Replanned {
        routes,
        tier,
        objective_before: now.objective,
        objective,
        touched,
        attempts: vec![Attempt {
            tier,
            outcome: outcome.map(|(_, j)| j),
            ms,
        }],
    })
}

/// A tier's routes with their J, or why they cannot be flown (a waypoint left unplaced).
fn complete(
    table: &RouteTable,
    tier: Tier,
    routes: Vec<Vec<usize>>,
) -> Result<(Vec<Vec<usize>>, f64), PlanError> {
    let RouteScore {
        objective,
        complete,
    } = table.score(&routes);
    if complete {
        Ok((routes, objective))
    } else {
        Err(PlanError::Infeasible {
            reason: format!("the {} tier left waypoints unplaced", tier.as_str()),
        })
    }
}

/// The current routes without what their vehicle may no longer serve (a waypoint a new zone
/// made unreachable for it) or what an earlier route already holds.
fn sanitized(table: &RouteTable, scenario: &Scenario, current: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let nw = scenario.waypoints.len();
    let mut seen = vec![false; nw];
    (0..scenario.vehicles.len())
        .map(|v| {
            current
                .get(v)
                .map(|route| {
                    route
                        .iter()
                        .copied()
                        .filter(|&w| {
                            let keep = w < nw && !seen[w] && table.can(v, w);
                            if keep {
                                seen[w] = true;
                            }
                            keep
                        })
                        .collect()
                })
                .unwrap_or_default()
        })
        .collect()
}

struct TierInput<'a> {
    scenario: &'a Scenario,
    table: &'a RouteTable<'a>,
    current: &'a [Vec<usize>],
    change: &'a Change,
    config: &'a ReplanConfig,
    options: &'a PlanOptions,
    time_limit_s: f64,
}

fn run_tier(tier: Tier, input: &TierInput) -> Result<Vec<Vec<usize>>, PlanError> {
    match tier {
        Tier::Local => Ok(input.table.insert_open(input.current.to_vec()).0),
        Tier::SubTeam => subteam(input),
        Tier::Full => full(input),
    }
}

/// The scenario with allocation only (the detailed stage runs once, on the chosen routes) and
/// the given time limit.
fn allocation_only(scenario: &Scenario, time_limit_s: f64) -> Scenario {
    let mut s = scenario.clone();
    s.planner.detail = None;
    s.planner.time_limit_s = time_limit_s;
    s
}

fn full(input: &TierInput) -> Result<Vec<Vec<usize>>, PlanError> {
    let s = allocation_only(input.scenario, input.time_limit_s);
    let plan = match input.options.method {
        // The search starts from the routes being flown with the open waypoints inserted.
        Method::Lns => {
            let start = input.table.insert_open(input.current.to_vec()).0;
            crate::plan::plan(
                &s,
                crate::plan::Request::repair(&start).within(input.time_limit_s),
            )?
        }
        _ => crate::plan::plan(&s, crate::plan::Request::new(*input.options))?,
    };
    Ok(plan.vehicles.into_iter().map(|v| v.waypoints).collect())
}

/// The vehicles a change influences (scenario indices, ascending).
pub fn influenced(
    scenario: &Scenario,
    table: &RouteTable,
    current: &[Vec<usize>],
    change: &Change,
    subteam_size: usize,
) -> Vec<usize> {
    let nv = scenario.vehicles.len();
    let mut team = vec![false; nv];
    for w in table.open(current) {
        for v in table
            .cheapest_hosts(current, w)
            .into_iter()
            .take(subteam_size)
        {
            team[v] = true;
        }
    }
    if let Some(previous) = &change.previous_zones {
        for v in rerouted(scenario, table, current, previous) {
            team[v] = true;
        }
    }
    if !change.joined.is_empty() {
        let finish = table.finish(current);
        let mut last: Vec<usize> = (0..nv).collect();
        last.sort_by(|&a, &b| finish[b].total_cmp(&finish[a]));
        for v in change
            .joined
            .iter()
            .copied()
            .chain(last.into_iter().take(subteam_size))
        {
            if v < nv {
                team[v] = true;
            }
        }
    }
    (0..nv).filter(|&v| team[v]).collect()
}

/// Vehicles whose current route costs differently with the previous zones than with the new
/// ones (the method's cost estimates with and without the change). Only the routes' own legs
/// are measured under the previous zones, on one graph of their corners: the full tables of
/// the previous problem would cost as much as the new problem's geometry again.
fn rerouted(
    scenario: &Scenario,
    table: &RouteTable,
    current: &[Vec<usize>],
    previous: &[Zone],
) -> Vec<usize> {
    let routed: Vec<usize> = (0..current.len())
        .filter(|&v| !current[v].is_empty() && v < scenario.vehicles.len())
        .collect();
    let mut legs = Vec::new();
    let mut ends = Vec::with_capacity(routed.len());
    for &v in &routed {
        let start = scenario.vehicles[v].start;
        let mut points = vec![start];
        points.extend(current[v].iter().map(|&w| scenario.waypoints[w].pos));
        if scenario.planner.return_to_start {
            points.push(start);
        }
        legs.extend(points.windows(2).map(|p| (p[0], p[1])));
        ends.push(legs.len());
    }
    let old = leg_lengths(&crate::plan::obstacles_of(scenario, previous), &legs);
    let mut from = 0;
    routed
        .into_iter()
        .zip(ends)
        .filter_map(|(v, end)| {
            let before: f64 = old[from..end].iter().sum::<f64>() / scenario.vehicles[v].speed;
            from = end;
            let now = table.travel(v, &current[v]);
            let same = (now - before).abs() <= 1e-9 * now.abs().max(before.abs()).max(1.0);
            (!same).then_some(v)
        })
        .collect()
}

/// Sub-team re-allocation: the influenced vehicles re-plan their own waypoints and the open
/// ones among themselves (allocation only); the others keep theirs.
fn subteam(input: &TierInput) -> Result<Vec<Vec<usize>>, PlanError> {
    let (s, current) = (input.scenario, input.current);
    let team = influenced(
        s,
        input.table,
        current,
        input.change,
        input.config.subteam_size,
    );
    let mut routes = current.to_vec();
    if team.is_empty() {
        return Ok(routes);
    }
    let mut waypoints: Vec<usize> = input.table.open(current);
    waypoints.extend(team.iter().flat_map(|&v| current[v].iter().copied()));
    waypoints.sort_unstable();
    let mut sub = allocation_only(s, input.time_limit_s);
    // Enumerating and solving columns is not interrupted by the time limit: only as many as
    // the sub-team's share of the budget allows go to the exact engine.
    sub.planner.max_columns = sub
        .planner
        .max_columns
        .min((input.time_limit_s * crate::plan::exact::estimate::EXACT_COLUMNS_PER_S) as usize);
    sub.vehicles = team.iter().map(|&v| s.vehicles[v].clone()).collect();
    sub.waypoints = waypoints.iter().map(|&w| s.waypoints[w].clone()).collect();
    let ids: Vec<&str> = sub.waypoints.iter().map(|w| w.id.as_str()).collect();
    // Constraints between the sub-team's waypoints; those reaching outside it are met by the
    // earliest schedule of all routes together (waits), which `Request::given` computes.
    sub.timing.retain(|c| {
        ids.contains(&c.then.as_str())
            && match &c.first {
                TimingFirst::Waypoint(id) => ids.contains(&id.as_str()),
                TimingFirst::At(_) => true,
            }
    });
    // A sub-team is small: the exact engine when its columns fit (auto), whatever engine the
    // whole fleet needs; greedy stays greedy.
    let options = PlanOptions {
        method: match input.options.method {
            Method::Greedy => Method::Greedy,
            _ => Method::Auto,
        },
        ..*input.options
    };
    let plan = crate::plan::plan(&sub, crate::plan::Request::new(options))?;
    for (k, &v) in team.iter().enumerate() {
        routes[v] = plan.vehicles[k]
            .waypoints
            .iter()
            .map(|&w| waypoints[w])
            .collect();
    }
    // Within its share of the budget the sub-team's engine may stop at an incumbent worse
    // than simply inserting the open waypoints: the sub-team is never worse than local repair.
    let (local, unplaced) = input.table.insert_open(current.to_vec());
    if unplaced.is_empty() {
        let (mine, repair) = (input.table.score(&routes), input.table.score(&local));
        if !mine.complete || repair.objective < mine.objective {
            return Ok(local);
        }
    }
    Ok(routes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Point, Polygon};
    use crate::plan::geometry;
    use crate::plan::CostMethod;
    use crate::scenario::random::{open_config, random_scenario, RandomShape};
    use crate::scenario::{Dynamics, Vehicle, Waypoint};

    fn exact() -> PlanOptions {
        PlanOptions {
            method: Method::Exact,
            costs: CostMethod::Dp,
        }
    }

    fn only(tier: Tier) -> ReplanConfig {
        ReplanConfig {
            policy: TierPolicy::Only(tier),
            ..ReplanConfig::default()
        }
    }

    fn random(seed: u64, vehicles: usize, waypoints: usize) -> Scenario {
        let shape = RandomShape {
            vehicles,
            waypoints,
            zones: 2,
            types: 0,
            size: 100.0,
        };
        random_scenario(seed, shape, open_config(0.1))
    }

    fn routes_of(s: &Scenario) -> Vec<Vec<usize>> {
        let p = crate::plan::plan(s, crate::plan::Request::new(exact())).unwrap();
        p.vehicles.into_iter().map(|v| v.waypoints).collect()
    }

    /// Every waypoint in exactly one route.
    fn assert_partition(s: &Scenario, routes: &[Vec<usize>]) {
        let mut all: Vec<usize> = routes.iter().flatten().copied().collect();
        all.sort_unstable();
        assert_eq!(
            all,
            (0..s.waypoints.len()).collect::<Vec<_>>(),
            "{routes:?}"
        );
    }

    fn vehicle(id: &str, x: f64, y: f64) -> Vehicle {
        Vehicle {
            id: id.into(),
            start: Point::new(x, y),
            speed: 1.0,
            capabilities: None,
            dynamics: Dynamics::default(),
            velocity: Point::new(0.0, 0.0),
        }
    }

    fn waypoint(id: &str, x: f64, y: f64, kind: Option<&str>) -> Waypoint {
        Waypoint {
            id: id.into(),
            pos: Point::new(x, y),
            kind: kind.map(str::to_string),
        }
    }

    /// Two vehicles 1 km apart, each flying two waypoints east of it.
    fn two_lanes() -> Scenario {
        let mut s = random(1, 1, 0);
        s.zones.clear();
        s.vehicles = vec![vehicle("v1", 0.0, 0.0), vehicle("v2", 0.0, 1000.0)];
        s.waypoints = vec![
            waypoint("a", 100.0, 0.0, None),
            waypoint("b", 200.0, 0.0, None),
            waypoint("c", 100.0, 1000.0, None),
            waypoint("d", 200.0, 1000.0, None),
        ];
        s
    }

    #[test]
    fn local_repair_puts_a_new_waypoint_into_one_route_and_moves_nothing_else() {
        let s = random(7, 4, 12);
        let mut current = routes_of(&s);
        // Waypoint 5 arrives late: it is in no route yet.
        for r in &mut current {
            r.retain(|&w| w != 5);
        }
        let r = replan(
            &s,
            &geometry(&s, None).unwrap(),
            &current,
            &Change::default(),
            &only(Tier::Local),
            &exact(),
        )
        .unwrap();
        assert_eq!(r.tier, Tier::Local);
        assert_eq!(r.touched.len(), 1, "{r:?}");
        let v = r.touched[0];
        assert!(r.routes[v].contains(&5));
        for u in (0..4).filter(|&u| u != v) {
            assert_eq!(r.routes[u], current[u]);
        }
        let mut without = r.routes[v].clone();
        without.retain(|&w| w != 5);
        assert_eq!(
            without, current[v],
            "the host's other waypoints keep their order"
        );
        assert_partition(&s, &r.routes);
        assert!(r.objective >= r.objective_before - 1e-9);
    }

    #[test]
    fn a_lost_vehicle_s_waypoints_are_all_reinserted_among_the_others() {
        let mut s = random(3, 4, 12);
        let mut current = routes_of(&s);
        let orphans = current[0].len();
        assert!(orphans > 0);
        s.vehicles.remove(0);
        current.remove(0);
        let r = replan(
            &s,
            &geometry(&s, None).unwrap(),
            &current,
            &Change::default(),
            &only(Tier::Local),
            &exact(),
        )
        .unwrap();
        assert_eq!(r.tier, Tier::Local);
        assert_partition(&s, &r.routes);
        assert!(!r.touched.is_empty());
    }

    #[test]
    fn a_zone_across_one_route_replans_that_vehicle_alone() {
        let mut s = two_lanes();
        let current = vec![vec![0, 1], vec![2, 3]];
        s.zones = vec![Zone {
            id: "new".into(),
            polygon: Polygon::rect(140.0, -20.0, 160.0, 20.0).unwrap(),
        }];
        let change = Change {
            previous_zones: Some(Vec::new()),
            joined: Vec::new(),
        };
        let table_times = crate::plan::geometry(&s, None).map(|g| g.times).unwrap();
        let rows = timing::rows(&s).unwrap();
        let table = RouteTable::new(&table_times, &rows, &s.planner);
        assert_eq!(influenced(&s, &table, &current, &change, 3), vec![0]);
        for tier in [Tier::SubTeam, Tier::Local] {
            let r = replan(
                &s,
                &geometry(&s, None).unwrap(),
                &current,
                &change,
                &only(tier),
                &exact(),
            )
            .unwrap();
            assert_eq!(r.tier, tier);
            assert_eq!(r.touched, vec![0], "{tier:?}: the detour changes v1's path");
            assert_eq!(r.routes[1], current[1]);
        }
        // Without the zone change nothing is touched.
        let r = replan(
            &s,
            &geometry(&s, None).unwrap(),
            &current,
            &Change::default(),
            &only(Tier::SubTeam),
            &exact(),
        )
        .unwrap();
        assert!(r.touched.is_empty(), "{r:?}");
        // A zone removed influences the vehicle it made detour, too.
        let removed = Change {
            previous_zones: Some(s.zones.clone()),
            joined: Vec::new(),
        };
        s.zones.clear();
        let times = crate::plan::geometry(&s, None).map(|g| g.times).unwrap();
        let table = RouteTable::new(&times, &rows, &s.planner);
        assert_eq!(influenced(&s, &table, &current, &removed, 3), vec![0]);
    }

    #[test]
    fn a_waypoint_local_repair_cannot_place_is_placed_by_a_larger_tier() {
        let mut s = two_lanes();
        s.planner.n_max = Some(3);
        // Only v1 may take "e", and its route is full: someone must trade.
        s.vehicles[0].capabilities = Some(vec!["x".into()]);
        s.vehicles[1].capabilities = Some(Vec::new());
        s.waypoints.push(waypoint("e", 150.0, 50.0, Some("x")));
        let current = vec![vec![0, 1, 2], vec![3]];
        let r = replan(
            &s,
            &geometry(&s, None).unwrap(),
            &current,
            &Change::default(),
            &only(Tier::Local),
            &exact(),
        )
        .unwrap();
        assert_ne!(r.tier, Tier::Local);
        assert!(r.attempts[0].outcome.is_err(), "{:?}", r.attempts);
        assert_partition(&s, &r.routes);
        assert!(r.routes[0].contains(&4));
    }

    #[test]
    fn auto_upgrades_only_for_a_gain_above_min_gain() {
        let s = random(5, 4, 10);
        // Everything on one vehicle: a bad plan that re-allocation improves a lot.
        let current = vec![(0..9).collect(), Vec::new(), Vec::new(), Vec::new()];
        let auto = |min_gain| ReplanConfig {
            min_gain,
            budget_s: 30.0,
            ..ReplanConfig::default()
        };
        let r = replan(
            &s,
            &geometry(&s, None).unwrap(),
            &current,
            &Change::default(),
            &auto(0.01),
            &exact(),
        )
        .unwrap();
        assert_ne!(r.tier, Tier::Local, "{:?}", r.attempts);
        let local_j = r.attempts[0].outcome.clone().unwrap();
        assert!(r.objective < local_j * 0.99);
        // Asking for a 99.99% gain keeps local repair, though every tier ran.
        let r = replan(
            &s,
            &geometry(&s, None).unwrap(),
            &current,
            &Change::default(),
            &auto(0.9999),
            &exact(),
        )
        .unwrap();
        assert_eq!(r.tier, Tier::Local);
        assert_eq!(r.attempts.len(), 3);
        assert_eq!(
            r.touched.len(),
            1,
            "local repair placed the open waypoint only"
        );
        assert_eq!(r.routes[0], current[0]);
    }
}
