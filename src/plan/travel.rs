//! Where a plan's vehicles can fly and how long it takes: the obstacles (the zones inflated
//! by the margin), the positions checked against them, and the shortest-path travel times
//! between every vehicle start and waypoint ([`Times`]), built once per plan as its
//! [`Geometry`] and reusable by the next plan ([`GeometryCache`]).
//!
//! Owns the path table of a plan. May not touch the engines or the clock; it is the first
//! stage and knows nothing of what comes after.

use crate::geometry::{ObstacleSet, PathTable, Point, PointClass};
use crate::plan::{Column, PlanError, VehicleTimes};
use crate::scenario::Scenario;

/// Travel times between the scenario's key points for every vehicle, with capabilities.
pub struct Times<'a> {
    pub(super) scenario: &'a Scenario,
    pub(super) table: PathTable,
    pub return_to_start: bool,
}

impl<'a> Times<'a> {
    /// Keys are vehicle starts (0..N_V) then waypoints; `previous` (a table and the obstacles
    /// it was built over) is reused where the keys and the obstacles are the same.
    pub(super) fn new(
        scenario: &'a Scenario,
        obstacles: &ObstacleSet,
        previous: Option<(&PathTable, &ObstacleSet)>,
    ) -> Self {
        let keys: Vec<Point> = scenario
            .vehicles
            .iter()
            .map(|v| v.start)
            .chain(scenario.waypoints.iter().map(|w| w.pos))
            .collect();
        let table = match previous {
            Some((table, was)) => PathTable::build_reusing(obstacles, &keys, table, was),
            None => PathTable::build(obstacles, &keys),
        };
        Self {
            scenario,
            table,
            return_to_start: scenario.planner.return_to_start,
        }
    }

    pub fn vehicles(&self) -> usize {
        self.scenario.vehicles.len()
    }

    pub fn waypoints(&self) -> usize {
        self.scenario.waypoints.len()
    }

    pub(super) fn wkey(&self, w: usize) -> usize {
        self.vehicles() + w
    }

    pub(super) fn speed(&self, v: usize) -> f64 {
        self.scenario.vehicles[v].speed
    }

    pub fn can_serve(&self, v: usize, w: usize) -> bool {
        self.scenario.vehicles[v].can_serve(&self.scenario.waypoints[w])
    }

    pub fn from_start(&self, v: usize, w: usize) -> f64 {
        self.table.length(v, self.wkey(w)) / self.speed(v)
    }

    pub fn between(&self, v: usize, a: usize, b: usize) -> f64 {
        self.table.length(self.wkey(a), self.wkey(b)) / self.speed(v)
    }

    pub fn back(&self, v: usize, w: usize) -> f64 {
        self.table.length(self.wkey(w), v) / self.speed(v)
    }

    /// The fastest capable vehicle's time from its start to waypoint w (and back with
    /// return_to_start); infinite when no capable vehicle reaches it.
    pub fn fastest_trip(&self, w: usize) -> f64 {
        (0..self.vehicles())
            .filter(|&v| self.can_serve(v, w))
            .map(|v| {
                let go = self.from_start(v, w);
                if self.return_to_start {
                    go + self.back(v, w)
                } else {
                    go
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Shortest path length between key points: vehicle starts 0..N_V, then waypoints.
    pub fn key_length(&self, a: usize, b: usize) -> f64 {
        self.table.length(a, b)
    }

    /// Waypoints vehicle v can serve and reach.
    pub(super) fn candidates(&self, v: usize) -> Vec<usize> {
        (0..self.waypoints())
            .filter(|&w| self.can_serve(v, w) && self.from_start(v, w).is_finite())
            .collect()
    }

    /// The travel-time tables for vehicle v over `candidates`.
    pub fn vehicle_times<'c>(&self, v: usize, candidates: &'c [usize]) -> VehicleTimes<'c> {
        let m = candidates.len();
        let mut between = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                between[i * m + j] = self.between(v, candidates[i], candidates[j]);
            }
        }
        VehicleTimes {
            vehicle: v,
            candidates,
            from_start: candidates.iter().map(|&w| self.from_start(v, w)).collect(),
            between,
            to_start: self
                .return_to_start
                .then(|| candidates.iter().map(|&w| self.back(v, w)).collect()),
        }
    }

    /// The column for vehicle v flying `order` (waypoint indices).
    pub fn column(&self, v: usize, order: &[usize]) -> Column {
        let positions: Vec<usize> = (0..order.len()).collect();
        self.vehicle_times(v, order).column(&positions)
    }

    /// The flown polyline for vehicle v visiting `order`: every leg's shortest path, or
    /// [`PlanError::NoPath`] for a leg whose table has a length but no polyline (a defect of
    /// the table: a leg is never left out, or its target would be missing from the mission).
    pub(super) fn polyline(&self, v: usize, order: &[usize]) -> Result<Vec<Point>, PlanError> {
        if order.is_empty() {
            return Ok(Vec::new());
        }
        let mut keys = vec![v];
        keys.extend(order.iter().map(|&w| self.wkey(w)));
        if self.return_to_start {
            keys.push(v);
        }
        let mut points = vec![self.table.nodes_point(v)];
        for leg in keys.windows(2) {
            let p = self.table.path(leg[0], leg[1]).ok_or_else(|| {
                let name = |key: usize| match key.checked_sub(self.vehicles()) {
                    Some(w) => self.scenario.waypoints[w].id.clone(),
                    None => format!("the start of {}", self.scenario.vehicles[key].id),
                };
                PlanError::NoPath {
                    vehicle: self.scenario.vehicles[v].id.clone(),
                    from: name(leg[0]),
                    to: name(leg[1]),
                }
            })?;
            points.extend_from_slice(&p.points[1..]);
        }
        Ok(points)
    }
}

/// Checks that every start and waypoint is outside the no-fly region.
fn check_positions(scenario: &Scenario, obstacles: &ObstacleSet) -> Result<(), PlanError> {
    let zone = |i: usize| scenario.zones[i].id.clone();
    let margin = scenario.planner.margin;
    for v in &scenario.vehicles {
        match obstacles.classify(v.start) {
            PointClass::Free => {}
            PointClass::InZone(z) => {
                return Err(PlanError::StartInZone {
                    vehicle: v.id.clone(),
                    zone: zone(z),
                })
            }
            PointClass::InMargin(z) => {
                return Err(PlanError::StartInMargin {
                    vehicle: v.id.clone(),
                    zone: zone(z),
                    margin,
                })
            }
        }
    }
    for w in &scenario.waypoints {
        match obstacles.classify(w.pos) {
            PointClass::Free => {}
            PointClass::InZone(z) => {
                return Err(PlanError::WaypointInZone {
                    waypoint: w.id.clone(),
                    zone: zone(z),
                })
            }
            PointClass::InMargin(z) => {
                return Err(PlanError::WaypointInMargin {
                    waypoint: w.id.clone(),
                    zone: zone(z),
                    margin,
                })
            }
        }
    }
    Ok(())
}

/// The shortest legal polyline from `a` to `b` around the scenario's zones (with its margin),
/// or `None` when one of them is enclosed.
pub fn shortest_path(scenario: &Scenario, a: Point, b: Point) -> Option<Vec<Point>> {
    let table = PathTable::build(&obstacles(scenario), &[a, b]);
    table.path(0, 1).map(|p| p.points)
}

/// The shortest path visiting `points` in order (the first point once, each leg around the
/// zones), or `None` when a leg has no path.
pub fn path_through(scenario: &Scenario, points: &[Point]) -> Option<Vec<Point>> {
    let table = PathTable::build(&obstacles(scenario), points);
    let mut path = points.first().copied().into_iter().collect::<Vec<_>>();
    for k in 1..points.len() {
        let leg = table.path(k - 1, k)?.points;
        path.extend(leg.into_iter().skip(1));
    }
    Some(path)
}

/// The obstacle set a scenario's paths avoid (its zones inflated by the margin).
pub fn obstacles(scenario: &Scenario) -> ObstacleSet {
    obstacles_of(scenario, &scenario.zones)
}

/// The obstacle set of `zones` with the scenario's margin, arc step and operating area.
pub fn obstacles_of(scenario: &Scenario, zones: &[crate::scenario::Zone]) -> ObstacleSet {
    ObstacleSet::new(
        zones.iter().map(|z| z.polygon.clone()).collect(),
        scenario.planner.margin,
        scenario.planner.arc_step_deg.to_radians(),
    )
    .with_area(scenario.area.clone())
}

/// What every plan of a scenario starts from: its obstacles (the zones inflated by the margin)
/// and the shortest-path tables between its key points, with the positions checked. Built once
/// and shared by a replan's tiers and the plan of the routes they choose.
pub struct Geometry<'a> {
    pub obstacles: ObstacleSet,
    pub times: Times<'a>,
}

/// What a later plan may reuse of a geometry: its obstacles and shortest-path table, owned
/// (a replan keeps the last plan's; [`geometry`]).
#[derive(Debug, Clone)]
pub struct GeometryCache {
    obstacles: ObstacleSet,
    table: PathTable,
}

impl Geometry<'_> {
    pub fn into_cache(self) -> GeometryCache {
        GeometryCache {
            obstacles: self.obstacles,
            table: self.times.table,
        }
    }
}

/// The geometry of `scenario`, reusing `cache` when given (`PathTable::build_reusing`): the
/// visibility between points both problems hold, away from any zone that changed, and with the
/// same zones the paths between them, are not searched again (a replan where the vehicles
/// moved, a few targets came or went or a zone changed costs what changed, not the whole
/// table). Fails when a start or waypoint lies in a zone or its margin.
pub fn geometry<'a>(
    scenario: &'a Scenario,
    cache: Option<&GeometryCache>,
) -> Result<Geometry<'a>, PlanError> {
    let obstacles = obstacles(scenario);
    check_positions(scenario, &obstacles)?;
    let previous = cache.map(|c| (&c.table, &c.obstacles));
    let times = Times::new(scenario, &obstacles, previous);
    Ok(Geometry { obstacles, times })
}
