//! Operators' uploads to the bridge, driven with explicit instants: who may change the plan,
//! how a refusal is answered (the precise MAV_MISSION_RESULT, nothing changed), and what an
//! accepted fence or target list does.
#![cfg(test)]

use super::*;
use crate::geodesy::deg_to_e7;
use crate::mavlink::dialect::{self, MavMissionResult};
use crate::mavlink::items::{
    fence_items, FenceRegion, MissionItem, CMD_FENCE_POLYGON_VERTEX_INCLUSION,
    CMD_NAV_FENCE_RETURN_POINT, CMD_NAV_WAYPOINT,
};
use crate::mavlink::transfer::{Outcome, Transfer, TransferError, Upload};
use crate::mavlink::{Endpoint, RetryConfig};

/// The operators' component id (a ground station's).
const GCS_COMP: u8 = 190;

/// (lat, lon) in degE7 of a local point (east, north metres from the origin).
pub(super) fn e7(e: f64, n: f64) -> (i32, i32) {
    let g = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(e, n, 0.0));
    (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
}

/// A no-fly polygon through the given local corners.
pub(super) fn exclusion(corners: &[(f64, f64)]) -> FenceRegion {
    FenceRegion::Polygon {
        vertices: corners.iter().map(|&(e, n)| e7(e, n)).collect(),
        inclusion: false,
    }
}

/// A wall between the homes and the spread targets (clear of both).
fn wall() -> FenceRegion {
    exclusion(&[(110.0, -60.0), (125.0, -60.0), (125.0, 60.0), (110.0, 60.0)])
}

/// Three vehicles flying the spread targets, `operators = [250, 251]` plus `bridge_extra`.
pub(super) fn flying(bridge_extra: &str, extra: &str) -> Harness {
    let text = fleet(
        3,
        &spread_targets(),
        &format!("operators = [250, 251]\n{bridge_extra}"),
        extra,
    );
    let mut h = Harness::new(&text, Flavour::Generic, 3);
    assert!(
        h.run_until(30.0, |h| h.count("mission_started") == 3),
        "{:#?}",
        h.names()
    );
    h
}

impl Harness {
    /// Runs one upload from system `sys`'s ground station to the bridge (over link 1) while
    /// the fleet keeps flying; its outcome.
    pub(super) fn operator_upload(
        &mut self,
        sys: u8,
        kind: MissionKind,
        items: Vec<MissionItem>,
    ) -> Result<Outcome, TransferError> {
        let me = Endpoint::new(sys, GCS_COMP);
        let bridge = self.bridge.identity();
        let retry = RetryConfig {
            step_timeout: Duration::from_millis(300),
            retries: 3,
        };
        let mut up = Upload::new(me, bridge, kind, items, retry, self.now);
        for _ in 0..2_000 {
            while let Some(m) = up.poll_transmit() {
                self.bridge.handle_frame(sys, GCS_COMP, 1, &m, self.now);
            }
            self.exchange();
            for (to, m) in std::mem::take(&mut self.others) {
                if to == sys {
                    up.handle_message(bridge, &m, self.now);
                }
            }
            if let Some(r) = up.outcome() {
                return r.clone();
            }
            self.step();
            if up.poll_timeout().is_some_and(|t| t <= self.now) {
                up.handle_timeout(self.now);
            }
        }
        panic!("the upload neither ended nor timed out");
    }

    fn zone_ids(&self) -> Vec<String> {
        self.bridge.all_zones().into_iter().map(|z| z.id).collect()
    }

    fn refusals(&self) -> Vec<(u8, &'static str, String)> {
        self.events
            .iter()
            .filter_map(|e| match &e.kind {
                EventKind::OperatorRefused {
                    system,
                    result,
                    reason,
                    ..
                } => Some((*system, *result, reason.clone())),
                _ => None,
            })
            .collect()
    }
}

fn denied_with(r: &Result<Outcome, TransferError>) -> Option<MavMissionResult> {
    let code = r.as_ref().err()?.denial()?;
    num_traits::FromPrimitive::from_u8(code)
}

#[test]
fn an_upload_from_a_system_that_is_not_an_operator_is_denied_and_changes_nothing() {
    let mut h = flying("", ZONE);
    let (zones, targets) = (h.zone_ids(), h.bridge.targets.len());
    let r = h.operator_upload(77, MissionKind::Fence, fence_items(&[wall()]));
    assert_eq!(
        denied_with(&r),
        Some(MavMissionResult::MAV_MISSION_DENIED),
        "{r:?}"
    );
    let (la, lo) = e7(200.0, 200.0);
    let wp = vec![MissionItem::global(0, CMD_NAV_WAYPOINT, la, lo, 20.0)];
    let r = h.operator_upload(77, MissionKind::Mission, wp.clone());
    assert_eq!(
        denied_with(&r),
        Some(MavMissionResult::MAV_MISSION_DENIED),
        "{r:?}"
    );
    assert_eq!(h.zone_ids(), zones);
    assert_eq!(h.bridge.targets.len(), targets);
    let refused = h.refusals();
    assert_eq!(refused.len(), 2, "{refused:?}");
    assert!(refused
        .iter()
        .all(|(s, res, _)| *s == 77 && *res == "MAV_MISSION_DENIED"));
    assert_eq!(h.count("fence_received") + h.count("targets_received"), 0);
    // The same upload from an operator is taken and re-plans the fleet.
    let r = h.operator_upload(250, MissionKind::Mission, wp);
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert_eq!(h.bridge.targets.len(), targets + 1);
    assert!(
        h.run_until(60.0, |h| h.count("replan") >= 1),
        "{:#?}",
        h.names()
    );
}

#[test]
fn without_operators_configured_every_upload_is_refused_and_said_at_start() {
    let text = fleet(1, &[(80.0, 0.0)], "", "");
    let mut h = Harness::new(&text, Flavour::Generic, 1);
    assert!(h.run_until(30.0, |h| h.count("mission_started") == 1));
    assert!(h
        .events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::Operators { systems } if systems.is_empty())));
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[wall()]));
    assert_eq!(
        denied_with(&r),
        Some(MavMissionResult::MAV_MISSION_DENIED),
        "{r:?}"
    );
}

#[test]
fn an_operator_fence_is_validated_completely_and_refused_with_the_precise_result() {
    let mut h = flying("max_fence_vertices = 40", ZONE);
    let zones = h.zone_ids();
    let bowtie = exclusion(&[(110.0, -60.0), (125.0, 60.0), (125.0, -60.0), (110.0, 60.0)]);
    let mut far_north = fence_items(&[wall()]);
    far_north[1].x = 950_000_000;
    let mut far_east = fence_items(&[wall()]);
    far_east[2].y = -1_900_000_000;
    let mut two = fence_items(&[exclusion(&[(110.0, -60.0), (125.0, -60.0)])]);
    for it in &mut two {
        it.param1 = 2.0;
    }
    let mut not_fence = fence_items(&[wall()]);
    not_fence.push(MissionItem::global(
        4,
        CMD_NAV_WAYPOINT,
        e7(0.0, 0.0).0,
        e7(0.0, 0.0).1,
        0.0,
    ));
    let many: Vec<(f64, f64)> = (0..41)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 41.0;
            (300.0 + 20.0 * a.cos(), 300.0 + 20.0 * a.sin())
        })
        .collect();
    let bad_radius = fence_items(&[FenceRegion::Circle {
        centre: e7(300.0, 300.0),
        radius_m: f32::NAN,
        inclusion: false,
    }]);
    let cases = [
        (
            "self-intersecting",
            fence_items(&[bowtie]),
            MavMissionResult::MAV_MISSION_INVALID,
        ),
        (
            "latitude 95",
            far_north,
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X,
        ),
        (
            "longitude -190",
            far_east,
            MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y,
        ),
        (
            "two vertices",
            two,
            MavMissionResult::MAV_MISSION_INVALID_PARAM1,
        ),
        (
            "a waypoint in a fence",
            not_fence,
            MavMissionResult::MAV_MISSION_UNSUPPORTED,
        ),
        (
            "41 vertices",
            fence_items(&[exclusion(&many)]),
            MavMissionResult::MAV_MISSION_NO_SPACE,
        ),
        (
            "NaN radius",
            bad_radius,
            MavMissionResult::MAV_MISSION_INVALID_PARAM1,
        ),
    ];
    for (k, (what, items, expected)) in cases.into_iter().enumerate() {
        let r = h.operator_upload(250, MissionKind::Fence, items);
        assert_eq!(denied_with(&r), Some(expected), "{what}: {r:?}");
        assert_eq!(
            h.refusals().len(),
            k + 1,
            "{what}: one operator_refused event"
        );
        assert_eq!(h.zone_ids(), zones, "{what} changed the zones");
    }
    assert_eq!(h.count("fence_received"), 0);
    // Hostile items that are not fences are refused the same way in a target list.
    let mut nan_alt = MissionItem::global(0, CMD_NAV_WAYPOINT, e7(9.0, 9.0).0, e7(9.0, 9.0).1, 0.0);
    nan_alt.x = -950_000_000;
    let r = h.operator_upload(250, MissionKind::Mission, vec![nan_alt]);
    assert_eq!(
        denied_with(&r),
        Some(MavMissionResult::MAV_MISSION_INVALID_PARAM5_X)
    );
    assert_eq!(h.bridge.targets.len(), spread_targets().len());
}

#[test]
fn a_huge_count_is_refused_and_a_stalled_upload_does_not_block_another_operator() {
    let mut h = flying("", "");
    let bridge = h.bridge.identity();
    let count = |n: u16| {
        Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
            target_system: bridge.system,
            target_component: bridge.component,
            count: n,
            mission_type: MissionKind::Fence.to_mav(),
            opaque_id: 0,
        })
    };
    h.bridge
        .handle_frame(251, GCS_COMP, 1, &count(u16::MAX), h.now);
    h.exchange();
    let acks: Vec<MavMissionResult> = std::mem::take(&mut h.others)
        .into_iter()
        .filter_map(|(to, m)| match m {
            Msg::MISSION_ACK(a) if to == 251 => Some(a.mavtype),
            _ => None,
        })
        .collect();
    assert_eq!(acks, vec![MavMissionResult::MAV_MISSION_NO_SPACE]);
    assert!(
        matches!(&h.refusals()[..], [(251, "MAV_MISSION_NO_SPACE", _)]),
        "{:?}",
        h.refusals()
    );
    // 251 starts a fence and never sends its items; 250's upload goes through meanwhile.
    h.bridge.handle_frame(251, GCS_COMP, 1, &count(4), h.now);
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[wall()]));
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert!(h.zone_ids().contains(&"fence1".to_string()));
    // The stalled upload expires after the protocol timeout: then nothing more goes to 251,
    // and 251 can upload again.
    let t = h.now.duration_since(h.t0).as_secs_f64();
    h.run_until(t + 15.0, |_| false);
    h.others.clear();
    h.run_until(t + 20.0, |_| false);
    assert!(
        h.others.iter().all(|(to, _)| *to != 251),
        "the stalled upload expired"
    );
    let r = h.operator_upload(251, MissionKind::Fence, fence_items(&[wall()]));
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
}

#[test]
fn an_empty_fence_removes_the_operators_zones_and_keeps_the_configured_ones() {
    let mut h = flying("", ZONE);
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[wall()]));
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert_eq!(h.zone_ids(), vec!["z1", "fence1"]);
    let r = h.operator_upload(250, MissionKind::Fence, Vec::new());
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert_eq!(h.zone_ids(), vec!["z1"]);
    // Allowed to clear: the configured zone goes too.
    let mut h = flying("operator_may_clear = true", ZONE);
    let r = h.operator_upload(251, MissionKind::Fence, Vec::new());
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert!(h.zone_ids().is_empty());
}

#[test]
fn a_mavproxy_style_fence_and_mission_are_taken_as_meant() {
    let mut h = flying("", "");
    // MAVProxy's fence file: a return point, then an inclusion polygon around the whole area.
    let (la, lo) = e7(0.0, 0.0);
    let mut items = vec![MissionItem::global(
        0,
        CMD_NAV_FENCE_RETURN_POINT,
        la,
        lo,
        0.0,
    )];
    for (k, &(e, n)) in [
        (-500.0, -500.0),
        (500.0, -500.0),
        (500.0, 500.0),
        (-500.0, 500.0),
    ]
    .iter()
    .enumerate()
    {
        let (la, lo) = e7(e, n);
        let mut it = MissionItem::global(
            k as u16 + 1,
            CMD_FENCE_POLYGON_VERTEX_INCLUSION,
            la,
            lo,
            0.0,
        );
        it.param1 = 4.0;
        items.push(it);
    }
    let r = h.operator_upload(250, MissionKind::Fence, items);
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    let area = h
        .bridge
        .airspace
        .area_or(None)
        .cloned()
        // Test assertion: no area is the failure this test reports.
        .expect("the inclusion polygon is the operating area");
    assert_eq!(area.vertices().len(), 4);
    assert!(h.zone_ids().is_empty(), "an inclusion region is not a zone");
    // Its waypoint upload: seq 0 is home (absolute frame), then targets in a relative frame.
    let (hl, ho) = e7(-50.0, 40.0);
    let mut home = MissionItem::global(0, CMD_NAV_WAYPOINT, hl, ho, 584.0);
    home.frame = 0;
    let (tl, to) = e7(260.0, 200.0);
    let target = MissionItem::global(1, CMD_NAV_WAYPOINT, tl, to, 20.0);
    let before = h.bridge.targets.len();
    let r = h.operator_upload(250, MissionKind::Mission, vec![home, target]);
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert_eq!(h.bridge.targets.len(), before + 1, "home is not a target");
}
