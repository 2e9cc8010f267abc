//! Where the fleet may fly: the configured zones, the zones and operating area of the
//! operators' last fence, and the exclusion fence items built from them for upload. One owner,
//! so the zones a plan avoids and the fence a vehicle is sent always come from the same place.
//!
//! Owns the zones and the fence items. May not touch the vehicles, the targets or the journal:
//! the operator module validates and journals a fence before handing it here, and the resume
//! puts back what the journal held.

use crate::fleet::Coordinates;
use crate::geodesy::LocalFrame;
use crate::geometry::Polygon;
use crate::mavlink::items::MissionItem;
use crate::scenario::Zone;

use super::planning::zones_as_fence;

/// The zones in force and the fence built from them.
#[derive(Debug, Clone)]
pub(super) struct Airspace {
    /// The configured zones (cleared only by an operator's empty fence, when allowed).
    configured: Vec<Zone>,
    /// The zones of the operators' last fence.
    operator: Vec<Zone>,
    /// The operating area of the operators' last fence (its inclusion region), if any.
    area: Option<Polygon>,
    /// Every zone as exclusion fence items (geodetic), rebuilt with each planning problem.
    fence: Vec<MissionItem>,
}

impl Airspace {
    pub(super) fn new(configured: Vec<Zone>) -> Self {
        Airspace {
            configured,
            operator: Vec::new(),
            area: None,
            fence: Vec::new(),
        }
    }

    /// Every zone in force: the configured ones, then the operators'.
    pub(super) fn zones(&self) -> Vec<Zone> {
        self.configured
            .iter()
            .chain(&self.operator)
            .cloned()
            .collect()
    }

    /// Vertices of the configured zones (what a new fence adds to).
    pub(super) fn configured_vertices(&self) -> usize {
        self.configured
            .iter()
            .map(|z| z.polygon.vertices().len())
            .sum()
    }

    /// An operator's fence replaces the last one; `clear_configured` (an empty fence, where
    /// `operator_may_clear` allows it) also drops the configured zones.
    pub(super) fn set_operator_fence(
        &mut self,
        zones: Vec<Zone>,
        area: Option<Polygon>,
        clear_configured: bool,
    ) {
        if clear_configured {
            self.configured.clear();
        }
        self.operator = zones;
        self.area = area;
    }

    /// The operators' inclusion region, else `configured` (the document's operating area).
    pub(super) fn area_or<'a>(&'a self, configured: Option<&'a Polygon>) -> Option<&'a Polygon> {
        self.area.as_ref().or(configured)
    }

    /// The zones in force for a plan, with the fence items rebuilt from them in `frame`.
    pub(super) fn zones_for_plan(&mut self, coords: Coordinates, frame: &LocalFrame) -> Vec<Zone> {
        let zones = self.zones();
        self.fence = zones_as_fence(coords, frame, &zones);
        zones
    }

    /// The fence to upload after a mission, if there is one.
    pub(super) fn fence(&self) -> Option<Vec<MissionItem>> {
        (!self.fence.is_empty()).then(|| self.fence.clone())
    }
}
