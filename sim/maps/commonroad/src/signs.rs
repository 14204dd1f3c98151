//! Per-lanelet speed limits from traffic signs, as commonroad-io's `TrafficSignInterpreter`
//! reads them (`speed_limit`: the least first value of the max-speed elements of the signs a
//! lanelet references): the max-speed sign is `274` in every country (commonroad-io's reader
//! maps it so) and the country's own id (`R2-1` in the USA, from commonroad-io's
//! `TrafficSignID<Country>` tables); 2018b files give a lanelet's `speedLimit` directly. Values
//! are in m/s, as CommonRoad specifies; a value written with a unit (`80kmh`, as the INTERACTION
//! conversions have it, `km/h`, `mph`, `m/s`) is read in that unit.

use rulesim_mapkit::ImportError;

use crate::read::CommonRoad;

/// The max-speed sign ids besides `274`, by country (commonroad-io 2024.3,
/// `commonroad/scenario/traffic_sign.py`).
const MAX_SPEED: [(&str, &str); 9] = [
    ("USA", "R2-1"),
    ("PRI", "R2-1"),
    ("ESP", "r301"),
    ("RUS", "3.24"),
    ("ARG", "R15"),
    ("BEL", "C43"),
    ("FRA", "B14"),
    ("GRC", "Ρ-32"),
    ("HRV", "B31"),
];

/// Whether a sign id is the max-speed sign in `country`.
pub fn is_max_speed(country: &str, sign_id: &str) -> bool {
    sign_id == "274"
        || MAX_SPEED
            .iter()
            .any(|(c, s)| *c == country && *s == sign_id)
}

/// A speed value (m/s) of a sign's text: a number in m/s, or a number with a unit.
pub fn speed_value(text: &str) -> Option<f64> {
    let t = text.trim();
    let split = t
        .find(|c: char| {
            !(c.is_ascii_digit() || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E')
        })
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num.trim().parse().ok()?;
    let factor = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "m/s" | "mps" => 1.0,
        "kmh" | "km/h" | "kph" => 1.0 / 3.6,
        "mph" => 0.44704,
        _ => return None,
    };
    let v = v * factor;
    (v.is_finite() && v > 0.0).then_some(v)
}

/// The speed limit (m/s) of every lanelet of the file, in file order (`None`: no sign limits
/// it). A max-speed sign without a usable value is an error naming the sign and its line.
pub fn speed_limits(file: &str, cr: &CommonRoad) -> Result<Vec<Option<f64>>, ImportError> {
    let country = cr.country();
    let mut sign_limit: Vec<Option<f64>> = Vec::with_capacity(cr.signs.len());
    for s in &cr.signs {
        let mut limit: Option<f64> = None;
        for e in s
            .elements
            .iter()
            .filter(|e| is_max_speed(country, &e.sign_id))
        {
            let Some(text) = e.values.first() else {
                return Err(ImportError::element(
                    file,
                    s.at,
                    &format!("trafficSign {}", s.id),
                    format!(
                        "max-speed element {}: expected an <additionalValue> with the limit (m/s)",
                        e.sign_id
                    ),
                ));
            };
            let Some(v) = speed_value(text) else {
                return Err(ImportError::element(
                    file,
                    s.at,
                    &format!("trafficSign {}", s.id),
                    format!(
                        "max-speed element {}: <additionalValue>{text}</additionalValue>: expected a speed > 0 in m/s (or with a unit: km/h, kmh, mph)",
                        e.sign_id
                    ),
                ));
            };
            limit = Some(limit.map_or(v, |l: f64| l.min(v)));
        }
        sign_limit.push(limit);
    }
    Ok(cr
        .lanelets
        .iter()
        .map(|l| {
            l.signs
                .iter()
                .filter_map(|r| cr.signs.iter().position(|s| s.id == *r))
                .filter_map(|k| sign_limit[k])
                .chain(l.speed_limit.filter(|v| *v > 0.0))
                .min_by(f64::total_cmp)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_values_with_and_without_units() {
        assert_eq!(speed_value("22.22"), Some(22.22));
        assert!((speed_value("80kmh").unwrap() - 22.222_222).abs() < 1e-5);
        assert!((speed_value(" 50 km/h").unwrap() - 13.888_889).abs() < 1e-5);
        assert!((speed_value("65mph").unwrap() - 29.0576).abs() < 1e-4);
        assert_eq!(speed_value("fast"), None);
        assert_eq!(speed_value("-3"), None);
        assert_eq!(speed_value("12 furlongs"), None);
    }

    #[test]
    fn max_speed_signs_by_country() {
        assert!(is_max_speed("DEU", "274") && is_max_speed("USA", "274"));
        assert!(is_max_speed("USA", "R2-1") && !is_max_speed("DEU", "R2-1"));
        assert!(!is_max_speed("DEU", "267"));
    }
}
