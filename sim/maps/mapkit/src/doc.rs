//! The map writer: an imported map as the rulesim map file's text.

use rulesim_schemas::map::{LaneSpec, MapSource};
use serde::Serialize;

/// The imported map, as written to the rulesim map file.
#[derive(Debug, Clone, Serialize)]
pub struct MapDoc {
    /// `rulesim-map`.
    pub format: &'static str,
    /// 1.
    pub version: u32,
    /// The map's name.
    pub name: String,
    /// Speed limit (m/s).
    pub speed_limit_mps: f64,
    /// Where the map came from.
    pub source: MapSource,
    /// The union of the lanelets.
    pub drivable_area: Vec<[f64; 2]>,
    /// Where the ending lane meets the continuing one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub merge_point: Option<[f64; 2]>,
    /// One lane per lanelet.
    pub lanes: Vec<LaneSpec>,
}

impl MapDoc {
    /// The file's text: serialised by serde, `source` as a table and `lanes` as an array of
    /// tables with a blank line before each, point lists one point per line.
    pub fn to_toml(&self) -> Result<String, toml_edit::ser::Error> {
        use toml_edit::{ArrayOfTables, Item, Value};
        fn one_per_line(v: &mut Value) {
            if let Value::Array(a) = v
                && a.iter().all(|x| x.is_array())
                && a.len() > 2
            {
                for x in a.iter_mut() {
                    x.decor_mut().set_prefix("\n    ");
                }
                a.set_trailing("\n");
                a.set_trailing_comma(true);
            }
        }
        let mut doc = toml_edit::ser::to_document(self)?;
        if let Some(Item::Value(v)) = doc.get_mut("drivable_area") {
            one_per_line(v);
        }
        if let Some(Item::Value(Value::InlineTable(src))) = doc.get_mut("source") {
            let mut t = std::mem::take(src).into_table();
            t.decor_mut().set_prefix("\n");
            doc.insert("source", Item::Table(t));
        }
        if let Some(Item::Value(Value::Array(lanes))) = doc.get_mut("lanes") {
            let mut tables = ArrayOfTables::new();
            for l in std::mem::take(lanes).into_iter() {
                if let Value::InlineTable(l) = l {
                    let mut t = l.into_table();
                    t.decor_mut().set_prefix("\n");
                    if let Some(Item::Value(v)) = t.get_mut("centerline") {
                        one_per_line(v);
                    }
                    tables.push(t);
                }
            }
            doc.insert("lanes", Item::ArrayOfTables(tables));
        }
        Ok(doc.to_string())
    }
}
