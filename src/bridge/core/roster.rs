//! Who a frame is from, in one map: the fleet vehicle a (link, system id) names, found in O(1)
//! whatever the fleet's size, and the link each operator's ground station was last heard on.
//!
//! A vehicle with a link of its own (`link = "<name>"` in the fleet file, or accepted unknown
//! on a named link) is keyed by that link and its system id: it is heard and addressed there
//! only. A vehicle without one is keyed by its system id alone and heard on whichever link it
//! speaks (as in a fleet whose links have no names). A frame is the vehicle of its link and
//! system id first, else the one of its system id alone; a frame that is neither is a stranger,
//! known to the fleet monitor by its link and system id on a named link (its own system-id
//! space) and by its system id alone on an unnamed one.

use std::collections::HashMap;

use crate::fleet::{FleetVehicle, LinkConfig};
use crate::mavlink::fleet::VehicleKey;
use crate::mavlink::Address;

#[derive(Debug, Default)]
pub(super) struct Roster {
    /// Each vehicle's index in `Bridge::vehicles`, by its key.
    vehicles: HashMap<VehicleKey, usize>,
    /// Per link (`[bridge] links`, in order): its name, if it has one.
    names: Vec<Option<String>>,
    /// The link each operator system (any system that is no fleet vehicle) was last heard on.
    operators: HashMap<u8, usize>,
}

impl Roster {
    pub(super) fn new(links: &[LinkConfig]) -> Self {
        Self {
            names: links.iter().map(|l| l.name.clone()).collect(),
            ..Self::default()
        }
    }

    /// The key a fleet vehicle is known by: its link and system id, or its system id alone.
    pub(super) fn key_of(spec: &FleetVehicle) -> VehicleKey {
        let system = spec.system_id.unwrap_or(0);
        match spec.link {
            Some(link) => VehicleKey::on(Address::new(link, system)),
            None => VehicleKey::any_link(system),
        }
    }

    /// Vehicle `i` is known by `key` from now on; false (and nothing changes) when another
    /// vehicle already is.
    pub(super) fn add(&mut self, key: VehicleKey, i: usize) -> bool {
        if self.vehicles.contains_key(&key) {
            return false;
        }
        self.vehicles.insert(key, i);
        true
    }

    pub(super) fn get(&self, key: VehicleKey) -> Option<usize> {
        self.vehicles.get(&key).copied()
    }

    /// The key a frame from `from` is known by: its vehicle's (the one of its link first, then
    /// the one of its system id alone), or a stranger's.
    pub(super) fn key(&self, from: Address) -> VehicleKey {
        let on_link = VehicleKey::on(from);
        let any_link = VehicleKey::any_link(from.system);
        if self.vehicles.contains_key(&on_link) {
            on_link
        } else if self.vehicles.contains_key(&any_link) || self.name(from.link).is_none() {
            any_link
        } else {
            on_link
        }
    }

    /// The vehicle a frame from `from` is, if any.
    pub(super) fn find(&self, from: Address) -> Option<usize> {
        self.get(self.key(from))
    }

    /// The name of link `link`, if it has one.
    pub(super) fn name(&self, link: usize) -> Option<&str> {
        self.names.get(link)?.as_deref()
    }

    /// How many links the bridge has.
    pub(super) fn links(&self) -> usize {
        self.names.len()
    }

    /// A system that is no fleet vehicle was heard on `link`: replies to it go there.
    pub(super) fn heard_operator(&mut self, system: u8, link: usize) {
        self.operators.insert(system, link);
    }

    /// The link operator system `system` was last heard on.
    pub(super) fn operator_link(&self, system: u8) -> Option<usize> {
        self.operators.get(&system).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::LinkAddress;

    fn link(name: Option<&str>) -> LinkConfig {
        LinkConfig {
            name: name.map(String::from),
            ..LinkConfig::plain(LinkAddress::parse("udpin:127.0.0.1:0").unwrap())
        }
    }

    #[test]
    fn a_frame_is_the_vehicle_of_its_link_first_then_of_its_system_id_alone() {
        let mut r = Roster::new(&[link(Some("radio1")), link(Some("radio2")), link(None)]);
        let pinned = VehicleKey::on(Address::new(0, 1));
        assert!(r.add(pinned, 0));
        assert!(r.add(VehicleKey::any_link(1), 1));
        assert!(r.add(VehicleKey::on(Address::new(1, 2)), 2));
        assert!(!r.add(pinned, 3), "a key names one vehicle");
        assert_eq!(r.find(Address::new(0, 1)), Some(0), "its own link");
        assert_eq!(r.find(Address::new(1, 1)), Some(1), "any other link");
        assert_eq!(r.find(Address::new(2, 1)), Some(1));
        assert_eq!(r.find(Address::new(1, 2)), Some(2));
        assert_eq!(r.find(Address::new(0, 2)), None, "pinned to radio2");
        // Strangers: by link on a named link, by system id alone on an unnamed one.
        assert_eq!(
            r.key(Address::new(0, 2)),
            VehicleKey::on(Address::new(0, 2))
        );
        assert_eq!(r.key(Address::new(2, 2)), VehicleKey::any_link(2));
        assert_eq!(
            (r.name(1), r.name(2), r.name(3), r.links()),
            (Some("radio2"), None, None, 3)
        );
    }

    #[test]
    fn without_link_names_a_system_id_is_one_vehicle_on_every_link() {
        let mut r = Roster::new(&[link(None), link(None)]);
        assert!(r.add(VehicleKey::any_link(4), 0));
        assert_eq!(r.find(Address::new(0, 4)), Some(0));
        assert_eq!(r.find(Address::new(1, 4)), Some(0));
        assert_eq!(r.key(Address::new(1, 9)), VehicleKey::any_link(9));
        r.heard_operator(250, 1);
        assert_eq!(
            (r.operator_link(250), r.operator_link(251)),
            (Some(1), None)
        );
    }
}
