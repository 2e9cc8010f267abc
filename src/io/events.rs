//! The bridge's event log as JSON lines (one object per decision, with `t` in seconds and
//! `event` naming it), and the one-line human summary printed beside it.

use serde_json::{json, Value};

use crate::bridge::events::{Event, EventKind};

/// One JSON line (without the newline).
pub fn to_json_line(e: &Event) -> String {
    let mut v = match &e.kind {
        EventKind::VehicleDiscovered {
            vehicle,
            system,
            autopilot,
        } => json!({"vehicle": vehicle, "system_id": system, "autopilot": autopilot}),
        EventKind::VehicleIgnored { system } => json!({"system_id": system}),
        EventKind::VehicleMissing { vehicle } => json!({"vehicle": vehicle}),
        EventKind::Plan {
            trigger,
            vehicles,
            mission_time,
            objective,
            solve_ms,
            latency_ms,
        } => json!({
            "trigger": trigger.to_string(),
            "assignments": vehicles.iter().map(|(v, t)| json!({"vehicle": v, "targets": t})).collect::<Vec<_>>(),
            "mission_time": mission_time, "objective": objective, "solve_ms": solve_ms, "latency_ms": latency_ms,
        }),
        EventKind::PlanFailed { trigger, reason } => {
            json!({"trigger": trigger.to_string(), "reason": reason})
        }
        EventKind::PlanSuperseded { trigger, by } => {
            json!({"trigger": trigger.to_string(), "by": by.to_string()})
        }
        EventKind::UploadStarted {
            vehicle,
            kind,
            items,
        } => json!({"vehicle": vehicle, "mission_type": kind, "items": items}),
        EventKind::UploadDone {
            vehicle,
            kind,
            latency_ms,
            verified,
        } => {
            json!({"vehicle": vehicle, "mission_type": kind, "latency_ms": latency_ms, "verified": verified})
        }
        EventKind::UploadFailed {
            vehicle,
            kind,
            reason,
            attempt,
            final_attempt,
        } => {
            json!({"vehicle": vehicle, "mission_type": kind, "reason": reason, "attempt": attempt, "final": final_attempt})
        }
        EventKind::CommandFailed {
            vehicle,
            command,
            result,
            attempt,
            final_attempt,
        } => {
            json!({"vehicle": vehicle, "command": command, "result": result, "attempt": attempt, "final": final_attempt})
        }
        EventKind::MissionStarted { vehicle, first_seq } => {
            json!({"vehicle": vehicle, "first_seq": first_seq})
        }
        EventKind::TargetReached { vehicle, target } => {
            json!({"vehicle": vehicle, "target": target})
        }
        EventKind::VehicleLost {
            vehicle,
            unvisited,
            withheld,
        } => {
            json!({"vehicle": vehicle, "unvisited": unvisited, "withheld": withheld})
        }
        EventKind::MissionIncomplete {
            vehicle,
            missing,
            at,
            reason,
        } => json!({"vehicle": vehicle, "missing": missing, "at": at.as_str(), "reason": reason}),
        EventKind::WithheldReleased {
            vehicle,
            targets,
            reason,
        } => {
            json!({"vehicle": vehicle, "targets": targets, "reason": reason.as_str()})
        }
        EventKind::VehicleReturned { vehicle } => json!({"vehicle": vehicle}),
        EventKind::VehicleLeftMission { vehicle, unvisited } => {
            json!({"vehicle": vehicle, "unvisited": unvisited})
        }
        EventKind::Replan {
            trigger,
            tier,
            latency_ms,
            objective_before,
            objective_after,
            touched,
            tried,
        } => json!({
            "trigger": trigger.to_string(), "tier": tier.as_str(), "latency_ms": latency_ms,
            "j_before": objective_before, "j_after": objective_after, "vehicles_touched": touched,
            "tiers_tried": tried.iter().map(|(t, j, ms)| json!({"tier": t.as_str(), "j": j, "ms": ms})).collect::<Vec<_>>(),
        }),
        EventKind::AllTargetsVisited { mission_time } => json!({"mission_time": mission_time}),
        EventKind::Resuming { records, visited } => {
            json!({"records": records, "visited": visited})
        }
        EventKind::VehicleResumed {
            vehicle,
            adopted,
            current_seq,
            counted,
            reason,
        } => json!({"vehicle": vehicle, "adopted": adopted, "current_seq": current_seq,
                    "counted": counted, "reason": reason}),
        EventKind::Resumed { adopted, open } => json!({"adopted": adopted, "open": open}),
        EventKind::LinkError { link, error } => json!({"link": link, "error": error}),
        EventKind::FenceReceived { from_system, zones } => {
            json!({"from_system": from_system, "zones": zones})
        }
        EventKind::TargetsReceived {
            from_system,
            targets,
        } => json!({"from_system": from_system, "targets": targets}),
        EventKind::TargetBlocked { target, reason } => json!({"target": target, "reason": reason}),
        EventKind::VehicleBlocked { vehicle, reason } => {
            json!({"vehicle": vehicle, "reason": reason})
        }
        EventKind::VehicleStatus {
            vehicle,
            severity,
            text,
        } => json!({"vehicle": vehicle, "severity": severity, "text": text}),
        EventKind::VehicleHeld {
            vehicle,
            hold,
            result,
        } => json!({"vehicle": vehicle, "hold": hold, "result": result}),
        EventKind::Operators { systems } => json!({"systems": systems}),
        EventKind::OperatorRefused {
            system,
            component,
            link,
            what,
            result,
            reason,
        } => json!({"system_id": system, "component": component, "link": link, "what": what,
                    "result": result, "reason": reason}),
        EventKind::SpoofSuspected {
            vehicle,
            system,
            link,
            from,
            known,
            count,
        } => json!({"vehicle": vehicle, "system_id": system, "link": link, "from": from,
                    "known": known, "count": count}),
        EventKind::LinkStats {
            link,
            frames,
            bad_crc,
            signed_ok,
            unsigned_accepted,
            unsigned_dropped,
            bad_signature,
            replayed,
        } => json!({"link": link, "frames": frames, "bad_crc": bad_crc, "signed_ok": signed_ok,
                    "unsigned_accepted": unsigned_accepted, "unsigned_dropped": unsigned_dropped,
                    "bad_signature": bad_signature, "replayed": replayed}),
    };
    if let Value::Object(m) = &mut v {
        m.insert("t".into(), json!((e.t * 1000.0).round() / 1000.0));
        m.insert("event".into(), json!(e.kind.name()));
    }
    v.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_lines_carry_time_name_and_fields() {
        let e = Event {
            t: 1.23456,
            kind: EventKind::TargetReached {
                vehicle: "uav1".into(),
                target: "t3".into(),
            },
        };
        let v: Value = serde_json::from_str(&to_json_line(&e)).unwrap();
        assert_eq!(v["event"], "target_reached");
        assert_eq!(v["t"], 1.235);
        assert_eq!(v["vehicle"], "uav1");
        assert_eq!(v["target"], "t3");
        assert!(e.to_string().contains("t3 by uav1"));
    }
}
