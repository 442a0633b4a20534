//! The analysis stages' progress callbacks: a recording callback leaves every result
//! as it is, and what it hears is, per step, one total and a count that never goes
//! back and ends at that total.

use std::path::Path;

use tilekit::cuts::{self, CutConfig};
use tilekit::mesh::{self, Model};
use tilekit::pipeline;

fn fixture(name: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
    mesh::load_model(&path, &Default::default()).expect("fixture loads")
}

/// Every `(what, done, of)` call, in order.
type Calls = Vec<(String, usize, usize)>;

/// The steps in the order they first report, each checked: one `of`, `done` never
/// decreasing and at most `of`, the last call `done == of`, and no step coming back
/// once another has started.
fn steps(calls: &Calls) -> Vec<(String, usize)> {
    let mut steps: Vec<(String, usize)> = Vec::new();
    let mut last_done = 0;
    for (what, done, of) in calls {
        match steps.last() {
            Some((w, o)) if w == what => {
                assert_eq!(o, of, "{what}: the total changed");
                assert!(*done >= last_done, "{what}: {done} after {last_done}");
            }
            _ => {
                if let Some((w, o)) = steps.last() {
                    assert_eq!(last_done, *o, "{w} ended at {last_done} of {o}");
                }
                assert!(
                    steps.iter().all(|(w, _)| w != what),
                    "{what} reported again after another step"
                );
                steps.push((what.clone(), *of));
            }
        }
        assert!(done <= of, "{what}: {done} of {of}");
        last_done = *done;
    }
    if let Some((w, o)) = steps.last() {
        assert_eq!(last_done, *o, "{w} ended at {last_done} of {o}");
    }
    steps
}

#[test]
fn the_analysis_with_a_recording_callback_equals_the_one_without() {
    let model = fixture("house");
    let radius = model.tolerances.radius;
    let plain = pipeline::analyze(&model, radius).expect("analysis");
    let mut calls: Calls = Vec::new();
    let recorded = pipeline::analyze_with_progress(&model, radius, &mut |what, done, of| {
        calls.push((what.to_owned(), done, of))
    })
    .expect("analysis");

    assert_eq!(recorded.features, plain.features);
    let (a, b) = (&recorded.symmetry, &plain.symmetry);
    assert_eq!(a.classes, b.classes);
    assert_eq!(a.class_of_corner, b.class_of_corner);
    assert_eq!(a.pose_of_corner, b.pose_of_corner);
    assert_eq!(
        (
            a.stats.corners,
            a.stats.buckets,
            a.stats.comparisons,
            a.stats.samples
        ),
        (
            b.stats.corners,
            b.stats.buckets,
            b.stats.comparisons,
            b.stats.samples
        )
    );
    assert_eq!(recorded.tiling.graph, plain.tiling.graph);
    assert_eq!(
        (
            recorded.tiling.stats.samples,
            recorded.tiling.stats.stretches
        ),
        (plain.tiling.stats.samples, plain.tiling.stats.stretches)
    );

    // The house: 200 corners, 204 stretches (tests/suite/tiles.rs).
    let graph = &plain.tiling.graph;
    let steps = steps(&calls);
    let names: Vec<&str> = steps.iter().map(|(w, _)| w.as_str()).collect();
    assert_eq!(
        names,
        [
            "symmetry: corners",
            "tiles: stretch profiles",
            "tiles: corner areas",
            "tiles: tile pairs"
        ]
    );
    assert_eq!(steps[0].1, 200);
    assert_eq!(steps[1].1, 204);
    assert_eq!(steps[2].1, 200);
    assert_eq!(steps[3].1, graph.edges.len());
    // Once per unit, so a counter can be redrawn as often as it likes.
    assert_eq!(calls.len(), 200 + 204 + 200 + graph.edges.len() + 4);
}

#[test]
fn the_cuts_with_a_recording_callback_equal_the_ones_without() {
    let model = fixture("house");
    let radius = model.tolerances.radius;
    let analysis = pipeline::analyze(&model, radius).expect("analysis");
    let graph = &analysis.tiling.graph;
    let config = CutConfig::with_radius(radius);
    let plain = cuts::find_cuts(
        &model.mesh,
        &analysis.features,
        graph,
        &model.tolerances,
        &config,
    );
    let mut calls: Calls = Vec::new();
    let recorded = cuts::find_cuts_with_progress(
        &model.mesh,
        &analysis.features,
        graph,
        &model.tolerances,
        &config,
        &mut |what, done, of| calls.push((what.to_owned(), done, of)),
    );
    assert_eq!(recorded.directions, plain.directions);
    assert_eq!(recorded.planes, plain.planes);
    assert_eq!(recorded.pairs, plain.pairs);
    assert_eq!(recorded.candidates, plain.candidates);
    assert!(!plain.pairs.is_empty(), "the house has cut pairs");
    assert_eq!(
        steps(&calls),
        [("cuts: directions".to_owned(), plain.directions.len())]
    );
}
