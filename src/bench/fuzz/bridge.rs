//! The whole sans-IO bridge core flying two simulated vehicles (the crate's own, which follow
//! the protocols), while hostile but well-formed frames arrive from anyone: the vehicles' own
//! system ids (spoofed), an operator, a ground station that is not one, unknown systems
//! (accepted as a profile's vehicles in half the episodes); mission-protocol messages with any
//! count, seq, result, NaN or out-of-range item; positions out of range; STATUSTEXT chunks;
//! progress reports for any seq; messages of every type; and now and then long pauses.
//! Plans are solved as the runner would (at once) and fed back.
//!
//! Invariants after every call into the core: no panic; the targets never shrink and a visit
//! is never undone or re-attributed; a target is newly marked visited only while a frame from
//! the visiting vehicle's own system id is handled; frames from systems that are not operators
//! add no target and change no zone; every open target assigned to a vehicle is a waypoint of
//! its newest mission, and right after a plan is applied every open target it covered is
//! assigned to a vehicle that can fly it (or a replan is due); and at most a bounded number of messages, events and
//! actions come out of one call (queues are drained after each).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::gen::{self, MissionTalk};
use super::{check, Step};
use crate::bridge::core::{Action, Bridge, FleetView};
use crate::bridge::events::EventKind;
use crate::fleet::FleetConfig;
use crate::geodesy::{deg_to_e7, LatLonAlt, LocalFrame};
use crate::io::scenario_file::{read, Source};
use crate::mavlink::dialect;
use crate::mavlink::{MissionKind, Msg, COMP_AUTOPILOT};
use crate::sim::{SimConfig, SimVehicle};

const ORIGIN: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);
const OPERATOR: u8 = 250;
/// Most messages, events or actions one call into the core may produce.
const MAX_OUTPUT: usize = 2_000;

fn fleet_text(accept_unknown: bool) -> String {
    let mut s = format!(
        "coordinates = \"local\"\n[origin]\nlat = {}\nlon = {}\nalt = {}\n[bridge]\n\
         links = [\"udpin:127.0.0.1:0\"]\nheartbeat_timeout_s = 3.0\naltitude_m = 20.0\n\
         on_finish = \"loiter\"\nstep_timeout_s = 0.5\nstartup_timeout_s = 5.0\n\
         operators = [{OPERATOR}]\nmax_fence_vertices = 50\n",
        ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m
    );
    if accept_unknown {
        s += "accept_unknown = \"scout\"\n[[profile]]\nid = \"scout\"\nspeed = 8.0\n";
    }
    s += "[planner]\nalpha = 0.1\ntrajectories = false\n";
    for v in 1..=2 {
        s += &format!("[[vehicle]]\nid = \"uav{v}\"\nsystem_id = {v}\nspeed = 10.0\n");
    }
    for (k, (e, n)) in [(60.0, -10.0), (80.0, 40.0), (40.0, 70.0)]
        .iter()
        .enumerate()
    {
        s += &format!(
            "[[waypoint]]\nid = \"t{}\"\npos = [{e:.1}, {n:.1}]\n",
            k + 1
        );
    }
    s
}

/// What the invariants compare between calls.
#[derive(Debug, Clone, PartialEq)]
struct Picture {
    targets: Vec<String>,
    zones: Vec<String>,
    /// Target id -> (vehicle id, when).
    visited: BTreeMap<String, (String, u64)>,
    /// Vehicle id -> system id.
    systems: BTreeMap<String, u8>,
}

fn picture(bridge: &Bridge) -> Picture {
    let view: FleetView = bridge.view(0.0);
    Picture {
        targets: view.targets.iter().map(|t| t.id.clone()).collect(),
        zones: view
            .zones
            .iter()
            .map(|z| format!("{}{:?}", z.id, z.outline))
            .collect(),
        visited: bridge
            .visited()
            .into_iter()
            .map(|(t, v, at)| (t, (v, at.to_bits())))
            .collect(),
        systems: view
            .vehicles
            .iter()
            .map(|v| (v.id.clone(), v.system))
            .collect(),
    }
}

pub struct BridgeEpisode {
    bridge: Bridge,
    sims: Vec<SimVehicle>,
    now: Instant,
    before: Picture,
    names: BTreeMap<&'static str, u64>,
    inputs_left: u32,
}

impl BridgeEpisode {
    /// `Err` when the fixed fleet `fleet_text` writes is refused: a defect of the harness, not
    /// an input under fuzzing.
    pub fn new(rng: &mut ChaCha8Rng) -> Result<Self, String> {
        let text = fleet_text(rng.gen_bool(0.5));
        let now = Instant::now();
        let path = Path::new("fuzz-fleet.toml");
        let doc = read(Source::text(&text, path)).map_err(|e| format!("the fuzz fleet: {e}"))?;
        let config = FleetConfig::new(doc).map_err(|e| format!("the fuzz fleet: {e}"))?;
        let bridge = Bridge::new(config, now);
        let sims = (1..=2u8)
            .map(|v| {
                let p = Vector3::new(-30.0, 30.0 * f64::from(v), 0.0);
                let g = LocalFrame::new(ORIGIN).to_geodetic(p);
                SimVehicle::new(
                    SimConfig::new(v, LatLonAlt::new(g.lat_deg, g.lon_deg, ORIGIN.alt_m)),
                    now,
                )
            })
            .collect();
        let before = picture(&bridge);
        Ok(Self {
            bridge,
            sims,
            now,
            before,
            names: BTreeMap::new(),
            inputs_left: rng.gen_range(100..3_000),
        })
    }

    /// Drains the core after one call and checks the invariants; `from` is the frame's system.
    fn settle(&mut self, from: Option<u8>) -> Result<(), String> {
        let mut outputs = (0, 0, 0);
        let me = self.bridge.identity();
        while let Some((to, msg)) = self.bridge.poll_transmit() {
            outputs.0 += 1;
            if let Some(sim) = self.sims.iter_mut().find(|s| s.system_id() == to.system) {
                sim.handle_message(me, &msg, self.now);
            }
        }
        while let Some(ev) = self.bridge.poll_event() {
            outputs.1 += 1;
            *self.names.entry(ev.kind.name()).or_default() += 1;
        }
        while let Some(Action::Plan(job)) = self.bridge.poll_action() {
            outputs.2 += 1;
            let outcome = job.solve();
            self.bridge.on_plan_result(outcome, self.now);
            let mut applied = false;
            while let Some(ev) = self.bridge.poll_event() {
                outputs.1 += 1;
                applied |= matches!(ev.kind, EventKind::Plan { .. });
                *self.names.entry(ev.kind.name()).or_default() += 1;
            }
            gaps(&self.bridge, applied)?;
            let before = std::mem::replace(&mut self.before, picture(&self.bridge));
            compare(&before, &self.before, None)?;
        }
        check(
            outputs.0 <= MAX_OUTPUT && outputs.1 <= MAX_OUTPUT && outputs.2 <= MAX_OUTPUT,
            || format!("one call produced {outputs:?} messages, events, actions"),
        )?;
        gaps(&self.bridge, false)?;
        let after = picture(&self.bridge);
        let before = std::mem::replace(&mut self.before, after);
        compare(&before, &self.before, from)
    }

    /// Delivers what the vehicles send until nothing moves.
    fn exchange(&mut self) -> Result<(), String> {
        for _ in 0..1_000 {
            let mut moved = false;
            for k in 0..self.sims.len() {
                while let Some(msg) = self.sims[k].poll_transmit() {
                    moved = true;
                    let system = self.sims[k].system_id();
                    self.bridge
                        .handle_frame(system, COMP_AUTOPILOT, 0, &msg, self.now);
                    self.settle(Some(system))?;
                }
            }
            if !moved {
                return Ok(());
            }
        }
        Err("the vehicles and the bridge never fall quiet".into())
    }

    fn hostile_frame(&mut self, rng: &mut ChaCha8Rng) -> Result<(), String> {
        let system = *[1u8, 2, OPERATOR, 251, rng.gen()]
            .choose(rng)
            .unwrap_or(&251);
        let component = *[1u8, 190, 0, rng.gen()].choose(rng).unwrap_or(&190);
        let near = (deg_to_e7(ORIGIN.lat_deg), deg_to_e7(ORIGIN.lon_deg));
        let kind = *[MissionKind::Mission, MissionKind::Fence, MissionKind::Rally]
            .choose(rng)
            .unwrap_or(&MissionKind::Fence);
        let talk = MissionTalk {
            to: self.bridge.identity(),
            kind,
            seq: rng.gen_range(0..12),
            count: rng.gen_range(0..12),
            near,
        };
        let msg = match rng.gen_range(0..10) {
            0..=3 => gen::mission_message(rng, talk),
            4 => gen::heartbeat(rng),
            5 => Msg::GLOBAL_POSITION_INT(dialect::GLOBAL_POSITION_INT_DATA {
                lat: gen::hostile_e7(rng, near.0),
                lon: gen::hostile_e7(rng, near.1),
                relative_alt: rng.gen(),
                vx: rng.gen(),
                vy: rng.gen(),
                ..Default::default()
            }),
            6 => {
                let mut text = [0u8; 50];
                let len = rng.gen_range(0..=50);
                rng.fill(&mut text[..len]);
                Msg::STATUSTEXT(dialect::STATUSTEXT_DATA {
                    text: text.into(),
                    id: rng.gen_range(0..3),
                    chunk_seq: rng.gen(),
                    ..Default::default()
                })
            }
            7 => Msg::MISSION_ITEM_REACHED(dialect::MISSION_ITEM_REACHED_DATA {
                seq: rng.gen_range(0..40),
            }),
            8 => Msg::MISSION_CURRENT(dialect::MISSION_CURRENT_DATA {
                seq: rng.gen_range(0..40),
                total: rng.gen_range(0..40),
                ..Default::default()
            }),
            _ => gen::any_message(rng),
        };
        let link = rng.gen_range(0..3);
        self.bridge
            .handle_frame(system, component, link, &msg, self.now);
        self.settle(Some(system))
    }

    fn input(&mut self, rng: &mut ChaCha8Rng) -> Result<(), String> {
        self.now += if rng.gen_bool(0.01) {
            gen::pause(rng)
        } else {
            Duration::from_millis(20)
        };
        for sim in &mut self.sims {
            if sim.poll_timeout() <= self.now {
                sim.handle_timeout(self.now);
            }
        }
        if self.bridge.poll_timeout().is_some_and(|t| t <= self.now) {
            self.bridge.handle_timeout(self.now);
            self.settle(None)?;
        }
        self.exchange()?;
        if rng.gen_bool(0.3) {
            self.hostile_frame(rng)?;
            self.exchange()?;
        }
        Ok(())
    }
}

/// No assigned target is missing from its vehicle's mission; right after a plan is applied
/// (`after_plan`), none of its open targets is assigned to nobody without a replan due.
fn gaps(bridge: &Bridge, after_plan: bool) -> Result<(), String> {
    let gaps = bridge.assignment_gaps(after_plan);
    check(gaps.is_empty(), || {
        let gaps: Vec<String> = gaps.iter().map(ToString::to_string).collect();
        format!("assignment gaps: {}", gaps.join("; "))
    })
}

/// The invariants between two pictures around one call (`from`: the frame's system, if any).
fn compare(before: &Picture, after: &Picture, from: Option<u8>) -> Result<(), String> {
    check(
        before.targets.iter().all(|t| after.targets.contains(t)),
        || {
            format!(
                "targets shrank: {:?} -> {:?}",
                before.targets, after.targets
            )
        },
    )?;
    for (t, v) in &before.visited {
        check(after.visited.get(t) == Some(v), || {
            format!("visit of {t} by {v:?} undone or changed")
        })?;
    }
    for (t, (vehicle, _)) in after
        .visited
        .iter()
        .filter(|(t, _)| !before.visited.contains_key(*t))
    {
        let system = after.systems.get(vehicle).copied();
        check(from.is_some() && system == from, || {
            format!("{t} marked visited by {vehicle} (system {system:?}) while handling a frame from {from:?}")
        })?;
    }
    if from.is_some_and(|s| s != OPERATOR) {
        check(
            after.targets == before.targets && after.zones == before.zones,
            || {
                format!(
                    "a frame from system {from:?}, not an operator, changed the targets or zones"
                )
            },
        )?;
    }
    Ok(())
}

impl super::Episode for BridgeEpisode {
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String> {
        self.input(rng)?;
        self.inputs_left -= 1;
        if self.inputs_left > 0 {
            return Ok(Step::Continue);
        }
        let view = self.bridge.view(0.0);
        let seen = |n: &str| self.names.contains_key(n);
        let label = format!(
            "{}{}{}{}",
            view.phase,
            if seen("mission_started") {
                ", started"
            } else {
                ""
            },
            if seen("target_reached") {
                ", reached"
            } else {
                ""
            },
            if seen("operator_refused") {
                ", operator refused"
            } else {
                ""
            },
        );
        Ok(Step::Ended(label))
    }
}
