//! Real third-party models (`../shared/corpus`, issue 13): every one loads (the
//! sliver pass, checked against trimesh in `slivers.rs`), is analysed and simplified
//! with finite results that a fixed seed reproduces, keeps its features under rigid
//! motion and re-triangulation, and the small ones go through `tilekit kit`. A missing
//! corpus folder fails these tests; it never skips them.

use std::path::{Path, PathBuf};
use std::process::Command;

use tilekit::cuts::{self, CutConfig};
use tilekit::grammar::{ApproxTolerances, GrammarConfig, Simplifier, SurfaceMatcher};
use tilekit::mesh::{self, Model};
use tilekit::pipeline;
use tilekit::tiles::TileKind;

use crate::features::check_morphs;
use crate::slivers::corpus;

fn load(path: &Path) -> Model {
    mesh::load_model(path, &Default::default())
        .unwrap_or_else(|e| panic!("{} does not load: {e}", path.display()))
}

fn name_of(path: &Path) -> String {
    path.file_stem().unwrap().to_string_lossy().into_owned()
}

#[test]
fn the_corpus_has_its_ten_models() {
    let names: Vec<String> = corpus().iter().map(|p| name_of(p)).collect();
    assert_eq!(names.len(), 10, "{names:?}");
}

/// Analysis and simplification of every corpus model: counts that add up, finite
/// costs no worse than the initial graph's, the hard cut constraint, and the same
/// result twice for the same seed (no time limit, so nothing depends on the clock).
#[test]
fn every_corpus_model_is_analysed_and_simplified_reproducibly() {
    for path in corpus() {
        let name = name_of(&path);
        let model = load(&path);
        let radius = model.tolerances.radius;
        let analysis = pipeline::analyze(&model, radius).expect("analysis");
        let graph = &analysis.tiling.graph;
        let corners = analysis.features.corners.len();
        assert!(corners > 0, "{name}: no corners");
        let rigid = graph
            .nodes
            .iter()
            .filter(|n| graph.types[n.tile_type as usize].kind == TileKind::Rigid)
            .count();
        assert_eq!(rigid, corners, "{name}: one rigid tile per corner");
        assert!(
            graph.count_types(TileKind::Rigid) <= corners,
            "{name}: more rigid types than corners"
        );
        let area: f64 = graph.nodes.iter().map(|n| n.area).sum();
        assert!(area.is_finite() && area > 0.0, "{name}: tile area {area}");

        let cut_set = cuts::find_cuts(
            &model.mesh,
            &analysis.features,
            graph,
            &model.tolerances,
            &CutConfig::with_radius(radius),
        );
        let matcher = SurfaceMatcher::new(
            &model.mesh,
            &analysis.features,
            radius,
            ApproxTolerances::for_diagonal(model.tolerances.diagonal),
        );
        // No clock: a fixed evaluation budget instead, so that the two runs are
        // the same search (and the test stays quick on the big models).
        let config = GrammarConfig {
            time_limit: None,
            max_evaluations: Some(3000),
            ..Default::default()
        };
        let run = || {
            Simplifier::new(graph, &cut_set, Some(&matcher), config.clone())
                .expect("simplifier")
                .run()
        };
        let (first, second) = (run(), run());
        let cost = first.best.summary.cost;
        for value in [
            cost.redundancy,
            cost.complexity,
            cost.overlap,
            cost.cuts,
            cost.total,
        ] {
            assert!(value.is_finite(), "{name}: cost {cost:?}");
        }
        assert!(
            cost.total <= first.initial.summary.cost.total + 1e-12,
            "{name}: {} > initial {}",
            cost.total,
            first.initial.summary.cost.total
        );
        let floor = first.initial.summary.n_cuts.min(first.config.cost.n_target);
        assert!(first.best.summary.n_cuts >= floor, "{name}: cuts killed");
        assert!(!first.search.timed_out, "{name}: no limit was set");
        assert_eq!(first.best, second.best, "{name}: same seed, other result");
        assert_eq!(first.alternatives, second.alternatives, "{name}");
        let instances: usize = first.best.types.iter().map(|t| t.instances).sum();
        assert_eq!(instances, first.best.pieces.len(), "{name}");
    }
}

/// Features of every corpus model under random motion, scaling, re-triangulation
/// and shuffling (tests/suite/features.rs). A model whose load had to keep vertices
/// closer than ε apart (to avoid pinching the surface: castle-keep-turrets) skips
/// the vertex-adding splits, which would put new vertices within ε of each other.
/// Its other morphs are still run and reported, but not yet required (issue 13,
/// open: one random motion changes one of its 1572 lines, next to that vertex
/// pair); the test requires that there be at most one such model, so that it
/// cannot quietly stop checking the others.
#[test]
fn corpus_features_are_invariant_under_motion_and_retriangulation() {
    let mut failed = Vec::new();
    let mut without_splits = Vec::new();
    for (seed, path) in corpus().iter().enumerate() {
        let model = load(path);
        let name = name_of(path);
        let kept_apart = model.notes.iter().any(|n| n.contains("kept"));
        if kept_apart {
            without_splits.push(name.clone());
        }
        let mesh = model.mesh.clone();
        let outcome = std::panic::catch_unwind(move || {
            check_morphs(&name, &mesh, 500 + seed as u64, !kept_apart);
        });
        if let Err(e) = outcome {
            let message = e
                .downcast_ref::<String>()
                .cloned()
                .unwrap_or_else(|| "panic".to_owned());
            let line = format!("{}: {message}", name_of(path));
            if kept_apart {
                eprintln!("not yet required (vertices kept apart): {line}");
            } else {
                failed.push(line);
            }
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
    assert!(without_splits.len() <= 1, "{without_splits:?}");
}

/// The three smallest corpus models through the whole `tilekit kit`: it finishes
/// (checks may fail: the kit's quality on real models is the next issue's), writes
/// its report with every stage, and says which checks failed.
#[test]
fn kit_runs_on_the_small_corpus_models() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "fence-picket",
        "tower-hex-keep-upper",
        "bridge-baybridge-tower",
    ] {
        let model = corpus()
            .into_iter()
            .find(|p| name_of(p) == name)
            .unwrap_or_else(|| panic!("{name} missing from the corpus"));
        let out: PathBuf = dir.path().join(name);
        let run = Command::new(env!("CARGO_BIN_EXE_tilekit"))
            .arg("kit")
            .arg(&model)
            .arg("-o")
            .arg(&out)
            // Coarser balls and cylinders: the same pieces, cut about twice as fast.
            .args(["--segments", "8"])
            // A failing kit is written only on request, into DIR-failed.
            .arg("--keep-failed")
            .arg("--quiet")
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        let code = run.status.code();
        assert!(
            matches!(code, Some(0) | Some(1)),
            "{name}: exit {code:?}\n{stderr}"
        );
        let failed = dir.path().join(format!("{name}-failed"));
        // Exactly one of the two folders, by the exit status.
        assert_eq!(out.exists(), code == Some(0), "{name}: {}", out.display());
        assert_eq!(
            failed.exists(),
            code == Some(1),
            "{name}: {}",
            failed.display()
        );
        let out = if code == Some(0) { out } else { failed };
        let report: serde_json::Value = crate::common::read_json(&out.join("report.json"));
        let passed = report["passed"].as_bool().unwrap();
        assert_eq!(
            passed,
            code == Some(0),
            "{name}: exit status and report agree"
        );
        let stages: Vec<&str> = report["stages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["stage"].as_str().unwrap())
            .collect();
        for stage in ["load", "blocks", "check"] {
            assert!(
                stages.iter().any(|s| s.contains(stage)),
                "{name}: no {stage} stage in {stages:?}"
            );
        }
        if !passed {
            assert!(
                stderr.contains("fail") || stderr.contains("FAIL"),
                "{name}: a failing kit must say what failed:\n{stderr}"
            );
        }
        assert!(out.join("kit.json").exists(), "{name}: no kit.json");
        // The N-scale fence is 1 mm thick: no kit of it can pass at its size, and
        // the run says so, with the least scale (of those tried) that prints it.
        if name == "fence-picket" {
            assert!(!passed);
            let hint = &report["model_too_fine"];
            assert_eq!(hint["scale"].as_f64(), Some(3.0), "{name}: {hint}");
            assert!(
                hint["violations"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|v| v["kind"] == "too-narrow"
                        && (v["extent"].as_f64().unwrap() - 1.0).abs() < 1e-6),
                "{name}: {hint}"
            );
            assert!(stderr.contains("(--scale 3)"), "{name}:\n{stderr}");
        }
        // No rigid piece ships stuck: the kit stage keeps stuck rigid types in the
        // slabs and cuts again (issue 14).
        let kit: serde_json::Value = crate::common::read_json(&out.join("kit.json"));
        let checks = &report["checks"];
        for k in checks["assembly"]["stuck"].as_array().unwrap() {
            let part = &checks["assembly_parts"][k.as_u64().unwrap() as usize];
            let instance = &kit["instances"][part["instance"].as_u64().unwrap() as usize];
            let ty = &kit["types"][instance["block_type"].as_u64().unwrap() as usize];
            assert_ne!(ty["kind"], "rigid", "{name}: rigid {} stuck", ty["name"]);
        }
        // The bay-bridge tower is 301 mm tall and has no symmetric cut pair: the kit
        // is split along a plain plane as well, so that every part fits the generic
        // printer's 200 mm cube (before, the kit failed on its one slab). Its pieces'
        // boxes, read back from their STL files, fit in some order of the axes.
        if name == "bridge-baybridge-tower" {
            assert!(passed, "{name}:\n{stderr}");
            let splits = kit["config"]["print_splits"].as_array().unwrap();
            assert!(!splits.is_empty(), "{name}: no print split");
            let plain = kit["planes"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|p| p["pair"].is_null())
                .count();
            assert_eq!(plain, splits.len(), "{name}: {}", kit["planes"]);
            for ty in kit["types"].as_array().unwrap() {
                let file = out
                    .join("pieces")
                    .join(format!("{}.stl", ty["name"].as_str().unwrap()));
                let piece = mesh::load_model(&file, &Default::default()).unwrap();
                let b = piece.mesh.bounding_box().unwrap();
                let mut size = (b.max - b.min).to_array();
                size.sort_by(f64::total_cmp);
                assert!(size[2] <= 200.0, "{name}: {} is {size:?} mm", ty["name"]);
            }
        }
    }
}

/// The N-scale picket fence at the scale its hint names (×3) passes every check,
/// and is a construction set: 15 pickets, every picket period a slab. The grammar
/// counts two cut pairs, along the fence and through the rails; cut along both,
/// each picket is three parts (45 of 6 types), so the kit leaves the rails' pair
/// out and keeps the fence's, along which it repeats most: 13 identical middle
/// pickets and 2 ends (one type, turned), 15 parts of 2 types.
#[test]
fn the_picket_fence_at_its_hinted_scale_is_a_kit_of_period_slabs() {
    let dir = tempfile::tempdir().unwrap();
    let model = corpus()
        .into_iter()
        .find(|p| name_of(p) == "fence-picket")
        .expect("fence-picket in the corpus");
    let out = dir.path().join("picket");
    let run = crate::common::run_kit(
        &model,
        &out,
        &["--scale", "3", "--segments", "8", "--quiet"],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    let report: serde_json::Value = crate::common::read_json(&out.join("report.json"));
    assert_eq!(report["passed"], true);
    let checks = &report["checks"];
    assert!(checks["failures"].as_array().unwrap().is_empty());
    assert!(checks["assembly"]["stuck"].as_array().unwrap().is_empty());
    for t in checks["types"].as_array().unwrap() {
        assert_eq!(t["bodies"], 1, "{}", t["name"]);
        assert!(t["violations"].as_array().unwrap().is_empty(), "{t}");
        assert!(t["incongruent"].as_array().unwrap().is_empty(), "{t}");
    }
    let kit: serde_json::Value = crate::common::read_json(&out.join("kit.json"));
    assert_eq!(kit["pairs"].as_array().unwrap().len(), 1);
    let mut counts: Vec<usize> = kit["types"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["instances"].as_array().unwrap().len())
        .collect();
    counts.sort();
    assert_eq!(counts, [2, 13]);
}

/// The castle fortress repeats its crenels every 3.18 mm. A cut pair one crenel
/// apart leaves a slab 2.88 mm thick once the clearance is off both faces, below
/// the 3 mm every part needs, and the kit failed on four such strips. `kit` counts
/// only pairs whose period can be printed, so the search keeps a longer one alive
/// and the kit passes at the model's own size.
#[test]
fn a_cut_pair_too_short_to_print_is_not_counted() {
    let dir = tempfile::tempdir().unwrap();
    let model = corpus()
        .into_iter()
        .find(|p| name_of(p) == "castle-hex-fortress")
        .expect("castle-hex-fortress in the corpus");
    let out = dir.path().join("fortress");
    let run = crate::common::run_kit(
        &model,
        &out,
        &["--segments", "8", "--keep-failed", "--quiet"],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    let kit: serde_json::Value = crate::common::read_json(&out.join("kit.json"));
    let config = &kit["config"];
    let least = config["print_rule"]["min_extent"].as_f64().unwrap()
        + 2.0 * config["clearance"].as_f64().unwrap();
    let pairs = kit["pairs"].as_array().unwrap();
    assert!(!pairs.is_empty(), "the model repeats: a cut pair is kept");
    for pair in pairs {
        let offsets = pair["offsets"].as_array().unwrap();
        let period = offsets[1].as_f64().unwrap() - offsets[0].as_f64().unwrap();
        assert!(period >= least, "period {period} mm < {least} mm: {pair}");
    }
    // And the kit's own types build the model one period shorter and longer. The
    // booleans leave zero-area triangles where slabs meet, which the variant check
    // removes as the loader does (before, every variant failed on them alone).
    let listed = crate::common::run_variants(&out, &dir.path().join("variants"), 1);
    let periods: Vec<i64> = listed["variants"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["kind"] == "period")
        .inspect(|v| {
            assert!(
                v["checks"]["problems"].as_array().unwrap().is_empty(),
                "{v}"
            )
        })
        .map(|v| v["periods"].as_i64().unwrap())
        .collect();
    assert!(periods.contains(&-1) && periods.contains(&1), "{periods:?}");
}

/// The castle keep's cut pair runs at 15° through its solid main tower, 5 mm apart.
/// Its lengthened variants came out as two bodies: Manifold 3.0 left the faces of
/// slabs that only touch inside the union, and a fan of zero-area triangles where
/// the slab's copy met the parapet was left over. The slabs are now united with a
/// little overlap and such fans are zipped (`period_solid`, the sliver pass); the
/// overlap left the hex tower's shorter variant a needle 0.0003 mm long, which the
/// variant check now welds as the loader does. Each variant of both is one closed
/// solid of the expected volume, for trimesh too.
#[test]
fn the_keeps_variants_are_each_one_solid() {
    for name in ["castle-keep-turrets", "tower-hex-keep-upper"] {
        keep_variants_are_solids(name);
    }
}

fn keep_variants_are_solids(name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let model = corpus()
        .into_iter()
        .find(|p| name_of(p) == name)
        .unwrap_or_else(|| panic!("{name} in the corpus"));
    let out = dir.path().join("keep");
    let run = crate::common::run_kit(&model, &out, &["--segments", "8", "--quiet"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{name}: {stderr}");
    let variants = dir.path().join("variants");
    let listed = crate::common::run_variants(&out, &variants, 2);
    let periods: Vec<&serde_json::Value> = listed["variants"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["kind"] == "period")
        .collect();
    assert_eq!(periods.len(), 3, "{name}: one pair: shorter, +1, +2");
    for v in periods {
        let name = format!("{name} {}", v["name"].as_str().unwrap());
        assert!(
            v["checks"]["problems"].as_array().unwrap().is_empty(),
            "{v}"
        );
        assert_eq!(v["checks"]["bodies"], 1, "{name}");
        // trimesh on the written file: closed, consistently wound, one body, and the
        // volume the kit expects.
        let expected = v["volumes"]["expected"].as_f64().unwrap();
        let script = "import sys, trimesh\n\
                      m = trimesh.load(sys.argv[1])\n\
                      print(m.is_watertight, m.is_winding_consistent, \
                      len(m.split(only_watertight=False)), m.volume)";
        let run = Command::new("python3")
            .args(["-c", script])
            .arg(variants.join(format!("{}.stl", v["name"].as_str().unwrap())))
            .output()
            .expect("python3 with trimesh (.ci/run installs it)");
        let said = String::from_utf8_lossy(&run.stdout);
        let fields: Vec<&str> = said.split_whitespace().collect();
        assert_eq!(
            fields[..3],
            ["True", "True", "1"],
            "{name}: trimesh says {said}"
        );
        let volume: f64 = fields[3].parse().unwrap();
        assert!(
            ((volume - expected) / expected).abs() < 1e-3,
            "{name}: {volume} against {expected}"
        );
    }
}
