//! `rulesim replay PATH --render OUT.html|OUT.svg`: the episode viewer.
//!
//! The recording is re-simulated exactly as `rulesim replay` does (every digest and violation
//! checked; a diverging recording fails with the same error), collecting every active
//! vehicle's state at every tick. Then:
//! - `OUT.html` is one self-contained page (inline SVG, CSS and JS, nothing fetched): the road
//!   drawn once, the vehicles redrawn by a small script from a JSON data block
//!   (`<script type="application/json" id="rulesim-data">`), a time slider with play/pause,
//!   the tick and simulated time, a timeline of violation marks per rule under the slider, and
//!   the list of violations (click: jump to the tick); the vehicles involved in a violation are
//!   outlined in red at its tick.
//! - `OUT.svg` is one static frame (default: the last tick) with a caption.
//!
//! Screen coordinates are world metres with y negated (world y points left of the driving
//! direction, the screen's y points down), so the picture is not mirrored.
//!
//! The data block (`format = "rulesim-viewer"`, version 1): `scenario`, `recording`,
//! `planner`, `seed`, `outcome`, `dt` (s), `ego`, `vehicles` (`[{id, length, width}]`),
//! `frame_fields` (`["id","x","y","theta","v"]`), `frames` (one flat number array per tick
//! 0..=last: the fields of each active vehicle in turn, x/y/v to 0.01, theta to 0.001) and
//! `violations` (`[{rule, tick, agents, at_end}]`, the recording's timeline).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use rulesim_schemas::ViolationEvent;
use rulesim_world::Road;
use rulesim_world::geom::{Polyline, Vec2, box_corners};

use crate::replay::{ReplayReport, replay_observed};

/// One vehicle at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleAt {
    /// Agent id.
    pub id: u32,
    /// Box centre x (m).
    pub x: f64,
    /// Box centre y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Speed (m/s).
    pub v: f64,
}

/// A re-simulated episode, ready to draw.
#[derive(Debug, Clone)]
pub struct EpisodeView {
    /// What `replay` found (scenario, seed, outcome, digests).
    pub report: ReplayReport,
    /// The planner that drove the ego (from the recording header).
    pub planner: String,
    /// The road.
    pub road: Road,
    /// The goal polygon.
    pub goal: Vec<Vec2>,
    /// The ego's id.
    pub ego: u32,
    /// World step (s).
    pub dt: f64,
    /// Box (length, width) of every vehicle that was ever active.
    pub sizes: BTreeMap<u32, (f64, f64)>,
    /// Active vehicles at every tick 0..=last, ascending id.
    pub frames: Vec<Vec<VehicleAt>>,
    /// The violation timeline.
    pub violations: Vec<ViolationEvent>,
}

/// What to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderKind {
    /// The animated viewer page.
    Html,
    /// One static frame.
    Svg,
}

impl RenderKind {
    /// The kind an output path asks for by its extension.
    pub fn of(out: &Path) -> Result<RenderKind> {
        match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("html" | "htm") => Ok(RenderKind::Html),
            Some("svg") => Ok(RenderKind::Svg),
            _ => bail!(
                "cannot render to {}: unknown extension, expected OUT.html (the animated viewer) \
                 or OUT.svg (one frame)",
                out.display()
            ),
        }
    }
}

/// Re-simulates a recording (digest-checked, as `replay`) and collects every tick's states.
pub fn load_view(recording: &Path) -> Result<EpisodeView> {
    let bytes =
        std::fs::read(recording).with_context(|| format!("cannot read {}", recording.display()))?;
    let planner = rulesim_schemas::recording::Recording::decode(&bytes)
        .map(|r| r.header.planner)
        .unwrap_or_default();
    let mut first: Option<(Road, Vec<Vec2>, u32, f64)> = None;
    let mut sizes = BTreeMap::new();
    let mut frames = Vec::new();
    let report = replay_observed(recording, |ep| {
        let w = ep.world();
        if first.is_none() {
            first = Some((
                w.road().clone(),
                ep.goal().points().to_vec(),
                w.ego_id(),
                w.params().dt(),
            ));
        }
        frames.push(
            w.vehicles()
                .iter()
                .map(|v| {
                    sizes.entry(v.id).or_insert((v.length, v.width));
                    VehicleAt {
                        id: v.id,
                        x: v.state.x,
                        y: v.state.y,
                        theta: v.state.theta,
                        v: v.state.v,
                    }
                })
                .collect(),
        );
    })?;
    let Some((road, goal, ego, dt)) = first else {
        bail!(
            "{}: the re-simulation produced no state",
            recording.display()
        );
    };
    Ok(EpisodeView {
        violations: report.events.clone(),
        report,
        planner,
        road,
        goal,
        ego,
        dt,
        sizes,
        frames,
    })
}

/// Renders a recording to `out` (`.html`: the viewer; `.svg`: the last tick): the entry point
/// for the report and batch code (viewer files for episodes with violations).
pub fn render_recording(recording: &Path, out: &Path) -> Result<()> {
    render_recording_at(recording, out, None).map(|_| ())
}

/// Renders a recording to `out`: `.html` opens at `frame` (default 0), `.svg` shows `frame`
/// (default the last tick). Returns the replay report.
pub fn render_recording_at(
    recording: &Path,
    out: &Path,
    frame: Option<u64>,
) -> Result<ReplayReport> {
    let _span = tracing::info_span!(
        "render",
        recording = %recording.display(),
        out = %out.display()
    )
    .entered();
    let kind = RenderKind::of(out)?;
    let view = load_view(recording)?;
    let last = view.frames.len() as u64 - 1;
    if let Some(f) = frame
        && f > last
    {
        bail!(
            "--frame {f} is outside the episode: {} has ticks 0..={last}",
            recording.display()
        );
    }
    let text = match kind {
        RenderKind::Html => html(&view, frame.unwrap_or(0)),
        RenderKind::Svg => svg_frame(&view, frame.unwrap_or(last)),
    };
    std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
    tracing::info!(frames = view.frames.len(), "rendered");
    Ok(view.report)
}

/// A number with at most `dec` decimals, trailing zeros dropped.
fn num(x: f64, dec: usize) -> String {
    let mut s = format!("{x:.dec$}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" { "0".into() } else { s }
}

/// Screen point of a world point: metres, y negated.
fn pt(p: Vec2) -> String {
    format!("{},{}", num(p.x, 2), num(-p.y, 2))
}

fn points(ps: &[Vec2]) -> String {
    ps.iter().map(|&p| pt(p)).collect::<Vec<_>>().join(" ")
}

/// Escapes text for XML/HTML content and attribute values.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// World bounds of the picture: road, goal and every vehicle box, plus a margin.
fn bounds(view: &EpisodeView) -> (Vec2, Vec2) {
    let (mut lo, mut hi) = view.road.drivable.bounds();
    let mut add = |p: &Vec2| {
        lo = lo.inf(p);
        hi = hi.sup(p);
    };
    view.goal.iter().for_each(&mut add);
    for f in &view.frames {
        for v in f {
            let (l, w) = view.sizes[&v.id];
            box_corners(Vec2::new(v.x, v.y), v.theta, l, w)
                .iter()
                .for_each(&mut add);
        }
    }
    let m = Vec2::new(3.0, 3.0);
    (lo - m, hi + m)
}

/// The left and right edges of a lane.
fn lane_edges(line: &Polyline, widths: &[f64]) -> [Vec<Vec2>; 2] {
    let cum = line.cumulative();
    let edge = |sign: f64| {
        cum.iter()
            .zip(widths)
            .map(|(&s, &w)| line.to_cartesian(s, sign * w / 2.0))
            .collect()
    };
    [edge(1.0), edge(-1.0)]
}

/// The road (drivable area, lane edges, dashed centerlines) and the goal, as SVG elements.
fn static_layer(view: &EpisodeView) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<g id=\"road\"><polygon class=\"drivable\" points=\"{}\"/>",
        points(view.road.drivable.points())
    );
    for lane in &view.road.lanes {
        for e in lane_edges(&lane.centerline, &lane.widths) {
            let _ = writeln!(
                s,
                "<polyline class=\"lane-edge\" points=\"{}\"/>",
                points(&e)
            );
        }
    }
    for lane in &view.road.lanes {
        let _ = writeln!(
            s,
            "<polyline class=\"centerline\" data-lane=\"{}\" points=\"{}\"><title>lane {}</title></polyline>",
            esc(&lane.id),
            points(lane.centerline.points()),
            esc(&lane.id)
        );
    }
    s.push_str("</g>\n");
    let _ = writeln!(
        s,
        "<g id=\"goal\"><polygon class=\"goal\" points=\"{}\"><title>goal region</title></polygon></g>",
        points(&view.goal)
    );
    s
}

/// The agents involved in the violations at `tick` (the ego is always involved).
fn involved(view: &EpisodeView, tick: u64) -> Vec<u32> {
    let mut ids: Vec<u32> = view
        .violations
        .iter()
        .filter(|e| e.tick == tick)
        .flat_map(|e| e.agents.iter().copied().chain(std::iter::once(view.ego)))
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// How far a vehicle's id label's baseline lies below the box centre (m): centres 1.3 m text.
const LABEL_DROP: f64 = 0.45;

/// Every active vehicle of a tick as a box with its id.
fn vehicle_layer(view: &EpisodeView, tick: u64) -> String {
    let hot = involved(view, tick);
    let mut s = String::new();
    for v in &view.frames[tick as usize] {
        let (l, w) = view.sizes[&v.id];
        let c = box_corners(Vec2::new(v.x, v.y), v.theta, l, w);
        let mut class = String::from("vehicle");
        if v.id == view.ego {
            class.push_str(" ego");
        }
        if hot.contains(&v.id) {
            class.push_str(" violating");
        }
        let _ = writeln!(
            s,
            "<g><polygon class=\"{class}\" data-id=\"{}\" points=\"{}\"><title>vehicle {}: {} m/s</title></polygon>\
             <text class=\"vid\" x=\"{}\" y=\"{}\">{}</text></g>",
            v.id,
            points(&c),
            v.id,
            num(v.v, 1),
            num(v.x, 2),
            num(-v.y + LABEL_DROP, 2),
            v.id
        );
    }
    s
}

/// Short text of one violation.
fn describe(e: &ViolationEvent) -> String {
    let who = match e.agents.as_slice() {
        [] => String::new(),
        [a] => format!(" with vehicle {a}"),
        many => format!(
            " with vehicles {}",
            many.iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    format!(
        "{}{}{}",
        e.rule,
        who,
        if e.at_end { " (final transit)" } else { "" }
    )
}

const STYLE_SVG: &str = "\
.drivable{fill:#5b5e63;stroke:#2e3033;stroke-width:0.15}\
.lane-edge{fill:none;stroke:#f4f4f4;stroke-width:0.15}\
.centerline{fill:none;stroke:#e8d27a;stroke-width:0.1;stroke-dasharray:1.5 1.5}\
.goal{fill:#3cb371;fill-opacity:0.28;stroke:#1e8c4e;stroke-width:0.25;stroke-dasharray:0.8 0.5}\
.vehicle{fill:#f2a541;stroke:#3a2a10;stroke-width:0.12}\
.vehicle.ego{fill:#2f7cf6;stroke:#0d2a5c}\
.vehicle.violating{stroke:#e0201b;stroke-width:0.45}\
.vid{font:bold 1.3px sans-serif;fill:#111;text-anchor:middle;pointer-events:none}\
.caption{font:1.6px sans-serif;fill:#222}\
.caption .bad{fill:#c01010}";

/// One static frame as a standalone SVG document.
pub fn svg_frame(view: &EpisodeView, tick: u64) -> String {
    let (lo, hi) = bounds(view);
    let (w, h) = (hi.x - lo.x, hi.y - lo.y);
    let lines = {
        let at: Vec<String> = view
            .violations
            .iter()
            .filter(|e| e.tick == tick)
            .map(describe)
            .collect();
        let mut l = vec![format!(
            "{} · tick {} of {} · t = {} s · ego {} (blue)",
            view.report.scenario,
            tick,
            view.frames.len() - 1,
            format!("{:.1}", tick as f64 * view.dt),
            view.ego
        )];
        l.push(if at.is_empty() {
            "no rule violation at this tick".to_string()
        } else {
            format!("violations: {}", at.join("; "))
        });
        (l, !at.is_empty())
    };
    let cap_h = 2.2 * lines.0.len() as f64 + 1.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" \
         viewBox=\"{} {} {} {}\" width=\"{}\" height=\"{}\">",
        num(lo.x, 2),
        num(-hi.y, 2),
        num(w, 2),
        num(h + cap_h, 2),
        (w * 10.0).round(),
        ((h + cap_h) * 10.0).round()
    );
    let _ = writeln!(s, "<style>{STYLE_SVG}</style>");
    let _ = writeln!(
        s,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#eef1ee\"/>",
        num(lo.x, 2),
        num(-hi.y, 2),
        num(w, 2),
        num(h + cap_h, 2)
    );
    s.push_str(&static_layer(view));
    let _ = writeln!(s, "<g id=\"vehicles\">\n{}</g>", vehicle_layer(view, tick));
    let _ = write!(s, "<g class=\"caption\">");
    for (i, line) in lines.0.iter().enumerate() {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\"{}>{}</text>",
            num(lo.x + 1.0, 2),
            num(-lo.y + 1.9 + 2.2 * i as f64, 2),
            if i == 1 && lines.1 {
                " class=\"bad\""
            } else {
                ""
            },
            esc(line)
        );
    }
    s.push_str("</g>\n</svg>\n");
    s
}

/// The JSON data block of the viewer page.
fn data_json(view: &EpisodeView, start: u64) -> String {
    use serde_json::{Value, json};
    // numbers with limited precision, written as raw JSON
    let frames: Vec<String> = view
        .frames
        .iter()
        .map(|f| {
            let fields: Vec<String> = f
                .iter()
                .flat_map(|v| {
                    [
                        v.id.to_string(),
                        num(v.x, 2),
                        num(v.y, 2),
                        num(v.theta, 3),
                        num(v.v, 2),
                    ]
                })
                .collect();
            format!("[{}]", fields.join(","))
        })
        .collect();
    let head = json!({
        "format": "rulesim-viewer",
        "version": 1,
        "scenario": view.report.scenario,
        "recording": view.report.recording,
        "planner": view.planner,
        "seed": view.report.seed,
        "outcome": view.report.outcome,
        "truncated": view.report.truncated,
        "final_digest": view.report.final_digest,
        "dt": view.dt,
        "ego": view.ego,
        "start": start,
        "label_drop": LABEL_DROP,
        "vehicles": view.sizes.iter().map(|(id, (l, w))| json!({"id": id, "length": l, "width": w})).collect::<Vec<Value>>(),
        "violations": view.violations,
        "frame_fields": ["id", "x", "y", "theta", "v"],
    });
    let mut s = head.to_string();
    s.pop(); // the closing brace
    let _ = write!(s, ",\"frames\":[\n{}\n]}}", frames.join(",\n"));
    // keep `</script>` and comments out of the script element
    s.replace('<', "\\u003c")
}

const STYLE_HTML: &str = "\
body{font:14px/1.4 system-ui,sans-serif;margin:0;padding:12px 18px;background:#f6f7f6;color:#222}\
h1{font-size:18px;margin:0 0 4px}\
.meta{color:#555;margin-bottom:8px}\
#view{width:100%;height:auto;background:#eef1ee;border:1px solid #ccc;display:block}\
#controls{display:flex;align-items:center;gap:10px;margin:8px 0 4px}\
#clock{font-family:monospace;white-space:pre}\
#now{min-height:1.4em;color:#c01010;margin-top:4px}\
#tl{display:grid;grid-template-columns:max-content 1fr;column-gap:8px;align-items:center}\
#tl .name{font-size:11px;color:#444;text-align:right}\
#slider{width:100%;margin:0;display:block}\
.row{position:relative;height:14px;margin:0 8px;border-bottom:1px solid #ddd}\
.mark{position:absolute;top:1px;width:3px;height:12px;margin-left:-1px;cursor:pointer;opacity:.85}\
.cursor{position:absolute;top:0;bottom:0;width:1px;background:#000;pointer-events:none}\
#violations{max-height:18em;overflow:auto;padding-left:2.2em}\
#violations li{cursor:pointer}\
#violations li:hover{text-decoration:underline}\
#violations li.current{background:#ffe0de}\
.legend span{display:inline-block;width:12px;height:10px;margin:0 3px 0 10px;vertical-align:middle;border:1px solid #333}";

const SCRIPT: &str = r#"
(function(){
const D=JSON.parse(document.getElementById('rulesim-data').textContent);
const N=D.frames.length, F=D.frame_fields.length;
const size={}; D.vehicles.forEach(v=>size[v.id]=v);
const at={}; D.violations.forEach((e,i)=>{(at[e.tick]=at[e.tick]||[]).push(i);});
const layer=document.getElementById('vehicles'), slider=document.getElementById('slider');
const clock=document.getElementById('clock'), now=document.getElementById('now');
const play=document.getElementById('play'), speed=document.getElementById('speed');
const items=[...document.querySelectorAll('#violations li')], cursors=[...document.querySelectorAll('.cursor')];
let tick=D.start, timer=null;
function f(x){return Math.round(x*100)/100;}
function desc(e){const a=e.agents.length?(' with vehicle'+(e.agents.length>1?'s ':' ')+e.agents.join(', ')):'';return e.rule+a+(e.at_end?' (final transit)':'');}
function draw(t){
  tick=t; slider.value=t;
  const fr=D.frames[t], hot=new Set();
  (at[t]||[]).forEach(i=>{hot.add(D.ego);D.violations[i].agents.forEach(a=>hot.add(a));});
  let h='';
  for(let k=0;k<fr.length;k+=F){
    const id=fr[k],x=fr[k+1],y=fr[k+2],th=fr[k+3],v=fr[k+4],s=size[id];
    const c=Math.cos(th),sn=Math.sin(th),fx=c*s.length/2,fy=sn*s.length/2,lx=-sn*s.width/2,ly=c*s.width/2;
    const P=[[x-fx-lx,y-fy-ly],[x+fx-lx,y+fy-ly],[x+fx+lx,y+fy+ly],[x-fx+lx,y-fy+ly]].map(p=>f(p[0])+','+f(-p[1])).join(' ');
    const cl='vehicle'+(id===D.ego?' ego':'')+(hot.has(id)?' violating':'');
    h+='<g><polygon class="'+cl+'" data-id="'+id+'" points="'+P+'"><title>vehicle '+id+': '+v.toFixed(1)+' m/s</title></polygon><text class="vid" x="'+f(x)+'" y="'+f(-y+D.label_drop)+'">'+id+'</text></g>';
  }
  layer.innerHTML=h;
  clock.textContent='tick '+t+' / '+(N-1)+'   t = '+(t*D.dt).toFixed(1)+' s';
  now.textContent=at[t]?'at this tick: '+at[t].map(i=>desc(D.violations[i])).join('; '):'';
  items.forEach(li=>li.classList.toggle('current',+li.dataset.tick===t));
  cursors.forEach(c=>c.style.left=(N>1?100*t/(N-1):0)+'%');
}
function stop(){if(timer){clearInterval(timer);timer=null;}play.textContent='\u25B6 play';}
function start(){
  if(tick>=N-1) draw(0);
  play.textContent='\u275A\u275A pause';
  timer=setInterval(()=>{if(tick>=N-1){stop();return;}draw(tick+1);},1000*D.dt/(+speed.value));
}
play.onclick=()=>timer?stop():start();
speed.onchange=()=>{if(timer){stop();start();}};
slider.oninput=()=>{stop();draw(+slider.value);};
document.querySelectorAll('[data-tick]').forEach(el=>el.addEventListener('click',()=>{stop();draw(+el.dataset.tick);}));
document.addEventListener('keydown',e=>{
  if(e.target.tagName==='SELECT') return;
  if(e.key===' '){e.preventDefault();timer?stop():start();}
  else if(e.key==='ArrowRight'){stop();draw(Math.min(N-1,tick+1));}
  else if(e.key==='ArrowLeft'){stop();draw(Math.max(0,tick-1));}
});
draw(tick);
})();
"#;

/// A colour per rule name (stable for a page).
fn rule_colour(i: usize) -> &'static str {
    const C: [&str; 6] = [
        "#d62728", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
    ];
    C[i % C.len()]
}

/// The self-contained viewer page.
pub fn html(view: &EpisodeView, start: u64) -> String {
    let (lo, hi) = bounds(view);
    let (w, h) = (hi.x - lo.x, hi.y - lo.y);
    let last = view.frames.len() - 1;
    let mut rules: Vec<&str> = view.violations.iter().map(|e| e.rule.as_str()).collect();
    rules.sort_unstable();
    rules.dedup();
    let mut s = String::new();
    let title = format!(
        "rulesim · {} · seed {}",
        view.report.scenario, view.report.seed
    );
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n\
         <style>{STYLE_HTML}\n{STYLE_SVG}</style>\n</head>\n<body>",
        esc(&title)
    );
    let _ = writeln!(s, "<h1>{}</h1>", esc(&title));
    let _ = writeln!(
        s,
        "<div class=\"meta\">planner {} · outcome {}{} · {} ticks of {} s · {} rule violation(s) · \
         recording {}<span class=\"legend\"><span style=\"background:#2f7cf6\"></span>ego {}\
         <span style=\"background:#f2a541\"></span>others<span style=\"background:#3cb371;opacity:.5\"></span>goal\
         <span style=\"border:2px solid #e0201b\"></span>in a violation</span></div>",
        esc(&view.planner),
        esc(view.report.outcome.as_deref().unwrap_or("unfinished")),
        if view.report.truncated {
            " (truncated)"
        } else {
            ""
        },
        last,
        num(view.dt, 3),
        view.violations.len(),
        esc(&view.report.recording),
        view.ego
    );
    let _ = writeln!(
        s,
        "<svg id=\"view\" viewBox=\"{} {} {} {}\" preserveAspectRatio=\"xMidYMid meet\">",
        num(lo.x, 2),
        num(-hi.y, 2),
        num(w, 2),
        num(h, 2)
    );
    s.push_str(&static_layer(view));
    let _ = writeln!(
        s,
        "<g id=\"vehicles\">\n{}</g>\n</svg>",
        vehicle_layer(view, start)
    );
    let _ = writeln!(
        s,
        "<div id=\"controls\"><button id=\"play\" type=\"button\">\u{25B6} play</button>\
         <select id=\"speed\" title=\"playback speed\"><option value=\"0.25\">0.25x</option>\
         <option value=\"0.5\">0.5x</option><option value=\"1\" selected>1x</option>\
         <option value=\"2\">2x</option><option value=\"4\">4x</option></select>\
         <span id=\"clock\">tick {start} / {last}</span></div>"
    );
    // the slider and under it one row of violation marks per rule, on the same time axis
    let _ = writeln!(
        s,
        "<div id=\"tl\"><span class=\"name\">tick</span><div>\
         <input id=\"slider\" type=\"range\" min=\"0\" max=\"{last}\" step=\"1\" value=\"{start}\"></div>"
    );
    for (ri, rule) in rules.iter().enumerate() {
        let _ = write!(
            s,
            "<span class=\"name\">{}</span><div class=\"row\" data-rule=\"{}\">",
            esc(rule),
            esc(rule)
        );
        for e in view.violations.iter().filter(|e| e.rule == *rule) {
            let pct = if last > 0 {
                100.0 * e.tick as f64 / last as f64
            } else {
                0.0
            };
            let _ = write!(
                s,
                "<span class=\"mark\" data-tick=\"{}\" style=\"left:{}%;background:{}\" title=\"tick {}: {}\"></span>",
                e.tick,
                num(pct, 2),
                rule_colour(ri),
                e.tick,
                esc(&describe(e))
            );
        }
        s.push_str("<span class=\"cursor\"></span></div>\n");
    }
    s.push_str("</div>\n");
    s.push_str("<div id=\"now\"></div>\n");
    if view.violations.is_empty() {
        s.push_str("<h2>Rule violations</h2>\n<p id=\"no-violations\">No rule violations.</p>\n");
    } else {
        let _ = writeln!(
            s,
            "<h2>Rule violations ({})</h2>\n<ol id=\"violations\">",
            view.violations.len()
        );
        for e in &view.violations {
            let _ = writeln!(
                s,
                "<li data-tick=\"{}\" data-rule=\"{}\">tick {} (t = {:.1} s): <b>{}</b>{}</li>",
                e.tick,
                esc(&e.rule),
                e.tick,
                e.tick as f64 * view.dt,
                esc(&e.rule),
                esc(describe(e).strip_prefix(e.rule.as_str()).unwrap_or(""))
            );
        }
        s.push_str("</ol>\n");
    }
    let _ = writeln!(
        s,
        "<script type=\"application/json\" id=\"rulesim-data\">{}</script>",
        data_json(view, start)
    );
    let _ = writeln!(s, "<script>{SCRIPT}</script>\n</body>\n</html>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short() {
        assert_eq!(num(1.0, 2), "1");
        assert_eq!(num(-0.001, 2), "0");
        assert_eq!(num(2.71349, 3), "2.713");
        assert_eq!(num(10.5, 2), "10.5");
    }

    #[test]
    fn extensions() {
        assert_eq!(
            RenderKind::of(Path::new("a.HTML")).unwrap(),
            RenderKind::Html
        );
        assert_eq!(RenderKind::of(Path::new("a.svg")).unwrap(), RenderKind::Svg);
        let e = RenderKind::of(Path::new("a.png")).unwrap_err().to_string();
        assert!(e.contains("unknown extension"), "{e}");
    }
}
