//! Seeded random scenarios: the benchmarks' instances and the property tests' (the same
//! seed gives the same scenario on every machine).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{PlannerConfig, Scenario, Vehicle, Waypoint, Zone};
use crate::geometry::{Point, Polygon};

/// Shape of a random scenario.
#[derive(Debug, Clone, Copy)]
pub struct RandomShape {
    pub vehicles: usize,
    pub waypoints: usize,
    pub zones: usize,
    /// Number of waypoint types; 0 = untyped, every vehicle serves everything.
    pub types: usize,
    /// Side of the square area, metres.
    pub size: f64,
}

/// A planner configuration with no limits, for generated scenarios.
pub fn open_config(alpha: f64) -> PlannerConfig {
    PlannerConfig {
        alpha,
        n_max: None,
        t_max: None,
        margin: 0.0,
        every_vehicle_used: false,
        return_to_start: false,
        mip_gap: crate::io::scenario_file::DEFAULT_MIP_GAP,
        time_limit_s: crate::io::scenario_file::DEFAULT_TIME_LIMIT_S,
        arc_step_deg: crate::io::scenario_file::DEFAULT_ARC_STEP_DEG,
        wait: crate::scenario::WaitMode::Loiter,
        detail: None,
        method: crate::scenario::Method::Auto,
        max_columns: crate::io::scenario_file::DEFAULT_MAX_COLUMNS,
        seed: 0,
        search: crate::scenario::SearchConfig {
            iterations: None,
            stall_iterations: Some(crate::io::scenario_file::DEFAULT_STALL_ITERATIONS),
            pool_size: crate::io::scenario_file::DEFAULT_POOL_SIZE,
            polish: true,
        },
    }
}

/// A seeded random scenario: rectangular zones that may overlap, points outside every zone,
/// random capabilities such that every type has at least one capable vehicle.
pub fn random_scenario(seed: u64, shape: RandomShape, planner: PlannerConfig) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let size = shape.size;
    let mut zones = Vec::new();
    for i in 0..shape.zones {
        let (w, h) = (
            rng.gen_range(0.05..0.2) * size,
            rng.gen_range(0.05..0.2) * size,
        );
        let (x, y) = (
            rng.gen_range(0.1..0.8) * size,
            rng.gen_range(0.1..0.8) * size,
        );
        if let Ok(polygon) = Polygon::rect(x, y, x + w, y + h) {
            zones.push(Zone {
                id: format!("z{}", i + 1),
                polygon,
            });
        }
    }
    let obstacles = crate::geometry::ObstacleSet::new(
        zones.iter().map(|z| z.polygon.clone()).collect(),
        planner.margin,
        planner.arc_step_deg.to_radians(),
    );
    let free_point = |rng: &mut ChaCha8Rng| loop {
        let p = Point::new(rng.gen_range(0.0..size), rng.gen_range(0.0..size));
        if obstacles.classify(p) == crate::geometry::PointClass::Free {
            return p;
        }
    };
    let type_name = |t: usize| format!("type{}", t + 1);
    let mut vehicles: Vec<Vehicle> = (0..shape.vehicles)
        .map(|i| {
            let start = free_point(&mut rng);
            let capabilities = (shape.types > 0).then(|| {
                let caps: Vec<String> = (0..shape.types)
                    .filter(|_| rng.gen_bool(0.6))
                    .map(type_name)
                    .collect();
                caps
            });
            Vehicle {
                id: format!("v{}", i + 1),
                start,
                speed: rng.gen_range(0.8..1.5),
                capabilities,
                dynamics: crate::scenario::Dynamics::default(),
                velocity: Point::new(0.0, 0.0),
            }
        })
        .collect();
    for t in 0..shape.types {
        let name = type_name(t);
        let covered = vehicles
            .iter()
            .any(|v| v.capabilities.as_ref().is_some_and(|c| c.contains(&name)));
        if !covered {
            let v = rng.gen_range(0..vehicles.len());
            if let Some(c) = vehicles[v].capabilities.as_mut() {
                c.push(name);
            }
        }
    }
    let waypoints = (0..shape.waypoints)
        .map(|i| Waypoint {
            id: format!("w{}", i + 1),
            pos: free_point(&mut rng),
            kind: (shape.types > 0).then(|| type_name(rng.gen_range(0..shape.types))),
        })
        .collect();
    Scenario {
        area: None,
        planner,
        vehicles,
        waypoints,
        zones,
        timing: Vec::new(),
    }
}
