//! Plain mission items and their conversion to and from MISSION_ITEM_INT; no-fly zones as
//! fence items (polygon vertices with the vertex count in param1, circles with the radius).

use num_traits::{FromPrimitive, ToPrimitive};

use super::dialect::{self, MavCmd, MavFrame};
use super::{Endpoint, MissionKind, Msg};

/// MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: latitude/longitude in degE7, altitude above home.
pub const FRAME_GLOBAL_RELATIVE_ALT_INT: u8 = 6;
/// MAV_FRAME_MISSION: for items whose x/y are not positions.
pub const FRAME_MISSION: u8 = 2;

pub const CMD_NAV_WAYPOINT: u16 = 16;
pub const CMD_NAV_LOITER_UNLIM: u16 = 17;
pub const CMD_NAV_LOITER_TIME: u16 = 19;
pub const CMD_NAV_RETURN_TO_LAUNCH: u16 = 20;
pub const CMD_NAV_LAND: u16 = 21;
pub const CMD_NAV_TAKEOFF: u16 = 22;
pub const CMD_NAV_DELAY: u16 = 93;
pub const CMD_DO_CHANGE_SPEED: u16 = 178;
pub const CMD_FENCE_POLYGON_VERTEX_INCLUSION: u16 = 5001;
pub const CMD_FENCE_POLYGON_VERTEX_EXCLUSION: u16 = 5002;
pub const CMD_FENCE_CIRCLE_INCLUSION: u16 = 5003;
pub const CMD_FENCE_CIRCLE_EXCLUSION: u16 = 5004;

/// One mission item as plain data (the fields of MISSION_ITEM_INT without addressing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    pub seq: u16,
    pub frame: u8,
    pub command: u16,
    pub current: u8,
    pub autocontinue: u8,
    pub param1: f32,
    pub param2: f32,
    pub param3: f32,
    pub param4: f32,
    /// Latitude in degE7 (global frames).
    pub x: i32,
    /// Longitude in degE7 (global frames).
    pub y: i32,
    /// Altitude in metres.
    pub z: f32,
}

impl MissionItem {
    /// A positional item in the relative-altitude global frame.
    pub fn global(seq: u16, command: u16, lat_e7: i32, lon_e7: i32, alt_m: f32) -> Self {
        Self {
            seq,
            frame: FRAME_GLOBAL_RELATIVE_ALT_INT,
            command,
            current: 0,
            autocontinue: 1,
            param1: 0.0,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            x: lat_e7,
            y: lon_e7,
            z: alt_m,
        }
    }

    /// The MISSION_ITEM_INT carrying this item to `target`. An unknown command or frame
    /// number (not in the common dialect) cannot be encoded and yields `None`.
    pub fn to_msg(&self, target: Endpoint, kind: MissionKind) -> Option<Msg> {
        Some(Msg::MISSION_ITEM_INT(dialect::MISSION_ITEM_INT_DATA {
            param1: self.param1,
            param2: self.param2,
            param3: self.param3,
            param4: self.param4,
            x: self.x,
            y: self.y,
            z: self.z,
            seq: self.seq,
            command: MavCmd::from_u16(self.command)?,
            target_system: target.system,
            target_component: target.component,
            frame: MavFrame::from_u8(self.frame)?,
            current: self.current,
            autocontinue: self.autocontinue,
            mission_type: kind.to_mav(),
        }))
    }

    pub fn from_data(d: &dialect::MISSION_ITEM_INT_DATA) -> Self {
        Self {
            seq: d.seq,
            frame: d.frame.to_u8().unwrap_or(0),
            command: d.command.to_u16().unwrap_or(0),
            current: d.current,
            autocontinue: d.autocontinue,
            param1: d.param1,
            param2: d.param2,
            param3: d.param3,
            param4: d.param4,
            x: d.x,
            y: d.y,
            z: d.z,
        }
    }
}

/// A mission for an autopilot that keeps home at seq 0 (ArduPilot): a placeholder waypoint at
/// `home` goes first (the autopilot overwrites it), and the items move up by one.
pub fn with_home_slot(items: &[MissionItem], home: (i32, i32, f32)) -> Vec<MissionItem> {
    let mut out = Vec::with_capacity(items.len() + 1);
    out.push(MissionItem::global(
        0,
        CMD_NAV_WAYPOINT,
        home.0,
        home.1,
        home.2,
    ));
    out.extend(items.iter().enumerate().map(|(i, it)| MissionItem {
        seq: i as u16 + 1,
        ..*it
    }));
    out
}

/// The inverse of [`with_home_slot`]: the mission without seq 0, renumbered from 0.
pub fn without_home_slot(items: &[MissionItem]) -> Vec<MissionItem> {
    items
        .iter()
        .skip(1)
        .enumerate()
        .map(|(i, it)| MissionItem {
            seq: i as u16,
            ..*it
        })
        .collect()
}

/// A fence region in geodetic degE7 coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum FenceRegion {
    /// Vertices (lat, lon) in degE7; `inclusion` false = no-fly zone.
    Polygon {
        vertices: Vec<(i32, i32)>,
        inclusion: bool,
    },
    Circle {
        centre: (i32, i32),
        radius_m: f32,
        inclusion: bool,
    },
}

/// Why fence items do not describe valid regions.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FenceError {
    #[error("fence item {seq}: polygon vertex count {count} is below 3")]
    TooFewVertices { seq: u16, count: u16 },
    #[error("fence item {seq}: polygon of {expected} vertices ends after {got}")]
    Truncated { seq: u16, expected: u16, got: u16 },
    #[error("fence item {seq}: vertex count {count} differs from the polygon's first vertex ({expected})")]
    CountMismatch { seq: u16, count: u16, expected: u16 },
    #[error("fence item {seq}: command {command} is not a fence polygon or circle")]
    UnsupportedCommand { seq: u16, command: u16 },
}

/// Fence items for `regions`, numbered from seq 0.
pub fn fence_items(regions: &[FenceRegion]) -> Vec<MissionItem> {
    let mut items = Vec::new();
    for r in regions {
        match r {
            FenceRegion::Polygon {
                vertices,
                inclusion,
            } => {
                let cmd = if *inclusion {
                    CMD_FENCE_POLYGON_VERTEX_INCLUSION
                } else {
                    CMD_FENCE_POLYGON_VERTEX_EXCLUSION
                };
                for &(lat, lon) in vertices {
                    let mut it = MissionItem::global(items.len() as u16, cmd, lat, lon, 0.0);
                    it.param1 = vertices.len() as f32;
                    items.push(it);
                }
            }
            FenceRegion::Circle {
                centre,
                radius_m,
                inclusion,
            } => {
                let cmd = if *inclusion {
                    CMD_FENCE_CIRCLE_INCLUSION
                } else {
                    CMD_FENCE_CIRCLE_EXCLUSION
                };
                let mut it = MissionItem::global(items.len() as u16, cmd, centre.0, centre.1, 0.0);
                it.param1 = *radius_m;
                items.push(it);
            }
        }
    }
    items
}

/// Regions described by fence items (the inverse of [`fence_items`]). Return points and other
/// fence commands are rejected, so nothing is silently ignored.
pub fn fence_regions(items: &[MissionItem]) -> Result<Vec<FenceRegion>, FenceError> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let it = &items[i];
        match it.command {
            CMD_FENCE_POLYGON_VERTEX_INCLUSION | CMD_FENCE_POLYGON_VERTEX_EXCLUSION => {
                // PX4 rounds param1 the same way.
                let count = (it.param1 + 0.5) as u16;
                if count < 3 {
                    return Err(FenceError::TooFewVertices { seq: it.seq, count });
                }
                let end = i + count as usize;
                if end > items.len() {
                    return Err(FenceError::Truncated {
                        seq: it.seq,
                        expected: count,
                        got: (items.len() - i) as u16,
                    });
                }
                let mut vertices = Vec::with_capacity(count as usize);
                for v in &items[i..end] {
                    let c = (v.param1 + 0.5) as u16;
                    if v.command != it.command || c != count {
                        return Err(FenceError::CountMismatch {
                            seq: v.seq,
                            count: c,
                            expected: count,
                        });
                    }
                    vertices.push((v.x, v.y));
                }
                out.push(FenceRegion::Polygon {
                    vertices,
                    inclusion: it.command == CMD_FENCE_POLYGON_VERTEX_INCLUSION,
                });
                i = end;
            }
            CMD_FENCE_CIRCLE_INCLUSION | CMD_FENCE_CIRCLE_EXCLUSION => {
                out.push(FenceRegion::Circle {
                    centre: (it.x, it.y),
                    radius_m: it.param1,
                    inclusion: it.command == CMD_FENCE_CIRCLE_INCLUSION,
                });
                i += 1;
            }
            command => {
                return Err(FenceError::UnsupportedCommand {
                    seq: it.seq,
                    command,
                })
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fences_convert_both_ways() {
        let regions = vec![
            FenceRegion::Polygon {
                vertices: vec![(1, 2), (3, 4), (5, 6)],
                inclusion: false,
            },
            FenceRegion::Circle {
                centre: (7, 8),
                radius_m: 25.0,
                inclusion: false,
            },
            FenceRegion::Polygon {
                vertices: vec![(0, 0), (0, 10), (10, 10), (10, 0)],
                inclusion: true,
            },
        ];
        let items = fence_items(&regions);
        assert_eq!(items.len(), 8);
        assert_eq!(items[0].command, CMD_FENCE_POLYGON_VERTEX_EXCLUSION);
        assert_eq!(items[0].param1, 3.0);
        assert_eq!(items[3].command, CMD_FENCE_CIRCLE_EXCLUSION);
        assert_eq!(items[7].seq, 7);
        assert_eq!(fence_regions(&items).unwrap(), regions);
    }

    #[test]
    fn home_slot_shifts_and_restores_the_mission() {
        let items: Vec<MissionItem> = (0..3)
            .map(|i| MissionItem::global(i, CMD_NAV_WAYPOINT, i32::from(i), 0, 10.0))
            .collect();
        let ap = with_home_slot(&items, (5, 6, 0.0));
        assert_eq!(ap.len(), 4);
        assert_eq!((ap[0].seq, ap[0].x, ap[0].y), (0, 5, 6));
        assert!(ap
            .iter()
            .enumerate()
            .all(|(i, it)| usize::from(it.seq) == i));
        assert_eq!(without_home_slot(&ap), items);
    }

    #[test]
    fn malformed_fences_are_rejected() {
        let mut items = fence_items(&[FenceRegion::Polygon {
            vertices: vec![(1, 2), (3, 4), (5, 6)],
            inclusion: false,
        }]);
        items.pop();
        assert!(matches!(
            fence_regions(&items),
            Err(FenceError::Truncated { .. })
        ));
        let mut two = items.clone();
        two[0].param1 = 2.0;
        assert!(matches!(
            fence_regions(&two),
            Err(FenceError::TooFewVertices { .. })
        ));
        let wp = [MissionItem::global(0, CMD_NAV_WAYPOINT, 0, 0, 0.0)];
        assert!(matches!(
            fence_regions(&wp),
            Err(FenceError::UnsupportedCommand { .. })
        ));
    }

    #[test]
    #[allow(deprecated)] // frame 6 is deprecated in the dialect, but it is what autopilots use
    fn items_round_trip_through_mission_item_int() {
        let mut it = MissionItem::global(3, CMD_NAV_TAKEOFF, -353_632_610, 1_491_652_300, 30.0);
        it.param4 = 1.5;
        let msg = it
            .to_msg(Endpoint::new(1, 1), MissionKind::Mission)
            .unwrap();
        let Msg::MISSION_ITEM_INT(d) = &msg else {
            panic!()
        };
        assert_eq!(d.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        assert_eq!(MissionItem::from_data(d), it);
        let mut bad = it;
        bad.command = 65_000;
        assert!(bad
            .to_msg(Endpoint::new(1, 1), MissionKind::Mission)
            .is_none());
    }
}
