//! COMMAND_LONG with retries against random COMMAND_ACKs (for this command or another, from
//! the target or anyone, addressed to us, broadcast or to someone else, any result including
//! IN_PROGRESS), messages of every type, and silences.
//!
//! Invariants, against a reference model of the engine's contract: no panic; the outcome is
//! exactly the first final answer from the target for this command addressed to us (or to
//! all), else a timeout after `retries + 1` sends; each resend raises the confirmation counter;
//! nothing is sent once finished; a deadline exactly while unfinished; and after the last
//! input, silence ends it within `(retries + 1)` step timeouts.

use std::time::{Duration, Instant};

use num_traits::FromPrimitive;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::gen;
use super::{check, Step};
use crate::mavlink::command::{CommandCall, CommandOutcome};
use crate::mavlink::dialect::{MavCmd, MavResult};
use crate::mavlink::{Endpoint, Msg, RetryConfig};

pub struct CommandEpisode {
    call: CommandCall,
    me: Endpoint,
    target: Endpoint,
    command: MavCmd,
    cfg: RetryConfig,
    now: Instant,
    sends: u32,
    /// The reference model's outcome.
    expected: Option<CommandOutcome>,
    inputs_left: u32,
}

impl CommandEpisode {
    pub fn new(rng: &mut ChaCha8Rng) -> Self {
        let me = Endpoint::new(rng.gen_range(200..=255), 190);
        let target = Endpoint::new(rng.gen_range(1..10), 1);
        let command =
            MavCmd::from_u16(rng.gen_range(0..600)).unwrap_or(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        let cfg = RetryConfig {
            step_timeout: Duration::from_millis(rng.gen_range(50..2_000)),
            retries: rng.gen_range(0..7),
        };
        let params = [(); 7].map(|_| gen::hostile_f32(rng));
        let now = Instant::now();
        Self {
            call: CommandCall::new(me, target, command, params, cfg, now),
            me,
            target,
            command,
            cfg,
            now,
            sends: 0,
            expected: None,
            inputs_left: rng.gen_range(1..40),
        }
    }

    fn drain(&mut self) -> Result<(), String> {
        while let Some(m) = self.call.poll_transmit() {
            let Msg::COMMAND_LONG(c) = &m else {
                return Err(format!("sent {m:?}"));
            };
            check(
                c.command == self.command && c.target_system == self.target.system,
                || format!("sent the wrong command or to the wrong system: {c:?}"),
            )?;
            check(u32::from(c.confirmation) == self.sends.min(255), || {
                format!(
                    "send {} carries confirmation {}",
                    self.sends, c.confirmation
                )
            })?;
            check(self.expected.is_none(), || "sent after the outcome".into())?;
            self.sends += 1;
        }
        check(self.sends <= self.cfg.retries + 1, || {
            format!("{} sends with {} retries", self.sends, self.cfg.retries)
        })?;
        check(self.call.outcome() == self.expected, || {
            format!(
                "outcome {:?}, the model says {:?}",
                self.call.outcome(),
                self.expected
            )
        })?;
        check(
            self.call.outcome().is_some() == self.call.poll_timeout().is_none(),
            || "deadline and outcome disagree".into(),
        )
    }

    fn input(&mut self, rng: &mut ChaCha8Rng) {
        if rng.gen_bool(0.3) {
            if let Some(d) = self.call.poll_timeout() {
                self.now = self.now.max(d);
                self.call.handle_timeout(self.now);
                if self.expected.is_none() && self.sends > self.cfg.retries {
                    self.expected = Some(CommandOutcome::TimedOut);
                }
            }
            return;
        }
        self.now += gen::pause(rng).min(self.cfg.step_timeout / 2);
        let msg = if rng.gen_bool(0.9) {
            gen::command_ack(rng, self.command, self.me)
        } else {
            gen::any_message(rng)
        };
        let from = if rng.gen_bool(0.8) {
            self.target
        } else {
            Endpoint::new(rng.gen(), rng.gen())
        };
        if let (Msg::COMMAND_ACK(a), None) = (&msg, self.expected) {
            let for_us = a.target_system == 0 || a.target_system == self.me.system;
            if from.system == self.target.system
                && a.command == self.command
                && for_us
                && a.result != MavResult::MAV_RESULT_IN_PROGRESS
            {
                self.expected = Some(CommandOutcome::Acked(a.result));
            }
        }
        self.call.handle_message(from, &msg);
    }
}

impl super::Episode for CommandEpisode {
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String> {
        self.drain()?;
        self.input(rng);
        self.drain()?;
        self.inputs_left -= 1;
        if self.inputs_left > 0 && self.expected.is_none() {
            return Ok(Step::Continue);
        }
        let last_input = self.now;
        for _ in 0..=self.cfg.retries + 1 {
            let Some(d) = self.call.poll_timeout() else {
                break;
            };
            self.now = self.now.max(d);
            self.call.handle_timeout(self.now);
            if self.expected.is_none() && self.sends > self.cfg.retries {
                self.expected = Some(CommandOutcome::TimedOut);
            }
            self.drain()?;
        }
        check(self.call.outcome().is_some(), || {
            "still waiting after the silent timeouts".into()
        })?;
        let bound = self.cfg.step_timeout * (self.cfg.retries + 1);
        check(self.now - last_input <= bound, || {
            format!(
                "silence took {:?} to end it, bound {bound:?}",
                self.now - last_input
            )
        })?;
        Ok(Step::Ended(match self.call.outcome() {
            Some(CommandOutcome::Acked(r)) => format!("acked {r:?}"),
            _ => "timed out".into(),
        }))
    }
}
