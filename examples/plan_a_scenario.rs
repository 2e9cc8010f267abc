//! Plan a scenario and read the plan: three vehicles, five targets and a no-fly zone, solved
//! with the paper's MILP on HiGHS.
//!
//! `cargo run --example plan_a_scenario`

use std::path::Path;

use mavfleet::io::scenario_file::{self, Placed, Source};
use mavfleet::plan::{self, CostMethod, Method, PlanOptions};

const SCENARIO: &str = r#"
[planner]
alpha = 0.1
[[vehicle]]
id = "uav1"
start = [0.0, 0.0]
speed = 10.0
[[vehicle]]
id = "uav2"
start = [0.0, 50.0]
speed = 10.0
[[vehicle]]
id = "uav3"
start = [0.0, 100.0]
speed = 10.0
[[waypoint]]
id = "t1"
pos = [150.0, 10.0]
[[waypoint]]
id = "t2"
pos = [180.0, 60.0]
[[waypoint]]
id = "t3"
pos = [120.0, 120.0]
[[waypoint]]
id = "t4"
pos = [220.0, 20.0]
[[waypoint]]
id = "t5"
pos = [230.0, 100.0]
[[nfz]]
id = "z1"
rect = [60.0, 20.0, 100.0, 70.0]
"#;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario =
        scenario_file::place::<Placed>(Source::text(SCENARIO, Path::new("example.toml")))
            .map(|p| p.scenario)?;
    let options = PlanOptions {
        method: Method::Exact,
        costs: CostMethod::Dp,
    };
    let plan = plan::plan(&scenario, plan::Request::new(options))?;
    assert!(
        plan.vehicles
            .iter()
            .map(|v| v.waypoints.len())
            .sum::<usize>()
            == 5
    );
    println!(
        "J = {:.1} s, mission time {:.1} s",
        plan.objective, plan.mission_time
    );
    for (vehicle, route) in scenario.vehicles.iter().zip(&plan.vehicles) {
        let visits: Vec<String> = route
            .waypoints
            .iter()
            .zip(&route.arrivals)
            .map(|(&w, t)| format!("{} at {t:.1} s", scenario.waypoints[w].id))
            .collect();
        println!("{}: {}", vehicle.id, visits.join(", "));
    }
    Ok(())
}
