//! The bridge core driven with explicit instants against in-process simulated vehicles, no
//! sockets: every message between the two is delivered by the harness, which can drop messages
//! (seeded), silence a vehicle, boot one late, or hide its heartbeats for a while.

mod assigned;
mod flights;
mod held;
mod links;
mod operators;
mod resume;
mod semantics;
mod tiers;

use std::time::{Duration, Instant};

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Bridge;
use crate::bridge::events::{Event, EventKind, Hold, PipelineEvent, Trigger};
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::io::scenario_file::{read, Source};
use crate::mavlink::items::{CMD_DO_CHANGE_SPEED, CMD_NAV_LOITER_TIME, CMD_NAV_TAKEOFF};
use crate::mavlink::{Address, MissionKind, Msg, COMP_AUTOPILOT};
use crate::sim::{Flavour, SimConfig, SimVehicle};

const ORIGIN: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);
/// The harness's time step.
const STEP: Duration = Duration::from_millis(20);

/// One simulated vehicle as the harness runs it.
struct Slot {
    cfg: SimConfig,
    /// The bridge link it speaks on (0 unless the test says).
    link: usize,
    /// Booted (created) at this time.
    boot_at: Instant,
    sim: Option<SimVehicle>,
    /// Neither sends nor hears anything while set.
    silent: bool,
    /// Its HEARTBEATs are lost until then (the rest goes through).
    no_heartbeats_until: Option<Instant>,
    /// Hears nothing (the bridge still hears it).
    deaf: bool,
}

/// Changes a plan result before the bridge sees it; says whether it changed this one.
type PlanTamper = fn(&mut super::PlanOutcome) -> bool;

struct Harness {
    bridge: Bridge,
    slots: Vec<Slot>,
    now: Instant,
    t0: Instant,
    events: Vec<Event>,
    loss: f64,
    rng: ChaCha8Rng,
    /// Runs on a vehicle after every message it is given (to corrupt what it stores).
    tamper: Option<fn(usize, &mut SimVehicle)>,
    /// The truth, from the vehicles themselves: the closest any vehicle came to each target
    /// (horizontally, metres), whatever the bridge believes.
    closest: Vec<f64>,
    /// How long a plan takes to solve (harness time): results come back that much later.
    compute: Duration,
    solving: Vec<(Instant, super::PlanOutcome)>,
    /// Runs on plan results before they are handed back (to corrupt a plan), until it has
    /// changed `.1` of them (it says whether it changed one).
    plan_tamper: Option<(PlanTamper, usize)>,
    /// Plan jobs asked for, and how many of them reuse the last plan's geometry.
    jobs: (usize, usize),
    /// What the bridge sent to systems that are not simulated vehicles (operators).
    others: Vec<(u8, Msg)>,
    /// What the bridge sent to a simulated vehicle's system id on a link it is not on.
    misrouted: Vec<(Address, Msg)>,
    /// Every record the bridge queued, in order (a journal that never loses a commit).
    journal: Vec<crate::bridge::journal::JournalRecord>,
    /// The bridge is down (crashed): it hears nothing and nothing it queued goes out.
    down: bool,
    /// The truth of visits: per target, how many times some vehicle came within 1.5 m of it
    /// (a new pass once it was more than 10 m away), and whether one is within it now.
    passes: Vec<(usize, bool)>,
    /// When the bridge's links send their next ground-station HEARTBEAT (1 Hz, as the runner's
    /// links do; only a vehicle with a GCS failsafe cares).
    next_heartbeat: Instant,
}

/// A fleet file: `n` vehicles (uav1.. on system ids 1..) at 10 m/s, the targets (local
/// metres), extra `[bridge]` lines.
fn fleet(n: usize, targets: &[(f64, f64)], bridge_extra: &str, extra: &str) -> String {
    let mut s = format!(
        "coordinates = \"local\"\n[origin]\nlat = {}\nlon = {}\nalt = {}\n[bridge]\n\
         links = [\"udpin:127.0.0.1:0\"]\nheartbeat_timeout_s = 3.0\naltitude_m = 20.0\n\
         on_finish = \"loiter\"\nstep_timeout_s = 0.5\n{bridge_extra}\n[planner]\nalpha = 0.1\n\
         trajectories = false\n",
        ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m
    );
    for v in 1..=n {
        s += &format!("[[vehicle]]\nid = \"uav{v}\"\nsystem_id = {v}\nspeed = 10.0\n");
    }
    for (k, (e, n)) in targets.iter().enumerate() {
        s += &format!(
            "[[waypoint]]\nid = \"t{}\"\npos = [{e:.1}, {n:.1}]\n",
            k + 1
        );
    }
    s + extra
}

/// Homes 40 m apart along the west edge of the area.
fn home(v: usize) -> LatLonAlt {
    let g = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(-50.0, 40.0 * v as f64, 0.0));
    LatLonAlt::new(g.lat_deg, g.lon_deg, ORIGIN.alt_m)
}

impl Harness {
    fn new(text: &str, flavour: Flavour, n: usize) -> Self {
        let on_link_0: Vec<(u8, usize)> = (1..=n).map(|v| (v as u8, 0)).collect();
        Self::on_links(text, flavour, &on_link_0)
    }

    /// A harness whose vehicle k has system id `vehicles[k].0` and speaks on bridge link
    /// `vehicles[k].1`.
    fn on_links(text: &str, flavour: Flavour, vehicles: &[(u8, usize)]) -> Self {
        let doc = read(Source::text(text, std::path::Path::new("fleet.toml"))).unwrap();
        let t0 = Instant::now();
        let slots = vehicles
            .iter()
            .enumerate()
            .map(|(v, &(system, link))| {
                let mut cfg = SimConfig::new(system, home(v));
                cfg.flavour = flavour;
                Slot {
                    cfg,
                    link,
                    boot_at: t0,
                    sim: None,
                    silent: false,
                    no_heartbeats_until: None,
                    deaf: false,
                }
            })
            .collect();
        Self {
            bridge: Bridge::new(crate::fleet::FleetConfig::new(doc).unwrap(), t0),
            slots,
            now: t0,
            t0,
            events: Vec::new(),
            loss: 0.0,
            rng: ChaCha8Rng::seed_from_u64(11),
            tamper: None,
            closest: Vec::new(),
            compute: Duration::ZERO,
            solving: Vec::new(),
            plan_tamper: None,
            jobs: (0, 0),
            others: Vec::new(),
            misrouted: Vec::new(),
            journal: Vec::new(),
            down: false,
            passes: Vec::new(),
            next_heartbeat: t0,
        }
    }

    fn at(&self, secs: f64) -> Instant {
        self.t0 + Duration::from_secs_f64(secs)
    }

    fn lost(&mut self) -> bool {
        self.loss > 0.0 && self.rng.gen_bool(self.loss)
    }

    /// Delivers everything queued on both sides, until nothing moves.
    fn exchange(&mut self) {
        let me = self.bridge.identity();
        for _ in 0..10_000 {
            let mut moved = false;
            // Records before frames, as the runner commits them (the bridge holds its frames
            // back until they are taken); a bridge that is down sends nothing and commits
            // nothing.
            while let Some((to, msg)) = (!self.down)
                .then(|| {
                    self.journal
                        .extend(std::iter::from_fn(|| self.bridge.poll_record()));
                    self.bridge.poll_transmit()
                })
                .flatten()
            {
                moved = true;
                if self.lost() {
                    continue;
                }
                let (now, tamper) = (self.now, self.tamper);
                let slot_of = |s: &Slot| s.cfg.system_id == to.system && s.link == to.link;
                if let Some(k) = self.slots.iter().position(slot_of) {
                    let slot = &mut self.slots[k];
                    if let (Some(sim), false) = (slot.sim.as_mut(), slot.silent || slot.deaf) {
                        sim.handle_message(me, &msg, now);
                        if let Some(f) = tamper {
                            f(k, sim);
                        }
                    }
                } else if self.slots.iter().any(|s| s.cfg.system_id == to.system) {
                    self.misrouted.push((to, msg));
                } else {
                    self.others.push((to.system, msg));
                }
            }
            for k in 0..self.slots.len() {
                while let Some(msg) = self.slots[k].sim.as_mut().and_then(|s| s.poll_transmit()) {
                    moved = true;
                    let slot = &self.slots[k];
                    let hidden = matches!(msg, Msg::HEARTBEAT(_))
                        && slot.no_heartbeats_until.is_some_and(|t| self.now < t);
                    let (silent, system, link) = (slot.silent, slot.cfg.system_id, slot.link);
                    if silent || hidden || self.down || self.lost() {
                        continue;
                    }
                    self.bridge
                        .handle_frame(system, COMP_AUTOPILOT, link, &msg, self.now);
                }
            }
            if !moved {
                break;
            }
        }
        if !self.down {
            self.events
                .extend(std::iter::from_fn(|| self.bridge.poll_event()));
        }
    }

    /// One time step: vehicles boot when due, every due deadline runs, messages flow.
    fn step(&mut self) {
        self.advance();
        self.solve_plans();
        self.track();
    }

    /// A time step without solving plans: vehicles boot, deadlines run, messages flow.
    fn advance(&mut self) {
        self.now += STEP;
        let now = self.now;
        for slot in &mut self.slots {
            if slot.sim.is_none() && now >= slot.boot_at {
                slot.sim = Some(SimVehicle::new(slot.cfg.clone(), now));
            }
            if let Some(sim) = slot.sim.as_mut() {
                if sim.poll_timeout() <= now {
                    sim.handle_timeout(now);
                }
            }
        }
        if !self.down && self.bridge.poll_timeout().is_some_and(|t| t <= now) {
            self.bridge.handle_timeout(now);
        }
        if !self.down && now >= self.next_heartbeat {
            self.next_heartbeat = now + crate::mavlink::heartbeat::GCS_HEARTBEAT_PERIOD;
            let me = self.bridge.identity();
            let beat = crate::mavlink::heartbeat::gcs_heartbeat();
            for slot in &mut self.slots {
                if let (Some(sim), false) = (slot.sim.as_mut(), slot.silent || slot.deaf) {
                    if !(self.loss > 0.0 && self.rng.gen_bool(self.loss)) {
                        sim.handle_message(me, &beat, now);
                    }
                }
            }
        }
        self.exchange();
    }

    /// Solves the plans the bridge asked for and hands each result back `compute` later.
    fn solve_plans(&mut self) {
        if self.down {
            // A crashed bridge's plans are lost with it.
            self.solving.clear();
            return;
        }
        while let Some(super::Action::Plan(job)) = self.bridge.poll_action() {
            self.jobs.0 += 1;
            self.jobs.1 += usize::from(job.reuses_geometry());
            let mut outcome = job.solve();
            if let Some((tamper, left)) = self.plan_tamper.as_mut() {
                *left -= usize::from(tamper(&mut outcome));
                if *left == 0 {
                    self.plan_tamper = None;
                }
            }
            self.solving.push((self.now + self.compute, outcome));
        }
        let now = self.now;
        let (due, later): (Vec<_>, Vec<_>) = self.solving.drain(..).partition(|(t, _)| *t <= now);
        self.solving = later;
        if !due.is_empty() {
            for (_, outcome) in due {
                self.bridge.on_plan_result(outcome, now);
            }
            self.exchange();
        }
    }

    /// Updates the closest approach of any vehicle to every target.
    fn track(&mut self) {
        let origin = LocalFrame::new(ORIGIN);
        let targets: Vec<crate::geometry::Point> =
            self.bridge.targets.iter().map(|t| t.waypoint.pos).collect();
        self.closest.resize(targets.len(), f64::INFINITY);
        self.passes.resize(targets.len(), (0, false));
        let mut near = vec![f64::INFINITY; targets.len()];
        for slot in &self.slots {
            let Some(sim) = &slot.sim else { continue };
            let g = LocalFrame::new(slot.cfg.home).to_geodetic(sim.position_enu());
            let p = origin.to_enu(LatLonAlt::new(g.lat_deg, g.lon_deg, ORIGIN.alt_m));
            for ((c, t), n) in self.closest.iter_mut().zip(&targets).zip(&mut near) {
                let d = ((p.x - t.x).powi(2) + (p.y - t.y).powi(2)).sqrt();
                *c = c.min(d);
                *n = n.min(d);
            }
        }
        for ((count, inside), d) in self.passes.iter_mut().zip(near) {
            if !*inside && d < 1.5 {
                *count += 1;
                *inside = true;
            } else if *inside && d > 10.0 {
                *inside = false;
            }
        }
    }

    /// Runs until `done` holds or `limit` seconds (harness time) have passed; false on timeout.
    fn run_until(&mut self, limit: f64, mut done: impl FnMut(&Harness) -> bool) -> bool {
        let end = self.at(limit);
        while self.now < end {
            self.step();
            if done(self) {
                return true;
            }
        }
        false
    }

    fn sim(&self, v: usize) -> &SimVehicle {
        self.slots[v].sim.as_ref().unwrap()
    }

    fn count(&self, name: &str) -> usize {
        self.events.iter().filter(|e| e.kind.name() == name).count()
    }

    fn names(&self) -> Vec<String> {
        self.events.iter().map(ToString::to_string).collect()
    }

    /// Targets per vehicle in the latest plan event.
    fn last_plan(&self) -> Vec<(String, Vec<String>)> {
        self.events
            .iter()
            .rev()
            .find_map(|e| match &e.kind {
                EventKind::Plan { vehicles, .. } => Some(vehicles.clone()),
                _ => None,
            })
            .unwrap_or_default()
    }
}

/// A zone between the homes and the targets: every vehicle gets a fence to upload and read back.
const ZONE: &str = "[[nfz]]\nid = \"z1\"\nrect = [60.0, 20.0, 100.0, 70.0]\n";

fn spread_targets() -> Vec<(f64, f64)> {
    vec![
        (150.0, -20.0),
        (180.0, 40.0),
        (150.0, 100.0),
        (220.0, 10.0),
        (230.0, 90.0),
        (120.0, 140.0),
    ]
}

/// Every target visited in the bridge's account and really flown over by some vehicle; after a
/// loss, a replan.
fn assert_all_visited_once(h: &Harness, lost: Option<&str>) {
    let visited = h.bridge.visited();
    let mut ids: Vec<&String> = visited.iter().map(|(t, _, _)| t).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), h.bridge.targets.len(), "{:#?}", h.names());
    for (t, d) in h.bridge.targets.iter().zip(&h.closest) {
        assert!(
            *d < 1.5,
            "{} counted visited but never flown over (closest {d:.1} m)",
            t.waypoint.id
        );
    }
    if let Some(lost) = lost {
        let after_loss = h
            .events
            .iter()
            .position(
                |e| matches!(&e.kind, EventKind::VehicleLost { vehicle, .. } if vehicle == lost),
            )
            .expect("the loss was detected");
        assert!(h.events[after_loss..]
            .iter()
            .any(|e| matches!(e.kind, EventKind::Replan { .. })));
    }
}
