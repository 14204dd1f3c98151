//! OSM-XML as Lanelet2 writes it: nodes (lat/lon, or x/y in `.osm_xy` copies), ways (node
//! lists with tags) and relations (typed members with roles, tags), each with the line and
//! column of its element for error messages.

use std::collections::BTreeMap;

use rulesim_mapkit::{ImportError, Pos, pos_of, xml_document};

use crate::utm::LocalProjector;

/// A node in local metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    /// East (m).
    pub x: f64,
    /// North (m).
    pub y: f64,
    /// The element's position.
    pub at: Pos,
}

/// A way: its nodes in stored order and its tags.
#[derive(Debug, Clone, PartialEq)]
pub struct Way {
    /// Node ids in stored order.
    pub nodes: Vec<i64>,
    /// Tags.
    pub tags: BTreeMap<String, String>,
    /// The element's position.
    pub at: Pos,
}

/// A relation member.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// `node`, `way` or `relation`.
    pub kind: String,
    /// The referenced id.
    pub id: i64,
    /// The member's role.
    pub role: String,
}

/// A relation.
#[derive(Debug, Clone, PartialEq)]
pub struct Relation {
    /// Id.
    pub id: i64,
    /// Members in file order.
    pub members: Vec<Member>,
    /// Tags.
    pub tags: BTreeMap<String, String>,
    /// The element's position.
    pub at: Pos,
}

/// A parsed OSM file, nodes projected.
#[derive(Debug, Clone, Default)]
pub struct Osm {
    /// Nodes by id.
    pub nodes: BTreeMap<i64, Node>,
    /// Ways by id.
    pub ways: BTreeMap<i64, Way>,
    /// Relations in file order.
    pub relations: Vec<Relation>,
    /// True if at least one node carried lat/lon (projected), false if all carried x/y.
    pub geographic: bool,
}

fn attr_f64(
    file: &str,
    e: roxmltree::Node,
    at: Pos,
    what: &str,
    name: &str,
) -> Result<Option<f64>, ImportError> {
    let Some(v) = e.attribute(name) else {
        return Ok(None);
    };
    match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(Some(x)),
        _ => Err(ImportError::element(
            file,
            at,
            what,
            format!("attribute {name}=\"{v}\": expected a finite number"),
        )),
    }
}

fn id_of(file: &str, e: roxmltree::Node, at: Pos, tag: &str) -> Result<i64, ImportError> {
    let v = e.attribute("id").ok_or_else(|| {
        ImportError::element(file, at, tag, "expected an attribute id=\"...\"".into())
    })?;
    v.trim().parse::<i64>().map_err(|_| {
        ImportError::element(
            file,
            at,
            tag,
            format!("attribute id=\"{v}\": expected an integer"),
        )
    })
}

fn tags_of(e: roxmltree::Node) -> BTreeMap<String, String> {
    e.children()
        .filter(|c| c.has_tag_name("tag"))
        .filter_map(|t| Some((t.attribute("k")?.to_string(), t.attribute("v")?.to_string())))
        .collect()
}

/// Parses an OSM-XML text; lat/lon nodes are projected with `proj`.
pub fn parse(file: &str, text: &str, proj: &LocalProjector) -> Result<Osm, ImportError> {
    let doc = xml_document(file, text)?;
    let pos = |n: roxmltree::Node| pos_of(&doc, n);
    let root = doc.root_element();
    if !root.has_tag_name("osm") {
        return Err(ImportError::element(
            file,
            pos(root),
            &format!("<{}>", root.tag_name().name()),
            "expected the root element <osm> of an OSM-XML (Lanelet2) file".into(),
        ));
    }
    let mut osm = Osm::default();
    for e in root.children().filter(|c| c.is_element()) {
        let at = pos(e);
        match e.tag_name().name() {
            "node" => {
                let id = id_of(file, e, at, "node")?;
                let what = format!("node {id}");
                let lat = attr_f64(file, e, at, &what, "lat")?;
                let lon = attr_f64(file, e, at, &what, "lon")?;
                let (x, y) = match (lat, lon) {
                    (Some(lat), Some(lon)) => {
                        if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
                            return Err(ImportError::element(
                                file,
                                at,
                                &what,
                                format!(
                                    "lat {lat}, lon {lon}: expected degrees in [-90, 90] and [-180, 180]"
                                ),
                            ));
                        }
                        osm.geographic = true;
                        proj.to_local(lat, lon)
                    }
                    _ => {
                        let x = attr_f64(file, e, at, &what, "x")?;
                        let y = attr_f64(file, e, at, &what, "y")?;
                        match (x, y) {
                            (Some(x), Some(y)) => (x, y),
                            _ => {
                                return Err(ImportError::element(
                                    file,
                                    at,
                                    &what,
                                    "expected attributes lat and lon (or x and y in an .osm_xy file)"
                                        .into(),
                                ));
                            }
                        }
                    }
                };
                if osm.nodes.insert(id, Node { x, y, at }).is_some() {
                    return Err(ImportError::element(
                        file,
                        at,
                        &what,
                        "appears twice".into(),
                    ));
                }
            }
            "way" => {
                let id = id_of(file, e, at, "way")?;
                let mut nodes = Vec::new();
                for nd in e.children().filter(|c| c.has_tag_name("nd")) {
                    let r = nd
                        .attribute("ref")
                        .and_then(|r| r.trim().parse::<i64>().ok());
                    let Some(r) = r else {
                        return Err(ImportError::element(
                            file,
                            pos(nd),
                            &format!("way {id}"),
                            "<nd>: expected an integer attribute ref".into(),
                        ));
                    };
                    nodes.push(r);
                }
                let way = Way {
                    nodes,
                    tags: tags_of(e),
                    at,
                };
                if osm.ways.insert(id, way).is_some() {
                    return Err(ImportError::element(
                        file,
                        at,
                        &format!("way {id}"),
                        "appears twice".into(),
                    ));
                }
            }
            "relation" => {
                let id = id_of(file, e, at, "relation")?;
                let mut members = Vec::new();
                for m in e.children().filter(|c| c.has_tag_name("member")) {
                    let r = m
                        .attribute("ref")
                        .and_then(|r| r.trim().parse::<i64>().ok());
                    let (Some(r), Some(kind)) = (r, m.attribute("type")) else {
                        return Err(ImportError::element(
                            file,
                            pos(m),
                            &format!("relation {id}"),
                            "<member>: expected attributes type and an integer ref".into(),
                        ));
                    };
                    members.push(Member {
                        kind: kind.to_string(),
                        id: r,
                        role: m.attribute("role").unwrap_or("").to_string(),
                    });
                }
                osm.relations.push(Relation {
                    id,
                    members,
                    tags: tags_of(e),
                    at,
                });
            }
            _ => {} // bounds, changesets and the like carry nothing for the road
        }
    }
    Ok(osm)
}
