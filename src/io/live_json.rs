//! The bridge's picture ([`FleetView`]) as the JSON document of the live map's `/api/state`:
//! `{t, phase, vehicles: [{id, system, autopilot, alive, given_up, lost, flying, position:
//! [lat, lon, alt] | null, heading_deg, path: [[lat, lon]...], assigned: [...]}], targets: [{id,
//! position: [lat, lon], state: "open" | "assigned" | "visited", vehicle, at}], zones: [{id,
//! outline}]}`. A vehicle is `lost` when it is no longer heard or was given up.

use serde_json::{json, Value};

use crate::bridge::core::{FleetView, TargetState};

/// The `/api/state` document.
pub fn view_json(v: &FleetView) -> String {
    let vehicles: Vec<Value> = v
        .vehicles
        .iter()
        .map(|x| {
            json!({
                "id": x.id, "system": x.system, "autopilot": x.autopilot,
                "alive": x.alive, "given_up": x.given_up,
                "lost": x.given_up || (!x.alive && x.position.is_some()),
                "flying": x.flying,
                "position": x.position.map(|(la, lo, al)| json!([la, lo, al])),
                "heading_deg": x.heading_deg,
                "path": x.path.iter().map(|&(la, lo)| json!([la, lo])).collect::<Vec<_>>(),
                "assigned": x.assigned,
            })
        })
        .collect();
    let targets: Vec<Value> = v
        .targets
        .iter()
        .map(|t| {
            let (state, vehicle, at) = match &t.state {
                TargetState::Open => ("open", None, None),
                TargetState::Assigned { vehicle } => ("assigned", Some(vehicle), None),
                TargetState::Visited { vehicle, at } => ("visited", Some(vehicle), Some(*at)),
            };
            json!({"id": t.id, "position": [t.position.0, t.position.1], "state": state,
                   "vehicle": vehicle, "at": at})
        })
        .collect();
    let zones: Vec<Value> = v
        .zones
        .iter()
        .map(|z| {
            let outline: Vec<Value> = z.outline.iter().map(|&(la, lo)| json!([la, lo])).collect();
            json!({"id": z.id, "outline": outline})
        })
        .collect();
    json!({"t": v.t, "phase": v.phase, "vehicles": vehicles, "targets": targets, "zones": zones})
        .to_string()
}
