//! `mavfleet plan --qgc DIR`: the missions the bridge would upload for a plan (the same builder,
//! `bridge::mission::build`), one `.plan` per vehicle, and `fleet.json`.

use nalgebra::Vector3;

use super::export::{FleetEntry, ItemRole, VehicleExport};
use crate::bridge::mission::{self, MissionError, MissionSpec};
use crate::fleet::OnFinish;
use crate::geodesy::LocalFrame;
use crate::geometry::{Point, Polygon};
use crate::plan::{self, Plan};
use crate::scenario::Scenario;

/// How the missions are written (the fleet file's `[bridge]` values, or the bridge defaults).
#[derive(Debug, Clone, Copy)]
pub struct ExportSettings {
    pub altitude_m: f64,
    pub on_finish: OnFinish,
    /// MAV_AUTOPILOT written as the plan's firmware (0 generic).
    pub firmware: u8,
}

/// Each vehicle's export and its `fleet.json` entry; `frame` places the scenario on the earth.
/// A vehicle whose mission cannot carry all its waypoints (`MissionError`, a planner defect)
/// fails the export with its id rather than writing a plan without them.
pub fn plan_exports(
    s: &Scenario,
    p: &Plan,
    frame: &LocalFrame,
    settings: ExportSettings,
) -> Result<Vec<(VehicleExport, FleetEntry)>, (String, MissionError)> {
    let geo = |q: Point| {
        let g = frame.to_geodetic(Vector3::new(q.x, q.y, 0.0));
        (g.lat_deg, g.lon_deg)
    };
    let outline = |poly: &Polygon| poly.vertices().iter().map(|&v| geo(v)).collect::<Vec<_>>();
    let zones: Vec<Vec<(f64, f64)>> = s.zones.iter().map(|z| outline(&z.polygon)).collect();
    let area = s.area.as_ref().map(outline);
    s.vehicles
        .iter()
        .zip(&p.vehicles)
        .enumerate()
        .map(|(k, (v, vp))| {
            let detail = p.detail.as_ref().and_then(|d| d.vehicles[k].as_ref());
            let (start_delay, waits, layer, finish) = match detail {
                Some(d) => (d.start_delay, &d.loiter, d.altitude_offset, d.finish_time),
                None => (vp.start_delay, &vp.loiter, 0.0, vp.finish_time),
            };
            let path = if vp.path.is_empty() {
                vec![v.start]
            } else {
                vp.path.clone()
            };
            let targets: Vec<(usize, Point, f32)> = vp
                .waypoints
                .iter()
                .zip(waits)
                .map(|(&w, &wait)| (w, s.waypoints[w].pos, wait as f32))
                .collect();
            let last = *path.last().unwrap_or(&v.start);
            let way_home = match settings.on_finish {
                OnFinish::Rtl => plan::shortest_path(s, last, v.start),
                _ => None,
            };
            let takeoff = !vp.waypoints.is_empty();
            let spec = MissionSpec {
                altitude_m: (settings.altitude_m + layer) as f32,
                on_finish: settings.on_finish,
                home_slot: false,
                takeoff,
                start_delay_s: start_delay as f32,
                speed_m_s: takeoff.then_some(v.speed as f32),
            };
            let built = mission::build(frame, &path, &targets, way_home.as_deref(), spec)
                .map_err(|e| (v.id.clone(), e))?;
            let items = built
                .items
                .iter()
                .zip(built.roles())
                .map(|(it, role)| {
                    let role = match role {
                        mission::ItemRole::Target(w) => ItemRole::Target {
                            id: s.waypoints[w].id.clone(),
                            kind: s.waypoints[w].kind.clone(),
                        },
                        mission::ItemRole::Corner => ItemRole::Corner,
                        _ => ItemRole::Other,
                    };
                    (*it, role)
                })
                .collect();
            let home = geo(v.start);
            let export = VehicleExport {
                vehicle: v.id.clone(),
                firmware: settings.firmware,
                vehicle_type: if v.dynamics.min_turn_radius.is_some() {
                    1
                } else {
                    2
                },
                speed_m_s: v.speed,
                home: (home.0, home.1, frame.origin().alt_m),
                items,
                zones: zones.clone(),
                area: area.clone(),
            };
            let entry = FleetEntry {
                vehicle: v.id.clone(),
                file: plan_file_name(&v.id),
                targets: vp
                    .waypoints
                    .iter()
                    .map(|&w| s.waypoints[w].id.clone())
                    .collect(),
                finish_time: finish,
            };
            Ok((export, entry))
        })
        .collect()
}

/// The file a vehicle's plan is written to: its id with anything but letters, digits, `-` and
/// `_` replaced, so an id never names a path outside the directory.
pub fn plan_file_name(vehicle: &str) -> String {
    let safe: String = vehicle
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{safe}.plan")
}
