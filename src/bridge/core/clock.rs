//! The bridge's two clocks. *Run time* counts from when the bridge (or the run a resumed
//! bridge continues) began: it times visits, the journal and every event's `t`. *Mission
//! time* counts from the first vehicle started on a mission (README: "Mission time 0 is the
//! moment the vehicles start their missions"): `all_targets_visited` reports it. A resumed
//! bridge takes both origins from the journal.

use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy)]
pub(super) struct Clock {
    run_began: Instant,
    mission_began: Option<Instant>,
}

impl Clock {
    pub(super) fn new(now: Instant) -> Self {
        Clock {
            run_began: now,
            mission_began: None,
        }
    }

    /// A run that began `elapsed` before `now`, its first mission started `mission_began_s`
    /// into it (when one was).
    pub(super) fn resumed(now: Instant, elapsed: Duration, mission_began_s: Option<f64>) -> Self {
        let run_began = now.checked_sub(elapsed).unwrap_or(now);
        let mission_began = mission_began_s
            .map(|s| run_began + Duration::from_secs_f64(s.clamp(0.0, elapsed.as_secs_f64())));
        Clock {
            run_began,
            mission_began,
        }
    }

    /// Seconds of run time at `now`.
    pub(super) fn run_s(&self, now: Instant) -> f64 {
        (now - self.run_began).as_secs_f64()
    }

    /// A vehicle was started on a mission at `now`: the first such start is mission time 0.
    pub(super) fn mission_started(&mut self, now: Instant) {
        self.mission_began.get_or_insert(now);
    }

    /// Seconds of mission time at `now`; 0 before any mission started.
    pub(super) fn mission_s(&self, now: Instant) -> f64 {
        self.mission_began
            .map_or(0.0, |t| now.saturating_duration_since(t).as_secs_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mission_time_counts_from_the_first_start_and_survives_a_resume() {
        let t0 = Instant::now();
        let mut c = Clock::new(t0);
        assert_eq!(c.mission_s(t0 + Duration::from_secs(5)), 0.0);
        c.mission_started(t0 + Duration::from_secs(20));
        c.mission_started(t0 + Duration::from_secs(30));
        let end = t0 + Duration::from_secs(92);
        assert_eq!(c.run_s(end), 92.0);
        assert_eq!(c.mission_s(end), 72.0);
        // The same run resumed 100 s in, its first start journalled at 20 s.
        let now = t0 + Duration::from_secs(500);
        let r = Clock::resumed(now, Duration::from_secs(100), Some(20.0));
        assert_eq!(r.run_s(now), 100.0);
        assert_eq!(r.mission_s(now), 80.0);
    }
}
