//! How a vehicle's mission server departs from the protocol as mavlink.io writes it: the
//! autopilot's own answers to wrong, busy, early and oversized transfers, its capacity per plan
//! type, its plan ids, its retry timing, and the checks and storage form it applies to items.
//! The server asks these rules; a ground station's server (the bridge) keeps the spec's.
//!
//! Sources: ArduPilot `libraries/GCS_MAVLink/MissionItemProtocol.cpp` (and `_Fence.cpp`), PX4
//! `src/modules/mavlink/mavlink_mission.cpp`, as summarised in the research notes §1.3.

use std::time::Duration;

use super::super::dialect::{MavMissionResult, MavSeverity};
use super::super::items::MissionItem;
use super::super::{MissionKind, RetryConfig};

/// Whose mission-protocol conventions a server follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// mavlink.io's reading: a wrong item re-requested, another sender DENIED, plans atomic.
    Spec,
    /// ArduPilot's `MissionItemProtocol`: a transfer per plan type; a wrong-seq item NACKed
    /// with INVALID_SEQUENCE (the upload goes on); a download of the type being uploaded
    /// DENIED; fence and rally only over MAVLink 2; missions written item by item as they
    /// arrive (not atomic), fences at the end; no opaque ids; no cancel by the ground station.
    ArduPilot,
    /// PX4's `MavlinkMissionManager`: one transfer at a time; a MISSION_COUNT while items are
    /// arriving answered ERROR (to the transfer's partner), a wrong-seq item ignored, a
    /// download request during an upload ignored with a text; CRC32 plan ids.
    Px4,
}

/// When an upload's requests are repeated and when it is given up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// Re-request after `step_timeout` of silence, give up after `retries` re-requests (with
    /// MISSION_ACK(OPERATION_CANCELLED)).
    Retries(RetryConfig),
    /// Re-request every `resend` without an item, give up `give_up` after the last item
    /// (ArduPilot 1 s / 8 s, with OPERATION_CANCELLED; PX4 250 ms / 5 s, silently).
    Silence { resend: Duration, give_up: Duration },
}

impl Timing {
    /// ArduPilot: `1000 ms + stream_slowdown` between requests, `upload_timeout_ms = 8000`.
    pub const ARDUPILOT: Timing = Timing::Silence {
        resend: Duration::from_millis(1000),
        give_up: Duration::from_millis(8000),
    };
    /// PX4: `MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT` 250 ms, `..._PROTOCOL_TIMEOUT_DEFAULT` 5 s.
    pub const PX4: Timing = Timing::Silence {
        resend: Duration::from_millis(250),
        give_up: Duration::from_secs(5),
    };

    /// How long after a request without an answer it is repeated.
    pub fn resend(&self) -> Duration {
        match self {
            Timing::Retries(r) => r.step_timeout,
            Timing::Silence { resend, .. } => *resend,
        }
    }
}

/// How a plan id (MISSION_ACK / MISSION_COUNT opaque_id, MISSION_CURRENT mission_id...) is
/// made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanIds {
    /// An FNV-1a hash of the stored items (our own servers).
    Hash,
    /// CRC32 of the items as received (PX4 keeps `_crc32[type]`): [`plan_crc32`].
    Crc32,
    /// None: every id is 0 (ArduPilot fills no opaque_id).
    Zero,
}

/// Why an item or a whole plan is refused: the MISSION_ACK result and the STATUSTEXTs sent
/// with it.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub result: MavMissionResult,
    pub texts: Vec<(MavSeverity, String)>,
}

impl Refusal {
    pub fn new(result: MavMissionResult) -> Self {
        Self {
            result,
            texts: Vec::new(),
        }
    }

    pub fn with_text(mut self, severity: MavSeverity, text: impl Into<String>) -> Self {
        self.texts.push((severity, text.into()));
        self
    }
}

/// Checks an item as it arrives (ArduPilot converts each item at once and aborts the upload
/// on the first it cannot store).
pub type ItemCheck = fn(MissionKind, &MissionItem) -> Result<(), Refusal>;
/// Checks a complete upload before it replaces the stored plan (ArduPilot's `write_fence`
/// validates the whole fence).
pub type PlanCheck = fn(MissionKind, &[MissionItem]) -> Result<(), Refusal>;
/// The item as the autopilot stores it (and reports and flies it).
pub type StoredForm = fn(MissionKind, &MissionItem) -> MissionItem;

/// Everything in which a server departs from the spec.
#[derive(Debug, Clone, Copy)]
pub struct Rules {
    pub protocol: Protocol,
    /// Largest plan of each kind (mission, fence, rally); a larger MISSION_COUNT gets NO_SPACE.
    pub capacity: [u16; 3],
    pub timing: Timing,
    pub ids: PlanIds,
    pub item_check: Option<ItemCheck>,
    pub plan_check: Option<PlanCheck>,
    pub stored_form: Option<StoredForm>,
}

impl Rules {
    /// The spec's server with one capacity for every kind and the given retries.
    pub fn spec(max_items: u16, retry: RetryConfig) -> Self {
        Self {
            protocol: Protocol::Spec,
            capacity: [max_items; 3],
            timing: Timing::Retries(retry),
            ids: PlanIds::Hash,
            item_check: None,
            plan_check: None,
            stored_form: None,
        }
    }

    pub fn capacity(&self, kind: MissionKind) -> u16 {
        self.capacity[kind_index(kind)]
    }

    /// Missions are written item by item as they arrive (ArduPilot; fences are written whole).
    pub fn written_as_received(&self, kind: MissionKind) -> bool {
        self.protocol == Protocol::ArduPilot && kind == MissionKind::Mission
    }

    pub fn store(&self, kind: MissionKind, item: &MissionItem) -> MissionItem {
        self.stored_form.map_or(*item, |f| f(kind, item))
    }

    pub fn plan_id(&self, items: &[MissionItem]) -> u32 {
        match self.ids {
            PlanIds::Hash => plan_hash(items),
            PlanIds::Crc32 => plan_crc32(items),
            PlanIds::Zero => 0,
        }
    }
}

pub(super) fn kind_index(kind: MissionKind) -> usize {
    match kind {
        MissionKind::Mission => 0,
        MissionKind::Fence => 1,
        MissionKind::Rally => 2,
    }
}

/// A plan id (FNV-1a over the items' fields): equal plans, equal ids; 0 for no plan.
pub fn plan_hash(items: &[MissionItem]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u32::from(b);
            h = h.wrapping_mul(0x0100_0193);
        }
    };
    for it in items {
        eat(&it.seq.to_le_bytes());
        eat(&it.command.to_le_bytes());
        eat(&[it.frame, it.current, it.autocontinue]);
        for p in [it.param1, it.param2, it.param3, it.param4, it.z] {
            eat(&p.to_le_bytes());
        }
        eat(&it.x.to_le_bytes());
        eat(&it.y.to_le_bytes());
    }
    if items.is_empty() {
        0
    } else {
        h.max(1)
    }
}

/// The CRC32 (IEEE 802.3, zlib's) of a plan, chained over each item's command (u16), frame,
/// autocontinue (u8 each), param1-4 (f32), x, y (i32) and z (f32), little-endian: the id PX4
/// reports for a plan (`crc32_for_mission_item`). Both simulators compute it alike (the
/// pymavlink one with `zlib.crc32`); 0 for no plan, as PX4 reports an empty one.
pub fn plan_crc32(items: &[MissionItem]) -> u32 {
    let mut crc = 0u32;
    for it in items {
        let mut b = Vec::with_capacity(32);
        b.extend_from_slice(&it.command.to_le_bytes());
        b.extend_from_slice(&[it.frame, it.autocontinue]);
        for p in [it.param1, it.param2, it.param3, it.param4] {
            b.extend_from_slice(&p.to_le_bytes());
        }
        b.extend_from_slice(&it.x.to_le_bytes());
        b.extend_from_slice(&it.y.to_le_bytes());
        b.extend_from_slice(&it.z.to_le_bytes());
        crc = crc32_update(crc, &b);
    }
    crc
}

/// zlib's `crc32(data, crc)`: reflected polynomial 0xEDB88320, pre- and post-inverted.
fn crc32_update(crc: u32, data: &[u8]) -> u32 {
    let mut c = !crc;
    for &b in data {
        c ^= u32::from(b);
        for _ in 0..8 {
            let mask = (c & 1).wrapping_neg();
            c = (c >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_is_zlib_s() {
        // zlib.crc32(b"123456789") == 0xCBF43926, the standard check value.
        assert_eq!(crc32_update(0, b"123456789"), 0xCBF4_3926);
        // Chaining equals one pass.
        assert_eq!(
            crc32_update(crc32_update(0, b"1234"), b"56789"),
            0xCBF4_3926
        );
        assert_eq!(plan_crc32(&[]), 0);
    }
}
