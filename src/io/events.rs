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

/// A short line for people.
pub fn summary_line(e: &Event) -> String {
    let what = match &e.kind {
        EventKind::VehicleDiscovered {
            vehicle,
            system,
            autopilot,
        } => format!("{vehicle} (system {system}, {autopilot})"),
        EventKind::VehicleIgnored { system } => format!("system {system} is not in the fleet file"),
        EventKind::VehicleMissing { vehicle } => {
            format!("{vehicle} did not report a position in time; planning without it")
        }
        EventKind::Plan {
            trigger,
            vehicles,
            mission_time,
            latency_ms,
            ..
        } => {
            let a: Vec<String> = vehicles
                .iter()
                .map(|(v, t)| {
                    format!(
                        "{v}: {}",
                        if t.is_empty() {
                            "-".into()
                        } else {
                            t.join(",")
                        }
                    )
                })
                .collect();
            format!("[{trigger}] est. mission time {mission_time:.1} s, planned in {latency_ms:.1} ms; {}", a.join("  "))
        }
        EventKind::PlanFailed { trigger, reason } => format!("[{trigger}] {reason}"),
        EventKind::PlanSuperseded { trigger, by } => {
            format!("[{trigger}] overtaken by {by}; its result will be dropped")
        }
        EventKind::UploadStarted {
            vehicle,
            kind,
            items,
        } => format!("{vehicle}: {kind} of {items} items"),
        EventKind::UploadDone {
            vehicle,
            kind,
            latency_ms,
            verified,
        } => format!(
            "{vehicle}: {kind} accepted{} after {latency_ms:.0} ms",
            if *verified {
                " and read back identical"
            } else {
                " (not read back)"
            }
        ),
        EventKind::UploadFailed {
            vehicle,
            kind,
            reason,
            attempt,
            final_attempt,
        } => {
            format!(
                "{vehicle}: {kind} attempt {attempt} failed: {reason}{}",
                if *final_attempt { " (giving up)" } else { "" }
            )
        }
        EventKind::CommandFailed {
            vehicle,
            result,
            attempt,
            final_attempt,
            ..
        } => {
            format!(
                "{vehicle}: attempt {attempt}: {result}{}",
                if *final_attempt { " (giving up)" } else { "" }
            )
        }
        EventKind::MissionStarted { vehicle, first_seq } => {
            format!("{vehicle} from item {first_seq}")
        }
        EventKind::TargetReached { vehicle, target } => format!("{target} by {vehicle}"),
        EventKind::VehicleLost {
            vehicle,
            unvisited,
            withheld,
        } => {
            let mut s = format!("{vehicle}; unvisited: {}", unvisited.join(","));
            if !withheld.is_empty() {
                s += &format!("; withheld: {}", withheld.join(","));
            }
            s
        }
        EventKind::MissionIncomplete {
            vehicle,
            missing,
            at,
            reason,
        } => format!(
            "{vehicle}: not flown, lacks {} ({}: {reason}); replanning",
            missing.join(","),
            at.as_str()
        ),
        EventKind::WithheldReleased {
            vehicle,
            targets,
            reason,
        } => format!("{vehicle} ({}): {}", reason.as_str(), targets.join(",")),
        EventKind::VehicleReturned { vehicle } => vehicle.clone(),
        EventKind::VehicleLeftMission { vehicle, unvisited } => {
            format!("{vehicle}; unvisited: {}", unvisited.join(","))
        }
        EventKind::Replan {
            trigger,
            tier,
            latency_ms,
            objective_before,
            objective_after,
            touched,
            ..
        } => {
            let before = objective_before.map_or("-".into(), |j| format!("{j:.1}"));
            let who = if touched.is_empty() {
                "no mission changed".to_string()
            } else {
                format!("missions changed: {}", touched.join(","))
            };
            format!(
                "{trigger}: {} in {latency_ms:.1} ms, J {before} -> {objective_after:.1}, {who}",
                tier.as_str()
            )
        }
        EventKind::AllTargetsVisited { mission_time } => format!("after {mission_time:.1} s"),
        EventKind::Resuming { records, visited } => {
            format!("{records} journal records, {visited} targets visited")
        }
        EventKind::VehicleResumed {
            vehicle,
            adopted: true,
            current_seq,
            counted,
            ..
        } => format!(
            "{vehicle} kept on its mission at item {}{}",
            current_seq.map_or("?".into(), |s| s.to_string()),
            if counted.is_empty() {
                String::new()
            } else {
                format!("; passed meanwhile: {}", counted.join(","))
            }
        ),
        EventKind::VehicleResumed {
            vehicle, reason, ..
        } => format!("{vehicle} replanned: {reason}"),
        EventKind::Resumed { adopted, open } => format!(
            "kept {}; planning {}",
            if adopted.is_empty() { "none".into() } else { adopted.join(",") },
            if open.is_empty() { "nothing".into() } else { open.join(",") }
        ),
        EventKind::LinkError { link, error } => format!("link {link}: {error} (reopening)"),
        EventKind::FenceReceived { from_system, zones } => format!(
            "from system {from_system}: {} zone(s) {}",
            zones.len(),
            zones.join(",")
        ),
        EventKind::TargetsReceived {
            from_system,
            targets,
        } => format!("from system {from_system}: {}", targets.join(",")),
        EventKind::TargetBlocked { target, reason } => {
            format!("{target}: {reason} (kept for later)")
        }
        EventKind::VehicleBlocked { vehicle, reason } => {
            format!("{vehicle}: {reason} (left out of this plan)")
        }
        EventKind::VehicleStatus {
            vehicle,
            severity,
            text,
        } => format!("{vehicle} [{severity}] {text}"),
        EventKind::VehicleHeld {
            vehicle,
            hold,
            result,
        } => format!("{vehicle} told to {hold} instead of its old mission: {result}"),
        EventKind::Operators { systems } if systems.is_empty() => {
            "none configured: fence and target uploads are refused".into()
        }
        EventKind::Operators { systems } => {
            let list: Vec<String> = systems.iter().map(|s| s.to_string()).collect();
            format!("systems {} may upload fences and targets", list.join(", "))
        }
        EventKind::OperatorRefused {
            system,
            what,
            result,
            reason,
            ..
        } => format!("system {system}: {what} refused ({result}): {reason}"),
        EventKind::SpoofSuspected {
            vehicle,
            from,
            known,
            count,
            ..
        } => format!("{vehicle}: frame {count} from {from}, the vehicle is at {known}; ignored"),
        EventKind::LinkStats {
            link,
            frames,
            signed_ok,
            unsigned_dropped,
            bad_signature,
            replayed,
            ..
        } => format!(
            "link {link}: {frames} frames, {signed_ok} signed; dropped {unsigned_dropped} unsigned, \
             {bad_signature} badly signed, {replayed} replayed"
        ),
    };
    format!("{:8.2}s  {:<20} {what}", e.t, e.kind.name())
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
        assert!(summary_line(&e).contains("t3 by uav1"));
    }
}
