//! CommonRoad XML as commonroad-io 2024.3 reads it (`commonroad/common/reader/file_reader_xml.py`),
//! formats 2018b and 2020a, into plain data with every element's position: the header, the
//! lanelets (bounds with their line markings, predecessors, successors, adjacency with the
//! driving direction, types, users, traffic sign references, 2018b's `speedLimit`), the traffic
//! signs and the obstacles (2018b: `<obstacle>` with a `<role>`; 2020a: `<dynamicObstacle>` and
//! `<staticObstacle>`) with their shapes and states. Every missing element or attribute and every
//! value that is not a number is an error naming the element (`lanelet 12`, `dynamicObstacle
//! 373 state at time 4`) and its line; nothing here panics on any input.

use rulesim_mapkit::{ImportError, Pos, pos_of, xml_document};
use rulesim_world::map::Vec2;

/// The CommonRoad versions this reader knows (as commonroad-io 2024.3's
/// `SUPPORTED_COMMONROAD_VERSIONS`, the two the fixtures come in).
pub const VERSIONS: [&str; 2] = ["2018b", "2020a"];

/// One bound of a lanelet.
#[derive(Debug, Clone, PartialEq)]
pub struct Bound {
    /// Its points, in the lanelet's driving direction.
    pub pts: Vec<Vec2>,
    /// Its `lineMarking`, if it has one (`dashed`, `solid`, `broad_solid`, ...).
    pub marking: Option<String>,
    /// Where it starts in the file.
    pub at: Pos,
}

/// An `adjacentLeft` / `adjacentRight` reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Adjacent {
    /// The adjacent lanelet's id.
    pub id: i64,
    /// `drivingDir="same"` (else opposite).
    pub same: bool,
}

/// A lanelet as the file has it.
#[derive(Debug, Clone, PartialEq)]
pub struct Lanelet {
    /// Its id.
    pub id: i64,
    /// Left bound.
    pub left: Bound,
    /// Right bound.
    pub right: Bound,
    /// Predecessor ids, in file order.
    pub predecessors: Vec<i64>,
    /// Successor ids, in file order.
    pub successors: Vec<i64>,
    /// The lanelet on the left.
    pub adjacent_left: Option<Adjacent>,
    /// The lanelet on the right.
    pub adjacent_right: Option<Adjacent>,
    /// `laneletType`s, in file order.
    pub types: Vec<String>,
    /// `userOneWay` and `userBidirectional` road users, in file order.
    pub users: Vec<String>,
    /// `trafficSignRef`s.
    pub signs: Vec<i64>,
    /// 2018b's `speedLimit` (m/s).
    pub speed_limit: Option<f64>,
    /// Where it starts in the file.
    pub at: Pos,
}

/// One element of a traffic sign.
#[derive(Debug, Clone, PartialEq)]
pub struct SignElement {
    /// `trafficSignID` (`274`, `R2-1`).
    pub sign_id: String,
    /// `additionalValue`s, as text.
    pub values: Vec<String>,
}

/// A traffic sign.
#[derive(Debug, Clone, PartialEq)]
pub struct Sign {
    /// Its id.
    pub id: i64,
    /// Its elements.
    pub elements: Vec<SignElement>,
    /// Where it starts in the file.
    pub at: Pos,
}

/// An obstacle's shape (its outline's extent around its position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    /// Extent along its orientation (m): a rectangle's length, a circle's diameter, a
    /// polygon's or shape group's bounding box.
    pub length: f64,
    /// Extent across it (m).
    pub width: f64,
    /// A rectangle (one `<rectangle>` around the position); false for circles, polygons and
    /// groups, whose extent is a bounding box.
    pub exact: bool,
}

/// One state of an obstacle (an interval's midpoint where the file gives an interval; the
/// centre of a position given as a shape).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Time step (`time`), in the scenario's step.
    pub step: i64,
    /// Position (m).
    pub x: f64,
    /// Position (m).
    pub y: f64,
    /// Orientation (rad).
    pub orientation: f64,
    /// Velocity (m/s), if the state has one.
    pub velocity: Option<f64>,
    /// Acceleration (m/s²), if the state has one.
    pub acceleration: Option<f64>,
    /// Where it starts in the file.
    pub at: Pos,
}

/// An obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Its id.
    pub id: i64,
    /// True for a dynamic obstacle (`dynamicObstacle`, or role `dynamic` in 2018b).
    pub dynamic: bool,
    /// Its `type` (`car`, `truck`, `pedestrian`, ...).
    pub kind: String,
    /// Its shape.
    pub shape: Shape,
    /// The initial state, then the trajectory's, in file order.
    pub states: Vec<State>,
    /// What its element is called in messages (`dynamicObstacle 373`).
    pub what: String,
    /// Where it starts in the file.
    pub at: Pos,
}

/// A CommonRoad file.
#[derive(Debug, Clone, PartialEq)]
pub struct CommonRoad {
    /// `commonRoadVersion`.
    pub version: String,
    /// `timeStepSize` (s).
    pub dt: f64,
    /// `benchmarkID`.
    pub benchmark: String,
    /// The lanelets, in file order.
    pub lanelets: Vec<Lanelet>,
    /// The traffic signs, in file order.
    pub signs: Vec<Sign>,
    /// The obstacles, in file order.
    pub obstacles: Vec<Obstacle>,
    /// Elements read but not imported, by kind (`trafficLight`, `intersection`, ...).
    pub other: Vec<(String, Pos)>,
}

impl CommonRoad {
    /// The country of the benchmark id (`DEU` of `DEU_A9-3_1_T-1`, `USA` of `C-USA_...`), as
    /// commonroad-io finds it.
    pub fn country(&self) -> &str {
        let b = self.benchmark.strip_prefix("C-").unwrap_or(&self.benchmark);
        b.get(..3).unwrap_or("")
    }
}

struct Ctx<'a, 't> {
    file: &'a str,
    doc: &'a roxmltree::Document<'t>,
}

type Node<'a, 't> = roxmltree::Node<'a, 't>;

impl<'a, 't> Ctx<'a, 't> {
    fn pos(&self, n: Node) -> Pos {
        pos_of(self.doc, n)
    }

    fn err(&self, n: Node, what: &str, message: String) -> ImportError {
        ImportError::element(self.file, self.pos(n), what, message)
    }

    fn child(&self, n: Node<'a, 't>, name: &str) -> Option<Node<'a, 't>> {
        n.children().find(|c| c.has_tag_name(name))
    }

    fn need(&self, n: Node<'a, 't>, name: &str, what: &str) -> Result<Node<'a, 't>, ImportError> {
        self.child(n, name)
            .ok_or_else(|| self.err(n, what, format!("expected a <{name}> element")))
    }

    fn id(&self, n: Node, tag: &str) -> Result<i64, ImportError> {
        let v = n
            .attribute("id")
            .ok_or_else(|| self.err(n, tag, "expected an attribute id=\"...\"".into()))?;
        v.trim()
            .parse::<i64>()
            .map_err(|_| self.err(n, tag, format!("attribute id=\"{v}\": expected an integer")))
    }

    fn reference(&self, n: Node, what: &str) -> Result<i64, ImportError> {
        let tag = n.tag_name().name();
        let v = n.attribute("ref").ok_or_else(|| {
            self.err(
                n,
                what,
                format!("<{tag}>: expected an attribute ref=\"...\""),
            )
        })?;
        v.trim().parse::<i64>().map_err(|_| {
            self.err(
                n,
                what,
                format!("<{tag} ref=\"{v}\">: expected an integer id"),
            )
        })
    }

    fn text<'n>(&self, n: Node<'n, 't>) -> &'n str {
        n.text().map_or("", str::trim)
    }

    /// The finite number an element holds.
    fn number(&self, n: Node, what: &str) -> Result<f64, ImportError> {
        let t = self.text(n);
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(
                n,
                what,
                format!(
                    "<{}>{t}</{}>: expected a finite number",
                    n.tag_name().name(),
                    n.tag_name().name()
                ),
            )),
        }
    }

    fn child_number(&self, n: Node<'a, 't>, name: &str, what: &str) -> Result<f64, ImportError> {
        self.number(self.need(n, name, what)?, what)
    }

    /// `<exact>` or the midpoint of `<intervalStart>`/`<intervalEnd>`.
    fn value(&self, n: Node<'a, 't>, what: &str) -> Result<f64, ImportError> {
        if let Some(e) = self.child(n, "exact") {
            return self.number(e, what);
        }
        match (self.child(n, "intervalStart"), self.child(n, "intervalEnd")) {
            (Some(a), Some(b)) => Ok((self.number(a, what)? + self.number(b, what)?) / 2.0),
            _ => Err(self.err(
                n,
                what,
                format!(
                    "<{}>: expected <exact> or <intervalStart> and <intervalEnd>",
                    n.tag_name().name()
                ),
            )),
        }
    }

    fn point(&self, n: Node<'a, 't>, what: &str) -> Result<Vec2, ImportError> {
        Ok(Vec2::new(
            self.child_number(n, "x", what)?,
            self.child_number(n, "y", what)?,
        ))
    }

    fn bound(&self, l: Node<'a, 't>, side: &str, what: &str) -> Result<Bound, ImportError> {
        let b = self.need(l, side, what)?;
        let bw = format!("{what} {side}");
        let pts = b
            .children()
            .filter(|c| c.has_tag_name("point"))
            .map(|p| self.point(p, &bw))
            .collect::<Result<Vec<_>, _>>()?;
        if pts.len() < 2 {
            return Err(self.err(
                b,
                what,
                format!(
                    "<{side}>: expected at least two <point>s, found {}",
                    pts.len()
                ),
            ));
        }
        Ok(Bound {
            pts,
            marking: self
                .child(b, "lineMarking")
                .map(|m| self.text(m).to_string()),
            at: self.pos(b),
        })
    }

    fn adjacent(
        &self,
        l: Node<'a, 't>,
        side: &str,
        what: &str,
    ) -> Result<Option<Adjacent>, ImportError> {
        let Some(a) = self.child(l, side) else {
            return Ok(None);
        };
        let id = self.reference(a, what)?;
        let same = match a.attribute("drivingDir") {
            Some("same") => true,
            Some("opposite") => false,
            other => {
                return Err(self.err(
                    a,
                    what,
                    format!(
                        "<{side} ref=\"{id}\">: expected drivingDir=\"same\" or \"opposite\", found {}",
                        other.map_or("none".to_string(), |o| format!("\"{o}\""))
                    ),
                ));
            }
        };
        Ok(Some(Adjacent { id, same }))
    }

    fn lanelet(&self, l: Node<'a, 't>) -> Result<Lanelet, ImportError> {
        let id = self.id(l, "lanelet")?;
        let what = format!("lanelet {id}");
        let refs = |name: &str| -> Result<Vec<i64>, ImportError> {
            l.children()
                .filter(|c| c.has_tag_name(name))
                .map(|c| self.reference(c, &what))
                .collect()
        };
        let texts = |names: &[&str]| -> Vec<String> {
            l.children()
                .filter(|c| names.iter().any(|n| c.has_tag_name(*n)))
                .map(|c| self.text(c).to_string())
                .collect()
        };
        Ok(Lanelet {
            id,
            left: self.bound(l, "leftBound", &what)?,
            right: self.bound(l, "rightBound", &what)?,
            predecessors: refs("predecessor")?,
            successors: refs("successor")?,
            adjacent_left: self.adjacent(l, "adjacentLeft", &what)?,
            adjacent_right: self.adjacent(l, "adjacentRight", &what)?,
            types: texts(&["laneletType"]),
            users: texts(&["userOneWay", "userBidirectional"]),
            signs: refs("trafficSignRef")?,
            speed_limit: self
                .child(l, "speedLimit")
                .map(|s| self.number(s, &what))
                .transpose()?,
            at: self.pos(l),
        })
    }

    fn sign(&self, s: Node<'a, 't>) -> Result<Sign, ImportError> {
        let id = self.id(s, "trafficSign")?;
        let what = format!("trafficSign {id}");
        let mut elements = Vec::new();
        for e in s
            .children()
            .filter(|c| c.has_tag_name("trafficSignElement"))
        {
            let sid = self.need(e, "trafficSignID", &what)?;
            elements.push(SignElement {
                sign_id: self.text(sid).to_string(),
                values: e
                    .children()
                    .filter(|c| c.has_tag_name("additionalValue"))
                    .map(|c| self.text(c).to_string())
                    .collect(),
            });
        }
        Ok(Sign {
            id,
            elements,
            at: self.pos(s),
        })
    }

    fn shape(&self, n: Node<'a, 't>, what: &str) -> Result<(Shape, Vec2), ImportError> {
        let parts: Vec<Node> = n.children().filter(|c| c.is_element()).collect();
        if parts.is_empty() {
            return Err(self.err(
                n,
                what,
                format!(
                    "<{}>: expected a <rectangle>, <circle> or <polygon>",
                    n.tag_name().name()
                ),
            ));
        }
        let (mut lo, mut hi) = (
            Vec2::new(f64::INFINITY, f64::INFINITY),
            Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        let mut grow = |p: Vec2| {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        };
        let mut rect = None;
        for p in &parts {
            let centre = |c: Option<Node<'a, 't>>| -> Result<Vec2, ImportError> {
                c.map_or(Ok(Vec2::zeros()), |c| self.point(c, what))
            };
            match p.tag_name().name() {
                "rectangle" => {
                    let (l, w) = (
                        self.child_number(*p, "length", what)?,
                        self.child_number(*p, "width", what)?,
                    );
                    if !(l > 0.0 && w > 0.0) {
                        return Err(self.err(
                            *p,
                            what,
                            format!("<rectangle>: length {l} and width {w}: expected numbers > 0"),
                        ));
                    }
                    let th = match self.child(*p, "orientation") {
                        Some(o) => self.number(o, what)?,
                        None => 0.0,
                    };
                    let c = centre(self.child(*p, "center"))?;
                    let (sin, cos) = th.sin_cos();
                    for (u, v) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                        let (a, b) = (u * l / 2.0, v * w / 2.0);
                        grow(c + Vec2::new(a * cos - b * sin, a * sin + b * cos));
                    }
                    rect = Some((l, w, th == 0.0 && c == Vec2::zeros()));
                }
                "circle" => {
                    let r = self.child_number(*p, "radius", what)?;
                    if r <= 0.0 {
                        return Err(self.err(
                            *p,
                            what,
                            format!("<circle>: radius {r}: expected a number > 0"),
                        ));
                    }
                    let c = centre(self.child(*p, "center"))?;
                    grow(c - Vec2::new(r, r));
                    grow(c + Vec2::new(r, r));
                }
                "polygon" => {
                    let pts: Vec<Node> = p.children().filter(|c| c.has_tag_name("point")).collect();
                    if pts.len() < 3 {
                        return Err(self.err(
                            *p,
                            what,
                            format!(
                                "<polygon>: expected at least three <point>s, found {}",
                                pts.len()
                            ),
                        ));
                    }
                    for q in pts {
                        grow(self.point(q, what)?);
                    }
                }
                other => {
                    return Err(self.err(
                        *p,
                        what,
                        format!("<{other}>: expected a <rectangle>, <circle> or <polygon>"),
                    ));
                }
            }
        }
        let centre = (lo + hi) / 2.0;
        let shape = match (parts.len(), rect) {
            (1, Some((l, w, true))) => Shape {
                length: l,
                width: w,
                exact: true,
            },
            _ => Shape {
                length: hi.x - lo.x,
                width: hi.y - lo.y,
                exact: false,
            },
        };
        Ok((shape, centre))
    }

    fn state(&self, s: Node<'a, 't>, what: &str) -> Result<State, ImportError> {
        let time = self.need(s, "time", what)?;
        let step_f = self.value(time, what)?;
        if step_f.fract() != 0.0 || step_f.abs() > 1e12 {
            return Err(self.err(
                time,
                what,
                format!("<time>: {step_f}: expected an integer time step"),
            ));
        }
        let step = step_f as i64;
        let what = format!("{what} state at time {step}");
        let pos = self.need(s, "position", &what)?;
        let p = match self.child(pos, "point") {
            Some(pt) => self.point(pt, &what)?,
            None if self.child(pos, "lanelet").is_some() => {
                return Err(self.err(
                    pos,
                    &what,
                    "<position>: a position given as lanelets is not a trajectory point (only goal states may use one)".into(),
                ));
            }
            None => self.shape(pos, &what)?.1,
        };
        let opt = |name: &str| -> Result<Option<f64>, ImportError> {
            self.child(s, name)
                .map(|n| self.value(n, &what))
                .transpose()
        };
        let orientation = self.value(self.need(s, "orientation", &what)?, &what)?;
        Ok(State {
            step,
            x: p.x,
            y: p.y,
            orientation,
            velocity: opt("velocity")?,
            acceleration: opt("acceleration")?,
            at: self.pos(s),
        })
    }

    fn obstacle(&self, o: Node<'a, 't>, v2018: bool) -> Result<Obstacle, ImportError> {
        let tag = o.tag_name().name();
        let id = self.id(o, tag)?;
        let what = format!("{tag} {id}");
        let dynamic = if v2018 {
            let role = self.need(o, "role", &what)?;
            match self.text(role) {
                "dynamic" => true,
                "static" => false,
                r => {
                    return Err(self.err(
                        role,
                        &what,
                        format!("<role>{r}</role>: expected dynamic or static"),
                    ));
                }
            }
        } else {
            tag == "dynamicObstacle"
        };
        let kind = self.text(self.need(o, "type", &what)?).to_string();
        let (shape, _) = self.shape(self.need(o, "shape", &what)?, &what)?;
        let mut states = vec![self.state(self.need(o, "initialState", &what)?, &what)?];
        if let Some(tr) = self.child(o, "trajectory") {
            for s in tr.children().filter(|c| c.has_tag_name("state")) {
                let st = self.state(s, &what)?;
                let last = states[states.len() - 1].step;
                if st.step == last {
                    // a trajectory that repeats the initial state's time step (ZAM_Zip-2_1):
                    // the first state of a time step is kept, as one per step is
                    continue;
                }
                if st.step < last {
                    return Err(self.err(
                        s,
                        &what,
                        format!(
                            "a state at time {} after one at time {last}: expected increasing time steps",
                            st.step
                        ),
                    ));
                }
                states.push(st);
            }
        }
        Ok(Obstacle {
            id,
            dynamic,
            kind,
            shape,
            states,
            what,
            at: self.pos(o),
        })
    }
}

/// Reads a CommonRoad XML text (`file` names it in messages).
pub fn parse(file: &str, text: &str) -> Result<CommonRoad, ImportError> {
    let doc = xml_document(file, text)?;
    let ctx = Ctx { file, doc: &doc };
    let root = doc.root_element();
    if !root.has_tag_name("commonRoad") {
        return Err(ctx.err(
            root,
            &format!("<{}>", root.tag_name().name()),
            "expected the root element <commonRoad> of a CommonRoad file".into(),
        ));
    }
    let version = root
        .attribute("commonRoadVersion")
        .unwrap_or("")
        .to_string();
    if !VERSIONS.contains(&version.as_str()) {
        return Err(ctx.err(
            root,
            "commonRoad",
            format!(
                "commonRoadVersion=\"{version}\": expected one of {}",
                VERSIONS.join(", ")
            ),
        ));
    }
    let dt_text = root.attribute("timeStepSize").unwrap_or("");
    let dt = match dt_text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => v,
        _ => {
            return Err(ctx.err(
                root,
                "commonRoad",
                format!("timeStepSize=\"{dt_text}\": expected a number > 0 (seconds)"),
            ));
        }
    };
    let v2018 = version == "2018b";
    let mut cr = CommonRoad {
        version,
        dt,
        benchmark: root.attribute("benchmarkID").unwrap_or("").to_string(),
        lanelets: Vec::new(),
        signs: Vec::new(),
        obstacles: Vec::new(),
        other: Vec::new(),
    };
    for e in root.children().filter(|c| c.is_element()) {
        match e.tag_name().name() {
            "lanelet" => cr.lanelets.push(ctx.lanelet(e)?),
            "trafficSign" => cr.signs.push(ctx.sign(e)?),
            "obstacle" if v2018 => cr.obstacles.push(ctx.obstacle(e, true)?),
            "dynamicObstacle" | "staticObstacle" if !v2018 => {
                cr.obstacles.push(ctx.obstacle(e, false)?)
            }
            // the scenario's metadata and the planning problem carry nothing for the road or
            // the recording
            "location" | "scenarioTags" | "planningProblem" => {}
            other => cr.other.push((other.to_string(), ctx.pos(e))),
        }
    }
    Ok(cr)
}
