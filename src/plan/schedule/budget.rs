//! The wall-clock budget of one plan. `time_limit_s` bounds the whole plan, so every stage
//! (cost estimation, the engine, the pool's polish, MILP solves) asks the same deadline how
//! much time is left instead of carrying its own limit.
//!
//! The deadline is plain data fixed when the plan starts; the only clock reading is
//! `Instant::now` in [`Budget::remaining_s`] and [`Budget::expired`] (the planner reads the
//! clock for budgets and timings only). Tests never depend on it: they bound the search by
//! iterations.

use std::time::{Duration, Instant};

/// A deadline shared by the stages of one plan.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    started: Instant,
    deadline: Instant,
}

/// Shortest time limit handed to HiGHS: it rejects a zero limit, and below this it stops
/// before reading the model.
pub const MIN_SOLVER_S: f64 = 0.01;

impl Budget {
    /// A budget of `limit_s` seconds from `started`.
    pub fn new(started: Instant, limit_s: f64) -> Self {
        let limit = Duration::try_from_secs_f64(limit_s.max(0.0)).unwrap_or(Duration::MAX);
        Self {
            started,
            deadline: started
                .checked_add(limit)
                .unwrap_or(started + Duration::from_secs(1 << 40)),
        }
    }

    /// The first `fraction` of this budget (the rest is kept for a later stage).
    pub fn share(&self, fraction: f64) -> Self {
        let total = self.deadline.saturating_duration_since(self.started);
        Self {
            started: self.started,
            deadline: self.started + total.mul_f64(fraction.clamp(0.0, 1.0)),
        }
    }

    /// Seconds from the start of the plan to the deadline.
    pub fn limit_s(&self) -> f64 {
        self.deadline
            .saturating_duration_since(self.started)
            .as_secs_f64()
    }

    /// Seconds since the plan started.
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Seconds left before the deadline (0 once it has passed).
    pub fn remaining_s(&self) -> f64 {
        self.deadline
            .saturating_duration_since(Instant::now())
            .as_secs_f64()
    }

    pub fn expired(&self) -> bool {
        Instant::now() >= self.deadline
    }

    /// A time limit for one solver call: `remaining_s`, at least [`MIN_SOLVER_S`].
    pub fn solver_limit_s(&self) -> f64 {
        self.remaining_s().max(MIN_SOLVER_S)
    }

    /// Where in the budget we are, 0 at the start and 1 at the deadline.
    pub fn progress(&self) -> f64 {
        let limit = self.limit_s();
        if limit <= 0.0 {
            1.0
        } else {
            (self.elapsed_s() / limit).min(1.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_and_remaining_time_are_consistent() {
        let start = Instant::now();
        let b = Budget::new(start, 10.0);
        assert!((b.limit_s() - 10.0).abs() < 1e-9);
        assert!((b.share(0.8).limit_s() - 8.0).abs() < 1e-9);
        assert!(b.remaining_s() <= 10.0 && b.remaining_s() > 9.0);
        assert!(!b.expired());
        let past = Budget::new(start, 0.0);
        assert!(past.expired());
        assert_eq!(past.remaining_s(), 0.0);
        assert_eq!(past.solver_limit_s(), MIN_SOLVER_S);
        assert_eq!(past.progress(), 1.0);
        assert!(Budget::new(start, f64::INFINITY).limit_s() > 1e9);
    }
}
