//! Turns one vehicle's planned path into MISSION_ITEM_INT items: takeoff (at the vehicle's
//! position: PX4 rejects a whole mission whose takeoff lies at 0, 0), the planned speed
//! (DO_CHANGE_SPEED: autopilots otherwise fly their own cruise speed and the plan's times do not
//! hold), a start delay (NAV_DELAY) when timing constraints need one, every corner point of its
//! path around the zones, its targets (each followed by a NAV_LOITER_TIME at the target when the
//! plan waits there, in whole seconds, the unit ArduPilot stores), and the finish behaviour. With RTL the corner
//! points of the way home are flown first, so the autopilot's final straight RTL leg does not
//! cross a zone. Pure: plan data and a frame in, items out.

use nalgebra::Vector3;

use crate::fleet::OnFinish;
use crate::geodesy::{deg_to_e7, LocalFrame};
use crate::geometry::Point;
use crate::mavlink::items::{
    MissionItem, CMD_DO_CHANGE_SPEED, CMD_NAV_DELAY, CMD_NAV_LAND, CMD_NAV_LOITER_TIME,
    CMD_NAV_LOITER_UNLIM, CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT,
    FRAME_MISSION,
};

/// How missions are written for one vehicle.
#[derive(Debug, Clone, Copy)]
pub struct MissionSpec {
    pub altitude_m: f32,
    pub on_finish: OnFinish,
    /// Reserve seq 0 for home (ArduPilot).
    pub home_slot: bool,
    /// Start with a NAV_TAKEOFF item (vehicles on the ground).
    pub takeoff: bool,
    /// Seconds to wait (hovering after takeoff, or in place) before flying the path.
    pub start_delay_s: f32,
    /// Ground speed the plan assumed, m/s (a DO_CHANGE_SPEED before the path); `None` leaves
    /// the autopilot's own cruise speed.
    pub speed_m_s: Option<f32>,
}

/// DO_CHANGE_SPEED param1: the speed is a ground speed.
const SPEED_TYPE_GROUND: f32 = 1.0;
/// DO_CHANGE_SPEED param3: leave the throttle as it is.
const THROTTLE_UNCHANGED: f32 = -1.0;
/// Waits within this of a whole second are that second (floating-point noise of the schedule).
const WHOLE_SECOND_SLACK: f32 = 1e-4;

/// A wait as a NAV_LOITER_TIME stores it: whole seconds, rounded up so that a timing constraint
/// the wait serves still holds when flown.
pub fn whole_seconds(wait_s: f32) -> f32 {
    (wait_s - WHOLE_SECOND_SLACK).ceil().max(0.0)
}

/// A mission and what its items mean.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltMission {
    pub items: Vec<MissionItem>,
    /// (target index, seq of its item).
    pub target_seqs: Vec<(usize, u16)>,
    /// The seq the vehicle should fly first.
    pub first_seq: u16,
}

/// Why no mission was built: the assignment and the path disagree. Never uploaded; the bridge
/// reports it and plans again.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MissionError {
    /// An assigned target is not a vertex of the path, in its order, so no waypoint flies it.
    #[error("an assigned target is not on the path built for it, in its order")]
    TargetOffPath { target: usize },
    /// The path does not begin where the vehicle is.
    #[error("the path is empty")]
    EmptyPath,
}

/// Builds the mission for a path (`path[0]` is the vehicle's position) whose vertices include
/// the assigned targets `targets` (index, position, seconds to wait there) in order;
/// `way_home` is the polyline from the last point back to home (used with RTL; its interior
/// corners become waypoints). Every assigned target gets its waypoint, or the whole mission is
/// refused with the first that has none: a mission never silently lacks a target.
pub fn build(
    frame: &LocalFrame,
    path: &[Point],
    targets: &[(usize, Point, f32)],
    way_home: Option<&[Point]>,
    spec: MissionSpec,
) -> Result<BuiltMission, MissionError> {
    if path.is_empty() {
        return Err(MissionError::EmptyPath);
    }
    let mut items = Vec::new();
    let alt = spec.altitude_m;
    let at = |p: Point| {
        let g = frame.to_geodetic(Vector3::new(p.x, p.y, 0.0));
        (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
    };
    let push = |items: &mut Vec<MissionItem>, cmd: u16, pos: Option<Point>, z: f32| -> u16 {
        let seq = items.len() as u16;
        let (lat, lon) = pos.map_or((0, 0), at);
        items.push(MissionItem::global(seq, cmd, lat, lon, z));
        seq
    };
    if spec.home_slot {
        // ArduPilot overwrites seq 0 with home; a placeholder at the start position is conventional.
        push(&mut items, CMD_NAV_WAYPOINT, path.first().copied(), 0.0);
    }
    let first_seq = items.len() as u16;
    if spec.takeoff {
        push(&mut items, CMD_NAV_TAKEOFF, path.first().copied(), alt);
    }
    if let Some(speed) = spec.speed_m_s {
        let seq = push(&mut items, CMD_DO_CHANGE_SPEED, None, 0.0);
        let it = &mut items[usize::from(seq)];
        it.frame = FRAME_MISSION;
        (it.param1, it.param2, it.param3) = (SPEED_TYPE_GROUND, speed, THROTTLE_UNCHANGED);
    }
    if spec.start_delay_s > 0.0 {
        let seq = push(&mut items, CMD_NAV_DELAY, None, 0.0);
        let it = &mut items[usize::from(seq)];
        it.frame = FRAME_MISSION;
        // param1 seconds; -1 leaves the time-of-day fields unused.
        (it.param1, it.param2, it.param3, it.param4) = (spec.start_delay_s, -1.0, -1.0, -1.0);
    }
    let mut target_seqs = Vec::new();
    let mut next = 0;
    for &p in path.iter().skip(1) {
        let seq = push(&mut items, CMD_NAV_WAYPOINT, Some(p), alt);
        if next < targets.len() && targets[next].1 == p {
            target_seqs.push((targets[next].0, seq));
            let wait = whole_seconds(targets[next].2);
            if wait > 0.0 {
                let hold = push(&mut items, CMD_NAV_LOITER_TIME, Some(p), alt);
                items[usize::from(hold)].param1 = wait;
            }
            next += 1;
        }
    }
    let last = path.last().copied();
    match spec.on_finish {
        OnFinish::Rtl => {
            if let Some(home) = way_home {
                // Interior corners only: the first is where we are, the last is home.
                for &p in home.iter().skip(1).take(home.len().saturating_sub(2)) {
                    push(&mut items, CMD_NAV_WAYPOINT, Some(p), alt);
                }
            }
            push(&mut items, CMD_NAV_RETURN_TO_LAUNCH, None, 0.0);
        }
        OnFinish::Loiter => {
            push(&mut items, CMD_NAV_LOITER_UNLIM, last, alt);
        }
        OnFinish::Land => {
            push(&mut items, CMD_NAV_LAND, last, 0.0);
        }
    }
    if let Some(&(target, _, _)) = targets.get(next) {
        return Err(MissionError::TargetOffPath { target });
    }
    Ok(BuiltMission {
        items,
        target_seqs,
        first_seq,
    })
}

/// Where a target must be flown, as MISSION_ITEM_INT stores it (degE7): what an upload is
/// checked against once it is read back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Required {
    pub target: usize,
    pub lat: i32,
    pub lon: i32,
}

impl Required {
    /// Target `target` at local position `p`.
    pub fn at(frame: &LocalFrame, target: usize, p: Point) -> Self {
        let g = frame.to_geodetic(Vector3::new(p.x, p.y, 0.0));
        Self {
            target,
            lat: deg_to_e7(g.lat_deg),
            lon: deg_to_e7(g.lon_deg),
        }
    }
}

/// Integer-degree slack (1e-7 degrees, about a centimetre) of a waypoint on a required target:
/// the rounding of one conversion.
const REQUIRED_SLACK_E7: i32 = 1;

/// The required targets no NAV_WAYPOINT of `items` flies (by position), in order.
pub fn uncovered(items: &[MissionItem], required: &[Required]) -> Vec<usize> {
    required
        .iter()
        .filter(|r| {
            !items.iter().any(|it| {
                it.command == CMD_NAV_WAYPOINT
                    && (it.x - r.lat).abs() <= REQUIRED_SLACK_E7
                    && (it.y - r.lon).abs() <= REQUIRED_SLACK_E7
            })
        })
        .map(|r| r.target)
        .collect()
}

/// What an item of a [`BuiltMission`] is for (`bridge --qgc` writes it into each waypoint).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ItemRole {
    /// ArduPilot's seq 0, which the autopilot overwrites with home.
    Home,
    Takeoff,
    /// DO_CHANGE_SPEED to the planned speed.
    Speed,
    /// NAV_DELAY before the path.
    StartDelay,
    /// A corner of the path around the zones (or of the way home).
    Corner,
    /// The waypoint of target `index` (the bridge's target list).
    Target(usize),
    /// NAV_LOITER_TIME at the target before it.
    Wait,
    /// RTL, land or loiter at the end.
    Finish,
}

impl BuiltMission {
    /// Each item's role, in item order.
    pub fn roles(&self) -> Vec<ItemRole> {
        self.items
            .iter()
            .map(|it| {
                if it.seq < self.first_seq {
                    return ItemRole::Home;
                }
                if let Some(&(t, _)) = self.target_seqs.iter().find(|(_, s)| *s == it.seq) {
                    return ItemRole::Target(t);
                }
                match it.command {
                    CMD_NAV_TAKEOFF => ItemRole::Takeoff,
                    CMD_DO_CHANGE_SPEED => ItemRole::Speed,
                    CMD_NAV_DELAY => ItemRole::StartDelay,
                    CMD_NAV_WAYPOINT => ItemRole::Corner,
                    CMD_NAV_LOITER_TIME => ItemRole::Wait,
                    _ => ItemRole::Finish,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geodesy::LatLonAlt;

    fn frame() -> LocalFrame {
        LocalFrame::new(LatLonAlt::new(-35.3632, 149.1652, 584.0))
    }

    #[test]
    fn corners_and_targets_become_waypoints_and_targets_are_mapped_to_their_seq() {
        let path = [
            Point::new(0.0, 0.0),
            Point::new(50.0, 10.0),
            Point::new(100.0, 0.0),
            Point::new(100.0, 80.0),
        ];
        let targets = [
            (3, Point::new(100.0, 0.0), 0.0),
            (0, Point::new(100.0, 80.0), 0.0),
        ];
        let home = [
            Point::new(100.0, 80.0),
            Point::new(40.0, 60.0),
            Point::new(0.0, 0.0),
        ];
        let spec = MissionSpec {
            altitude_m: 30.0,
            on_finish: OnFinish::Rtl,
            home_slot: true,
            takeoff: true,
            start_delay_s: 0.0,
            speed_m_s: None,
        };
        let m = build(&frame(), &path, &targets, Some(&home), spec).unwrap();
        let cmds: Vec<u16> = m.items.iter().map(|i| i.command).collect();
        assert_eq!(
            cmds,
            vec![
                CMD_NAV_WAYPOINT,
                CMD_NAV_TAKEOFF,
                16,
                16,
                16,
                16,
                CMD_NAV_RETURN_TO_LAUNCH
            ]
        );
        assert_eq!(m.target_seqs, vec![(3, 3), (0, 4)]);
        assert_eq!(m.first_seq, 1);
        use ItemRole::*;
        assert_eq!(
            m.roles(),
            vec![Home, Takeoff, Corner, Target(3), Target(0), Corner, Finish],
            "the way home's corner is a corner too"
        );
        assert!(m
            .items
            .iter()
            .enumerate()
            .all(|(i, it)| usize::from(it.seq) == i));
        assert_eq!(m.items[2].z, 30.0);
        // The takeoff lies where the vehicle is (PX4 rejects a mission whose takeoff is at 0, 0).
        assert_eq!((m.items[1].x, m.items[1].y), (m.items[0].x, m.items[0].y));
        assert_ne!(m.items[1].x, 0);
    }

    #[test]
    fn waits_round_up_to_whole_seconds() {
        assert_eq!(whole_seconds(4.2), 5.0);
        assert_eq!(whole_seconds(5.0), 5.0);
        assert_eq!(
            whole_seconds(5.000_01),
            5.0,
            "schedule noise is not a second"
        );
        assert_eq!(whole_seconds(0.0), 0.0);
    }

    #[test]
    fn a_vehicle_without_targets_gets_only_its_finish() {
        let spec = MissionSpec {
            altitude_m: 30.0,
            on_finish: OnFinish::Loiter,
            home_slot: false,
            takeoff: false,
            start_delay_s: 0.0,
            speed_m_s: None,
        };
        let m = build(&frame(), &[Point::new(5.0, 5.0)], &[], None, spec).unwrap();
        assert_eq!(m.items.len(), 1);
        assert_eq!(m.items[0].command, CMD_NAV_LOITER_UNLIM);
        assert!(m.target_seqs.is_empty());
    }

    #[test]
    fn the_speed_a_start_delay_and_a_wait_become_change_speed_nav_delay_and_loiter_time() {
        let path = [
            Point::new(0.0, 0.0),
            Point::new(50.0, 0.0),
            Point::new(50.0, 50.0),
        ];
        let targets = [
            (0, Point::new(50.0, 0.0), 4.5),
            (1, Point::new(50.0, 50.0), 0.0),
        ];
        let spec = MissionSpec {
            altitude_m: 40.0,
            on_finish: OnFinish::Loiter,
            home_slot: true,
            takeoff: true,
            start_delay_s: 7.0,
            speed_m_s: Some(8.0),
        };
        let m = build(&frame(), &path, &targets, None, spec).unwrap();
        let cmds: Vec<u16> = m.items.iter().map(|i| i.command).collect();
        assert_eq!(
            cmds,
            vec![
                CMD_NAV_WAYPOINT,
                CMD_NAV_TAKEOFF,
                CMD_DO_CHANGE_SPEED,
                CMD_NAV_DELAY,
                CMD_NAV_WAYPOINT,
                CMD_NAV_LOITER_TIME,
                CMD_NAV_WAYPOINT,
                CMD_NAV_LOITER_UNLIM
            ]
        );
        assert_eq!(
            (m.items[2].param1, m.items[2].param2, m.items[2].param3),
            (1.0, 8.0, -1.0),
            "ground speed 8 m/s, throttle unchanged"
        );
        assert_eq!((m.items[3].param1, m.items[3].param2), (7.0, -1.0));
        // A 4.5 s wait is flown as 5 whole seconds (ArduPilot truncates a fraction away).
        assert_eq!(m.items[5].param1, 5.0);
        assert_eq!((m.items[5].x, m.items[5].y), (m.items[4].x, m.items[4].y));
        // The target is reached on arrival (its waypoint), before the wait.
        assert_eq!(m.target_seqs, vec![(0, 4), (1, 6)]);
        let positional = m
            .items
            .iter()
            .skip(1)
            .filter(|i| i.command != CMD_NAV_DELAY && i.command != CMD_DO_CHANGE_SPEED);
        assert!(
            positional.into_iter().all(|i| i.z == 40.0),
            "the layer's altitude"
        );
    }

    #[test]
    fn a_target_missing_from_the_path_refuses_the_mission_and_an_upload_is_checked_by_position() {
        let spec = MissionSpec {
            altitude_m: 30.0,
            on_finish: OnFinish::Loiter,
            home_slot: true,
            takeoff: true,
            start_delay_s: 0.0,
            speed_m_s: Some(5.0),
        };
        let (a, b) = (Point::new(80.0, 0.0), Point::new(80.0, 60.0));
        let targets = [(7, a, 0.0), (3, b, 0.0)];
        // Issue 20: the first leg was dropped and the path reached only the second target.
        let path = [Point::new(0.0, 0.0), Point::new(40.0, 30.0), b];
        assert_eq!(
            build(&frame(), &path, &targets, None, spec),
            Err(MissionError::TargetOffPath { target: 7 })
        );
        // Out of order is off the path too: once 7 is flown, 3 has no waypoint after it.
        let path = [Point::new(0.0, 0.0), b, a];
        assert_eq!(
            build(&frame(), &path, &targets, None, spec),
            Err(MissionError::TargetOffPath { target: 3 })
        );
        assert_eq!(
            build(&frame(), &[], &[], None, spec),
            Err(MissionError::EmptyPath)
        );
        let m = build(
            &frame(),
            &[Point::new(0.0, 0.0), a, b],
            &targets,
            None,
            spec,
        )
        .unwrap();
        let required = [Required::at(&frame(), 7, a), Required::at(&frame(), 3, b)];
        assert!(uncovered(&m.items, &required).is_empty());
        // A loiter or a takeoff at a target's position is not its waypoint.
        let mut cut = m.items.clone();
        cut.retain(|it| (it.x, it.y) != (required[0].lat, required[0].lon));
        cut.push(MissionItem::global(
            9,
            CMD_NAV_LOITER_UNLIM,
            required[0].lat,
            required[0].lon,
            30.0,
        ));
        assert_eq!(uncovered(&cut, &required), vec![7]);
    }
}
