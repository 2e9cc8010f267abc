//! COMMAND_LONG with retries as a sans-IO state machine: send, wait for the matching
//! COMMAND_ACK from the target, resend (with the confirmation counter raised, as the spec asks)
//! on silence, and end with the vehicle's MAV_RESULT or a timeout.

use std::time::Instant;

use super::dialect::{self, MavCmd, MavResult};
use super::{Endpoint, Msg, RetryConfig};

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandOutcome {
    Acked(MavResult),
    TimedOut,
}

#[derive(Debug)]
pub struct CommandCall {
    me: Endpoint,
    target: Endpoint,
    command: MavCmd,
    params: [f32; 7],
    cfg: RetryConfig,
    attempts: u32,
    deadline: Option<Instant>,
    pending: Option<Msg>,
    outcome: Option<CommandOutcome>,
}

impl CommandCall {
    pub fn new(
        me: Endpoint,
        target: Endpoint,
        command: MavCmd,
        params: [f32; 7],
        cfg: RetryConfig,
        now: Instant,
    ) -> Self {
        let mut c = Self {
            me,
            target,
            command,
            params,
            cfg,
            attempts: 0,
            deadline: None,
            pending: None,
            outcome: None,
        };
        c.send(now);
        c
    }

    fn send(&mut self, now: Instant) {
        let p = self.params;
        self.pending = Some(Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: self.command,
            target_system: self.target.system,
            target_component: self.target.component,
            confirmation: self.attempts.min(255) as u8,
        }));
        self.attempts += 1;
        self.deadline = Some(now + self.cfg.step_timeout);
    }

    pub fn command(&self) -> MavCmd {
        self.command
    }

    pub fn handle_message(&mut self, from: Endpoint, msg: &Msg) {
        if let Msg::COMMAND_ACK(a) = msg {
            let for_us = a.target_system == 0 || a.target_system == self.me.system;
            if self.outcome.is_none()
                && from.system == self.target.system
                && a.command == self.command
                && for_us
            {
                // IN_PROGRESS is not an answer yet; keep waiting.
                if a.result != MavResult::MAV_RESULT_IN_PROGRESS {
                    self.outcome = Some(CommandOutcome::Acked(a.result));
                    self.deadline = None;
                }
            }
        }
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        if self.deadline.is_none_or(|d| now < d) {
            return;
        }
        if self.attempts > self.cfg.retries {
            self.outcome = Some(CommandOutcome::TimedOut);
            self.deadline = None;
        } else {
            self.send(now);
        }
    }

    pub fn poll_transmit(&mut self) -> Option<Msg> {
        self.pending.take()
    }

    pub fn poll_timeout(&self) -> Option<Instant> {
        self.deadline
    }

    pub fn outcome(&self) -> Option<CommandOutcome> {
        self.outcome
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    const ME: Endpoint = Endpoint::new(245, 190);
    const V: Endpoint = Endpoint::new(3, 1);
    const CFG: RetryConfig = RetryConfig {
        step_timeout: Duration::from_millis(500),
        retries: 2,
    };

    fn ack(cmd: MavCmd, result: MavResult, to: u8) -> Msg {
        Msg::COMMAND_ACK(dialect::COMMAND_ACK_DATA {
            command: cmd,
            result,
            progress: 0,
            result_param2: 0,
            target_system: to,
            target_component: 190,
        })
    }

    #[test]
    fn resends_with_rising_confirmation_then_times_out() {
        let t0 = Instant::now();
        let mut c = CommandCall::new(
            ME,
            V,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            CFG,
            t0,
        );
        let mut confirmations = Vec::new();
        loop {
            if let Some(Msg::COMMAND_LONG(l)) = c.poll_transmit() {
                confirmations.push(l.confirmation);
            }
            let Some(d) = c.poll_timeout() else { break };
            c.handle_timeout(d);
        }
        assert_eq!(confirmations, vec![0, 1, 2]);
        assert_eq!(c.outcome(), Some(CommandOutcome::TimedOut));
    }

    #[test]
    fn only_the_matching_ack_from_the_target_counts() {
        let t0 = Instant::now();
        let mut c = CommandCall::new(ME, V, MavCmd::MAV_CMD_MISSION_START, [0.0; 7], CFG, t0);
        c.handle_message(
            Endpoint::new(4, 1),
            &ack(
                MavCmd::MAV_CMD_MISSION_START,
                MavResult::MAV_RESULT_ACCEPTED,
                245,
            ),
        );
        c.handle_message(
            V,
            &ack(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                MavResult::MAV_RESULT_ACCEPTED,
                245,
            ),
        );
        c.handle_message(
            V,
            &ack(
                MavCmd::MAV_CMD_MISSION_START,
                MavResult::MAV_RESULT_ACCEPTED,
                200,
            ),
        );
        c.handle_message(
            V,
            &ack(
                MavCmd::MAV_CMD_MISSION_START,
                MavResult::MAV_RESULT_IN_PROGRESS,
                245,
            ),
        );
        assert_eq!(c.outcome(), None);
        c.handle_message(
            V,
            &ack(
                MavCmd::MAV_CMD_MISSION_START,
                MavResult::MAV_RESULT_DENIED,
                245,
            ),
        );
        assert_eq!(
            c.outcome(),
            Some(CommandOutcome::Acked(MavResult::MAV_RESULT_DENIED))
        );
    }
}
