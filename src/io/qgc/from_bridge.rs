//! `mavfleet bridge --qgc DIR`: the missions the vehicles accepted, taken from the bridge's
//! picture (`FleetView`: each live vehicle's uploaded items with their roles, the zones, the
//! operating area), as one `.plan` per vehicle and `fleet.json`. [`QgcDir::update`] rewrites
//! the directory whenever a settled picture (no plan being solved, no upload under way) holds
//! other missions than the files do, that is after each plan's uploads; each file is written
//! beside its place and renamed into it, so a reader never sees half a file, and the plans of
//! vehicles no longer in the fleet's missions (lost, given up) are removed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use super::export::{fleet_json, vehicle_plan, FleetEntry, ItemRole, VehicleExport};
use super::from_plan::plan_file_name;
use super::QgcError;
use crate::bridge::core::{FleetView, UploadedView, VehicleView};
use crate::bridge::mission::ItemRole as BridgeRole;
use crate::geodesy::{e7_to_deg, LatLonAlt, LocalFrame};
use crate::mavlink::items::{CMD_DO_CHANGE_SPEED, CMD_NAV_DELAY, CMD_NAV_LOITER_TIME};

/// MAV_AUTOPILOT values QGC keeps as `firmwareType`.
fn firmware(autopilot: &str) -> u8 {
    match autopilot {
        "ardupilot" => 3,
        "px4" => 12,
        _ => 0,
    }
}

/// Each live vehicle's uploaded mission as an export and its `fleet.json` entry, in the
/// picture's vehicle order.
pub fn bridge_exports(view: &FleetView) -> Vec<(VehicleExport, FleetEntry)> {
    let zones: Vec<Vec<(f64, f64)>> = view.zones.iter().map(|z| z.outline.clone()).collect();
    view.vehicles
        .iter()
        .filter(|v| v.alive && !v.given_up)
        .filter_map(|v| Some((v, v.uploaded.as_ref()?)))
        .map(|(v, up)| export(v, up, &zones, view.area.as_ref()))
        .collect()
}

fn export(
    v: &VehicleView,
    up: &UploadedView,
    zones: &[Vec<(f64, f64)>],
    area: Option<&Vec<(f64, f64)>>,
) -> (VehicleExport, FleetEntry) {
    let mut targets = Vec::new();
    let items = up
        .items
        .iter()
        .filter(|u| u.role != BridgeRole::Home)
        .enumerate()
        .map(|(seq, u)| {
            let role = match (&u.role, &u.target) {
                (BridgeRole::Target(_), Some((id, kind))) => {
                    targets.push(id.clone());
                    ItemRole::Target {
                        id: id.clone(),
                        kind: kind.clone(),
                    }
                }
                (BridgeRole::Corner, _) => ItemRole::Corner,
                _ => ItemRole::Other,
            };
            let mut item = u.item;
            // At most 65535 items reach a vehicle (MISSION_COUNT is a u16).
            item.seq = u16::try_from(seq).unwrap_or(u16::MAX);
            (item, role)
        })
        .collect::<Vec<_>>();
    let finish_time = estimated_finish(up);
    let export = VehicleExport {
        vehicle: v.id.clone(),
        firmware: firmware(v.autopilot),
        vehicle_type: if up.fixed_wing { 1 } else { 2 },
        speed_m_s: up.speed_m_s,
        home: up.home,
        items,
        zones: zones.to_vec(),
        area: area.cloned(),
    };
    let entry = FleetEntry {
        vehicle: v.id.clone(),
        file: plan_file_name(&v.id),
        targets,
        finish_time,
    };
    (export, entry)
}

/// Seconds from the mission's first position to its last target as uploaded: straight legs
/// at the uploaded speed (else the planned one), the start delay and the waits. The plan's own
/// finish time is not part of the mission; this is what the mission itself implies.
pub fn estimated_finish(up: &UploadedView) -> f64 {
    let frame = LocalFrame::new(LatLonAlt::new(up.home.0, up.home.1, up.home.2));
    let mut speed = up.speed_m_s;
    let (mut t, mut finish) = (0.0, 0.0);
    let mut at: Option<Vector3<f64>> = None;
    for u in up.items.iter().filter(|u| u.role != BridgeRole::Home) {
        let it = &u.item;
        match it.command {
            CMD_DO_CHANGE_SPEED if it.param2 > 0.0 => speed = f64::from(it.param2),
            CMD_NAV_DELAY => t += f64::from(it.param1.max(0.0)),
            CMD_NAV_LOITER_TIME => t += f64::from(it.param1.max(0.0)),
            _ => {}
        }
        let positional = matches!(
            u.role,
            BridgeRole::Takeoff | BridgeRole::Corner | BridgeRole::Target(_)
        );
        if positional && (it.x, it.y) != (0, 0) {
            let p = frame.to_enu(LatLonAlt::new(e7_to_deg(it.x), e7_to_deg(it.y), up.home.2));
            if let Some(q) = at {
                t += (p - q).xy().norm() / speed.max(f64::MIN_POSITIVE);
            }
            at = Some(p);
        }
        if matches!(u.role, BridgeRole::Target(_) | BridgeRole::Wait) {
            finish = t;
        }
    }
    finish
}

/// The directory `bridge --qgc` keeps up to date.
#[derive(Debug)]
pub struct QgcDir {
    dir: PathBuf,
    last: Option<Vec<(VehicleExport, FleetEntry)>>,
    /// The plan files written so far and still there.
    written: BTreeSet<String>,
}

impl QgcDir {
    /// Creates the directory if it is not there.
    pub fn create(dir: &Path) -> Result<Self, QgcError> {
        std::fs::create_dir_all(dir).map_err(|source| QgcError::Write {
            path: dir.to_owned(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_owned(),
            last: None,
            written: BTreeSet::new(),
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes the picture's missions when it is settled and they differ from the files';
    /// returns the number of plans written, `None` when nothing was written.
    pub fn update(&mut self, view: &FleetView) -> Result<Option<usize>, QgcError> {
        if !view.settled {
            return Ok(None);
        }
        let exports = bridge_exports(view);
        let unchanged = self.last.as_ref() == Some(&exports);
        if unchanged || (self.last.is_none() && exports.is_empty()) {
            return Ok(None);
        }
        let mut now: BTreeSet<String> = BTreeSet::new();
        for (export, entry) in &exports {
            self.write(&entry.file, &vehicle_plan(export))?;
            now.insert(entry.file.clone());
        }
        for stale in self.written.difference(&now) {
            let path = self.dir.join(stale);
            match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(QgcError::Write { path, source: e });
                }
                _ => {}
            }
        }
        let entries: Vec<FleetEntry> = exports.iter().map(|(_, e)| e.clone()).collect();
        let mission_time = entries.iter().map(|e| e.finish_time).fold(0.0, f64::max);
        self.write("fleet.json", &fleet_json(&entries, mission_time))?;
        self.written = now;
        let n = exports.len();
        self.last = Some(exports);
        Ok(Some(n))
    }

    /// Writes `name` in the directory through a temporary file renamed into place.
    fn write(&self, name: &str, text: &str) -> Result<(), QgcError> {
        let path = self.dir.join(name);
        let tmp = self.dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text)
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|source| QgcError::Write { path, source })
    }
}
