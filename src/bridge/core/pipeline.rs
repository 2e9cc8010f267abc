//! One vehicle's pipeline: upload its mission, read it back and compare it by meaning, the same
//! for the fence, then run its family's start sequence. Each step is a protocol engine driven
//! the same way; a refusal is retried after a back-off, arming within its own window (a real
//! autopilot refuses for seconds after boot, with a STATUSTEXT reason), and MISSION_START is only
//! sent once a HEARTBEAT confirms the vehicle armed. A vehicle that never takes its mission is
//! given up: its targets go to others and, if it is flying, it is told to hold.

use std::time::{Duration, Instant};

use super::{Bridge, VehicleState};
use crate::bridge::events::{EventKind, Trigger};
use crate::mavlink::autopilot::{Hold, StartStage};
use crate::mavlink::command::{CommandCall, CommandOutcome};
use crate::mavlink::dialect::MavResult;
use crate::mavlink::items::MissionItem;
use crate::mavlink::readback;
use crate::mavlink::transfer::{Download, Outcome, Transfer, Upload};
use crate::mavlink::{Endpoint, MissionKind, Msg, COMP_AUTOPILOT};
use crate::scenario::OnFinish;

#[derive(Debug)]
pub(super) enum Step {
    Idle,
    Upload {
        engine: Upload,
        kind: MissionKind,
        started: Instant,
    },
    /// Reading the plan back to compare it with what was uploaded.
    Verify {
        engine: Download,
        kind: MissionKind,
        started: Instant,
    },
    /// Command `index` of the vehicle's start sequence.
    Command {
        call: CommandCall,
        index: usize,
    },
    /// Armed by COMMAND_ACK; waiting for a HEARTBEAT to say so before command `next`.
    WaitArmed {
        until: Instant,
        next: usize,
    },
    /// Waiting before retrying `next`.
    Backoff {
        until: Instant,
        next: Pending,
    },
    Flying,
    /// Given up while flying: told to stop its old mission.
    Hold {
        call: CommandCall,
        hold: Hold,
    },
    Holding,
    Failed,
}

/// The protocol engine a step runs, driven the same way whatever it is.
impl Step {
    pub(super) fn poll_timeout(&self) -> Option<Instant> {
        match self {
            Step::Upload { engine, .. } => engine.poll_timeout(),
            Step::Verify { engine, .. } => engine.poll_timeout(),
            Step::Command { call, .. } | Step::Hold { call, .. } => call.poll_timeout(),
            Step::WaitArmed { until, .. } | Step::Backoff { until, .. } => Some(*until),
            Step::Idle | Step::Flying | Step::Holding | Step::Failed => None,
        }
    }

    pub(super) fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        match self {
            Step::Upload { engine, .. } => engine.handle_message(from, msg, now),
            Step::Verify { engine, .. } => engine.handle_message(from, msg, now),
            Step::Command { call, .. } | Step::Hold { call, .. } => call.handle_message(from, msg),
            _ => {}
        }
    }

    pub(super) fn handle_timeout(&mut self, now: Instant) {
        match self {
            Step::Upload { engine, .. } => engine.handle_timeout(now),
            Step::Verify { engine, .. } => engine.handle_timeout(now),
            Step::Command { call, .. } | Step::Hold { call, .. } => call.handle_timeout(now),
            _ => {}
        }
    }

    fn poll_transmit(&mut self) -> Option<Msg> {
        match self {
            Step::Upload { engine, .. } => engine.poll_transmit(),
            Step::Verify { engine, .. } => engine.poll_transmit(),
            Step::Command { call, .. } | Step::Hold { call, .. } => call.poll_transmit(),
            _ => None,
        }
    }
}

/// A step to begin.
#[derive(Debug, Clone, Copy)]
pub(super) enum Pending {
    Upload(MissionKind),
    /// Command `index` of the start sequence.
    Command(usize),
    Hold(Hold),
}

/// How a vehicle that is given up while flying is told to stop.
fn hold_for(on_finish: OnFinish) -> Hold {
    match on_finish {
        OnFinish::Rtl => Hold::ReturnToLaunch,
        OnFinish::Loiter => Hold::Loiter,
        OnFinish::Land => Hold::Land,
    }
}

impl VehicleState {
    /// The refusal reason with the vehicle's own words, when it sent any since the command.
    fn reason(&self, what: String) -> String {
        match &self.status {
            Some(text) => format!("{what} ({text})"),
            None => what,
        }
    }
}

impl Bridge {
    /// Starts step `next` for vehicle i.
    pub(super) fn begin(&mut self, i: usize, next: Pending, now: Instant) {
        let (me, retry) = (self.me, self.retry);
        let target = Endpoint::new(self.vehicles[i].system, COMP_AUTOPILOT);
        let v = &mut self.vehicles[i];
        v.status = None;
        match next {
            Pending::Upload(kind) => {
                let items = match kind {
                    MissionKind::Fence => self.fence.clone(),
                    _ => v
                        .mission
                        .as_ref()
                        .map(|m| m.items.clone())
                        .unwrap_or_default(),
                };
                let n = items.len();
                v.step = Step::Upload {
                    engine: Upload::new(me, target, kind, items, retry, now),
                    kind,
                    started: now,
                };
                let vehicle = v.id.clone();
                self.emit(
                    now,
                    EventKind::UploadStarted {
                        vehicle,
                        kind: kind.as_str(),
                        items: n,
                    },
                );
            }
            Pending::Command(index) => {
                let Some(c) = v.start.get(index).copied() else {
                    v.step = Step::Idle;
                    return;
                };
                if c.stage == StartStage::Arm && v.arm_until.is_none() {
                    v.arm_until = Some(now + Duration::from_secs_f64(self.settings.arm_timeout_s));
                }
                v.step = Step::Command {
                    call: CommandCall::new(me, target, c.command, c.params, retry, now),
                    index,
                };
            }
            Pending::Hold(hold) => {
                let c = v.family.hold_command(hold);
                v.step = Step::Hold {
                    call: CommandCall::new(me, target, c.command, c.params, retry, now),
                    hold,
                };
            }
        }
    }

    /// Moves vehicle i's pipeline on when its current step has ended.
    pub(super) fn advance(&mut self, i: usize, now: Instant) {
        if let Some(c) = &self.vehicles[i].stream {
            if c.outcome().is_some() {
                self.vehicles[i].stream = None;
            }
        }
        while let Some(m) = self.vehicles[i]
            .stream
            .as_mut()
            .and_then(|c| c.poll_transmit())
        {
            self.out.push_back((self.vehicles[i].system, m));
        }
        loop {
            let system = self.vehicles[i].system;
            while let Some(m) = self.vehicles[i].step.poll_transmit() {
                self.out.push_back((system, m));
            }
            if !self.step_finished(i, now) {
                return;
            }
        }
    }

    /// A HEARTBEAT that says armed completes the wait for it.
    pub(super) fn on_heartbeat_armed(&mut self, i: usize, now: Instant) {
        if let Step::WaitArmed { next, .. } = self.vehicles[i].step {
            if self.vehicles[i].armed {
                self.begin(i, Pending::Command(next), now);
            }
        }
    }

    /// Handles the end of the current step; true when a new step began (to flush it too).
    fn step_finished(&mut self, i: usize, now: Instant) -> bool {
        match &self.vehicles[i].step {
            Step::Upload {
                engine,
                kind,
                started,
            } => {
                let (kind, started) = (*kind, *started);
                let Some(outcome) = engine.outcome().cloned() else {
                    return false;
                };
                match outcome {
                    Ok(_) => {
                        // Read the plan back: an accepted upload is not proof of what was stored
                        // (ArduPilot's mission uploads are not atomic).
                        let target = Endpoint::new(self.vehicles[i].system, COMP_AUTOPILOT);
                        let engine = Download::new(self.me, target, kind, self.retry, now);
                        self.vehicles[i].step = Step::Verify {
                            engine,
                            kind,
                            started,
                        };
                    }
                    Err(e) => self.retry_or_fail(i, Pending::Upload(kind), e.to_string(), now),
                }
                true
            }
            Step::Verify {
                engine,
                kind,
                started,
            } => {
                let (kind, started) = (*kind, *started);
                let Some(outcome) = engine.outcome().cloned() else {
                    return false;
                };
                let read = match outcome {
                    Ok(Outcome::Items(got)) => Some(got),
                    // A vehicle that cannot be read back is trusted on its acknowledgement.
                    _ => None,
                };
                self.on_read_back(i, kind, started, read, now);
                true
            }
            Step::Command { call, index } => {
                let index = *index;
                let Some(outcome) = call.outcome() else {
                    return false;
                };
                self.on_command_outcome(i, index, outcome, now)
            }
            Step::WaitArmed { until, next } => {
                if now < *until {
                    return false;
                }
                let arm = next.saturating_sub(1);
                let reason = "armed, but no HEARTBEAT says so".to_string();
                self.retry_arming(i, arm, reason, now);
                true
            }
            Step::Backoff { until, next } => {
                if now < *until {
                    return false;
                }
                let next = *next;
                self.begin(i, next, now);
                true
            }
            Step::Hold { call, hold } => {
                let hold = *hold;
                let Some(outcome) = call.outcome() else {
                    return false;
                };
                let result = match outcome {
                    CommandOutcome::Acked(r) => format!("{r:?}"),
                    CommandOutcome::TimedOut => "no COMMAND_ACK".into(),
                };
                let v = &mut self.vehicles[i];
                v.step = Step::Holding;
                let vehicle = v.id.clone();
                self.emit(
                    now,
                    EventKind::VehicleHeld {
                        vehicle,
                        hold: hold.as_str(),
                        result,
                    },
                );
                false
            }
            Step::Idle | Step::Flying | Step::Holding | Step::Failed => false,
        }
    }

    /// The read-back of an upload: compared by meaning (`mavlink::readback`); a real difference
    /// is retried like a refusal and reported with the first differing item and field.
    fn on_read_back(
        &mut self,
        i: usize,
        kind: MissionKind,
        started: Instant,
        read: Option<Vec<MissionItem>>,
        now: Instant,
    ) {
        let v = &self.vehicles[i];
        let expected: &[MissionItem] = match kind {
            MissionKind::Fence => &self.fence,
            _ => v.mission.as_ref().map_or(&[], |m| &m.items),
        };
        let verified = match &read {
            Some(got) => match readback::compare(v.family, kind, expected, got) {
                Ok(()) => true,
                Err(mismatch) => {
                    let reason = format!("the plan read back differs from the upload: {mismatch}");
                    self.retry_or_fail(i, Pending::Upload(kind), reason, now);
                    return;
                }
            },
            None => false,
        };
        let v = &mut self.vehicles[i];
        v.attempts = 0;
        let vehicle = v.id.clone();
        let latency_ms = (now - started).as_secs_f64() * 1e3;
        self.emit(
            now,
            EventKind::UploadDone {
                vehicle,
                kind: kind.as_str(),
                latency_ms,
                verified,
            },
        );
        let next = match kind {
            MissionKind::Mission if self.settings.upload_fence && !self.zones.is_empty() => {
                Some(Pending::Upload(MissionKind::Fence))
            }
            _ => self.start_stage(i),
        };
        self.then(i, next, now);
    }

    /// The vehicle answered command `index` of its start sequence (or never did).
    fn on_command_outcome(
        &mut self,
        i: usize,
        index: usize,
        outcome: CommandOutcome,
        now: Instant,
    ) -> bool {
        let v = &mut self.vehicles[i];
        let c = v.start[index];
        let refusal = match outcome {
            CommandOutcome::Acked(MavResult::MAV_RESULT_ACCEPTED) => None,
            CommandOutcome::Acked(result) => Some(format!("{:?}: {result:?}", c.command)),
            CommandOutcome::TimedOut => Some(format!("{:?}: no COMMAND_ACK", c.command)),
        };
        let Some(refusal) = refusal else {
            v.attempts = 0;
            match c.stage {
                StartStage::Arm => {
                    // Trust the HEARTBEAT, not only the acknowledgement, before starting.
                    let until = now + Duration::from_secs_f64(self.settings.heartbeat_timeout_s);
                    v.step = Step::WaitArmed {
                        until,
                        next: index + 1,
                    };
                    self.on_heartbeat_armed(i, now);
                    return true;
                }
                StartStage::Start => {
                    let first_seq = v.mission.as_ref().map_or(0, |m| m.first_seq);
                    v.step = Step::Flying;
                    let vehicle = v.id.clone();
                    self.emit(now, EventKind::MissionStarted { vehicle, first_seq });
                    return false;
                }
                StartStage::Mode | StartStage::SetCurrent => {
                    self.begin(i, Pending::Command(index + 1), now);
                    return true;
                }
            }
        };
        let reason = v.reason(refusal);
        let arm_index = v.start.iter().position(|s| s.stage == StartStage::Arm);
        match (c.stage, arm_index) {
            (StartStage::Arm, _) => self.retry_arming(i, index, reason, now),
            // Disarmed again before the start (PX4 disarms a vehicle that does not take off):
            // arm again.
            (StartStage::Start, Some(arm)) if !v.armed => self.retry_arming(i, arm, reason, now),
            _ => self.retry_or_fail(i, Pending::Command(index), reason, now),
        }
        true
    }

    /// Arming is asked again every `arm_retry_s` until the arming window ends.
    fn retry_arming(&mut self, i: usize, arm: usize, reason: String, now: Instant) {
        let retry = Duration::from_secs_f64(self.settings.arm_retry_s);
        let v = &mut self.vehicles[i];
        if !v.alive || v.arm_until.is_some_and(|end| now + retry >= end) {
            let reason = format!("{reason}; not armed within arm_timeout_s");
            self.fail(i, Pending::Command(arm), reason, now);
            return;
        }
        v.attempts += 1;
        v.step = Step::Backoff {
            until: now + retry,
            next: Pending::Command(arm),
        };
        self.report_failure(i, Pending::Command(arm), reason, false, now);
    }

    /// The first start command for vehicle i, or `None` when the bridge does not start missions.
    fn start_stage(&mut self, i: usize) -> Option<Pending> {
        let v = &mut self.vehicles[i];
        if !self.settings.start || (!v.airborne && v.assigned.is_empty()) {
            return None;
        }
        let first = v.mission.as_ref().map_or(0, |m| m.first_seq);
        v.start = v.family.start_sequence(v.airborne, first);
        v.arm_until = None;
        Some(Pending::Command(0))
    }

    fn then(&mut self, i: usize, next: Option<Pending>, now: Instant) {
        match next {
            Some(n) => self.begin(i, n, now),
            None => self.vehicles[i].step = Step::Idle,
        }
    }

    /// A refused step is tried again after a growing back-off, `attempts` times in all; then
    /// the vehicle is given up.
    fn retry_or_fail(&mut self, i: usize, what: Pending, reason: String, now: Instant) {
        let v = &mut self.vehicles[i];
        if v.attempts + 1 >= self.settings.attempts || !v.alive {
            self.fail(i, what, reason, now);
            return;
        }
        v.attempts += 1;
        let backoff = Duration::from_secs_f64(self.settings.backoff_s * f64::from(v.attempts));
        v.step = Step::Backoff {
            until: now + backoff,
            next: what,
        };
        self.report_failure(i, what, reason, false, now);
    }

    /// The final failure of `what`: reported, and a live vehicle is given up.
    fn fail(&mut self, i: usize, what: Pending, reason: String, now: Instant) {
        let v = &mut self.vehicles[i];
        v.attempts += 1;
        v.step = Step::Failed;
        self.report_failure(i, what, reason, true, now);
        if self.vehicles[i].alive {
            self.give_up(i, now);
        }
    }

    fn report_failure(
        &mut self,
        i: usize,
        what: Pending,
        reason: String,
        final_attempt: bool,
        now: Instant,
    ) {
        let v = &self.vehicles[i];
        let (vehicle, attempt) = (v.id.clone(), v.attempts);
        let kind = match what {
            Pending::Upload(k) => {
                return self.emit(
                    now,
                    EventKind::UploadFailed {
                        vehicle,
                        kind: k.as_str(),
                        reason,
                        attempt,
                        final_attempt,
                    },
                )
            }
            Pending::Command(index) => v.start.get(index).map(|c| c.command),
            Pending::Hold(hold) => Some(v.family.hold_command(hold).command),
        };
        self.emit(
            now,
            EventKind::CommandFailed {
                vehicle,
                command: kind.map_or_else(|| "command".into(), |c| format!("{c:?}")),
                result: reason,
                attempt,
                final_attempt,
            },
        );
    }

    /// A vehicle that never takes its mission must not keep targets: they are re-allocated, and
    /// a flying vehicle is told to hold (or return, or land, after `on_finish`) instead of
    /// flying its old mission.
    fn give_up(&mut self, i: usize, now: Instant) {
        let v = &mut self.vehicles[i];
        v.given_up = true;
        v.in_plans = false;
        let airborne = v.airborne;
        if !self.done {
            self.replan_due = Some((Trigger::GaveUp(v.id.clone()), now));
        }
        if airborne {
            let hold = hold_for(self.settings.on_finish);
            self.begin(i, Pending::Hold(hold), now);
        }
    }
}
