//! The transverse Mercator projection on the WGS84 ellipsoid (Krüger's series to fourth order in
//! the third flattening, Karney 2011, eqs. 35-36; the latitude from the conformal latitude by
//! Newton's method), in the UTM zones, as Lanelet2's `UtmProjector`
//! uses it: one zone fixed by the origin, local coordinates relative to the origin's
//! projection, for every point (also those across the zone's edges or the equator).
//!
//! The series is accurate to well under a millimetre within a few hundred kilometres of the
//! central meridian; the tests check it against published UTM coordinates and against its
//! own inverse.

/// WGS84 semi-major axis (m).
const A: f64 = 6_378_137.0;
/// WGS84 flattening.
const F: f64 = 1.0 / 298.257_223_563;
/// UTM scale on the central meridian.
const K0: f64 = 0.9996;
/// UTM false easting (m).
const FALSE_EASTING: f64 = 500_000.0;
/// UTM false northing in the southern hemisphere (m).
const FALSE_NORTHING_SOUTH: f64 = 10_000_000.0;

/// A UTM zone: its number (1..=60) and hemisphere.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Zone {
    /// Zone number, 1..=60.
    pub number: u8,
    /// True in the northern hemisphere (latitude >= 0 at the origin).
    pub north: bool,
}

impl Zone {
    /// The standard UTM zone of a point (with the Norway and Svalbard exceptions).
    pub fn of(lat: f64, lon: f64) -> Zone {
        let lon = normalize_lon(lon);
        let mut number = (((lon + 180.0) / 6.0).floor() as i32 + 1).clamp(1, 60);
        // southwest Norway: 32V is widened to 3°E
        if (56.0..64.0).contains(&lat) && (3.0..12.0).contains(&lon) {
            number = 32;
        }
        // Svalbard
        if (72.0..=84.0).contains(&lat) && lon >= 0.0 {
            number = if lon < 9.0 {
                31
            } else if lon < 21.0 {
                33
            } else if lon < 33.0 {
                35
            } else if lon < 42.0 {
                37
            } else {
                number
            };
        }
        Zone {
            number: number as u8,
            north: lat >= 0.0,
        }
    }

    /// The zone's central meridian (degrees).
    pub fn central_meridian(self) -> f64 {
        f64::from(self.number) * 6.0 - 183.0
    }
}

fn normalize_lon(lon: f64) -> f64 {
    let l = (lon + 180.0).rem_euclid(360.0) - 180.0;
    if l == -180.0 && lon > 0.0 { 180.0 } else { l }
}

struct Series {
    n: f64,
    big_a: f64,
    e: f64,
    alpha: [f64; 4],
    beta: [f64; 4],
}

fn series() -> Series {
    let n = F / (2.0 - F);
    let (n2, n3, n4) = (n * n, n * n * n, n * n * n * n);
    Series {
        n,
        big_a: A / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0),
        e: (F * (2.0 - F)).sqrt(),
        alpha: [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0,
            49561.0 * n4 / 161_280.0,
        ],
        beta: [
            n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0 - n4 / 360.0,
            n2 / 48.0 + n3 / 15.0 - 437.0 * n4 / 1440.0,
            17.0 * n3 / 480.0 - 37.0 * n4 / 840.0,
            4397.0 * n4 / 161_280.0,
        ],
    }
}

/// tan of the geographic latitude whose conformal latitude has tangent `tau_c` (Karney 2011,
/// eqs. 7-8 and 19-21, by Newton's method).
fn tau_of_conformal(tau_c: f64, e: f64) -> f64 {
    let e2m = 1.0 - e * e;
    let mut tau = tau_c;
    for _ in 0..6 {
        let sig = (e * (e * tau / tau.hypot(1.0)).atanh()).sinh();
        let tau_p = tau * sig.hypot(1.0) - sig * tau.hypot(1.0);
        let d =
            (tau_c - tau_p) * (1.0 + e2m * tau * tau) / (e2m * tau.hypot(1.0) * tau_p.hypot(1.0));
        tau += d;
        if d.abs() < 1e-15 * tau.abs().max(1.0) {
            break;
        }
    }
    tau
}

/// Projects a point (degrees) into a zone: (easting, northing) in metres, with the false
/// easting and, in the southern hemisphere, the false northing.
pub fn forward(zone: Zone, lat: f64, lon: f64) -> (f64, f64) {
    let s = series();
    let phi = lat.to_radians();
    let dl = (normalize_lon(lon - zone.central_meridian())).to_radians();
    let c = 2.0 * s.n.sqrt() / (1.0 + s.n);
    let sp = phi.sin();
    let t = (sp.atanh() - c * (c * sp).atanh()).sinh();
    let xi_p = t.atan2(dl.cos());
    let eta_p = (dl.sin() / (1.0 + t * t).sqrt()).atanh();
    let mut xi = xi_p;
    let mut eta = eta_p;
    for (j, a) in s.alpha.iter().enumerate() {
        let k = 2.0 * (j as f64 + 1.0);
        xi += a * (k * xi_p).sin() * (k * eta_p).cosh();
        eta += a * (k * xi_p).cos() * (k * eta_p).sinh();
    }
    let e = FALSE_EASTING + K0 * s.big_a * eta;
    let n = K0 * s.big_a * xi
        + if zone.north {
            0.0
        } else {
            FALSE_NORTHING_SOUTH
        };
    (e, n)
}

/// The inverse of [`forward`]: (latitude, longitude) in degrees.
pub fn inverse(zone: Zone, easting: f64, northing: f64) -> (f64, f64) {
    let s = series();
    let north0 = if zone.north {
        0.0
    } else {
        FALSE_NORTHING_SOUTH
    };
    let xi = (northing - north0) / (K0 * s.big_a);
    let eta = (easting - FALSE_EASTING) / (K0 * s.big_a);
    let mut xi_p = xi;
    let mut eta_p = eta;
    for (j, b) in s.beta.iter().enumerate() {
        let k = 2.0 * (j as f64 + 1.0);
        xi_p -= b * (k * xi).sin() * (k * eta).cosh();
        eta_p -= b * (k * xi).cos() * (k * eta).sinh();
    }
    // the conformal latitude, then the geographic one
    let tau_c = xi_p.sin() / (eta_p.sinh().hypot(xi_p.cos()));
    let phi = tau_of_conformal(tau_c, s.e).atan();
    let dl = eta_p.sinh().atan2(xi_p.cos());
    (
        phi.to_degrees(),
        normalize_lon(zone.central_meridian() + dl.to_degrees()),
    )
}

/// Lanelet2's `UtmProjector(Origin(lat, lon))`: the zone of the origin, local coordinates in
/// metres relative to the origin's projection (x east, y north).
#[derive(Debug, Clone, Copy)]
pub struct LocalProjector {
    zone: Zone,
    origin: (f64, f64),
}

impl LocalProjector {
    /// The projector of an origin (degrees).
    pub fn new(lat: f64, lon: f64) -> LocalProjector {
        let zone = Zone::of(lat, lon);
        LocalProjector {
            zone,
            origin: forward(zone, lat, lon),
        }
    }

    /// The zone all points are projected into.
    pub fn zone(&self) -> Zone {
        self.zone
    }

    /// Local (x, y) of a point (degrees).
    pub fn to_local(&self, lat: f64, lon: f64) -> (f64, f64) {
        let (e, n) = forward(self.zone, lat, lon);
        (e - self.origin.0, n - self.origin.1)
    }

    /// The point (lat, lon in degrees) of local (x, y).
    pub fn to_geo(&self, x: f64, y: f64) -> (f64, f64) {
        inverse(self.zone, x + self.origin.0, y + self.origin.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn zones_follow_the_standard() {
        assert_eq!(Zone::of(0.0, 0.0).number, 31);
        assert_eq!(Zone::of(0.0, 0.0).central_meridian(), 3.0);
        assert_eq!(Zone::of(48.1, 11.6).number, 32); // Munich
        assert_eq!(Zone::of(43.64, -79.39).number, 17); // Toronto
        assert_eq!(Zone::of(60.0, 5.0).number, 32); // Norway exception (Bergen)
        assert_eq!(Zone::of(78.0, 15.0).number, 33); // Svalbard
        assert!(!Zone::of(-33.9, 18.4).north);
        assert_eq!(Zone::of(0.0, 180.0).number, 60);
        assert_eq!(Zone::of(0.0, -180.0).number, 1);
    }

    /// Published values: GeographicLib's `GeoConvert -u` manual example (33.3N 44.4E ->
    /// 38n 444140.54 3684706.36, to the centimetre) and the Wikipedia/NGA example of the CN
    /// Tower (43.642567N 79.387139W -> 17T 630084 4833439, to the metre).
    #[test]
    fn matches_published_utm_coordinates() {
        let z = Zone::of(33.3, 44.4);
        assert_eq!((z.number, z.north), (38, true));
        let (e, n) = forward(z, 33.3, 44.4);
        assert!((e - 444_140.54).abs() < 0.006, "easting {e}");
        assert!((n - 3_684_706.36).abs() < 0.006, "northing {n}");
        let z = Zone::of(43.642567, -79.387139);
        let (e, n) = forward(z, 43.642567, -79.387139);
        assert!((e - 630_084.0).abs() < 0.6, "easting {e}");
        assert!((n - 4_833_439.0).abs() < 0.6, "northing {n}");
        // the central meridian on the equator
        let (e, n) = forward(Zone::of(0.0, 3.0), 0.0, 3.0);
        assert!((e - 500_000.0).abs() < 1e-9 && n.abs() < 1e-9);
        // to the millimetre against GeographicLib (through lanelet2 1.2.3's UtmProjector without
        // offset): the same two points, and one in the southern hemisphere (false northing)
        let (e, n) = forward(Zone::of(33.3, 44.4), 33.3, 44.4);
        assert!((e - 444_140.544_918).abs() < 1e-3 && (n - 3_684_706.355_550).abs() < 1e-3);
        let (e, n) = forward(Zone::of(43.642567, -79.387139), 43.642567, -79.387139);
        assert!((e - 630_084.300_834).abs() < 1e-3 && (n - 4_833_438.585_674).abs() < 1e-3);
        let z = Zone::of(-33.9249, 18.4241);
        assert_eq!((z.number, z.north), (34, false));
        let (e, n) = forward(z, -33.9249, 18.4241);
        assert!(
            (e - 261_881.598_524).abs() < 1e-3 && (n - 6_243_182.354_518).abs() < 1e-3,
            "{e} {n}"
        );
    }

    /// Lanelet2's INTERACTION convention: origin (0, 0), zone 31N, so a point near 0°E lies about
    /// 333 km west of the central meridian and is still projected in zone 31 relative to the
    /// origin: x grows east, y north, and points south/west of the origin are negative.
    #[test]
    fn local_coordinates_relative_to_the_origin() {
        let p = LocalProjector::new(0.0, 0.0);
        assert_eq!(p.zone().number, 31);
        let (x, y) = p.to_local(0.0, 0.0);
        assert!(x.abs() < 1e-9 && y.abs() < 1e-9);
        // node 2 of INTERACTION's TestScenarioForScripts.osm: (101.0, 1.0) in lanelet2
        let (x, y) = p.to_local(0.00000903484, 0.00090640957);
        assert!(
            (x - 101.0).abs() < 1e-3 && (y - 1.0).abs() < 1e-3,
            "{x} {y}"
        );
        let (x, y) = p.to_local(-0.001, -0.001);
        assert!(x < -100.0 && y < -100.0);
    }

    proptest! {
        #[test]
        fn inverse_undoes_forward(lat in -80.0f64..84.0, dlon in -3.5f64..3.5, zone in 1u8..=60) {
            let z = Zone { number: zone, north: lat >= 0.0 };
            let lon = normalize_lon(z.central_meridian() + dlon);
            let (e, n) = forward(z, lat, lon);
            let (lat2, lon2) = inverse(z, e, n);
            prop_assert!((lat2 - lat).abs() < 1e-9, "lat {} -> {}", lat, lat2);
            prop_assert!(normalize_lon(lon2 - lon).abs() < 1e-9, "lon {} -> {}", lon, lon2);
        }

        #[test]
        fn local_round_trip(x in -5000.0f64..5000.0, y in -5000.0f64..5000.0,
                            olat in -60.0f64..60.0, olon in -179.0f64..179.0) {
            let p = LocalProjector::new(olat, olon);
            let (lat, lon) = p.to_geo(x, y);
            let (x2, y2) = p.to_local(lat, lon);
            prop_assert!((x2 - x).abs() < 1e-6 && (y2 - y).abs() < 1e-6);
        }
    }
}
