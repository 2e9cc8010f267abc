//! Is the plan a vehicle reports the plan we uploaded? Compared by meaning, not bytes: an
//! autopilot stores items in its own form (ArduCopter reports frame 6 as 3, items without a
//! position with frame 0, a loiter time in whole seconds with param3 = 1; PX4 reports every
//! fence vertex with frame 5 and marks its active item `current`), so a byte comparison rejects
//! every upload to a real autopilot (research notes 9.1, 9.2). What is compared, per item:
//! - the command;
//! - for items with a position: the frame up to equivalence (6 = 3 relative, 5 = 0 above mean
//!   sea level, 11 = 10 above terrain; ignored on fence items, which carry no altitude), x and
//!   y exactly in degE7, z to 1 cm (ArduPilot stores centimetres);
//! - the parameters the autopilot stores, under its storage rule ([`param_rules`], from
//!   ArduPilot's `AP_Mission::mission_cmd_to_mavlink_int`; PX4 keeps all four);
//! - `autocontinue` on mission items where the autopilot keeps it (not ArduPilot, which stores
//!   none and reports 1); `current` never (it is the vehicle's state, not the plan's).

use super::autopilot::Family;
use super::items::{
    MissionItem, CMD_DO_CHANGE_SPEED, CMD_NAV_DELAY, CMD_NAV_LAND, CMD_NAV_LOITER_TIME,
    CMD_NAV_LOITER_UNLIM, CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT,
};
use super::MissionKind;

/// Altitudes closer than this are the same (ArduPilot stores centimetres).
pub const ALTITUDE_TOLERANCE_M: f32 = 0.01;

/// A field of a mission item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    Command,
    Frame,
    X,
    Y,
    Z,
    Param(u8),
    Autocontinue,
}

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Field::Command => write!(f, "command"),
            Field::Frame => write!(f, "frame"),
            Field::X => write!(f, "x (latitude)"),
            Field::Y => write!(f, "y (longitude)"),
            Field::Z => write!(f, "z (altitude)"),
            Field::Param(n) => write!(f, "param{n}"),
            Field::Autocontinue => write!(f, "autocontinue"),
        }
    }
}

/// How a plan read back differs from the upload: the first difference.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Mismatch {
    #[error("{read} items read back, {sent} uploaded")]
    Count { sent: usize, read: usize },
    #[error("item {seq}: {field} uploaded as {sent}, read back as {read}")]
    Field {
        seq: u16,
        field: Field,
        sent: f64,
        read: f64,
    },
}

/// How an autopilot stores one parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamRule {
    /// Not stored (or set by the autopilot itself): not compared.
    Ignored,
    /// Kept as sent (NaN included).
    Kept,
    /// Stored as whole units, the fraction truncated (ArduPilot's integer fields).
    Truncated,
}

/// The storage rule of each of param1-4 of `command` on `family`.
pub fn param_rules(family: Family, kind: MissionKind, command: u16) -> [ParamRule; 4] {
    use ParamRule::{Ignored as I, Kept as K, Truncated as T};
    if kind != MissionKind::Mission {
        // Fence and rally items: param1 is the vertex count or the radius, the rest unused.
        return [K, I, I, I];
    }
    match family {
        Family::ArduPilot => match command {
            CMD_NAV_WAYPOINT => [T, I, I, I],
            CMD_NAV_LOITER_UNLIM => [I, I, K, I],
            CMD_NAV_LOITER_TIME => [T, I, I, I],
            CMD_NAV_RETURN_TO_LAUNCH => [I, I, I, I],
            CMD_NAV_LAND | CMD_NAV_TAKEOFF => [K, I, I, I],
            CMD_NAV_DELAY => [K, K, K, K],
            CMD_DO_CHANGE_SPEED => [T, K, K, I],
            _ => [K, K, K, K],
        },
        Family::Px4 | Family::Generic => [K, K, K, K],
    }
}

/// True for commands whose x, y, z are a position (the rest carry no location).
pub fn has_position(kind: MissionKind, command: u16) -> bool {
    kind != MissionKind::Mission
        || matches!(
            command,
            CMD_NAV_WAYPOINT
                | CMD_NAV_LOITER_UNLIM
                | CMD_NAV_LOITER_TIME
                | CMD_NAV_LAND
                | CMD_NAV_TAKEOFF
        )
}

/// The altitude reference of a frame: frames that mean the same thing map to one class.
fn frame_class(frame: u8) -> u8 {
    match frame {
        // GLOBAL_INT = GLOBAL (above mean sea level).
        5 => 0,
        // GLOBAL_RELATIVE_ALT_INT = GLOBAL_RELATIVE_ALT.
        6 => 3,
        // GLOBAL_TERRAIN_ALT_INT = GLOBAL_TERRAIN_ALT.
        11 => 10,
        f => f,
    }
}

fn param_matches(rule: ParamRule, sent: f32, read: f32) -> bool {
    let same = |a: f32, b: f32| a == b || (a.is_nan() && b.is_nan());
    match rule {
        ParamRule::Ignored => true,
        ParamRule::Kept => same(sent, read),
        ParamRule::Truncated => same(sent.trunc(), read) || same(sent, read),
    }
}

/// Compares one item; the first differing field.
fn compare_item(
    family: Family,
    kind: MissionKind,
    sent: &MissionItem,
    read: &MissionItem,
) -> Result<(), Mismatch> {
    let differ = |field: Field, a: f64, b: f64| Mismatch::Field {
        seq: sent.seq,
        field,
        sent: a,
        read: b,
    };
    if sent.command != read.command {
        return Err(differ(
            Field::Command,
            f64::from(sent.command),
            f64::from(read.command),
        ));
    }
    if has_position(kind, sent.command) {
        if kind == MissionKind::Mission && frame_class(sent.frame) != frame_class(read.frame) {
            return Err(differ(
                Field::Frame,
                f64::from(sent.frame),
                f64::from(read.frame),
            ));
        }
        if sent.x != read.x {
            return Err(differ(Field::X, f64::from(sent.x), f64::from(read.x)));
        }
        if sent.y != read.y {
            return Err(differ(Field::Y, f64::from(sent.y), f64::from(read.y)));
        }
        let z_matters = kind == MissionKind::Mission;
        if z_matters && (sent.z - read.z).abs() > ALTITUDE_TOLERANCE_M {
            return Err(differ(Field::Z, f64::from(sent.z), f64::from(read.z)));
        }
    }
    let params = [
        (sent.param1, read.param1),
        (sent.param2, read.param2),
        (sent.param3, read.param3),
        (sent.param4, read.param4),
    ];
    for (n, (rule, (a, b))) in param_rules(family, kind, sent.command)
        .into_iter()
        .zip(params)
        .enumerate()
    {
        if !param_matches(rule, a, b) {
            return Err(differ(
                Field::Param(n as u8 + 1),
                f64::from(a),
                f64::from(b),
            ));
        }
    }
    let keeps_autocontinue = kind == MissionKind::Mission && family != Family::ArduPilot;
    if keeps_autocontinue && sent.autocontinue != read.autocontinue {
        return Err(differ(
            Field::Autocontinue,
            f64::from(sent.autocontinue),
            f64::from(read.autocontinue),
        ));
    }
    Ok(())
}

/// Checks that `read` (downloaded from a vehicle of `family`) holds the plan `sent`. Seq 0 of
/// an ArduPilot mission is its home, whatever was uploaded there, and is not compared.
pub fn compare(
    family: Family,
    kind: MissionKind,
    sent: &[MissionItem],
    read: &[MissionItem],
) -> Result<(), Mismatch> {
    if sent.len() != read.len() {
        return Err(Mismatch::Count {
            sent: sent.len(),
            read: read.len(),
        });
    }
    let skip = usize::from(kind == MissionKind::Mission && family.home_slot());
    sent.iter()
        .zip(read)
        .skip(skip)
        .try_for_each(|(a, b)| compare_item(family, kind, a, b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::items::{CMD_FENCE_POLYGON_VERTEX_EXCLUSION, FRAME_MISSION};

    fn wp(seq: u16, command: u16) -> MissionItem {
        MissionItem::global(seq, command, -353_632_610, 1_491_652_300, 30.0)
    }

    /// What research notes 9.1 saw ArduCopter report for an upload, item by item.
    fn ardupilot_readback(items: &[MissionItem]) -> Vec<MissionItem> {
        items
            .iter()
            .map(|it| {
                let mut r = *it;
                r.frame = if has_position(MissionKind::Mission, it.command) {
                    3
                } else {
                    0
                };
                if it.command == CMD_NAV_LOITER_TIME {
                    r.param1 = it.param1.trunc();
                    r.param3 = 1.0;
                }
                r
            })
            .collect()
    }

    #[test]
    fn ardupilot_storage_differences_are_accepted() {
        let mut delay = MissionItem::global(2, CMD_NAV_DELAY, 0, 0, 0.0);
        delay.frame = FRAME_MISSION;
        (delay.param1, delay.param2, delay.param3, delay.param4) = (3.7, -1.0, -1.0, -1.0);
        let mut loiter = wp(4, CMD_NAV_LOITER_TIME);
        loiter.param1 = 4.0;
        let sent = vec![
            wp(0, CMD_NAV_WAYPOINT),
            wp(1, CMD_NAV_TAKEOFF),
            delay,
            wp(3, CMD_NAV_WAYPOINT),
            loiter,
            MissionItem::global(5, CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0),
        ];
        let mut read = ardupilot_readback(&sent);
        read[0] = MissionItem::global(0, CMD_NAV_WAYPOINT, 0, 0, 0.0); // home not set yet
        assert_eq!(
            compare(Family::ArduPilot, MissionKind::Mission, &sent, &read),
            Ok(())
        );
        // The byte comparison the bridge used to make rejects it.
        assert_ne!(sent, read);
        // A generic vehicle must report frames as sent.
        assert!(compare(Family::Generic, MissionKind::Mission, &sent, &read).is_err());
    }

    #[test]
    fn real_differences_name_the_first_item_and_field() {
        let sent = vec![wp(0, CMD_NAV_WAYPOINT), wp(1, CMD_NAV_WAYPOINT)];
        let mut read = sent.clone();
        read[1].y += 1;
        assert_eq!(
            compare(Family::Px4, MissionKind::Mission, &sent, &read),
            Err(Mismatch::Field {
                seq: 1,
                field: Field::Y,
                sent: f64::from(sent[1].y),
                read: f64::from(read[1].y)
            })
        );
        let e = compare(Family::Px4, MissionKind::Mission, &sent, &read[..1]).unwrap_err();
        assert_eq!(e.to_string(), "1 items read back, 2 uploaded");
        let mut high = sent.clone();
        high[0].z += 0.02;
        let e = compare(Family::Px4, MissionKind::Mission, &sent, &high).unwrap_err();
        assert!(e.to_string().starts_with("item 0: z (altitude)"), "{e}");
        // A loiter time stored shorter than the plan's whole seconds is a real difference.
        let mut l = wp(1, CMD_NAV_LOITER_TIME);
        l.param1 = 5.0;
        let mut lr = ardupilot_readback(&[wp(0, CMD_NAV_WAYPOINT), l]);
        lr[1].param1 = 4.0;
        assert!(matches!(
            compare(
                Family::ArduPilot,
                MissionKind::Mission,
                &[wp(0, 16), l],
                &lr
            ),
            Err(Mismatch::Field {
                field: Field::Param(1),
                ..
            })
        ));
    }

    #[test]
    fn px4_fence_and_current_flags_are_not_differences() {
        let mut v = MissionItem::global(0, CMD_FENCE_POLYGON_VERTEX_EXCLUSION, 10, 20, 0.0);
        v.param1 = 3.0;
        let sent: Vec<MissionItem> = (0..3).map(|i| MissionItem { seq: i, ..v }).collect();
        let read: Vec<MissionItem> = sent
            .iter()
            .map(|it| MissionItem {
                frame: 5,
                autocontinue: 0,
                current: u8::from(it.seq == 0),
                ..*it
            })
            .collect();
        assert_eq!(
            compare(Family::Px4, MissionKind::Fence, &sent, &read),
            Ok(())
        );
        let mut nan = wp(0, CMD_NAV_WAYPOINT);
        nan.param4 = f32::NAN;
        let mut active = nan;
        active.current = 1;
        assert_eq!(
            compare(Family::Px4, MissionKind::Mission, &[nan], &[active]),
            Ok(())
        );
    }
}
