//! The simulated vehicle's flight: time steps bounded by `MAX_STEP_S`, climbing, flying the
//! mission item by item at the cruise speed (holds, loiters, landing, RTL), reporting
//! MISSION_ITEM_REACHED, and disarming on the ground.

use super::*;

impl SimVehicle {
    /// Advances the simulation to `now` in bounded steps.
    pub(super) fn update(&mut self, now: Instant) {
        if now <= self.last_update {
            return;
        }
        let mut remaining = (now - self.last_update).as_secs_f64() * self.cfg.speedup;
        self.last_update = now;
        while remaining > 0.0 {
            let dt = remaining.min(MAX_STEP_S);
            remaining -= dt;
            self.sim_time += dt;
            self.step(dt, now);
        }
        if self.flavour() == Flavour::ArduPilot && self.gps_ready() {
            let home = self.cfg.home;
            self.server.set_home(
                deg_to_e7(home.lat_deg),
                deg_to_e7(home.lon_deg),
                home.alt_m as f32,
            );
        }
    }

    pub(super) fn step(&mut self, dt: f64, now: Instant) {
        self.vel = Vector3::zeros();
        match self.activity {
            Activity::Idle => {}
            Activity::ClimbTo(z) => {
                if self.fly_towards(Vector3::new(self.pos.x, self.pos.y, z), dt) {
                    self.activity = Activity::Idle;
                }
            }
            Activity::ReturnHome => {
                let above_home = Vector3::new(0.0, 0.0, self.pos.z);
                if self.fly_towards(above_home, dt) {
                    self.activity = Activity::Landing;
                }
            }
            Activity::Landing => {
                if self.fly_towards(Vector3::new(self.pos.x, self.pos.y, 0.0), dt) {
                    self.activity = Activity::Idle;
                    self.armed = false;
                }
            }
            Activity::Mission {
                seq,
                item,
                hold_until,
            } => self.step_mission(seq, item, hold_until, dt, now),
        }
        self.auto_disarm();
        self.check_fence(now);
    }

    /// PX4 disarms a vehicle that was armed and never took off.
    pub(super) fn auto_disarm(&mut self) {
        let Some(at) = self.armed_on_ground_at else {
            return;
        };
        if !self.on_ground() {
            self.armed_on_ground_at = None;
        } else if self.flavour() == Flavour::Px4
            && self.sim_time - at >= flavour::PX4_PREFLIGHT_DISARM.as_secs_f64()
        {
            self.armed = false;
            self.armed_on_ground_at = None;
            self.activity = Activity::Idle;
            self.status_text(
                MavSeverity::MAV_SEVERITY_INFO,
                "Disarmed by auto preflight disarming",
            );
        }
    }

    /// Begins flying item `seq` of the stored mission (idle when there is none).
    pub(super) fn fly_item(&mut self, seq: u16) {
        self.activity = match self.mission().get(usize::from(seq)) {
            Some(&item) => Activity::Mission {
                seq,
                item,
                hold_until: None,
            },
            None => Activity::Idle,
        };
    }

    pub(super) fn step_mission(
        &mut self,
        seq: u16,
        item: MissionItem,
        hold_until: Option<f64>,
        dt: f64,
        now: Instant,
    ) {
        if !self.armed {
            self.activity = Activity::Idle;
            return;
        }
        let target = self.item_position(&item);
        let done = match item.command {
            items::CMD_NAV_TAKEOFF => {
                self.fly_towards(Vector3::new(self.pos.x, self.pos.y, f64::from(item.z)), dt)
            }
            items::CMD_NAV_WAYPOINT => self.fly_towards(target, dt),
            items::CMD_NAV_LOITER_TIME | items::CMD_NAV_DELAY => {
                let arrived = item.command == items::CMD_NAV_DELAY || self.fly_towards(target, dt);
                match (arrived, hold_until) {
                    (false, _) => false,
                    (true, None) => {
                        let until = self.sim_time + f64::from(item.param1.max(0.0));
                        self.activity = Activity::Mission {
                            seq,
                            item,
                            hold_until: Some(until),
                        };
                        false
                    }
                    (true, Some(until)) => self.sim_time >= until,
                }
            }
            items::CMD_NAV_RETURN_TO_LAUNCH => {
                self.mark_reached(seq, &item, now);
                self.mode = Mode::Rtl;
                self.activity = Activity::ReturnHome;
                return;
            }
            items::CMD_NAV_LAND => {
                self.mark_reached(seq, &item, now);
                self.mode = Mode::Land;
                self.activity = Activity::Landing;
                return;
            }
            items::CMD_NAV_LOITER_UNLIM => {
                if self.fly_towards(target, dt) {
                    self.mark_reached(seq, &item, now);
                    self.mode = Mode::Hold;
                    self.activity = Activity::Idle;
                }
                return;
            }
            items::CMD_DO_CHANGE_SPEED => {
                self.change_speed(item.param2);
                true
            }
            // Other non-navigation items (DO_*) complete at once.
            _ => true,
        };
        if done {
            self.mark_reached(seq, &item, now);
            let next = seq + 1;
            if usize::from(next) < self.mission().len() {
                self.set_current(next);
            } else {
                // Complete: the next start begins afresh.
                self.current_seq = next;
                self.resume_seq = None;
                self.activity = Activity::Idle;
                self.queue.push_back(self.mission_current());
            }
        }
    }

    pub(super) fn mark_reached(&mut self, seq: u16, item: &MissionItem, now: Instant) {
        self.reached.push(seq);
        self.flown.push((item.command, item.x, item.y));
        self.queue.push_back(Msg::MISSION_ITEM_REACHED(
            dialect::MISSION_ITEM_REACHED_DATA { seq },
        ));
        if self.flavour() == Flavour::Px4 {
            self.last_reached = Some((seq, now + ONE_HZ));
        }
    }

    /// Where an item is, in our frame; items without a position (0, 0) stay where we are.
    pub(super) fn item_position(&self, item: &MissionItem) -> Vector3<f64> {
        if item.x == 0 && item.y == 0 {
            return Vector3::new(self.pos.x, self.pos.y, f64::from(item.z));
        }
        let lla = LatLonAlt::new(
            f64::from(item.x) / 1e7,
            f64::from(item.y) / 1e7,
            self.cfg.home.alt_m,
        );
        let mut p = self.frame.to_enu(lla);
        p.z = f64::from(item.z);
        p
    }

    /// Moves at most speed * dt towards `target`; true once within the acceptance radius.
    pub(super) fn fly_towards(&mut self, target: Vector3<f64>, dt: f64) -> bool {
        let d = target - self.pos;
        let dist = d.norm();
        let step = self.cruise_m_s * dt;
        if dist <= step {
            self.pos = target;
        } else {
            self.pos += d * (step / dist);
            self.vel = d * (self.cruise_m_s / dist);
        }
        (target - self.pos).norm() <= self.cfg.acceptance_radius_m
    }
}
