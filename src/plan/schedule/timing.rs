//! Timing constraints between waypoints ("A at least `gap` before B") on a fixed allocation:
//! the earliest schedule (start delays and loiters) that meets them, or the constraints that
//! make it impossible.
//!
//! For a fixed allocation the constraints are difference constraints over a few event times:
//! each vehicle's start `s_p` and, when loitering is allowed, its departure `d_i` from every
//! constrained waypoint it serves. Every arrival is one of these times plus a known travel time,
//! so "B - A >= gap" and "B - A <= max_gap" become edges of a graph, and the earliest schedule is
//! the longest path from a zero-time node (Bellman-Ford). A positive cycle is an infeasible set
//! of constraints, and its edges name them. The earliest schedule minimises every finish time
//! at once, hence any objective that grows with them (J in particular).
//!
//! The MILP in `alloc` chooses the allocation; this module turns the chosen columns into exact
//! delays (free of big-M round-off), checks the greedy baseline and serves as the reference in
//! tests.

use crate::scenario::{Scenario, TimingFirst, WaitMode};

use crate::plan::exact::costs::Column;
use crate::plan::PlanError;

/// A timing constraint with waypoint indices.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingRow {
    pub label: String,
    pub first: First,
    pub then: usize,
    pub gap: f64,
    pub max_gap: Option<f64>,
}

/// The earlier end of a constraint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum First {
    Waypoint(usize),
    /// A fixed time from the mission start (may be negative after a replan).
    At(f64),
}

impl TimingRow {
    /// The waypoints this constraint names.
    pub fn waypoints(&self) -> impl Iterator<Item = usize> + '_ {
        let first = match self.first {
            First::Waypoint(w) => Some(w),
            First::At(_) => None,
        };
        first.into_iter().chain(std::iter::once(self.then))
    }
}

/// Resolves a scenario's constraints to waypoint indices.
pub fn rows(scenario: &Scenario) -> Result<Vec<TimingRow>, PlanError> {
    let index = |id: &str, label: &str| {
        scenario
            .waypoints
            .iter()
            .position(|w| w.id == id)
            .ok_or_else(|| PlanError::TimingUnknownWaypoint {
                constraint: label.to_owned(),
                waypoint: id.to_owned(),
            })
    };
    scenario
        .timing
        .iter()
        .map(|t| {
            Ok(TimingRow {
                label: t.label.clone(),
                first: match &t.first {
                    TimingFirst::Waypoint(id) => First::Waypoint(index(id, &t.label)?),
                    TimingFirst::At(time) => First::At(*time),
                },
                then: index(&t.then, &t.label)?,
                gap: t.gap,
                max_gap: t.max_gap,
            })
        })
        .collect()
}

/// The timed form of an allocation, one entry per vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub start_delay: Vec<f64>,
    /// Absolute arrival time at each of the vehicle's waypoints, in visiting order.
    pub arrivals: Vec<Vec<f64>>,
    /// Time waited at each of the vehicle's waypoints after arriving, in visiting order.
    pub loiter: Vec<Vec<f64>>,
    /// Absolute completion time (0 for a vehicle without waypoints).
    pub finish: Vec<f64>,
}

/// Constraints that no schedule of the allocation can meet (the labels of a positive cycle).
#[derive(Debug, Clone, PartialEq)]
pub struct Unschedulable {
    pub constraints: Vec<usize>,
}

/// Comparisons of times below this are ties (seconds).
const TOL: f64 = 1e-9;

/// The earliest schedule of `routes` (one column per vehicle, travel times without waiting)
/// that meets `rows`, with each vehicle starting no earlier than `min_start[p]`.
pub fn schedule(
    routes: &[Column],
    rows: &[TimingRow],
    mode: WaitMode,
    min_start: &[f64],
) -> Result<Schedule, Unschedulable> {
    schedule_bounded(routes, rows, mode, min_start, &[])
}

/// Rounds of [`schedule_in_whole_seconds`] before it gives up making waits whole.
const WHOLE_WAIT_ROUNDS: usize = 64;

/// The earliest schedule whose loiters are whole seconds (what ArduPilot stores of a
/// NAV_LOITER_TIME), meeting every constraint: each fractional loiter becomes a lower bound of
/// the next whole second and the schedule is solved again, until every loiter is whole. The
/// least solution only grows with its lower bounds, so loiters never shrink between rounds.
/// Start delays stay fractional (NAV_DELAY keeps them). `None` when no such schedule exists
/// (a `max_gap` that whole seconds overshoot) or the rounds run out.
pub fn schedule_in_whole_seconds(
    routes: &[Column],
    rows: &[TimingRow],
    mode: WaitMode,
    min_start: &[f64],
) -> Option<Schedule> {
    let whole = |l: f64| (l - WHOLE_SLACK).ceil().max(0.0);
    let mut bounds: Vec<Vec<f64>> = Vec::new();
    for _ in 0..WHOLE_WAIT_ROUNDS {
        let s = schedule_bounded(routes, rows, mode, min_start, &bounds).ok()?;
        let is_whole = s
            .loiter
            .iter()
            .flatten()
            .all(|&l| (l - whole(l)).abs() <= WHOLE_SLACK);
        if is_whole {
            return Some(s);
        }
        bounds = s
            .loiter
            .iter()
            .map(|ls| ls.iter().map(|&l| whole(l)).collect())
            .collect();
    }
    None
}

/// Loiters within this of a whole second count as whole (floating-point noise).
const WHOLE_SLACK: f64 = 1e-6;

/// [`schedule`] with a least loiter per vehicle and waypoint position (`min_loiter[p][k]`;
/// missing entries are 0; only waypoints with a departure node, i.e. constrained ones in loiter
/// mode, can wait).
fn schedule_bounded(
    routes: &[Column],
    rows: &[TimingRow],
    mode: WaitMode,
    min_start: &[f64],
    min_loiter: &[Vec<f64>],
) -> Result<Schedule, Unschedulable> {
    let nv = routes.len();
    let mut constrained = std::collections::HashSet::new();
    for r in rows {
        constrained.extend(r.waypoints());
    }
    // Node 0 is time zero, 1..=nv the starts, then one departure node per constrained waypoint
    // a vehicle serves (loiter mode only).
    let mut nodes = 1 + nv;
    // Per vehicle and position: the node the arrival is measured from and the offset.
    let mut base: Vec<Vec<(usize, f64)>> = Vec::with_capacity(nv);
    let mut departure: Vec<Vec<Option<usize>>> = Vec::with_capacity(nv);
    let mut edges: Vec<(usize, usize, f64, Option<usize>)> = Vec::new();
    let mut at = std::collections::HashMap::new();
    for (p, route) in routes.iter().enumerate() {
        let s = 1 + p;
        edges.push((0, s, min_start.get(p).copied().unwrap_or(0.0), None));
        let (mut node, mut t0) = (s, 0.0);
        let mut b = Vec::new();
        let mut d = Vec::new();
        for (k, (&w, &t)) in route.waypoints.iter().zip(&route.arrivals).enumerate() {
            b.push((node, t - t0));
            at.insert(w, (p, k));
            if mode == WaitMode::Loiter && constrained.contains(&w) {
                let dn = nodes;
                nodes += 1;
                let least = min_loiter
                    .get(p)
                    .and_then(|l| l.get(k))
                    .copied()
                    .unwrap_or(0.0);
                edges.push((node, dn, t - t0 + least, None));
                d.push(Some(dn));
                node = dn;
                t0 = t;
            } else {
                d.push(None);
            }
        }
        base.push(b);
        departure.push(d);
    }
    let arrival_of = |w: usize| at.get(&w).map(|&(p, k)| base[p][k]);
    for (i, r) in rows.iter().enumerate() {
        let a = match r.first {
            First::Waypoint(w) => arrival_of(w),
            First::At(t) => Some((0, t)),
        };
        let (Some((na, oa)), Some((nb, ob))) = (a, arrival_of(r.then)) else {
            continue;
        };
        edges.push((na, nb, oa + r.gap - ob, Some(i)));
        if let Some(m) = r.max_gap {
            edges.push((nb, na, ob - oa - m, Some(i)));
        }
    }

    let dist = longest_paths(nodes, &edges)?;

    let mut out = Schedule {
        start_delay: Vec::with_capacity(nv),
        arrivals: Vec::with_capacity(nv),
        loiter: Vec::with_capacity(nv),
        finish: Vec::with_capacity(nv),
    };
    for (p, route) in routes.iter().enumerate() {
        out.start_delay.push(dist[1 + p]);
        let arrivals: Vec<f64> = base[p].iter().map(|&(n, o)| dist[n] + o).collect();
        let loiter: Vec<f64> = departure[p]
            .iter()
            .zip(&arrivals)
            .map(|(d, &a)| d.map_or(0.0, |n| (dist[n] - a).max(0.0)))
            .collect();
        let finish = match route.waypoints.len() {
            0 => 0.0,
            n => arrivals[n - 1] + loiter[n - 1] + (route.cost - route.arrivals[n - 1]),
        };
        out.arrivals.push(arrivals);
        out.loiter.push(loiter);
        out.finish.push(finish);
    }
    Ok(out)
}

/// Longest times from node 0 over `edges` (from, to, least gap, timing row), by Bellman-Ford;
/// a positive cycle (the constraints contradict each other) is the error, with its rows.
fn longest_paths(
    nodes: usize,
    edges: &[(usize, usize, f64, Option<usize>)],
) -> Result<Vec<f64>, Unschedulable> {
    let mut dist = vec![f64::NEG_INFINITY; nodes];
    let mut pred: Vec<Option<usize>> = vec![None; nodes];
    dist[0] = 0.0;
    let mut changed_last = None;
    for _ in 0..nodes {
        changed_last = None;
        for (e, &(u, v, w, _)) in edges.iter().enumerate() {
            if dist[u] > f64::NEG_INFINITY && dist[u] + w > dist[v] + TOL {
                dist[v] = dist[u] + w;
                pred[v] = Some(e);
                changed_last = Some(v);
            }
        }
        if changed_last.is_none() || dist[0] > TOL {
            break;
        }
    }
    let cycle_from = if dist[0] > TOL { Some(0) } else { changed_last };
    match cycle_from {
        Some(start) => Err(Unschedulable {
            constraints: cycle_labels(edges, &pred, start, nodes),
        }),
        None => Ok(dist),
    }
}

/// The constraint labels on the positive cycle reached by walking predecessors from `start`.
fn cycle_labels(
    edges: &[(usize, usize, f64, Option<usize>)],
    pred: &[Option<usize>],
    start: usize,
    nodes: usize,
) -> Vec<usize> {
    // Walking `nodes` steps back from a node still changing lands on the cycle.
    let mut v = start;
    for _ in 0..nodes {
        match pred[v] {
            Some(e) => v = edges[e].0,
            None => break,
        }
    }
    let mut labels = Vec::new();
    let first = v;
    for _ in 0..nodes {
        let Some(e) = pred[v] else { break };
        if let Some(l) = edges[e].3 {
            labels.push(l);
        }
        v = edges[e].0;
        if v == first {
            break;
        }
    }
    labels.sort_unstable();
    labels.dedup();
    labels
}

/// Constraints that contradict each other whatever the allocation (a cycle of gaps with a
/// positive sum, or a fixed time already too late), checked on arrival times alone.
pub fn contradictions(rows: &[TimingRow], waypoints: usize) -> Option<Vec<usize>> {
    // One pseudo-vehicle per waypoint, arriving at time 0, shows the graph of the constraints
    // alone: delays are free, so only the constraints' own cycles can be infeasible.
    let routes: Vec<Column> = (0..waypoints)
        .map(|w| Column {
            vehicle: w,
            waypoints: vec![w],
            arrivals: vec![0.0],
            cost: 0.0,
        })
        .collect();
    schedule(&routes, rows, WaitMode::StartDelay, &[])
        .err()
        .map(|u| u.constraints)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn col(v: usize, wps: &[usize], arrivals: &[f64], cost: f64) -> Column {
        Column {
            vehicle: v,
            waypoints: wps.to_vec(),
            arrivals: arrivals.to_vec(),
            cost,
        }
    }

    fn row(first: usize, then: usize, gap: f64, max_gap: Option<f64>) -> TimingRow {
        TimingRow {
            label: format!("{first}->{then}"),
            first: First::Waypoint(first),
            then,
            gap,
            max_gap,
        }
    }

    #[test]
    fn a_start_delay_makes_the_later_vehicle_wait() {
        // Vehicle 0 reaches w0 at 4, vehicle 1 reaches w1 at 6; w0 must be 5 before w1.
        let routes = [col(0, &[0], &[4.0], 4.0), col(1, &[1], &[6.0], 6.0)];
        let s = schedule(&routes, &[row(0, 1, 5.0, None)], WaitMode::StartDelay, &[]).unwrap();
        assert_eq!(s.start_delay, vec![0.0, 3.0]);
        assert_eq!(s.arrivals, vec![vec![4.0], vec![9.0]]);
        assert_eq!(s.finish, vec![4.0, 9.0]);
    }

    #[test]
    fn whole_second_waits_are_retimed_so_every_constraint_still_holds() {
        // Vehicle 0: w0 at 1, w2 at 2; vehicle 1: w3 at 8. w0 at least 4.3 before w2 (a 3.3 s
        // loiter at w0), w2 at least 3 before w3.
        let routes = [col(0, &[0, 2], &[1.0, 2.0], 2.0), col(1, &[3], &[8.0], 8.0)];
        let rows = [row(0, 2, 4.3, None), row(2, 3, 3.0, None)];
        let exact = schedule(&routes, &rows, WaitMode::Loiter, &[]).unwrap();
        assert!((exact.loiter[0][0] - 3.3).abs() < 1e-9);
        assert!((exact.arrivals[1][0] - 8.3).abs() < 1e-9);
        let s = schedule_in_whole_seconds(&routes, &rows, WaitMode::Loiter, &[]).unwrap();
        assert_eq!(s.loiter[0], vec![4.0, 0.0], "3.3 s flown as 4 s");
        // Rounding the loiter alone would leave w3 at 8.3, only 2.3 after w2 at 6: re-timed.
        assert!((s.arrivals[0][1] - 6.0).abs() < 1e-9);
        assert!(s.arrivals[1][0] >= s.arrivals[0][1] + 3.0 - 1e-9);
        assert!(s.arrivals[0][1] >= s.arrivals[0][0] + 4.3 - 1e-9);
        // A window that whole seconds cannot meet has no such schedule.
        let tight = [row(0, 2, 4.3, Some(4.5))];
        assert!(schedule(&routes, &tight, WaitMode::Loiter, &[]).is_ok());
        assert_eq!(
            schedule_in_whole_seconds(&routes, &tight, WaitMode::Loiter, &[]),
            None
        );
    }

    #[test]
    fn a_window_can_delay_the_first_vehicle_too() {
        // w1 at 10 but w0 must be at most 2 before it: vehicle 0 waits 4.
        let routes = [col(0, &[0], &[4.0], 5.0), col(1, &[1], &[10.0], 10.0)];
        let s = schedule(
            &routes,
            &[row(0, 1, 1.0, Some(2.0))],
            WaitMode::StartDelay,
            &[],
        )
        .unwrap();
        assert_eq!(s.start_delay, vec![4.0, 0.0]);
        assert_eq!(s.finish, vec![9.0, 10.0]);
    }

    #[test]
    fn one_vehicle_needs_a_loiter_to_serve_both_ends() {
        // One vehicle visits w0 at 1 then w1 at 2; w0 must be 5 before w1.
        let routes = [col(0, &[0, 1], &[1.0, 2.0], 3.0)];
        let rows = [row(0, 1, 5.0, None)];
        let e = schedule(&routes, &rows, WaitMode::StartDelay, &[]).unwrap_err();
        assert_eq!(e.constraints, vec![0]);
        let s = schedule(&routes, &rows, WaitMode::Loiter, &[]).unwrap();
        assert_eq!(s.loiter, vec![vec![4.0, 0.0]]);
        assert_eq!(s.arrivals, vec![vec![1.0, 6.0]]);
        assert_eq!(s.finish, vec![7.0]);
        // Visiting them the other way round cannot be mended by waiting.
        let backwards = [col(0, &[1, 0], &[1.0, 2.0], 3.0)];
        assert!(schedule(&backwards, &rows, WaitMode::Loiter, &[]).is_err());
    }

    #[test]
    fn cycles_are_named_and_fixed_times_respected() {
        let rows = [
            row(0, 1, 1.0, None),
            row(1, 2, 1.0, None),
            row(2, 0, 1.0, None),
            row(0, 3, 1.0, None),
        ];
        assert_eq!(contradictions(&rows, 4), Some(vec![0, 1, 2]));
        assert_eq!(contradictions(&rows[..2], 4), None);
        // "w0 at most 1 after time -5" cannot hold: arrivals are never before 0.
        let late = [TimingRow {
            label: "fixed".into(),
            first: First::At(-5.0),
            then: 0,
            gap: 0.0,
            max_gap: Some(1.0),
        }];
        assert_eq!(contradictions(&late, 1), Some(vec![0]));
        let routes = [col(0, &[0], &[4.0], 4.0)];
        let release = [TimingRow {
            max_gap: None,
            first: First::At(3.0),
            gap: 2.0,
            ..late[0].clone()
        }];
        let s = schedule(&routes, &release, WaitMode::StartDelay, &[]).unwrap();
        assert_eq!(s.arrivals, vec![vec![5.0]]);
    }

    #[test]
    fn minimum_starts_shift_and_keep_constraints() {
        let routes = [col(0, &[0], &[4.0], 4.0), col(1, &[1], &[6.0], 6.0)];
        let s = schedule(
            &routes,
            &[row(0, 1, 5.0, None)],
            WaitMode::StartDelay,
            &[2.0, 0.0],
        )
        .unwrap();
        assert_eq!(s.start_delay, vec![2.0, 5.0]);
    }
}
