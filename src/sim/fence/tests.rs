//! ArduCopter's fence checks and breach rule, case by case.
#![cfg(test)]

use super::*;
use crate::geodesy::deg_to_e7;
use crate::mavlink::items::{fence_items, FenceRegion};

const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);

/// A square of `half` m around (east, north) m from home, as degE7 vertices.
fn square(frame: &LocalFrame, e: f64, n: f64, half: f64) -> Vec<(i32, i32)> {
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(de, dn)| {
            let g = frame.to_geodetic(Vector3::new(e + de * half, n + dn * half, 0.0));
            (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
        })
        .collect()
}

fn result(r: Result<(), Refusal>) -> Option<MavMissionResult> {
    r.err().map(|e| e.result)
}

#[test]
fn items_are_checked_by_frame_command_and_param1_as_they_arrive() {
    let mut v = MissionItem::global(0, CMD_FENCE_POLYGON_VERTEX_EXCLUSION, 1, 2, 0.0);
    v.param1 = 4.0;
    assert_eq!(result(ardupilot_item_check(MissionKind::Fence, &v)), None);
    for frame in [0, 3, 5, 6, 10, 11] {
        let it = MissionItem { frame, ..v };
        assert_eq!(result(ardupilot_item_check(MissionKind::Fence, &it)), None);
    }
    let local = MissionItem { frame: 1, ..v };
    assert_eq!(
        result(ardupilot_item_check(MissionKind::Fence, &local)),
        Some(MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME)
    );
    let mission_frame = MissionItem { frame: 2, ..v };
    assert_eq!(
        result(ardupilot_item_check(MissionKind::Fence, &mission_frame)),
        Some(MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME)
    );
    for p1 in [256.0, -1.0, f32::NAN] {
        let it = MissionItem { param1: p1, ..v };
        assert_eq!(
            result(ardupilot_item_check(MissionKind::Fence, &it)),
            Some(MavMissionResult::MAV_MISSION_INVALID_PARAM1),
            "{p1}"
        );
    }
    let wp = MissionItem::global(0, items::CMD_NAV_WAYPOINT, 1, 2, 0.0);
    assert_eq!(
        result(ardupilot_item_check(MissionKind::Fence, &wp)),
        Some(MavMissionResult::MAV_MISSION_UNSUPPORTED)
    );
    assert_eq!(
        result(ardupilot_item_check(MissionKind::Mission, &wp)),
        None
    );
}

#[test]
fn a_fence_is_validated_whole_and_refused_with_error_and_its_texts() {
    let frame = LocalFrame::new(HOME);
    let good = fence_items(&[
        FenceRegion::Polygon {
            vertices: square(&frame, 100.0, 0.0, 20.0),
            inclusion: false,
        },
        FenceRegion::Circle {
            centre: square(&frame, 0.0, 0.0, 1.0)[0],
            radius_m: 50.0,
            inclusion: true,
        },
    ]);
    assert_eq!(ardupilot_plan_check(MissionKind::Fence, &good), Ok(()));
    let texts = |plan: &[MissionItem]| {
        let r = ardupilot_plan_check(MissionKind::Fence, plan).unwrap_err();
        assert_eq!(r.result, MavMissionResult::MAV_MISSION_ERROR);
        r.texts.into_iter().map(|t| t.1).collect::<Vec<_>>()
    };
    // A triangle declared with two vertices.
    let mut two = good.clone();
    for it in &mut two[..4] {
        it.param1 = 2.0;
    }
    assert_eq!(
        texts(&two[..2]),
        vec!["Invalid vertex count (2)", "Fence validation failed"]
    );
    // A polygon cut short.
    assert_eq!(texts(&good[..3])[0], "Incorrect item count");
    // A circle in the middle of a polygon.
    let mut mixed = good.clone();
    mixed.swap(1, 4);
    assert_eq!(texts(&mixed)[0], "Received incorrect type (want=97 got=92)");
    let mut counts = good.clone();
    counts[2].param1 = 5.0;
    assert_eq!(texts(&counts)[0], "Unexpected vertex count want=4 got=5");
    let mut radius = good.clone();
    radius[4].param1 = 0.0;
    assert_eq!(texts(&radius)[0], "Non-positive circle radius");
    // 70 items fit the count, but not the storage: a polygon of 70 vertices takes 4 + 2 + 560
    // bytes of 560.
    let big: Vec<(i32, i32)> = (0..70).map(|k| (k * 10, k * 7)).collect();
    let plan = fence_items(&[FenceRegion::Polygon {
        vertices: big,
        inclusion: true,
    }]);
    assert_eq!(texts(&plan), vec!["Fence exceeds storage size"]);
    assert_eq!(ARDUPILOT_FENCE_ITEMS, 70);
}

#[test]
fn breach_inside_any_exclusion_or_outside_an_inclusion_zone() {
    let frame = LocalFrame::new(HOME);
    let plan = fence_items(&[
        FenceRegion::Polygon {
            vertices: square(&frame, 100.0, 0.0, 20.0),
            inclusion: false,
        },
        FenceRegion::Polygon {
            vertices: square(&frame, 0.0, 0.0, 200.0),
            inclusion: true,
        },
        FenceRegion::Polygon {
            vertices: square(&frame, 150.0, 0.0, 100.0),
            inclusion: true,
        },
    ]);
    let z = Zones::from_plan(&plan, &frame);
    // In both inclusion squares, outside the exclusion square.
    assert!(!z.breached((60.0, 0.0), false));
    // In the exclusion square: a breach whatever the inclusion rule.
    assert!(z.breached((100.0, 5.0), false));
    assert!(z.breached((100.0, 5.0), true));
    // In the first inclusion square only: a breach of the intersection, not of the union.
    assert!(z.breached((-100.0, 0.0), false));
    assert!(!z.breached((-100.0, 0.0), true));
    // Outside both.
    assert!(z.breached((400.0, 400.0), true));
    assert!(Zones::from_plan(&[], &frame).is_empty());
    assert!(!Zones::from_plan(&[], &frame).breached((0.0, 0.0), true));
}

#[test]
fn the_enabled_types_alone_are_checked() {
    let p = FenceParams::default();
    let z = Zones::default();
    let high_and_far = Vector3::new(310.0, 0.0, 120.0);
    assert_eq!(breaches(&p, &z, 0, high_and_far), 0);
    assert_eq!(
        breaches(&p, &z, TYPE_ALT_MAX | TYPE_CIRCLE, high_and_far),
        TYPE_ALT_MAX | TYPE_CIRCLE
    );
    assert_eq!(breaches(&p, &z, TYPE_POLYGON, high_and_far), 0);
    assert_eq!(breaches(&p, &z, TYPE_ALL, Vector3::new(10.0, 0.0, 20.0)), 0);
}
