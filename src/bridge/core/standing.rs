//! Where a vehicle stands with the plans: heard but not planned with yet (it joins at once
//! with a replan when it becomes ready), included in a plan, or given up (it refused its mission
//! or start too often, and is left out of plans until it is lost and returns). One enum, so a
//! vehicle is never both given up and in the plans.
//!
//! Owns the vehicle's standing. May not touch anything else: the core decides when a vehicle
//! is planned, given up or returns.

/// A vehicle's standing with the plans.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) enum Standing {
    /// Heard (or heard again after being given up), in no plan since.
    #[default]
    Unplanned,
    /// Included in a plan since it was first heard or came back.
    Planned,
    /// Left out of plans until it is lost and returns.
    GivenUp,
}

impl Standing {
    pub(super) fn is_given_up(self) -> bool {
        self == Standing::GivenUp
    }

    /// Included in a plan since it was heard (a ready vehicle that is not joins with a replan).
    pub(super) fn is_planned(self) -> bool {
        self == Standing::Planned
    }

    /// It was included in a plan.
    pub(super) fn planned(&mut self) {
        *self = Standing::Planned;
    }

    /// A plan was made without it (a resume that did not hear it): it joins when it is ready.
    pub(super) fn left_out(&mut self) {
        if *self == Standing::Planned {
            *self = Standing::Unplanned;
        }
    }

    /// It refused too often: out of the plans.
    pub(super) fn give_up(&mut self) {
        *self = Standing::GivenUp;
    }

    /// Heard again after it was lost: one given up joins afresh; any other keeps its standing.
    pub(super) fn returned(&mut self) {
        if self.is_given_up() {
            *self = Standing::Unplanned;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_given_up_vehicle_is_out_of_the_plans_until_it_returns_and_then_joins_afresh() {
        let mut s = Standing::default();
        assert!(!s.is_planned() && !s.is_given_up());
        s.planned();
        s.returned();
        assert!(
            s.is_planned(),
            "a planned vehicle that returns stays planned"
        );
        s.give_up();
        assert!(s.is_given_up() && !s.is_planned());
        s.returned();
        assert_eq!(s, Standing::Unplanned, "it joins afresh");
    }
}
