//! The bridge's durable record of what it decided, as plain data: every decision that matters
//! after a crash (a vehicle's mission and the targets it holds, an upload verified, a mission
//! started, a target reached, a vehicle lost or back, an operator's fence or targets) is a
//! [`JournalRecord`], queued by the core (`Bridge::poll_record`) in the step that makes it.
//! The runner appends and commits every pending record through a [`JournalSink`] *before* it
//! sends the frames of that step, so nothing the vehicles or operators are told is missing from
//! the journal. [`replay`] folds the records back into the state a resumed bridge starts from
//! ([`Recovered`]); `Bridge::resume` takes it. No serde and no storage here: the SQLite edge is
//! `io::journal`.

use crate::geometry::{Point, Polygon};
use crate::mavlink::items::MissionItem;
use crate::scenario::{Waypoint, Zone};

/// One decision, as the journal holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum JournalRecord {
    /// The local frame's origin, fixed at the first plan (the first reported position when the
    /// fleet file has no `[origin]`): a resumed bridge must place targets exactly as before.
    Origin {
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
    },
    /// A vehicle's new mission, recorded before its upload begins.
    Plan(PlanRecord),
    /// The vehicle accepted its mission and read it back as uploaded.
    UploadDone {
        vehicle: String,
    },
    /// The vehicle was started on its latest mission, `at_s` seconds of run time (the first
    /// such record is mission time 0).
    MissionStarted {
        vehicle: String,
        at_s: f64,
    },
    /// A target was reached by a vehicle, `at_s` seconds of run time (since the run began).
    TargetReached {
        target: String,
        vehicle: String,
        at_s: f64,
    },
    VehicleLost {
        vehicle: String,
    },
    VehicleReturned {
        vehicle: String,
    },
    /// An operator's fence: the operator zones and operating area now in force (raw
    /// coordinates); `cleared_configured` when it also removed the configured zones.
    Fence {
        zones: Vec<Zone>,
        area: Option<Polygon>,
        cleared_configured: bool,
    },
    /// Targets an operator uploaded (raw coordinates, ids `op1`, `op2`, ...).
    TargetsAdded {
        targets: Vec<Waypoint>,
    },
}

impl JournalRecord {
    /// The record's kind, as the journal's `kind` column and logs name it.
    pub fn kind(&self) -> RecordKind {
        match self {
            JournalRecord::Origin { .. } => RecordKind::Origin,
            JournalRecord::Plan(_) => RecordKind::Plan,
            JournalRecord::UploadDone { .. } => RecordKind::UploadDone,
            JournalRecord::MissionStarted { .. } => RecordKind::MissionStarted,
            JournalRecord::TargetReached { .. } => RecordKind::TargetReached,
            JournalRecord::VehicleLost { .. } => RecordKind::VehicleLost,
            JournalRecord::VehicleReturned { .. } => RecordKind::VehicleReturned,
            JournalRecord::Fence { .. } => RecordKind::Fence,
            JournalRecord::TargetsAdded { .. } => RecordKind::TargetsAdded,
        }
    }
}

/// The kinds of [`JournalRecord`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordKind {
    Origin,
    Plan,
    UploadDone,
    MissionStarted,
    TargetReached,
    VehicleLost,
    VehicleReturned,
    Fence,
    TargetsAdded,
}

impl RecordKind {
    pub const ALL: [RecordKind; 9] = [
        RecordKind::Origin,
        RecordKind::Plan,
        RecordKind::UploadDone,
        RecordKind::MissionStarted,
        RecordKind::TargetReached,
        RecordKind::VehicleLost,
        RecordKind::VehicleReturned,
        RecordKind::Fence,
        RecordKind::TargetsAdded,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            RecordKind::Origin => "origin",
            RecordKind::Plan => "plan",
            RecordKind::UploadDone => "upload_done",
            RecordKind::MissionStarted => "mission_started",
            RecordKind::TargetReached => "target_reached",
            RecordKind::VehicleLost => "vehicle_lost",
            RecordKind::VehicleReturned => "vehicle_returned",
            RecordKind::Fence => "fence",
            RecordKind::TargetsAdded => "targets_added",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == s)
    }
}

/// A vehicle's mission as planned: what it was told to fly and which targets it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanRecord {
    pub vehicle: String,
    pub system: u8,
    /// Where it was at its first plan (local frame): the home its way back is planned to.
    pub home: Point,
    /// The mission items as uploaded.
    pub items: Vec<MissionItem>,
    /// (target id, seq of its item), in the order flown.
    pub target_seqs: Vec<(String, u16)>,
    /// The seq the vehicle was to fly first.
    pub first_seq: u16,
}

/// Where a journal leaves a vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoveredVehicle {
    pub id: String,
    pub system: u8,
    /// Its latest mission, if it was ever given one.
    pub plan: Option<PlanRecord>,
    /// The latest mission was verified on the vehicle.
    pub uploaded: bool,
    /// The latest mission was started.
    pub started: bool,
    pub lost: bool,
    /// The last mission it was known to hold (its last `UploadDone`): the latest one, or an
    /// older one when the bridge stopped before the latest was accepted.
    pub held: Option<HeldRecord>,
}

/// A mission a vehicle accepted, and whether it was started on it.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldRecord {
    pub plan: PlanRecord,
    pub started: bool,
}

/// The state a journal describes: what a resumed bridge starts from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recovered {
    pub origin: Option<(f64, f64, f64)>,
    /// (target, vehicle, seconds of run time), first visit only.
    pub visited: Vec<(String, String, f64)>,
    /// When the first vehicle was started on a mission (seconds of run time), if one was.
    pub mission_began_s: Option<f64>,
    /// Operator targets in the order received.
    pub added_targets: Vec<Waypoint>,
    /// The operators' last fence, if any.
    pub operator_zones: Vec<Zone>,
    pub area: Option<Polygon>,
    pub cleared_configured: bool,
    /// Every vehicle a record names, in the order first named.
    pub vehicles: Vec<RecoveredVehicle>,
    /// Number of records replayed.
    pub records: usize,
}

impl Recovered {
    fn vehicle(&mut self, id: &str) -> Option<&mut RecoveredVehicle> {
        self.vehicles.iter_mut().find(|v| v.id == id)
    }

    /// True when some target is left: `configured` target ids plus those operators added,
    /// less those visited.
    pub fn unfinished(&self, configured: &[String]) -> bool {
        configured
            .iter()
            .chain(self.added_targets.iter().map(|w| &w.id))
            .any(|t| !self.visited.iter().any(|(v, _, _)| v == t))
    }
}

/// Folds the records, oldest first, into the state they describe. Records about a vehicle
/// never planned for (lost before any plan) are kept as its liveness only.
pub fn replay(records: &[JournalRecord]) -> Recovered {
    let mut r = Recovered {
        records: records.len(),
        ..Recovered::default()
    };
    for rec in records {
        match rec {
            JournalRecord::Origin {
                lat_deg,
                lon_deg,
                alt_m,
            } => r.origin = Some((*lat_deg, *lon_deg, *alt_m)),
            JournalRecord::Plan(p) => {
                if r.vehicle(&p.vehicle).is_none() {
                    r.vehicles.push(RecoveredVehicle {
                        id: p.vehicle.clone(),
                        system: p.system,
                        plan: None,
                        uploaded: false,
                        started: false,
                        lost: false,
                        held: None,
                    });
                }
                if let Some(v) = r.vehicle(&p.vehicle) {
                    v.plan = Some(p.clone());
                    v.uploaded = false;
                    v.started = false;
                }
            }
            JournalRecord::UploadDone { vehicle } => {
                if let Some(v) = r.vehicle(vehicle) {
                    v.uploaded = true;
                    v.held = v.plan.clone().map(|plan| HeldRecord {
                        plan,
                        started: false,
                    });
                }
            }
            JournalRecord::MissionStarted { vehicle, at_s } => {
                r.mission_began_s = Some(r.mission_began_s.map_or(*at_s, |s| s.min(*at_s)));
                if let Some(v) = r.vehicle(vehicle) {
                    v.started = true;
                    if let Some(h) = v.held.as_mut().filter(|h| Some(&h.plan) == v.plan.as_ref()) {
                        h.started = true;
                    }
                }
            }
            JournalRecord::TargetReached {
                target,
                vehicle,
                at_s,
            } => {
                if !r.visited.iter().any(|(t, _, _)| t == target) {
                    r.visited.push((target.clone(), vehicle.clone(), *at_s));
                }
            }
            JournalRecord::VehicleLost { vehicle } | JournalRecord::VehicleReturned { vehicle } => {
                let lost = matches!(rec, JournalRecord::VehicleLost { .. });
                if let Some(v) = r.vehicle(vehicle) {
                    v.lost = lost;
                }
            }
            JournalRecord::Fence {
                zones,
                area,
                cleared_configured,
            } => {
                r.operator_zones = zones.clone();
                r.area = area.clone();
                r.cleared_configured |= *cleared_configured;
            }
            JournalRecord::TargetsAdded { targets } => {
                r.added_targets.extend(targets.iter().cloned());
            }
        }
    }
    r
}

/// Where the runner appends records: all of one step in one durable commit, before the frames
/// of that step are sent. `io::journal::SqliteJournal` is the real one.
pub trait JournalSink {
    type Error: std::error::Error + Send + Sync + 'static;
    /// Appends `records` (in order) and makes them durable before returning.
    fn append(&mut self, records: &[JournalRecord]) -> Result<(), Self::Error>;
}

/// A sink that keeps the records in memory (tests; also the type of a run without a journal).
#[derive(Debug, Default)]
pub struct MemoryJournal {
    pub records: Vec<JournalRecord>,
}

impl JournalSink for MemoryJournal {
    type Error = std::convert::Infallible;
    fn append(&mut self, records: &[JournalRecord]) -> Result<(), Self::Error> {
        self.records.extend_from_slice(records);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(vehicle: &str, targets: &[&str]) -> JournalRecord {
        JournalRecord::Plan(PlanRecord {
            vehicle: vehicle.into(),
            system: 1,
            home: Point::new(0.0, 0.0),
            items: Vec::new(),
            target_seqs: targets
                .iter()
                .enumerate()
                .map(|(k, t)| (t.to_string(), k as u16 + 2))
                .collect(),
            first_seq: 1,
        })
    }

    #[test]
    fn a_new_plan_resets_the_upload_and_start_of_the_old_one() {
        let r = replay(&[
            plan("uav1", &["t1", "t2"]),
            JournalRecord::UploadDone {
                vehicle: "uav1".into(),
            },
            JournalRecord::MissionStarted {
                vehicle: "uav1".into(),
                at_s: 2.0,
            },
            JournalRecord::TargetReached {
                target: "t1".into(),
                vehicle: "uav1".into(),
                at_s: 4.0,
            },
            plan("uav1", &["t2"]),
            JournalRecord::UploadDone {
                vehicle: "uav1".into(),
            },
        ]);
        let v = &r.vehicles[0];
        assert!(v.uploaded && !v.started);
        assert_eq!(v.plan.as_ref().unwrap().target_seqs.len(), 1);
        let held = v.held.as_ref().unwrap();
        assert_eq!((held.plan.target_seqs.len(), held.started), (1, false));
        assert_eq!(r.visited, vec![("t1".into(), "uav1".into(), 4.0)]);
        assert_eq!(r.mission_began_s, Some(2.0));
        assert!(r.unfinished(&["t1".into(), "t2".into()]));
        assert!(!r.unfinished(&["t1".into()]));
    }

    #[test]
    fn a_second_visit_keeps_the_first_and_lost_follows_the_last_record() {
        let reached = |v: &str, at| JournalRecord::TargetReached {
            target: "t1".into(),
            vehicle: v.into(),
            at_s: at,
        };
        let r = replay(&[
            plan("uav1", &["t1"]),
            reached("uav1", 3.0),
            reached("uav2", 5.0),
            JournalRecord::VehicleLost {
                vehicle: "uav1".into(),
            },
        ]);
        assert_eq!(r.visited, vec![("t1".into(), "uav1".into(), 3.0)]);
        assert!(r.vehicles[0].lost);
    }

    #[test]
    fn the_held_mission_is_the_last_one_accepted_with_its_start() {
        let done = || JournalRecord::UploadDone {
            vehicle: "uav1".into(),
        };
        let started = || JournalRecord::MissionStarted {
            vehicle: "uav1".into(),
            at_s: 1.0,
        };
        // t1, t2 accepted and started; then t2 alone planned, its upload never finished.
        let r = replay(&[
            plan("uav1", &["t1", "t2"]),
            done(),
            started(),
            plan("uav1", &["t2"]),
        ]);
        let v = &r.vehicles[0];
        assert!(!v.uploaded && !v.started);
        let held = v.held.as_ref().unwrap();
        assert!(held.started);
        assert_eq!(held.plan.target_seqs.len(), 2, "the older mission");
        assert_ne!(v.plan.as_ref(), Some(&held.plan));
    }

    #[test]
    fn record_kinds_round_trip_through_their_names() {
        for k in RecordKind::ALL {
            assert_eq!(RecordKind::from_name(k.as_str()), Some(k));
        }
        assert_eq!(RecordKind::from_name("nonsense"), None);
    }
}
