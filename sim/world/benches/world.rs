//! Criterion benchmarks of the world's hot paths: one world step on dense merges with 5, 20
//! and 50 vehicles, an episode step (world step + evaluators + digest), Frenet projection, the
//! lane lookup of vehicle centres and the parry2d collision check, and the labels plus all monitors of the bundled merge rules for
//! one step (goal: under 2 µs with 20 vehicles).

use std::hint::black_box;

use criterion::measurement::WallTime;
use criterion::{
    BatchSize, BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main,
};
use rulesim_schemas::{BehaviorSpec, EgoAction, MacroAction, Tracking};
use rulesim_world::generation::{dense_merge, dense_merge_with, merge_road};
use rulesim_world::map::{Polyline, Vec2};
use rulesim_world::mechanics::collide;
use rulesim_world::observation::LabelFrame;
use rulesim_world::{RuleBook, World};

const MERGE_RULES: &str = include_str!("../../../scenarios/rules/merge.toml");

fn labels_and_monitors(c: &mut Criterion) {
    let book = std::sync::Arc::new(
        RuleBook::load(&rulesim_schemas::SourceText::new("merge.toml", MERGE_RULES)).unwrap(),
    );
    let action = EgoAction::Macro(MacroAction::GapKeeping);
    let mut g = c.benchmark_group("rules_step");
    for n in [5usize, 20, 50] {
        // states spread over the first 5 s of a dense merge, with evaluators that have read
        // every state before (instances exist, as in the steady state of an episode)
        let mut e = dense_merge(n, 7).with_rules(book.clone()).unwrap();
        let mut states = Vec::new();
        for _ in 0..25 {
            let mut l = e.ltl().unwrap().clone();
            l.step(e.world());
            states.push((e.world().clone(), l));
            e.step(&action).unwrap();
        }
        let mut k = 0;
        g.bench_function(format!("labels_and_monitors/{n}_vehicles"), |b| {
            b.iter_batched_ref(
                || {
                    k = (k + 1) % states.len();
                    states[k].clone()
                },
                |(w, l)| l.step(black_box(w)),
                BatchSize::SmallInput,
            )
        });
        let mut frame = LabelFrame::new();
        let needs = book.needs();
        g.bench_function(format!("labels_only/{n}_vehicles"), |b| {
            b.iter(|| {
                k = (k + 1) % states.len();
                frame.compute(black_box(&states[k].0), needs);
            })
        });
    }
    g.finish();
}

/// Times one world step from each of 25 states spread over the first 5 s from `start`.
fn bench_world_steps(g: &mut BenchmarkGroup<'_, WallTime>, name: String, start: &World) {
    let action = EgoAction::Macro(MacroAction::GapKeeping);
    let mut states = Vec::new();
    let mut w = start.clone();
    for _ in 0..25 {
        states.push(w.clone());
        w.step(&action).unwrap();
    }
    let mut k = 0;
    g.bench_function(name, |b| {
        b.iter_batched_ref(
            || {
                k = (k + 1) % states.len();
                states[k].clone()
            },
            |w| w.step(black_box(&action)).unwrap(),
            BatchSize::SmallInput,
        )
    });
}

fn world_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("world_step");
    g.throughput(Throughput::Elements(1));
    for n in [5usize, 20, 50] {
        bench_world_steps(&mut g, format!("{n}_vehicles"), dense_merge(n, 7).world());
    }
    g.finish();
}

/// One world step of the 20-vehicle dense merge with BARK's Stanley tracking (the default: ten
/// Euler sub-steps, a front-axle projection each) against rulesim's pure pursuit (one steering,
/// the world's two sub-steps).
fn tracking(c: &mut Criterion) {
    let mut g = c.benchmark_group("world_step_tracking");
    g.throughput(Throughput::Elements(1));
    for (name, mode) in [
        ("stanley", Tracking::Stanley),
        ("pursuit", Tracking::Pursuit),
    ] {
        let spec = BehaviorSpec {
            tracking: Some(mode),
            ..Default::default()
        };
        let e = dense_merge_with(20, 7, &spec);
        bench_world_steps(&mut g, format!("20_vehicles/{name}"), e.world());
    }
    g.finish();
}

fn episode_step(c: &mut Criterion) {
    let action = EgoAction::Macro(MacroAction::GapKeeping);
    let start = dense_merge(20, 7);
    c.bench_function("episode_step/20_vehicles", |b| {
        b.iter_batched_ref(
            || start.clone(),
            |e| e.step(black_box(&action)).unwrap(),
            BatchSize::SmallInput,
        )
    });
}

fn frenet(c: &mut Criterion) {
    let road = merge_road(70.0, 35.0, 55.0);
    let cor = &road.corridors[0];
    let mut x = 0.0;
    c.bench_function("frenet_project", |b| {
        b.iter(|| {
            x = (x + 7.3) % 125.0;
            black_box(cor.project(black_box(Vec2::new(x, -0.7))))
        })
    });
    // a curved lane as imported maps have them: a 180 m arc of 100 m radius in 2 m chords (90
    // segments, the projection's broad phase)
    let arc = Polyline::new(
        (0..=90)
            .map(|k| {
                let th = f64::from(k) * 0.02;
                Vec2::new(100.0 * th.sin(), 100.0 - 100.0 * th.cos())
            })
            .collect(),
    )
    .unwrap_or_else(|e| unreachable!("an arc is a polyline: {e}"));
    let mut k = 0u32;
    c.bench_function("frenet_project/arc_90_segments", |b| {
        b.iter(|| {
            k = (k + 7) % 90;
            let th = f64::from(k) * 0.02 + 0.01;
            let p = Vec2::new(101.0 * th.sin(), 100.0 - 101.0 * th.cos());
            black_box(arc.project(black_box(p)))
        })
    });
}

/// The lane of every vehicle centre of a 20-vehicle dense merge: the plain lookup (every lane
/// projected) and the world's, which reuses the corridor projections it has already.
fn lane_lookup(c: &mut Criterion) {
    let e = dense_merge(20, 7);
    let road = e.world().road_arc().clone();
    let pts: Vec<Vec2> = e.world().vehicles().iter().map(|v| v.state.pos()).collect();
    let frames: Vec<Vec<_>> = pts
        .iter()
        .map(|&p| road.corridors.iter().map(|c| c.project(p)).collect())
        .collect();
    c.bench_function("nearest_lane/20_centres", |b| {
        b.iter(|| {
            for &p in &pts {
                black_box(road.nearest_lane(black_box(p)));
            }
        })
    });
    c.bench_function("nearest_lane_with_corridor_frames/20_centres", |b| {
        b.iter(|| {
            for (&p, f) in pts.iter().zip(&frames) {
                black_box(road.nearest_lane_with(black_box(p), f));
            }
        })
    });
}

fn collision(c: &mut Criterion) {
    let e = dense_merge(2, 1);
    let vs = e.world().vehicles();
    let (a, mut b) = (vs[0].clone(), vs[1].clone());
    b.state.x = a.state.x + 3.0;
    b.state.y = a.state.y + 1.0;
    b.state.theta = 0.3;
    c.bench_function("collision_check/near", |bch| {
        bch.iter(|| collide(black_box(&a), black_box(&b)))
    });
    let far = vs[1].clone();
    c.bench_function("collision_check/far", |bch| {
        bch.iter(|| collide(black_box(&a), black_box(&far)))
    });
}

criterion_group!(
    benches,
    labels_and_monitors,
    world_step,
    tracking,
    episode_step,
    frenet,
    lane_lookup,
    collision
);
criterion_main!(benches);
