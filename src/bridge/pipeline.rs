//! One vehicle's way from a plan to a flying mission, as a sans-IO engine shaped like the
//! protocol engines it drives: upload the mission, read it back and compare it by meaning, the
//! same for the fence, then run the vehicle's family's start sequence. It owns its step, its
//! attempts and its back-off; it is fed messages, the vehicle's armed state and STATUSTEXTs and
//! `now`, and returns what to send, what happened (`PipelineEvent`) and its next deadline.
//!
//! A refused step is retried after a growing back-off, `attempts` times; arming has its own
//! window (a real autopilot refuses for seconds after boot, with a STATUSTEXT reason), and
//! MISSION_START is only sent once a HEARTBEAT confirms the vehicle armed. A pipeline that
//! never gets its mission flying says `GaveUp`; told to `hold`, it makes a flying vehicle stop
//! its old mission.
//!
//! Owns one vehicle's upload, read-back, fence and start steps. May not touch the fleet, the
//! targets or the plan: the core gives it a `MissionRun` and reads its events.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use super::mission::{self, Required};
use crate::mavlink::autopilot::{Family, Hold, StartCommand, StartStage};
use crate::mavlink::command::{CommandCall, CommandOutcome};
use crate::mavlink::dialect::MavResult;
use crate::mavlink::items::MissionItem;
use crate::mavlink::readback;
use crate::mavlink::transfer::{Download, Outcome, Transfer, Upload};
use crate::mavlink::{Endpoint, MissionKind, Msg, RetryConfig};

/// The knobs of every pipeline, from `[bridge]`.
#[derive(Debug, Clone, Copy)]
pub struct PipelineConfig {
    pub me: Endpoint,
    pub retry: RetryConfig,
    /// Refused attempts at an upload or command before giving up.
    pub attempts: u32,
    /// Back-off after a refusal, times the attempt number.
    pub backoff: Duration,
    /// How long arming is asked again while the vehicle refuses.
    pub arm_timeout: Duration,
    /// Pause between arming attempts.
    pub arm_retry: Duration,
    /// How long to wait for a HEARTBEAT saying armed after arming was acknowledged.
    pub armed_confirm: Duration,
}

/// What a pipeline reports.
#[derive(Debug, Clone, PartialEq)]
pub enum PipelineEvent {
    UploadStarted {
        kind: MissionKind,
        items: usize,
    },
    /// The vehicle acknowledged the whole upload (its final MISSION_ACK): from now on it holds
    /// the new plan, before the read-back.
    Accepted {
        kind: MissionKind,
    },
    /// The flying vehicle was pointed at the new mission's first item (DO_SET_MISSION_CURRENT
    /// accepted, before the MISSION_START that follows).
    Pointed {
        first_seq: u16,
    },
    /// Accepted; `verified` when the plan read back holds what was uploaded.
    UploadDone {
        kind: MissionKind,
        latency: Duration,
        verified: bool,
    },
    UploadFailed {
        kind: MissionKind,
        reason: String,
        attempt: u32,
        final_attempt: bool,
    },
    CommandFailed {
        command: String,
        reason: String,
        attempt: u32,
        final_attempt: bool,
    },
    MissionStarted {
        first_seq: u16,
    },
    /// The mission never got flying: the vehicle should be given up.
    GaveUp,
    /// The mission was accepted (and read back), but what was sent flies none of these
    /// assigned targets (`MissionRun::required`): it is not started, and an airborne vehicle is
    /// told to hold. The targets must be planned again.
    Incomplete {
        missing: Vec<usize>,
    },
    /// The hold command was answered (or not).
    Held {
        hold: Hold,
        result: String,
    },
}

/// What a mission run needs to know of the vehicle and the plan.
#[derive(Debug, Clone)]
pub struct MissionRun {
    pub family: Family,
    pub items: Vec<MissionItem>,
    /// Uploaded after the mission when some zones exist.
    pub fence: Option<Vec<MissionItem>>,
    pub first_seq: u16,
    /// Flying when the run began: the in-flight start sequence, no arming.
    pub airborne: bool,
    /// Start the mission once uploaded (else the vehicle just holds it).
    pub start: bool,
    /// Tell the flying vehicle to hold first (its old mission flies towards targets the new
    /// one gives to others), then upload.
    pub hold_first: Option<Hold>,
    /// The open targets assigned to the vehicle, by position: once the mission is read back,
    /// what was sent must fly each of them, or it is not started (`Incomplete`).
    pub required: Vec<Required>,
}

#[derive(Debug)]
enum Step {
    Idle,
    /// Holding the vehicle before the upload (`MissionRun::hold_first`).
    Pause {
        call: CommandCall,
        hold: Hold,
    },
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
    /// Command `index` of the start sequence.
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
    Hold {
        call: CommandCall,
        hold: Hold,
    },
    Holding,
    Failed,
}

/// A step to begin.
#[derive(Debug, Clone, Copy)]
enum Pending {
    Upload(MissionKind),
    /// Command `index` of the start sequence.
    Command(usize),
}

#[derive(Debug)]
pub struct Pipeline {
    cfg: PipelineConfig,
    target: Endpoint,
    run: Option<MissionRun>,
    step: Step,
    attempts: u32,
    start: Vec<StartCommand>,
    /// End of the arming window of the current start (set at the first arming attempt).
    arm_until: Option<Instant>,
    /// What the latest HEARTBEAT says.
    armed: bool,
    /// The last STATUSTEXT since the current command was sent: the vehicle's own reason.
    status: Option<String>,
    out: VecDeque<Msg>,
    events: VecDeque<PipelineEvent>,
    /// The current run's mission was accepted (and read back, when the vehicle can).
    uploaded: bool,
}

impl Pipeline {
    pub fn new(cfg: PipelineConfig, target: Endpoint) -> Self {
        Self {
            cfg,
            target,
            run: None,
            step: Step::Idle,
            attempts: 0,
            start: Vec::new(),
            arm_until: None,
            armed: false,
            status: None,
            out: VecDeque::new(),
            events: VecDeque::new(),
            uploaded: false,
        }
    }

    /// Replaces whatever the pipeline was doing with a new mission: upload it (and the fence),
    /// then start it.
    pub fn run(&mut self, run: MissionRun, now: Instant) {
        let hold_first = run.hold_first.map(|h| (run.family.hold_command(h), h));
        self.run = Some(run);
        self.uploaded = false;
        self.attempts = 0;
        match hold_first {
            Some((c, hold)) => {
                let (me, target, retry) = (self.cfg.me, self.target, self.cfg.retry);
                let call = CommandCall::new(me, target, c.command, c.params, retry, now);
                self.step = Step::Pause { call, hold };
            }
            None => self.begin(Pending::Upload(MissionKind::Mission), now),
        }
        self.flush(now);
    }

    /// Takes over a mission the vehicle already flies (a resumed bridge read it back as the
    /// journal recorded it, and it was started): nothing is uploaded, nothing is sent.
    pub fn adopt(&mut self, run: MissionRun) {
        self.run = Some(run);
        self.attempts = 0;
        self.step = Step::Flying;
    }

    /// Tells a flying vehicle to stop its mission and hold, whatever the pipeline was doing.
    pub fn hold(&mut self, family: Family, hold: Hold, now: Instant) {
        let c = family.hold_command(hold);
        self.step = Step::Hold {
            call: CommandCall::new(
                self.cfg.me,
                self.target,
                c.command,
                c.params,
                self.cfg.retry,
                now,
            ),
            hold,
        };
        self.flush(now);
    }

    /// The vehicle is gone: nothing more is sent.
    pub fn stop(&mut self) {
        self.step = Step::Idle;
    }

    /// Moves the start of the run's mission on to `seq` (never back): the vehicle flew on into
    /// the new mission's first items while it was uploaded (an in-place replacement) and
    /// reached them, and starting at the old first item would fly them again. Before the start
    /// sequence the new start is simply used; during an in-flight start (no arming) the
    /// sequence begins again with it. Whether it moved.
    pub fn start_later(&mut self, seq: u16, now: Instant) -> bool {
        let before_start = matches!(
            self.step,
            Step::Pause { .. }
                | Step::Upload { .. }
                | Step::Verify { .. }
                | Step::Backoff {
                    next: Pending::Upload(_),
                    ..
                }
        );
        let starting = matches!(
            self.step,
            Step::Command { .. }
                | Step::Backoff {
                    next: Pending::Command(_),
                    ..
                }
        );
        let Some(run) = self.run.as_mut() else {
            return false;
        };
        if seq <= run.first_seq || !(before_start || starting && run.airborne) {
            return false;
        }
        run.first_seq = seq;
        if starting {
            self.start = run.family.start_sequence(true, seq);
            self.begin(Pending::Command(0), now);
            self.flush(now);
        }
        true
    }

    pub fn is_flying(&self) -> bool {
        matches!(self.step, Step::Flying)
    }

    /// Working towards a flying mission (or flying it): not idle, failed or holding.
    pub fn is_active(&self) -> bool {
        !matches!(self.step, Step::Idle | Step::Failed | Step::Holding)
    }

    /// Whether the vehicle holds the current run's mission: accepted, and read back equal
    /// when it can be read.
    pub fn mission_uploaded(&self) -> bool {
        self.uploaded
    }

    /// The mission this pipeline runs, if any.
    pub fn mission(&self) -> Option<&[MissionItem]> {
        self.run.as_ref().map(|r| r.items.as_slice())
    }

    /// What the vehicle's latest HEARTBEAT says about arming.
    pub fn on_armed(&mut self, armed: bool, now: Instant) {
        self.armed_changed(armed, now);
        self.flush(now);
    }

    fn armed_changed(&mut self, armed: bool, now: Instant) {
        self.armed = armed;
        if let Step::WaitArmed { next, .. } = self.step {
            if armed {
                self.begin(Pending::Command(next), now);
            }
        }
    }

    /// A STATUSTEXT of the vehicle: the reason reported with the next failure.
    pub fn on_status(&mut self, text: String) {
        self.status = Some(text);
    }

    pub fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        match &mut self.step {
            Step::Upload { engine, .. } => engine.handle_message(from, msg, now),
            Step::Verify { engine, .. } => engine.handle_message(from, msg, now),
            Step::Command { call, .. } | Step::Hold { call, .. } | Step::Pause { call, .. } => {
                call.handle_message(from, msg)
            }
            _ => {}
        }
        self.flush(now);
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        match &mut self.step {
            Step::Upload { engine, .. } => engine.handle_timeout(now),
            Step::Verify { engine, .. } => engine.handle_timeout(now),
            Step::Command { call, .. } | Step::Hold { call, .. } | Step::Pause { call, .. } => {
                call.handle_timeout(now)
            }
            _ => {}
        }
        self.flush(now);
    }

    pub fn poll_timeout(&self) -> Option<Instant> {
        match &self.step {
            Step::Upload { engine, .. } => engine.poll_timeout(),
            Step::Verify { engine, .. } => engine.poll_timeout(),
            Step::Command { call, .. } | Step::Hold { call, .. } | Step::Pause { call, .. } => {
                call.poll_timeout()
            }
            Step::WaitArmed { until, .. } | Step::Backoff { until, .. } => Some(*until),
            Step::Idle | Step::Flying | Step::Holding | Step::Failed => None,
        }
    }

    pub fn poll_transmit(&mut self) -> Option<Msg> {
        self.out.pop_front()
    }

    pub fn poll_event(&mut self) -> Option<PipelineEvent> {
        self.events.pop_front()
    }

    /// Collects what the current step sends, and moves on from every step that has ended.
    fn flush(&mut self, now: Instant) {
        loop {
            let sent = match &mut self.step {
                Step::Upload { engine, .. } => engine.poll_transmit(),
                Step::Verify { engine, .. } => engine.poll_transmit(),
                Step::Command { call, .. } | Step::Hold { call, .. } | Step::Pause { call, .. } => {
                    call.poll_transmit()
                }
                _ => None,
            };
            if let Some(m) = sent {
                self.out.push_back(m);
                continue;
            }
            if !self.step_finished(now) {
                return;
            }
        }
    }

    fn begin(&mut self, next: Pending, now: Instant) {
        self.status = None;
        let (me, target, retry) = (self.cfg.me, self.target, self.cfg.retry);
        match next {
            Pending::Upload(kind) => {
                let items = self.items(kind).to_vec();
                self.events.push_back(PipelineEvent::UploadStarted {
                    kind,
                    items: items.len(),
                });
                self.step = Step::Upload {
                    engine: Upload::new(me, target, kind, items, retry, now),
                    kind,
                    started: now,
                };
            }
            Pending::Command(index) => {
                let Some(c) = self.start.get(index).copied() else {
                    self.step = Step::Idle;
                    return;
                };
                if c.stage == StartStage::Arm && self.arm_until.is_none() {
                    self.arm_until = Some(now + self.cfg.arm_timeout);
                }
                self.step = Step::Command {
                    call: CommandCall::new(me, target, c.command, c.params, retry, now),
                    index,
                };
            }
        }
    }

    fn items(&self, kind: MissionKind) -> &[MissionItem] {
        let run = self.run.as_ref();
        match kind {
            MissionKind::Fence => run.and_then(|r| r.fence.as_deref()).unwrap_or(&[]),
            _ => run.map_or(&[], |r| &r.items),
        }
    }

    /// Handles the end of the current step; true when a new step began.
    fn step_finished(&mut self, now: Instant) -> bool {
        match &self.step {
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
                    // An accepted upload is not proof of what was stored (ArduPilot's mission
                    // uploads are not atomic): read it back.
                    Ok(_) => {
                        self.events.push_back(PipelineEvent::Accepted { kind });
                        let engine =
                            Download::new(self.cfg.me, self.target, kind, self.cfg.retry, now);
                        self.step = Step::Verify {
                            engine,
                            kind,
                            started,
                        };
                    }
                    Err(e) => self.retry_or_fail(Pending::Upload(kind), e.to_string(), now),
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
                self.on_read_back(kind, started, read, now);
                true
            }
            Step::Command { call, index } => {
                let index = *index;
                let Some(outcome) = call.outcome() else {
                    return false;
                };
                self.on_command_outcome(index, outcome, now);
                true
            }
            Step::WaitArmed { until, next } => {
                if now < *until {
                    return false;
                }
                let arm = next.saturating_sub(1);
                self.retry_arming(arm, "armed, but no HEARTBEAT says so".into(), now);
                true
            }
            Step::Backoff { until, next } => {
                if now < *until {
                    return false;
                }
                let next = *next;
                self.begin(next, now);
                true
            }
            Step::Pause { call, hold } => {
                let hold = *hold;
                let Some(outcome) = call.outcome() else {
                    return false;
                };
                // Held or not, the new mission goes up: a vehicle that did not hold is
                // re-pointed by it as soon as it is started.
                let result = command_result(outcome);
                self.events.push_back(PipelineEvent::Held { hold, result });
                self.begin(Pending::Upload(MissionKind::Mission), now);
                true
            }
            Step::Hold { call, hold } => {
                let hold = *hold;
                let Some(outcome) = call.outcome() else {
                    return false;
                };
                let result = command_result(outcome);
                self.step = Step::Holding;
                self.events.push_back(PipelineEvent::Held { hold, result });
                false
            }
            Step::Idle | Step::Flying | Step::Holding | Step::Failed => false,
        }
    }

    /// A read-back compared by meaning (`mavlink::readback`): a real difference is retried like
    /// a refusal and reported with the first differing item and field.
    fn on_read_back(
        &mut self,
        kind: MissionKind,
        started: Instant,
        read: Option<Vec<MissionItem>>,
        now: Instant,
    ) {
        let family = self.run.as_ref().map_or(Family::Generic, |r| r.family);
        if let Some(got) = &read {
            if let Err(mismatch) = readback::compare(family, kind, self.items(kind), got) {
                let reason = format!("the plan read back differs from the upload: {mismatch}");
                self.retry_or_fail(Pending::Upload(kind), reason, now);
                return;
            }
        }
        self.attempts = 0;
        self.uploaded |= kind == MissionKind::Mission;
        self.events.push_back(PipelineEvent::UploadDone {
            kind,
            latency: now - started,
            verified: read.is_some(),
        });
        let run = self.run.as_ref();
        let missing = match run {
            Some(r) if kind == MissionKind::Mission => mission::uncovered(&r.items, &r.required),
            _ => Vec::new(),
        };
        if !missing.is_empty() {
            let flying = run.filter(|r| r.airborne).map(|r| r.family);
            self.events.push_back(PipelineEvent::Incomplete { missing });
            match flying {
                Some(family) => self.hold(family, Hold::Loiter, now),
                None => self.step = Step::Idle,
            }
            return;
        }
        let next = match kind {
            MissionKind::Mission if run.is_some_and(|r| r.fence.is_some()) => {
                Some(Pending::Upload(MissionKind::Fence))
            }
            _ => self.start_stage(),
        };
        match next {
            Some(n) => self.begin(n, now),
            None => self.step = Step::Idle,
        }
    }

    /// The vehicle answered command `index` of its start sequence (or never did).
    fn on_command_outcome(&mut self, index: usize, outcome: CommandOutcome, now: Instant) {
        let c = self.start[index];
        let refusal = match outcome {
            CommandOutcome::Acked(MavResult::MAV_RESULT_ACCEPTED) => None,
            CommandOutcome::Acked(result) => Some(format!("{:?}: {result:?}", c.command)),
            CommandOutcome::TimedOut => Some(format!("{:?}: no COMMAND_ACK", c.command)),
        };
        let Some(refusal) = refusal else {
            self.attempts = 0;
            match c.stage {
                StartStage::Arm => {
                    // Trust the HEARTBEAT, not only the acknowledgement, before starting.
                    self.step = Step::WaitArmed {
                        until: now + self.cfg.armed_confirm,
                        next: index + 1,
                    };
                    let armed = self.armed;
                    self.armed_changed(armed, now);
                }
                StartStage::Start => {
                    let first_seq = self.run.as_ref().map_or(0, |r| r.first_seq);
                    self.step = Step::Flying;
                    self.events
                        .push_back(PipelineEvent::MissionStarted { first_seq });
                }
                StartStage::SetCurrent => {
                    let first_seq = self.run.as_ref().map_or(0, |r| r.first_seq);
                    self.events.push_back(PipelineEvent::Pointed { first_seq });
                    self.begin(Pending::Command(index + 1), now)
                }
                StartStage::Mode => self.begin(Pending::Command(index + 1), now),
            }
            return;
        };
        let reason = match &self.status {
            Some(text) => format!("{refusal} ({text})"),
            None => refusal,
        };
        let arm_index = self.start.iter().position(|s| s.stage == StartStage::Arm);
        match (c.stage, arm_index) {
            (StartStage::Arm, _) => self.retry_arming(index, reason, now),
            // Disarmed again before the start (PX4 disarms a vehicle that does not take off):
            // arm again.
            (StartStage::Start, Some(arm)) if !self.armed => self.retry_arming(arm, reason, now),
            _ => self.retry_or_fail(Pending::Command(index), reason, now),
        }
    }

    /// Arming is asked again every `arm_retry` until the arming window ends.
    fn retry_arming(&mut self, arm: usize, reason: String, now: Instant) {
        let retry = self.cfg.arm_retry;
        if self.arm_until.is_some_and(|end| now + retry >= end) {
            let reason = format!("{reason}; not armed within arm_timeout_s");
            self.fail(Pending::Command(arm), reason);
            return;
        }
        self.attempts += 1;
        self.step = Step::Backoff {
            until: now + retry,
            next: Pending::Command(arm),
        };
        self.report_failure(Pending::Command(arm), reason, false);
    }

    /// The first start command, or `None` when the mission is not to be started.
    fn start_stage(&mut self) -> Option<Pending> {
        let run = self.run.as_ref()?;
        if !run.start {
            return None;
        }
        self.start = run.family.start_sequence(run.airborne, run.first_seq);
        self.arm_until = None;
        Some(Pending::Command(0))
    }

    /// A refused step is tried again after a growing back-off, `attempts` times in all.
    fn retry_or_fail(&mut self, what: Pending, reason: String, now: Instant) {
        if self.attempts + 1 >= self.cfg.attempts {
            self.fail(what, reason);
            return;
        }
        self.attempts += 1;
        self.step = Step::Backoff {
            until: now + self.cfg.backoff * self.attempts,
            next: what,
        };
        self.report_failure(what, reason, false);
    }

    /// The final failure of `what`.
    fn fail(&mut self, what: Pending, reason: String) {
        self.attempts += 1;
        self.step = Step::Failed;
        self.report_failure(what, reason, true);
        self.events.push_back(PipelineEvent::GaveUp);
    }

    fn report_failure(&mut self, what: Pending, reason: String, final_attempt: bool) {
        let attempt = self.attempts;
        let event = match what {
            Pending::Upload(kind) => PipelineEvent::UploadFailed {
                kind,
                reason,
                attempt,
                final_attempt,
            },
            Pending::Command(index) => PipelineEvent::CommandFailed {
                command: self
                    .start
                    .get(index)
                    .map_or_else(|| "command".into(), |c| format!("{:?}", c.command)),
                reason,
                attempt,
                final_attempt,
            },
        };
        self.events.push_back(event);
    }
}

/// A command's outcome as the event log says it.
fn command_result(outcome: CommandOutcome) -> String {
    match outcome {
        CommandOutcome::Acked(r) => format!("{r:?}"),
        CommandOutcome::TimedOut => "no COMMAND_ACK".into(),
    }
}

#[cfg(test)]
mod tests;
