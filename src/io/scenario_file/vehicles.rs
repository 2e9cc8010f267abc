//! The `[[vehicle]]` and `[[profile]]` tables of a scenario or fleet file: ids, speeds,
//! capabilities, dynamics, system ids unique per link; every error names the file, the entry
//! and the reason.

use std::collections::HashSet;

use super::*;

/// `[[vehicle]]`: at least one; in a fleet file (one with `[bridge]`) each with a system id,
/// unique within its link (`link = "<name>"`, a named `[bridge] links` entry) or, without
/// one, among the vehicles without a link; none is the bridge's own.
pub(super) fn vehicles(
    docs: Vec<VehicleDoc>,
    bridge: Option<&BridgeSettings>,
    seen: &mut HashSet<String>,
    cx: &FileContext,
) -> Result<Vec<FleetVehicle>, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    if docs.is_empty() {
        return Err(invalid(
            "[[vehicle]]".into(),
            "the scenario has no vehicle".into(),
        ));
    }
    let mut ids = SystemIds::default();
    let mut vehicles = Vec::new();
    for (i, v) in docs.into_iter().enumerate() {
        let entry = format!("vehicle '{}' (entry {})", v.id, i + 1);
        check_id(&v.id, "vehicle", seen).map_err(|r| invalid(entry.clone(), r))?;
        let start = v
            .start
            .map(|s| cx.raw(s, "start"))
            .transpose()
            .map_err(|r| invalid(entry.clone(), r))?;
        if !(v.speed.is_finite() && v.speed > 0.0) {
            return Err(invalid(
                entry,
                format!("speed must be a positive number, got {}", v.speed),
            ));
        }
        let link = v
            .link
            .as_deref()
            .map(|name| link_index(name, bridge))
            .transpose()
            .map_err(|r| invalid(entry.clone(), r))?;
        let system_id = ids
            .take(v.system_id, link, &entry, bridge)
            .map_err(|r| invalid(entry.clone(), r))?;
        if bridge.is_some() && system_id.is_none() {
            return Err(invalid(
                entry,
                "a fleet file needs a system_id for every vehicle".into(),
            ));
        }
        let dynamics =
            dynamics(v.max_accel, v.min_turn_radius).map_err(|r| invalid(entry.clone(), r))?;
        vehicles.push(FleetVehicle {
            id: v.id,
            system_id,
            link,
            start,
            speed: v.speed,
            capabilities: v.capabilities,
            dynamics,
        });
    }
    if let Some(b) = bridge {
        if let Some(entry) = ids.first_with(b.system_id) {
            return Err(invalid(
                "[bridge] system_id".into(),
                format!(
                    "{} is also a vehicle's system_id ({entry}); the bridge speaks as {} on \
                     every link",
                    b.system_id, b.system_id
                ),
            ));
        }
    }
    Ok(vehicles)
}

/// The system ids taken so far: per named link, and among the vehicles without a link, with
/// the entry that took each (and its place in the file).
#[derive(Default)]
struct SystemIds {
    taken: std::collections::HashMap<(Option<usize>, u8), (usize, String)>,
}

impl SystemIds {
    /// A vehicle's `system_id` on `link` (`None`: no link), if free: 1..254.
    fn take(
        &mut self,
        id: Option<i64>,
        link: Option<usize>,
        entry: &str,
        bridge: Option<&BridgeSettings>,
    ) -> Result<Option<u8>, String> {
        let Some(id) = id else { return Ok(None) };
        let id = u8::try_from(id)
            .ok()
            .filter(|id| (1..=254).contains(id))
            .ok_or_else(|| format!("system_id must be 1..254, got {id}"))?;
        let place = self.taken.len();
        if let Some((_, first)) = self.taken.insert((link, id), (place, entry.to_owned())) {
            let on = match link.and_then(|l| bridge?.links.get(l)?.name.as_deref()) {
                Some(name) => format!(" on link \"{name}\""),
                None => String::new(),
            };
            return Err(format!("duplicate system_id {id}{on} (also {first})"));
        }
        Ok(Some(id))
    }

    /// The first entry (in file order) with system id `id`, on any link or none.
    fn first_with(&self, id: u8) -> Option<&str> {
        self.taken
            .iter()
            .filter(|((_, s), _)| *s == id)
            .map(|(_, (place, entry))| (place, entry.as_str()))
            .min()
            .map(|(_, entry)| entry)
    }
}

/// The index of the `[bridge] links` entry a vehicle's `link = "<name>"` names.
fn link_index(name: &str, bridge: Option<&BridgeSettings>) -> Result<usize, String> {
    let links = bridge.map_or(&[][..], |b| &b.links[..]);
    let names: Vec<&str> = links.iter().filter_map(|l| l.name.as_deref()).collect();
    if names.is_empty() {
        return Err(format!(
            "link \"{name}\": no [bridge] links entry has a name (give it one: \
             {{ address = \"...\", name = \"{name}\" }})"
        ));
    }
    links
        .iter()
        .position(|l| l.name.as_deref() == Some(name))
        .ok_or_else(|| {
            format!(
                "link \"{name}\": no [bridge] links entry has that name (named: {})",
                names.join(", ")
            )
        })
}

/// `[[profile]]`: the vehicles the bridge may accept unknown; `[bridge] accept_unknown` must
/// name one of them.
pub(super) fn profiles(
    docs: Vec<ProfileDoc>,
    bridge: Option<&BridgeSettings>,
    seen: &mut HashSet<String>,
    cx: &FileContext,
) -> Result<Vec<Profile>, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    let mut profiles = Vec::new();
    for (i, p) in docs.into_iter().enumerate() {
        let entry = format!("profile '{}' (entry {})", p.id, i + 1);
        check_id(&p.id, "profile", seen).map_err(|r| invalid(entry.clone(), r))?;
        if !(p.speed.is_finite() && p.speed > 0.0) {
            return Err(invalid(
                entry,
                format!("speed must be a positive number, got {}", p.speed),
            ));
        }
        let dynamics =
            dynamics(p.max_accel, p.min_turn_radius).map_err(|r| invalid(entry.clone(), r))?;
        profiles.push(Profile {
            id: p.id,
            speed: p.speed,
            capabilities: p.capabilities,
            dynamics,
        });
    }
    if let Some(id) = bridge.and_then(|b| b.accept_unknown.as_ref()) {
        if !profiles.iter().any(|p| &p.id == id) {
            return Err(invalid(
                "[bridge] accept_unknown".into(),
                format!("no [[profile]] with id '{id}'"),
            ));
        }
    }
    Ok(profiles)
}
