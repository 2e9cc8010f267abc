//! The bridge's targets and their visits: the one owner of both. Targets are only added
//! (configured, or an operator's), and a visit, once credited, is never undone or given to
//! another vehicle: [`Ledger::visit`] refuses a target already visited. Everything else reads.

use crate::scenario::Waypoint;

#[derive(Debug, Clone)]
pub(super) struct Target {
    pub(super) waypoint: Waypoint,
    /// Who reached it, and when (seconds after the bridge started).
    pub(super) visited: Option<(String, f64)>,
}

#[derive(Debug, Clone, Default)]
pub(super) struct Ledger {
    targets: Vec<Target>,
    /// How many came from the configuration (the rest are operators').
    configured: usize,
}

impl Ledger {
    pub(super) fn new(waypoints: &[Waypoint]) -> Self {
        let mut ledger = Self::default();
        for w in waypoints {
            ledger.add(w.clone());
        }
        ledger.configured = waypoints.len();
        ledger
    }

    /// How many targets operators added (they are numbered `op1`, `op2`, ... in that order).
    pub(super) fn added_by_operators(&self) -> usize {
        self.targets.len() - self.configured
    }

    /// A new open target; its index is the previous `len()`.
    pub(super) fn add(&mut self, waypoint: Waypoint) {
        self.targets.push(Target {
            waypoint,
            visited: None,
        });
    }

    /// Target t reached by `vehicle` at `at`; false (and nothing changes) when it was visited
    /// already.
    pub(super) fn visit(&mut self, t: usize, vehicle: &str, at: f64) -> bool {
        let target = &mut self.targets[t];
        if target.visited.is_some() {
            return false;
        }
        target.visited = Some((vehicle.to_string(), at));
        true
    }

    pub(super) fn get(&self, t: usize) -> Option<&Target> {
        self.targets.get(t)
    }

    pub(super) fn len(&self) -> usize {
        self.targets.len()
    }

    pub(super) fn iter(&self) -> std::slice::Iter<'_, Target> {
        self.targets.iter()
    }
}

impl std::ops::Index<usize> for Ledger {
    type Output = Target;

    fn index(&self, t: usize) -> &Target {
        &self.targets[t]
    }
}

impl<'a> IntoIterator for &'a Ledger {
    type Item = &'a Target;
    type IntoIter = std::slice::Iter<'a, Target>;

    fn into_iter(self) -> Self::IntoIter {
        self.targets.iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;

    #[test]
    fn a_visit_is_never_undone_or_given_to_another_vehicle() {
        let w = |id: &str| Waypoint {
            id: id.into(),
            pos: Point::new(0.0, 0.0),
            kind: None,
        };
        let mut l = Ledger::new(&[w("t1")]);
        assert_eq!(l.added_by_operators(), 0);
        l.add(w("op1"));
        assert_eq!(l.len(), 2);
        assert_eq!(l.added_by_operators(), 1, "the next operator target is op2");
        assert!(l.visit(1, "uav2", 3.0));
        assert!(!l.visit(1, "uav1", 4.0), "already visited");
        assert_eq!(l[1].visited, Some(("uav2".to_string(), 3.0)));
        assert_eq!(l[0].visited, None);
    }
}
