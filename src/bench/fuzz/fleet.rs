//! Discovery and liveness (`mavlink::fleet::FleetMonitor` over `heartbeat::LivenessMonitor`)
//! and the ground station's heartbeat schedule, against random traffic: HEARTBEATs of every
//! type and autopilot (ground stations and AUTOPILOT_INVALID components included) and
//! messages of every type from a few systems and from anyone, on several links, with pauses
//! from none to minutes and `check` calls at and between deadlines. The few systems are keyed
//! by system id alone (heard on any link); the others by their link and system id.
//!
//! Invariants, against a reference model: no panic; exactly the model's events (discovered by a
//! first vehicle HEARTBEAT only, lost once after `lost_after` of silence, returned on the next
//! message); the same alive set, links and next deadline; the heartbeat emitter beats at most
//! once per call, exactly when due (skipping missed beats, keeping its phase), and its next beat
//! lies ahead.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::gen;
use super::{check, Step};
use crate::mavlink::dialect::{MavAutopilot, MavType};
use crate::mavlink::fleet::{FleetEvent, FleetMonitor, VehicleKey};
use crate::mavlink::heartbeat::HeartbeatEmitter;
use crate::mavlink::{Address, Msg};

#[derive(Debug, Clone, Copy)]
struct Known {
    last_seen: Instant,
    alive: bool,
    link: usize,
}

pub struct FleetEpisode {
    monitor: FleetMonitor,
    lost_after: Duration,
    model: BTreeMap<VehicleKey, Known>,
    emitter: HeartbeatEmitter,
    period: Duration,
    next_beat: Instant,
    now: Instant,
    /// Which kinds of fleet event happened.
    seen: [bool; 3],
    inputs_left: u32,
}

impl FleetEpisode {
    pub fn new(rng: &mut ChaCha8Rng) -> Self {
        let now = Instant::now();
        let lost_after = Duration::from_millis(rng.gen_range(1..5_000));
        let period = Duration::from_millis(rng.gen_range(1..2_000));
        Self {
            monitor: FleetMonitor::new(lost_after),
            lost_after,
            model: BTreeMap::new(),
            emitter: HeartbeatEmitter::new(period, now),
            period,
            next_beat: now,
            now,
            seen: [false; 3],
            inputs_left: rng.gen_range(1..300),
        }
    }

    /// The model's answer to a frame.
    fn model_frame(&mut self, link: usize, key: VehicleKey, msg: &Msg) -> Option<FleetEvent> {
        let now = self.now;
        if let Some(k) = self.model.get_mut(&key) {
            k.link = link;
            k.last_seen = k.last_seen.max(now);
            if k.alive {
                return None;
            }
            k.alive = true;
            return Some(FleetEvent::Returned { key });
        }
        let Msg::HEARTBEAT(h) = msg else { return None };
        if h.mavtype == MavType::MAV_TYPE_GCS || h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID
        {
            return None;
        }
        self.model.insert(
            key,
            Known {
                last_seen: now,
                alive: true,
                link,
            },
        );
        Some(FleetEvent::Discovered { key, link })
    }

    fn model_check(&mut self) -> Vec<FleetEvent> {
        let (now, lost_after) = (self.now, self.lost_after);
        self.model
            .iter_mut()
            .filter(|(_, k)| k.alive && now >= k.last_seen + lost_after)
            .map(|(&key, k)| {
                k.alive = false;
                FleetEvent::Lost { key }
            })
            .collect()
    }

    fn input(&mut self, rng: &mut ChaCha8Rng) -> Result<(), String> {
        if rng.gen_bool(0.3) {
            // At the deadline, or at any moment.
            let at = self.monitor.poll_timeout().filter(|_| rng.gen_bool(0.7));
            self.now = at.unwrap_or(self.now + gen::pause(rng)).max(self.now);
            let got = self.monitor.check(self.now);
            let want = self.model_check();
            self.note(&got);
            return check(got == want, || {
                format!("check gave {got:?}, the model {want:?}")
            });
        }
        self.now += gen::pause(rng);
        let few = rng.gen_bool(0.8);
        let system = if few { rng.gen_range(1..6) } else { rng.gen() };
        let msg = if rng.gen_bool(0.6) {
            gen::heartbeat(rng)
        } else {
            gen::any_message(rng)
        };
        let link = rng.gen_range(0..3);
        let key = if few {
            VehicleKey::any_link(system)
        } else {
            VehicleKey::on(Address::new(link, system))
        };
        let got = self.monitor.on_frame(key, link, rng.gen(), &msg, self.now);
        let want = self.model_frame(link, key, &msg);
        self.note(got.as_slice());
        check(got == want, || {
            format!("frame from {system} gave {got:?}, the model {want:?}")
        })
    }

    fn note(&mut self, events: &[FleetEvent]) {
        for e in events {
            let k = match e {
                FleetEvent::Discovered { .. } => 0,
                FleetEvent::Lost { .. } => 1,
                FleetEvent::Returned { .. } => 2,
            };
            self.seen[k] = true;
        }
    }

    fn compare(&self) -> Result<(), String> {
        let alive: Vec<VehicleKey> = self.monitor.alive().map(|v| v.key).collect();
        let want: Vec<VehicleKey> = self
            .model
            .iter()
            .filter(|(_, k)| k.alive)
            .map(|(&s, _)| s)
            .collect();
        check(alive == want, || {
            format!("alive {alive:?}, the model {want:?}")
        })?;
        for (&s, k) in &self.model {
            let link = self.monitor.get(s).map(|v| v.link);
            check(link == Some(k.link), || {
                format!("{s:?} on link {link:?}, the model {}", k.link)
            })?;
        }
        let deadline = self
            .model
            .values()
            .filter(|k| k.alive)
            .map(|k| k.last_seen + self.lost_after)
            .min();
        check(self.monitor.poll_timeout() == deadline, || {
            format!(
                "deadline {:?}, the model {deadline:?}",
                self.monitor.poll_timeout()
            )
        })
    }

    fn beat(&mut self) -> Result<(), String> {
        let beat = self.emitter.poll(self.now);
        let due = self.now >= self.next_beat;
        check(beat.is_some() == due, || {
            format!("heartbeat {} while due = {due}", beat.is_some())
        })?;
        if due {
            while self.next_beat <= self.now {
                self.next_beat += self.period;
            }
        }
        let next = self.emitter.poll_timeout();
        check(next == self.next_beat && next > self.now, || {
            format!("next heartbeat {next:?}, the model {:?}", self.next_beat)
        })
    }
}

impl super::Episode for FleetEpisode {
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String> {
        self.input(rng)?;
        self.compare()?;
        self.beat()?;
        self.inputs_left -= 1;
        if self.inputs_left > 0 {
            return Ok(Step::Continue);
        }
        // Silence: everyone alive is lost by the last deadline.
        if let Some(d) = self.monitor.poll_timeout() {
            let last = self
                .model
                .values()
                .map(|k| k.last_seen + self.lost_after)
                .max();
            self.now = self.now.max(last.unwrap_or(d));
            let got = self.monitor.check(self.now);
            let want = self.model_check();
            check(got == want, || {
                format!("final check gave {got:?}, the model {want:?}")
            })?;
        }
        check(self.monitor.alive().next().is_none(), || {
            "alive after the silence".into()
        })?;
        let names = ["discovered", "lost", "returned"];
        let seen: Vec<&str> = (0..3).filter(|&k| self.seen[k]).map(|k| names[k]).collect();
        let vehicles = match self.model.len() {
            0 => "no vehicle",
            1 => "1 vehicle",
            _ => "vehicles",
        };
        Ok(Step::Ended(format!("{vehicles}: {}", seen.join(", "))))
    }
}
