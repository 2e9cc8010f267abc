//! Follow the bridge's events as typed values: the demo's fleet (six simulated vehicles, one
//! lost on the way); each event is matched by kind, and printed as its summary line.
//!
//! `cargo run --example follow_events`

use std::path::Path;

use mavfleet::bench::demo::{self, DemoOptions};
use mavfleet::bridge::events::EventKind;
use mavfleet::io::scenario_file::{self, Placed, Source};

const SCENARIO: &str = include_str!("../configs/paper_6x12.toml");

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario =
        scenario_file::place::<Placed>(Source::text(SCENARIO, Path::new("paper_6x12.toml")))
            .map(|p| p.scenario)?;
    let report = demo::run(&scenario, DemoOptions::default()).await?;
    let (mut plans, mut reached) = (0, 0);
    for e in &report.events {
        match &e.kind {
            EventKind::Plan { .. } => plans += 1,
            EventKind::TargetReached { .. } => reached += 1,
            EventKind::VehicleLost {
                vehicle, unvisited, ..
            } => {
                println!("lost {vehicle} with {} targets unvisited", unvisited.len());
            }
            _ => {}
        }
        println!("{}", e);
    }
    assert!(report.all_visited);
    println!("{plans} plans, {reached} targets reached");
    Ok(())
}
