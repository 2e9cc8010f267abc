//! ArduCopter's geofence as pure functions: the checks its mission server applies to fence
//! items as they arrive and to a complete fence upload, its parameters' defaults, and the
//! breach rule. The simulated vehicle (`vehicle/fence.rs`) holds the state around them.
//!
//! Sources (ArduPilot/ardupilot): `libraries/GCS_MAVLink/MissionItemProtocol_Fence.cpp`
//! (`convert_MISSION_ITEM_INT_to_AC_PolyFenceItem`: frames, commands, param1),
//! `libraries/AC_Fence/AC_PolyFence_loader.cpp` (`validate_fence`, `write_fence`,
//! `fence_storage_space_required`, `breached`), `libraries/AC_Fence/AC_Fence.cpp` (parameter
//! defaults, `check`), `libraries/StorageManager/StorageManager.cpp` (the copter layout's fence
//! area), as the research notes §2 summarise them.
//!
//! Owns the rules as data and pure functions: the item and upload checks, the parameters'
//! defaults and the breach test. May not touch a vehicle's state (`vehicle/fence.rs` holds it
//! and calls these) or anything beyond `mavlink` (items, refusals) and `geodesy`.

use nalgebra::Vector3;

use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::mavlink::dialect::{MavMissionResult, MavSeverity};
use crate::mavlink::items::{
    self, MissionItem, CMD_FENCE_CIRCLE_EXCLUSION, CMD_FENCE_CIRCLE_INCLUSION,
    CMD_FENCE_POLYGON_VERTEX_EXCLUSION, CMD_FENCE_POLYGON_VERTEX_INCLUSION,
    CMD_NAV_FENCE_RETURN_POINT,
};
use crate::mavlink::server::Refusal;
use crate::mavlink::MissionKind;

/// FENCE_TYPE bits (AC_FENCE_TYPE_*), also MAV_CMD_DO_FENCE_ENABLE's param2 bits.
pub const TYPE_ALT_MAX: u8 = 1;
pub const TYPE_CIRCLE: u8 = 2;
pub const TYPE_POLYGON: u8 = 4;
pub const TYPE_ALT_MIN: u8 = 8;
pub const TYPE_ALL: u8 = TYPE_ALT_MAX | TYPE_CIRCLE | TYPE_POLYGON | TYPE_ALT_MIN;

/// Bytes of the copter layout's fence storage (StorageManager: 48 + 256 + 256 on a board of
/// 16 KiB or more): 8 bytes a point, so `max_items` = 70.
pub const ARDUPILOT_FENCE_STORAGE: usize = 560;
pub const ARDUPILOT_FENCE_ITEMS: u16 = (ARDUPILOT_FENCE_STORAGE / 8) as u16;

/// The fence parameters, at ArduCopter's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceParams {
    /// FENCE_TYPE: max altitude, the circle around home, polygons and circles (7 on Copter).
    pub types: u8,
    /// FENCE_ALT_MAX, m above home (100).
    pub alt_max_m: f64,
    /// FENCE_RADIUS, m from home (300).
    pub radius_m: f64,
    /// FENCE_OPTIONS bit 1 (INCLUSION_UNION): outside *all* inclusion zones is a breach,
    /// instead of outside *any* (the default).
    pub inclusion_union: bool,
    /// FENCE_ACTION: true = 1 "RTL or Land" (the default), false = 0 report only.
    pub rtl_on_breach: bool,
}

impl Default for FenceParams {
    fn default() -> Self {
        Self {
            types: TYPE_ALT_MAX | TYPE_CIRCLE | TYPE_POLYGON,
            alt_max_m: 100.0,
            radius_m: 300.0,
            inclusion_union: false,
            rtl_on_breach: true,
        }
    }
}

/// AC_PolyFenceType numbers, as ArduPilot's texts print them.
fn poly_type(command: u16) -> u8 {
    match command {
        CMD_FENCE_POLYGON_VERTEX_INCLUSION => 98,
        CMD_FENCE_POLYGON_VERTEX_EXCLUSION => 97,
        CMD_NAV_FENCE_RETURN_POINT => 95,
        CMD_FENCE_CIRCLE_EXCLUSION => 93,
        CMD_FENCE_CIRCLE_INCLUSION => 92,
        _ => 99,
    }
}

fn is_polygon(command: u16) -> bool {
    matches!(
        command,
        CMD_FENCE_POLYGON_VERTEX_INCLUSION | CMD_FENCE_POLYGON_VERTEX_EXCLUSION
    )
}

/// ArduPilot's conversion of one item as it arrives. A fence item: the global frames only
/// (UNSUPPORTED_FRAME), a finite param1 and a vertex count of 0-255 (INVALID_PARAM1), the five
/// fence commands (UNSUPPORTED). A mission item: a fence command is a command AP_Mission does
/// not know (`mavlink_int_to_mission_cmd`'s default: UNSUPPORTED). Rally points pass.
pub fn ardupilot_item_check(kind: MissionKind, it: &MissionItem) -> Result<(), Refusal> {
    let fence_command =
        (CMD_NAV_FENCE_RETURN_POINT..=CMD_FENCE_CIRCLE_EXCLUSION).contains(&it.command);
    match kind {
        MissionKind::Fence => {}
        MissionKind::Mission if fence_command => {
            return Err(Refusal::new(MavMissionResult::MAV_MISSION_UNSUPPORTED))
        }
        MissionKind::Mission | MissionKind::Rally => return Ok(()),
    }
    // GLOBAL, GLOBAL_RELATIVE_ALT, GLOBAL_TERRAIN_ALT and their _INT forms.
    if !matches!(it.frame, 0 | 3 | 10 | 5 | 6 | 11) {
        return Err(Refusal::new(
            MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
        ));
    }
    if !it.param1.is_finite() {
        return Err(Refusal::new(MavMissionResult::MAV_MISSION_INVALID_PARAM1));
    }
    match it.command {
        c if is_polygon(c) => {
            if !(0.0..=255.0).contains(&it.param1) {
                return Err(Refusal::new(MavMissionResult::MAV_MISSION_INVALID_PARAM1));
            }
            Ok(())
        }
        CMD_NAV_FENCE_RETURN_POINT | CMD_FENCE_CIRCLE_INCLUSION | CMD_FENCE_CIRCLE_EXCLUSION => {
            Ok(())
        }
        _ => Err(Refusal::new(MavMissionResult::MAV_MISSION_UNSUPPORTED)),
    }
}

/// ArduPilot's `write_fence` of a complete fence upload: `validate_fence` (polygons of at least
/// 3 vertices, each sent whole with one count, positive radii, one return point, valid
/// positions), then the storage space; a failure is MAV_MISSION_ERROR with its texts and the
/// stored fence stays.
pub fn ardupilot_plan_check(kind: MissionKind, plan: &[MissionItem]) -> Result<(), Refusal> {
    if kind != MissionKind::Fence {
        return Ok(());
    }
    let fail = |text: String| {
        Refusal::new(MavMissionResult::MAV_MISSION_ERROR)
            .with_text(MavSeverity::MAV_SEVERITY_WARNING, text)
            .with_text(MavSeverity::MAV_SEVERITY_WARNING, "Fence validation failed")
    };
    if let Err(text) = validate(plan) {
        return Err(fail(text));
    }
    if storage_required(plan) > ARDUPILOT_FENCE_STORAGE {
        return Err(Refusal::new(MavMissionResult::MAV_MISSION_ERROR).with_text(
            MavSeverity::MAV_SEVERITY_WARNING,
            "Fence exceeds storage size",
        ));
    }
    Ok(())
}

/// `validate_fence`: the first problem as ArduPilot words it.
fn validate(plan: &[MissionItem]) -> Result<(), String> {
    let (mut expecting, mut left, mut count) = (0u16, 0u8, 0u8);
    let mut return_point = false;
    for it in plan {
        // `static_cast<uint8_t>(param1)`: truncated (the item check kept it in 0-255).
        let vertices = it.param1 as u8;
        if is_polygon(it.command) {
            if vertices < 3 {
                return Err(format!("Invalid vertex count ({vertices})"));
            }
            if left == 0 {
                (expecting, left, count) = (it.command, vertices, vertices);
            } else if it.command != expecting {
                let (want, got) = (poly_type(expecting), poly_type(it.command));
                return Err(format!(
                    "Received incorrect vertex type (want={want} got={got})"
                ));
            } else if vertices != count {
                return Err(format!(
                    "Unexpected vertex count want={count} got={vertices}"
                ));
            }
            left -= 1;
        } else {
            if left > 0 {
                let (want, got) = (poly_type(expecting), poly_type(it.command));
                return Err(format!("Received incorrect type (want={want} got={got})"));
            }
            match it.command {
                CMD_NAV_FENCE_RETURN_POINT if return_point => {
                    return Err("Multiple return points".into())
                }
                CMD_NAV_FENCE_RETURN_POINT => return_point = true,
                _ if it.param1 <= 0.0 => return Err("Non-positive circle radius".into()),
                _ => {}
            }
        }
        if !(-900_000_000..=900_000_000).contains(&it.x)
            || !(-1_800_000_000..=1_800_000_000).contains(&it.y)
        {
            return Err("Bad lat or lon".into());
        }
    }
    if left > 0 {
        return Err("Incorrect item count".into());
    }
    Ok(())
}

/// `fence_storage_space_required`: a 4-byte header; per polygon a type, a count and 8 bytes a
/// vertex; per circle a type and 12 bytes; per return point a type and 8 bytes.
fn storage_required(plan: &[MissionItem]) -> usize {
    let mut bytes = 4;
    let mut i = 0;
    while i < plan.len() {
        let it = &plan[i];
        bytes += 1;
        if is_polygon(it.command) {
            let n = usize::from(it.param1 as u8).max(1);
            bytes += 1 + 8 * n;
            i += n;
            continue;
        }
        bytes += if it.command == CMD_NAV_FENCE_RETURN_POINT {
            8
        } else {
            12
        };
        i += 1;
    }
    bytes
}

/// The polygon and circle fences of a (validated) fence plan, in the frame around home.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Zones {
    inclusion_polygons: Vec<Vec<(f64, f64)>>,
    exclusion_polygons: Vec<Vec<(f64, f64)>>,
    /// (east, north, radius), m.
    inclusion_circles: Vec<(f64, f64, f64)>,
    exclusion_circles: Vec<(f64, f64, f64)>,
}

impl Zones {
    pub fn from_plan(plan: &[MissionItem], frame: &LocalFrame) -> Self {
        let at = |it: &MissionItem| {
            let p = frame.to_enu(LatLonAlt::new(
                f64::from(it.x) / 1e7,
                f64::from(it.y) / 1e7,
                0.0,
            ));
            (p.x, p.y)
        };
        let mut z = Zones::default();
        let mut i = 0;
        while i < plan.len() {
            let it = &plan[i];
            if is_polygon(it.command) {
                let n = usize::from(it.param1 as u8).max(1);
                let ring: Vec<(f64, f64)> =
                    plan[i..(i + n).min(plan.len())].iter().map(at).collect();
                if it.command == CMD_FENCE_POLYGON_VERTEX_INCLUSION {
                    z.inclusion_polygons.push(ring);
                } else {
                    z.exclusion_polygons.push(ring);
                }
                i += n;
                continue;
            }
            let (e, n) = at(it);
            let r = f64::from(it.param1);
            match it.command {
                items::CMD_FENCE_CIRCLE_INCLUSION => z.inclusion_circles.push((e, n, r)),
                items::CMD_FENCE_CIRCLE_EXCLUSION => z.exclusion_circles.push((e, n, r)),
                _ => {}
            }
            i += 1;
        }
        z
    }

    /// Whether there is any polygon or circle (AC_Fence::present's polygon bit).
    pub fn is_empty(&self) -> bool {
        self.inclusion_polygons.is_empty()
            && self.exclusion_polygons.is_empty()
            && self.inclusion_circles.is_empty()
            && self.exclusion_circles.is_empty()
    }

    /// `AC_PolyFence_loader::breached`: inside any exclusion zone, or outside any inclusion
    /// zone (outside all of them with `union`).
    pub fn breached(&self, p: (f64, f64), union: bool) -> bool {
        let in_circle = |&(e, n, r): &(f64, f64, f64)| (p.0 - e).hypot(p.1 - n) < r;
        if self.exclusion_polygons.iter().any(|ring| inside(ring, p))
            || self.exclusion_circles.iter().any(in_circle)
        {
            return true;
        }
        let total = self.inclusion_polygons.len() + self.inclusion_circles.len();
        let outside = self
            .inclusion_polygons
            .iter()
            .filter(|ring| !inside(ring, p))
            .count()
            + self
                .inclusion_circles
                .iter()
                .filter(|&&(e, n, r)| (p.0 - e).hypot(p.1 - n) > r)
                .count();
        if union {
            total > 0 && outside == total
        } else {
            outside > 0
        }
    }
}

/// Even-odd point-in-polygon test (`Polygon_outside` negated).
fn inside(ring: &[(f64, f64)], p: (f64, f64)) -> bool {
    let mut c = false;
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + n - 1) % n]);
        if (a.1 > p.1) != (b.1 > p.1) && p.0 < (b.0 - a.0) * (p.1 - a.1) / (b.1 - a.1) + a.0 {
            c = !c;
        }
    }
    c
}

/// The fence types a position breaches among `enabled` (max altitude, the circle around
/// home, the polygon zones), by `AC_Fence::check`'s rules.
pub fn breaches(params: &FenceParams, zones: &Zones, enabled: u8, pos: Vector3<f64>) -> u8 {
    let mut b = 0;
    if enabled & TYPE_ALT_MAX != 0 && pos.z >= params.alt_max_m {
        b |= TYPE_ALT_MAX;
    }
    if enabled & TYPE_CIRCLE != 0 && pos.x.hypot(pos.y) >= params.radius_m {
        b |= TYPE_CIRCLE;
    }
    if enabled & TYPE_POLYGON != 0 && zones.breached((pos.x, pos.y), params.inclusion_union) {
        b |= TYPE_POLYGON;
    }
    b
}

#[cfg(test)]
mod tests;
