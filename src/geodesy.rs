//! WGS84 geodetic coordinates, ECEF, and the local east-north-up frame the planner works in.
//! Exact conversions (no flat-earth approximation), so positions tens of kilometres from the
//! origin come back to well under a millimetre. Pure functions over plain data.

use nalgebra::{Matrix3, Vector3};

/// WGS84 semi-major axis (m).
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

fn e2() -> f64 {
    WGS84_F * (2.0 - WGS84_F)
}

/// A geodetic position: degrees and metres above the ellipsoid (or above home: the frame only
/// needs altitudes to be consistent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatLonAlt {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl LatLonAlt {
    pub const fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self {
            lat_deg,
            lon_deg,
            alt_m,
        }
    }

    /// Earth-centred, earth-fixed coordinates (m).
    pub fn to_ecef(self) -> Vector3<f64> {
        let (lat, lon) = (self.lat_deg.to_radians(), self.lon_deg.to_radians());
        let n = WGS84_A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
        Vector3::new(
            (n + self.alt_m) * lat.cos() * lon.cos(),
            (n + self.alt_m) * lat.cos() * lon.sin(),
            (n * (1.0 - e2()) + self.alt_m) * lat.sin(),
        )
    }

    /// Inverse of [`to_ecef`](Self::to_ecef), iterated to convergence (sub-millimetre).
    pub fn from_ecef(p: Vector3<f64>) -> Self {
        let r = p.x.hypot(p.y);
        let lon = p.y.atan2(p.x);
        let mut lat = p.z.atan2(r * (1.0 - e2()));
        let mut alt = 0.0;
        for _ in 0..10 {
            let s = lat.sin();
            let n = WGS84_A / (1.0 - e2() * s * s).sqrt();
            // This form of the height stays accurate near the poles, where r / cos(lat) does not.
            alt = r * lat.cos() + p.z * s - WGS84_A * (1.0 - e2() * s * s).sqrt();
            lat = p.z.atan2(r * (1.0 - e2() * n / (n + alt)));
        }
        Self::new(lat.to_degrees(), lon.to_degrees(), alt)
    }
}

/// A local east-north-up frame tangent to the ellipsoid at `origin`.
///
/// A position converts to metres east, north and up and back exactly (no flat-earth
/// approximation), and MAVLink's integer degrees keep it to about a centimetre:
///
/// ```
/// use mavfleet::geodesy::{deg_to_e7, e7_to_deg, LatLonAlt, LocalFrame};
/// use nalgebra::Vector3;
///
/// let home = LatLonAlt::new(-35.363_261, 149.165_230, 584.0); // ArduPilot's SITL home
/// let frame = LocalFrame::new(home);
/// assert!(frame.to_enu(home).norm() < 1e-6);
///
/// // 3 km east, 4 km north and 120 m up, to geodetic and back.
/// let p = frame.to_geodetic(Vector3::new(3_000.0, 4_000.0, 120.0));
/// assert!(p.lat_deg > home.lat_deg && p.lon_deg > home.lon_deg);
/// let back = frame.to_enu(p);
/// assert!((back - Vector3::new(3_000.0, 4_000.0, 120.0)).norm() < 1e-6);
///
/// // Through MISSION_ITEM_INT's 1e-7 degrees: within 2 cm.
/// let e7 = |deg: f64| e7_to_deg(deg_to_e7(deg));
/// let sent = LatLonAlt::new(e7(p.lat_deg), e7(p.lon_deg), p.alt_m);
/// assert!((frame.to_enu(sent) - back).norm() < 0.02);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    origin: LatLonAlt,
    origin_ecef: Vector3<f64>,
    /// Rows are the east, north and up unit vectors in ECEF.
    rotation: Matrix3<f64>,
}

impl LocalFrame {
    pub fn new(origin: LatLonAlt) -> Self {
        let (lat, lon) = (origin.lat_deg.to_radians(), origin.lon_deg.to_radians());
        let (sl, cl, sp, cp) = (lon.sin(), lon.cos(), lat.sin(), lat.cos());
        let rotation = Matrix3::new(-sl, cl, 0.0, -sp * cl, -sp * sl, cp, cp * cl, cp * sl, sp);
        Self {
            origin,
            origin_ecef: origin.to_ecef(),
            rotation,
        }
    }

    pub fn origin(&self) -> LatLonAlt {
        self.origin
    }

    /// East, north, up (m) of a geodetic position.
    pub fn to_enu(&self, p: LatLonAlt) -> Vector3<f64> {
        self.rotation * (p.to_ecef() - self.origin_ecef)
    }

    /// The geodetic position of a local east, north, up point (m).
    pub fn to_geodetic(&self, enu: Vector3<f64>) -> LatLonAlt {
        LatLonAlt::from_ecef(self.origin_ecef + self.rotation.transpose() * enu)
    }
}

/// Degrees to the integer 1e-7 degree units of MISSION_ITEM_INT and GLOBAL_POSITION_INT.
/// Out-of-range input saturates (valid latitudes and longitudes never do).
pub fn deg_to_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

pub fn e7_to_deg(e7: i32) -> f64 {
    f64::from(e7) / 1e7
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference ECEF values computed with PROJ (pyproj 3.7, EPSG:4979 -> EPSG:4978).
    // (ArduPilot's and PX4's default SITL homes among them.)
    const REFERENCE: [(f64, f64, f64, [f64; 3]); 6] = [
        (0.0, 0.0, 0.0, [6_378_137.0, 0.0, 0.0]),
        (90.0, 0.0, 0.0, [0.0, 0.0, 6_356_752.314_245_179]),
        (0.0, 90.0, 100.0, [0.0, 6_378_237.0, 0.0]),
        (
            -35.363_261,
            149.165_230,
            584.0,
            [-4_471_571.438_424, 2_669_270.759_980, -3_671_144.536_754],
        ),
        (
            47.397_742,
            8.545_594,
            488.0,
            [4_277_551.168_822, 642_764.676_214, 4_672_168.685_565],
        ),
        (
            64.1466,
            -21.9426,
            -20.0,
            [2_586_845.816_481, -1_042_140.181_923, 5_716_842.325_365],
        ),
    ];

    #[test]
    fn geodetic_to_ecef_matches_reference_values() {
        for (lat, lon, alt, xyz) in REFERENCE {
            let p = LatLonAlt::new(lat, lon, alt).to_ecef();
            for k in 0..3 {
                assert!(
                    (p[k] - xyz[k]).abs() < 1e-3,
                    "({lat}, {lon}): {p:?} vs {xyz:?}"
                );
            }
            let back = LatLonAlt::from_ecef(p);
            assert!((back.lat_deg - lat).abs() < 1e-10 && (back.alt_m - alt).abs() < 1e-4);
        }
    }

    #[test]
    fn enu_axes_point_east_north_up() {
        let frame = LocalFrame::new(LatLonAlt::new(-35.3632, 149.1652, 584.0));
        let north = frame.to_enu(LatLonAlt::new(-35.3532, 149.1652, 584.0));
        assert!(north.y > 1100.0 && north.x.abs() < 1e-6, "{north:?}");
        let east = frame.to_enu(LatLonAlt::new(-35.3632, 149.1752, 584.0));
        assert!(east.x > 900.0 && east.y.abs() < 1.0, "{east:?}");
        let up = frame.to_enu(LatLonAlt::new(-35.3632, 149.1652, 684.0));
        assert!((up.z - 100.0).abs() < 1e-6 && up.x.abs() < 1e-6);
    }

    #[test]
    fn round_trip_is_exact_to_a_millimetre_over_tens_of_kilometres() {
        let frame = LocalFrame::new(LatLonAlt::new(-35.3632, 149.1652, 584.0));
        for (e, n, u) in [
            (50_000.0, 0.0, 30.0),
            (-30_000.0, 40_000.0, 0.0),
            (12.34, -56.78, 9.0),
        ] {
            let enu = Vector3::new(e, n, u);
            let back = frame.to_enu(frame.to_geodetic(enu));
            assert!((back - enu).norm() < 1e-3, "{enu:?} -> {back:?}");
        }
    }

    #[test]
    fn degrees_e7_round_to_the_nearest_unit() {
        assert_eq!(deg_to_e7(69.69), 696_900_000);
        assert_eq!(deg_to_e7(-35.363_261_4), -353_632_614);
        assert_eq!(e7_to_deg(1_491_652_300), 149.16523);
    }
}
