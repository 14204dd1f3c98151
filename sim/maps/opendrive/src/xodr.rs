//! OpenDRIVE XML as read: the header offset, roads with their links, plan view geometries, lane
//! offsets, lane sections and lanes (type, width records, links, road marks' lane-change
//! permissions), each with the line and column of its element. Checks what the conversion
//! relies on: numbers, required attributes, positive lengths, ordered records, consecutive
//! lane ids.

use rulesim_mapkit::{Pos, pos_of, xml_document};

use crate::ImportError;

/// The header's `<offset>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offset {
    /// Inertial x offset (m).
    pub x: f64,
    /// Inertial y offset (m).
    pub y: f64,
    /// Heading offset (rad).
    pub hdg: f64,
}

/// Where a road link leads.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadLink {
    /// `road` or `junction`.
    pub element_type: String,
    /// The linked element's id.
    pub element_id: String,
    /// For roads: true if the link reaches the other road's start (`contactPoint="start"`).
    pub at_start: bool,
    /// The element's position.
    pub at: Pos,
}

/// A cubic polynomial record: `a + b ds + c ds² + d ds³` from `s` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cubic {
    /// Where it starts (road s for `laneOffset`, section-relative `sOffset` for `width`).
    pub s: f64,
    /// Coefficients.
    pub a: f64,
    /// Coefficients.
    pub b: f64,
    /// Coefficients.
    pub c: f64,
    /// Coefficients.
    pub d: f64,
}

impl Cubic {
    /// The value at `ds` from the record's start.
    pub fn at(&self, ds: f64) -> f64 {
        self.a + ds * (self.b + ds * (self.c + ds * self.d))
    }
}

/// The value of the record of `records` (ordered by `s`) in force at `s`: the last one
/// starting at or before it (the first before all of them); 0 without records.
pub fn piecewise(records: &[Cubic], s: f64) -> f64 {
    let i = records.partition_point(|r| r.s <= s + 1e-9);
    match records.get(i.saturating_sub(1)) {
        Some(r) => r.at(s - r.s),
        None => 0.0,
    }
}

/// A plan view geometry kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A straight line.
    Line,
    /// Constant curvature (1/m, positive: turning left).
    Arc {
        /// Curvature.
        curvature: f64,
    },
    /// A clothoid: curvature linear in s from `start` to `end`.
    Spiral {
        /// Curvature at the start.
        start: f64,
        /// Curvature at the end.
        end: f64,
    },
    /// `v = a + b u + c u² + d u³` in the geometry's local frame.
    Poly3 {
        /// Coefficients.
        a: f64,
        /// Coefficients.
        b: f64,
        /// Coefficients.
        c: f64,
        /// Coefficients.
        d: f64,
    },
    /// `u(p)`, `v(p)` cubic in `p`.
    ParamPoly3 {
        /// `u` coefficients a, b, c, d.
        u: [f64; 4],
        /// `v` coefficients a, b, c, d.
        v: [f64; 4],
        /// `pRange="normalized"`: p runs over [0, 1]; else over [0, length].
        normalized: bool,
    },
}

/// One `<geometry>` of a plan view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Start along the reference line.
    pub s: f64,
    /// Start point.
    pub x: f64,
    /// Start point.
    pub y: f64,
    /// Start heading (rad).
    pub hdg: f64,
    /// Length along the reference line (> 0).
    pub length: f64,
    /// What it is.
    pub kind: Kind,
    /// The element's position.
    pub at: Pos,
}

/// Whether a road mark lets vehicles cross it (`laneChange`, default `both`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaneChange {
    /// To higher and lower lane ids.
    Both,
    /// Only to higher lane ids.
    Increase,
    /// Only to lower lane ids.
    Decrease,
    /// Never.
    None,
}

/// One `<lane>` of a lane section (not the centre lane).
#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    /// Its id (negative: right of the reference line, positive: left).
    pub id: i32,
    /// Its `type` (`driving`, `shoulder`, `border`, ...).
    pub kind: String,
    /// Width records (`s` = `sOffset` from the section start), ordered.
    pub widths: Vec<Cubic>,
    /// Lane link predecessor id and where it stands.
    pub predecessor: Option<(i32, Pos)>,
    /// Lane link successor id and where it stands.
    pub successor: Option<(i32, Pos)>,
    /// The lane-change permissions of its road marks (its outer border), in file order.
    pub marks: Vec<LaneChange>,
    /// The element's position.
    pub at: Pos,
}

/// One `<laneSection>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Start along the reference line.
    pub s: f64,
    /// Left lanes, ids 1, 2, ... in that order.
    pub left: Vec<Lane>,
    /// Right lanes, ids -1, -2, ... in that order.
    pub right: Vec<Lane>,
    /// The element's position.
    pub at: Pos,
}

impl Section {
    /// The lane with this id.
    pub fn lane(&self, id: i32) -> Option<&Lane> {
        let side = if id > 0 { &self.left } else { &self.right };
        side.get(usize::try_from(id.unsigned_abs()).ok()?.checked_sub(1)?)
    }
}

/// One `<road>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    /// Its id.
    pub id: String,
    /// Its length along the reference line (> 0).
    pub length: f64,
    /// Road link predecessor.
    pub predecessor: Option<RoadLink>,
    /// Road link successor.
    pub successor: Option<RoadLink>,
    /// The plan view, ordered by s.
    pub geometries: Vec<Geometry>,
    /// `laneOffset` records (`s` along the road), ordered.
    pub lane_offsets: Vec<Cubic>,
    /// Lane sections, ordered by s.
    pub sections: Vec<Section>,
    /// The first `<type><speed max>` of the road (m/s), if any.
    pub speed_mps: Option<f64>,
    /// The element's position.
    pub at: Pos,
}

impl Road {
    /// Where section `k` ends.
    pub fn section_end(&self, k: usize) -> f64 {
        self.sections.get(k + 1).map_or(self.length, |n| n.s)
    }
}

/// A parsed OpenDRIVE file.
#[derive(Debug, Clone, PartialEq)]
pub struct Xodr {
    /// The header's offset, if it has one.
    pub offset: Option<Offset>,
    /// Roads in file order.
    pub roads: Vec<Road>,
    /// Junctions in the file (not imported).
    pub junctions: usize,
}

/// How far consecutive records may overlap or leave a gap, and a geometry run past its road
/// (m): RoadRunner writes them to 1e-12, others round to a millimetre.
const S_SLACK_M: f64 = 1e-3;

struct Reader<'a, 'd> {
    file: &'a str,
    doc: &'d roxmltree::Document<'d>,
}

impl<'d> Reader<'_, 'd> {
    fn pos(&self, n: roxmltree::Node) -> Pos {
        pos_of(self.doc, n)
    }

    fn err(&self, n: roxmltree::Node, what: &str, message: String) -> ImportError {
        ImportError::element(self.file, self.pos(n), what, message)
    }

    fn str_attr<'n>(
        &self,
        n: roxmltree::Node<'n, 'd>,
        what: &str,
        name: &str,
    ) -> Result<&'n str, ImportError> {
        n.attribute(name).ok_or_else(|| {
            self.err(
                n,
                what,
                format!(
                    "<{}>: expected an attribute {name}=\"...\"",
                    n.tag_name().name()
                ),
            )
        })
    }

    /// An attribute parsed as `T` and accepted by `ok`, else an error saying it must be
    /// `expected`.
    fn parsed<T: std::str::FromStr>(
        &self,
        n: roxmltree::Node,
        what: &str,
        name: &str,
        expected: &str,
        ok: impl Fn(&T) -> bool,
    ) -> Result<T, ImportError> {
        let v = self.str_attr(n, what, name)?;
        match v.trim().parse::<T>() {
            Ok(x) if ok(&x) => Ok(x),
            _ => Err(self.err(
                n,
                what,
                format!(
                    "<{}>: attribute {name}=\"{v}\": expected {expected}",
                    n.tag_name().name()
                ),
            )),
        }
    }

    fn num(&self, n: roxmltree::Node, what: &str, name: &str) -> Result<f64, ImportError> {
        self.parsed(n, what, name, "a finite number", |x: &f64| x.is_finite())
    }

    fn int(&self, n: roxmltree::Node, what: &str, name: &str) -> Result<i32, ImportError> {
        self.parsed(n, what, name, "an integer", |_: &i32| true)
    }

    fn cubic(
        &self,
        n: roxmltree::Node,
        what: &str,
        s_name: &str,
        min_s: f64,
    ) -> Result<Cubic, ImportError> {
        let c = Cubic {
            s: self.num(n, what, s_name)?,
            a: self.num(n, what, "a")?,
            b: self.num(n, what, "b")?,
            c: self.num(n, what, "c")?,
            d: self.num(n, what, "d")?,
        };
        if c.s < min_s - S_SLACK_M {
            return Err(self.err(
                n,
                what,
                format!(
                    "<{}>: {s_name} = {} comes before the record in force there (from {min_s}); records must be ordered",
                    n.tag_name().name(),
                    c.s
                ),
            ));
        }
        Ok(c)
    }

    fn children<'n>(
        &self,
        n: roxmltree::Node<'n, 'd>,
        tag: &'static str,
    ) -> impl Iterator<Item = roxmltree::Node<'n, 'd>> + use<'n, 'd> {
        n.children().filter(move |c| c.has_tag_name(tag))
    }

    fn child<'n>(
        &self,
        n: roxmltree::Node<'n, 'd>,
        what: &str,
        tag: &'static str,
    ) -> Result<roxmltree::Node<'n, 'd>, ImportError> {
        self.children(n, tag).next().ok_or_else(|| {
            self.err(
                n,
                what,
                format!("expected a <{tag}> in <{}>", n.tag_name().name()),
            )
        })
    }

    fn road_link(
        &self,
        n: roxmltree::Node,
        what: &str,
        road_id: &str,
    ) -> Result<RoadLink, ImportError> {
        let what = format!("{what} ({} of road {road_id})", n.tag_name().name());
        let element_type = self.str_attr(n, &what, "elementType")?.to_string();
        let element_id = self.str_attr(n, &what, "elementId")?.to_string();
        let at_start = match element_type.as_str() {
            "road" => match self.str_attr(n, &what, "contactPoint")? {
                "start" => true,
                "end" => false,
                other => {
                    return Err(self.err(
                        n,
                        &what,
                        format!("contactPoint=\"{other}\": expected \"start\" or \"end\""),
                    ));
                }
            },
            "junction" => false,
            other => {
                return Err(self.err(
                    n,
                    &what,
                    format!("elementType=\"{other}\": expected \"road\" or \"junction\""),
                ));
            }
        };
        Ok(RoadLink {
            element_type,
            element_id,
            at_start,
            at: self.pos(n),
        })
    }

    fn geometry(&self, g: roxmltree::Node, what: &str) -> Result<Geometry, ImportError> {
        let s = self.num(g, what, "s")?;
        let x = self.num(g, what, "x")?;
        let y = self.num(g, what, "y")?;
        let hdg = self.num(g, what, "hdg")?;
        let length = self.num(g, what, "length")?;
        if length <= 0.0 {
            return Err(self.err(
                g,
                what,
                format!("<geometry>: length = {length}: expected a length > 0"),
            ));
        }
        let kinds: Vec<roxmltree::Node> = g.children().filter(|c| c.is_element()).collect();
        let [k] = kinds.as_slice() else {
            return Err(self.err(
                g,
                what,
                format!(
                    "<geometry>: expected exactly one of <line>, <arc>, <spiral>, <poly3>, <paramPoly3>, found {}",
                    kinds.len()
                ),
            ));
        };
        let kind = match k.tag_name().name() {
            "line" => Kind::Line,
            "arc" => Kind::Arc {
                curvature: self.num(*k, what, "curvature")?,
            },
            "spiral" => Kind::Spiral {
                start: self.num(*k, what, "curvStart")?,
                end: self.num(*k, what, "curvEnd")?,
            },
            "poly3" => Kind::Poly3 {
                a: self.num(*k, what, "a")?,
                b: self.num(*k, what, "b")?,
                c: self.num(*k, what, "c")?,
                d: self.num(*k, what, "d")?,
            },
            "paramPoly3" => {
                let mut u = [0.0; 4];
                let mut v = [0.0; 4];
                for (i, c) in ["a", "b", "c", "d"].into_iter().enumerate() {
                    u[i] = self.num(*k, what, &format!("{c}U"))?;
                    v[i] = self.num(*k, what, &format!("{c}V"))?;
                }
                let normalized = match k.attribute("pRange").unwrap_or("normalized") {
                    "normalized" => true,
                    "arcLength" => false,
                    other => {
                        return Err(self.err(
                            *k,
                            what,
                            format!(
                                "<paramPoly3>: pRange=\"{other}\": expected \"arcLength\" or \"normalized\""
                            ),
                        ));
                    }
                };
                Kind::ParamPoly3 { u, v, normalized }
            }
            other => {
                return Err(self.err(
                    *k,
                    what,
                    format!(
                        "unknown geometry kind <{other}>: expected <line>, <arc>, <spiral>, <poly3> or <paramPoly3>"
                    ),
                ));
            }
        };
        Ok(Geometry {
            s,
            x,
            y,
            hdg,
            length,
            kind,
            at: self.pos(g),
        })
    }

    fn lane(&self, l: roxmltree::Node, road_id: &str) -> Result<Lane, ImportError> {
        let id0 = self.int(l, &format!("road {road_id} lane"), "id")?;
        let what = format!("road {road_id} lane {id0}");
        let kind = self.str_attr(l, &what, "type")?.to_string();
        if let Some(b) = self.children(l, "border").next() {
            return Err(self.err(
                b,
                &what,
                "<border> records are not supported: give the lane's <width> records".into(),
            ));
        }
        let mut widths: Vec<Cubic> = Vec::new();
        for w in self.children(l, "width") {
            let min = widths.last().map_or(0.0, |p| p.s);
            widths.push(self.cubic(w, &what, "sOffset", min)?);
        }
        let mut predecessor = None;
        let mut successor = None;
        if let Some(link) = self.children(l, "link").next() {
            for (tag, slot) in [
                ("predecessor", &mut predecessor),
                ("successor", &mut successor),
            ] {
                if let Some(p) = link.children().find(|c| c.has_tag_name(tag)) {
                    *slot = Some((self.int(p, &what, "id")?, self.pos(p)));
                }
            }
        }
        let mut marks = Vec::new();
        for m in self.children(l, "roadMark") {
            marks.push(match m.attribute("laneChange").unwrap_or("both") {
                "both" => LaneChange::Both,
                "increase" => LaneChange::Increase,
                "decrease" => LaneChange::Decrease,
                "none" => LaneChange::None,
                other => {
                    return Err(self.err(
                        m,
                        &what,
                        format!(
                            "<roadMark>: laneChange=\"{other}\": expected both, increase, decrease or none"
                        ),
                    ));
                }
            });
        }
        Ok(Lane {
            id: id0,
            kind,
            widths,
            predecessor,
            successor,
            marks,
            at: self.pos(l),
        })
    }

    fn section(&self, sec: roxmltree::Node, road_id: &str) -> Result<Section, ImportError> {
        let what = format!("road {road_id} laneSection");
        let s = self.num(sec, &what, "s")?;
        let mut out = Section {
            s,
            left: Vec::new(),
            right: Vec::new(),
            at: self.pos(sec),
        };
        for (side, sign) in [("left", 1), ("right", -1)] {
            let Some(group) = self.children(sec, side).next() else {
                continue;
            };
            let mut lanes = Vec::new();
            for l in self.children(group, "lane") {
                let lane = self.lane(l, road_id)?;
                if lane.id.signum() != sign {
                    return Err(self.err(
                        l,
                        &format!("road {road_id} lane {}", lane.id),
                        format!(
                            "a lane in <{side}> must have a {} id",
                            if sign > 0 { "positive" } else { "negative" }
                        ),
                    ));
                }
                lanes.push(lane);
            }
            lanes.sort_by_key(|l| l.id.unsigned_abs());
            for (k, l) in lanes.iter().enumerate() {
                if usize::try_from(l.id.unsigned_abs()).ok() != Some(k + 1) {
                    return Err(ImportError::element(
                        self.file,
                        l.at,
                        &format!("road {road_id} lane {}", l.id),
                        format!(
                            "the lanes in <{side}> must be numbered {}1, {}2, ... without gaps or repeats",
                            if sign > 0 { "" } else { "-" },
                            if sign > 0 { "" } else { "-" }
                        ),
                    ));
                }
            }
            if sign > 0 {
                out.left = lanes;
            } else {
                out.right = lanes;
            }
        }
        Ok(out)
    }

    fn road(&self, r: roxmltree::Node) -> Result<Road, ImportError> {
        let id = self.str_attr(r, "road", "id")?.to_string();
        let what = format!("road {id}");
        let length = self.num(r, &what, "length")?;
        if length <= 0.0 {
            return Err(self.err(
                r,
                &what,
                format!("length = {length}: expected a length > 0"),
            ));
        }
        let (mut predecessor, mut successor) = (None, None);
        if let Some(link) = self.children(r, "link").next() {
            if let Some(p) = self.children(link, "predecessor").next() {
                predecessor = Some(self.road_link(p, &what, &id)?);
            }
            if let Some(p) = self.children(link, "successor").next() {
                successor = Some(self.road_link(p, &what, &id)?);
            }
        }
        let plan = self.child(r, &what, "planView")?;
        let mut geometries: Vec<Geometry> = Vec::new();
        for g in self.children(plan, "geometry") {
            let geo = self.geometry(g, &format!("{what} geometry"))?;
            let expect = geometries.last().map_or(0.0, |p| p.s + p.length);
            if (geo.s - expect).abs() > S_SLACK_M {
                return Err(self.err(
                    g,
                    &format!("{what} geometry"),
                    format!(
                        "s = {}: expected the geometry to start where the previous one ends (s = {expect})",
                        geo.s
                    ),
                ));
            }
            geometries.push(geo);
        }
        let Some(last) = geometries.last() else {
            return Err(self.err(plan, &what, "the plan view has no <geometry>".into()));
        };
        if (last.s + last.length - length).abs() > 0.01 {
            return Err(self.err(
                r,
                &what,
                format!(
                    "length = {length}, but its geometries end at s = {}",
                    last.s + last.length
                ),
            ));
        }
        let lanes = self.child(r, &what, "lanes")?;
        let mut lane_offsets: Vec<Cubic> = Vec::new();
        for o in self.children(lanes, "laneOffset") {
            let min = lane_offsets.last().map_or(0.0, |p| p.s);
            lane_offsets.push(self.cubic(o, &format!("{what} laneOffset"), "s", min)?);
        }
        let mut sections: Vec<Section> = Vec::new();
        for sec in self.children(lanes, "laneSection") {
            let section = self.section(sec, &id)?;
            if let Some(prev) = sections.last()
                && section.s <= prev.s + S_SLACK_M
            {
                return Err(self.err(
                    sec,
                    &format!("{what} laneSection"),
                    format!(
                        "s = {}: lane sections must start at increasing s (the previous one at {})",
                        section.s, prev.s
                    ),
                ));
            }
            if section.s >= length - S_SLACK_M {
                return Err(self.err(
                    sec,
                    &format!("{what} laneSection"),
                    format!(
                        "s = {}: starts at or beyond the road's end ({length})",
                        section.s
                    ),
                ));
            }
            sections.push(section);
        }
        if sections.is_empty() {
            return Err(self.err(lanes, &what, "<lanes> has no <laneSection>".into()));
        }
        if sections[0].s.abs() > S_SLACK_M {
            return Err(ImportError::element(
                self.file,
                sections[0].at,
                &format!("{what} laneSection"),
                format!(
                    "s = {}: the first lane section must start at 0",
                    sections[0].s
                ),
            ));
        }
        let mut speed_mps = None;
        for t in self.children(r, "type") {
            if let Some(sp) = self.children(t, "speed").next() {
                let max = self.str_attr(sp, &what, "max")?;
                if matches!(max, "no limit" | "undefined") {
                    continue;
                }
                let v = self.num(sp, &what, "max")?;
                let factor = match sp.attribute("unit").unwrap_or("m/s") {
                    "m/s" => 1.0,
                    "km/h" => 1.0 / 3.6,
                    "mph" => 0.447_04,
                    other => {
                        return Err(self.err(
                            sp,
                            &what,
                            format!("<speed>: unit=\"{other}\": expected m/s, km/h or mph"),
                        ));
                    }
                };
                if v <= 0.0 {
                    return Err(self.err(
                        sp,
                        &what,
                        format!("<speed>: max = {v}: expected a speed > 0"),
                    ));
                }
                speed_mps = Some(v * factor);
                break;
            }
        }
        Ok(Road {
            id,
            length,
            predecessor,
            successor,
            geometries,
            lane_offsets,
            sections,
            speed_mps,
            at: self.pos(r),
        })
    }
}

/// Parses an OpenDRIVE text (`file` names it in messages).
pub fn parse(file: &str, text: &str) -> Result<Xodr, ImportError> {
    let doc = xml_document(file, text)?;
    let rd = Reader { file, doc: &doc };
    let root = doc.root_element();
    if !root.has_tag_name("OpenDRIVE") {
        return Err(rd.err(
            root,
            &format!("<{}>", root.tag_name().name()),
            "expected the root element <OpenDRIVE> of an OpenDRIVE file".into(),
        ));
    }
    let mut offset = None;
    if let Some(h) = rd.children(root, "header").next()
        && let Some(o) = rd.children(h, "offset").next()
    {
        offset = Some(Offset {
            x: rd.num(o, "header offset", "x")?,
            y: rd.num(o, "header offset", "y")?,
            hdg: rd.num(o, "header offset", "hdg")?,
        });
    }
    let mut roads: Vec<Road> = Vec::new();
    for r in rd.children(root, "road") {
        let road = rd.road(r)?;
        if roads.iter().any(|o| o.id == road.id) {
            return Err(rd.err(r, &format!("road {}", road.id), "appears twice".into()));
        }
        roads.push(road);
    }
    if roads.is_empty() {
        return Err(ImportError::Map {
            file: file.to_string(),
            message: "the file has no <road>".into(),
        });
    }
    Ok(Xodr {
        offset,
        roads,
        junctions: rd.children(root, "junction").count(),
    })
}
