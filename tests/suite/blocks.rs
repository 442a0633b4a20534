//! Volumetric blocks and kit checks (paper Sec. 5): the pieces partition the model,
//! every instance is its type at its pose, clearance only removes material, the
//! fence and house kits pass every check with a complete assembly order, the cells of `--pieces cuts` partition the whole model, the kit does not
//! depend on where the model stands, and `tilekit kit` writes a folder or nothing.

use std::path::Path;
use std::process::Command;

use glam::{DMat3, DVec3};
use tilekit::blocks::{BlockConfig, BlockKind, Kit, PieceMode};
use tilekit::grammar::GrammarConfig;
use tilekit::mesh::{self, Model};
use tilekit::pipeline;

fn fixture(name: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
    mesh::load_model(&path, &Default::default()).expect("fixture loads")
}

fn kit_of(model: &Model, config: &BlockConfig) -> Kit {
    pipeline::kit(
        model,
        model.tolerances.radius,
        GrammarConfig::default(),
        config,
    )
    .expect("kit")
    .kit
}

fn coarse() -> BlockConfig {
    // Coarse balls keep the test quick; the identities do not depend on it. Every
    // rigid piece is cut, printable or not: these tests are about the cutting (the
    // printability rule's own tests are below).
    BlockConfig {
        resolution: tilekit::blocks::shape::Resolution { segments: 12 },
        print_rule: None,
        ..BlockConfig::default()
    }
}

/// Every instance is its type at its pose.
fn assert_congruence(kit: &Kit) {
    for (i, inst) in kit.instances.iter().enumerate() {
        assert!(
            inst.congruence.holds(),
            "instance {i} of {}: {:?}",
            kit.types[inst.block_type].name,
            inst.congruence
        );
    }
}

/// The identities every kit must satisfy.
fn assert_partition(kit: &Kit) {
    let v = &kit.volumes;
    assert!(
        v.covered > 0.0 && v.covered <= v.model * (1.0 + 1e-6),
        "{v:?}"
    );
    // Σ exact pieces = the union of all tile regions ∩ model, computed on its own.
    let identity = (v.pieces_exact - v.covered).abs() / v.covered;
    assert!(
        identity < 0.005,
        "pieces add up to {identity:.4} off: {v:?}"
    );
    assert!(v.overlaps < 1e-3 * v.covered, "overlaps {v:?}");
    // Clearance only removes, and at most clearance × area.
    let loss = v.pieces_exact - v.pieces;
    assert!(loss > 0.0, "clearance removed nothing: {v:?}");
    assert!(loss <= kit.config.clearance * v.exact_area, "{v:?}");
    // Every instance belongs to exactly one type, and is it.
    let mut seen = vec![0usize; kit.instances.len()];
    for (t, ty) in kit.types.iter().enumerate() {
        assert!(!ty.instances.is_empty());
        for &i in &ty.instances {
            seen[i] += 1;
            assert_eq!(kit.instances[i].block_type, t);
        }
        // The printed solid is the representative's cut, moved into the type frame.
        let rep = &kit.instances[ty.instances[0]];
        let placed = kit.placed(ty.instances[0]);
        let d = tilekit::check::hausdorff(&placed, &rep.solid, 200).unwrap();
        assert!(d < 1e-3, "{}: printed solid is {d} mm off its cut", ty.name);
    }
    assert!(seen.iter().all(|&n| n == 1));
    for inst in &kit.instances {
        // Its own clearance cut lies within its exact cut.
        assert!(
            inst.volume <= inst.exact_volume + 1e-6,
            "{} > {}",
            inst.volume,
            inst.exact_volume
        );
    }
}

#[test]
fn fence_pieces_partition_the_covered_model_and_instances_are_their_types() {
    let model = fixture("fence");
    let kit = kit_of(&model, &coarse());
    assert_partition(&kit);
    assert_congruence(&kit);
    // The fence's two rigid tile types (post tops and rail ends) survive as types.
    assert!(kit.count_types(BlockKind::Rigid) >= 2);
    assert_eq!(
        kit.count_instances(BlockKind::Rigid),
        kit.instances
            .iter()
            .filter(|i| kit.types[i.block_type].kind == BlockKind::Rigid)
            .count()
    );
    // Rigid pieces never cross a chosen cut plane; slippable ones were split there.
    for inst in &kit.instances {
        let b = inst.exact.bounding_box().unwrap();
        for plane in &kit.planes {
            let corners = [b.min, b.max];
            let lo = corners
                .iter()
                .map(|c| plane.normal.dot(*c))
                .fold(f64::MAX, f64::min);
            let hi = corners
                .iter()
                .map(|c| plane.normal.dot(*c))
                .fold(f64::MIN, f64::max);
            let crosses = lo < plane.offset - 0.01 && hi > plane.offset + 0.01;
            if crosses {
                // The box may straddle; the solid itself must not.
                let below = inst
                    .exact
                    .positions
                    .iter()
                    .any(|p| plane.normal.dot(*p) < plane.offset - 0.01);
                let above = inst
                    .exact
                    .positions
                    .iter()
                    .any(|p| plane.normal.dot(*p) > plane.offset + 0.01);
                assert!(!(below && above), "a piece crosses cut plane {plane:?}");
            }
        }
    }
}

#[test]
fn the_kit_does_not_depend_on_where_the_model_stands() {
    let model = fixture("window-wall");
    let turned = {
        // A quarter turn about z and a shift: the same model, elsewhere.
        let r = DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z);
        let mesh = model.mesh.transformed(r, DVec3::new(40.0, -13.0, 7.5));
        mesh::model_from_mesh(mesh, &Default::default()).expect("turned model")
    };
    let a = kit_of(&model, &coarse());
    let b = kit_of(&turned, &coarse());
    // (Congruence does not hold for every instance here yet: docs/results.md.)
    assert_partition(&a);
    assert_partition(&b);
    // Rigid pieces: the same ones, with the same volumes.
    assert_eq!(
        a.count_instances(BlockKind::Rigid),
        b.count_instances(BlockKind::Rigid)
    );
    let rigid_volumes = |k: &Kit| {
        let mut v: Vec<f64> = k
            .instances
            .iter()
            .filter(|i| k.types[i.block_type].kind == BlockKind::Rigid)
            .map(|i| i.exact_volume)
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    for (x, y) in rigid_volumes(&a).iter().zip(rigid_volumes(&b)) {
        assert!((x - y).abs() <= 1e-3 * x.max(1.0), "{x} vs {y}");
    }
    // The covered volume and all pieces together. (How the slippable part is split
    // into bars and plates still depends on the pose: docs/results.md, "Kits".)
    assert!((a.volumes.covered - b.volumes.covered).abs() < 1e-4 * a.volumes.covered);
    assert!((a.volumes.pieces_exact - b.volumes.pieces_exact).abs() < 1e-4 * a.volumes.covered);
}

#[test]
fn cut_cells_partition_the_whole_model() {
    let model = fixture("bridge");
    let config = BlockConfig {
        mode: PieceMode::Cuts,
        ..coarse()
    };
    let kit = kit_of(&model, &config);
    let v = &kit.volumes;
    assert!((v.covered - v.model).abs() < 1e-6 * v.model);
    assert!((v.pieces_exact - v.model).abs() < 0.005 * v.model, "{v:?}");
    assert!(kit.types.iter().all(|t| t.kind == BlockKind::Cell));
    // Every chosen plane cuts the model once more.
    assert!(!kit.planes.is_empty());
    assert!(
        kit.instances.len() > kit.planes.len(),
        "{} cells",
        kit.instances.len()
    );
    assert!(kit.types.len() <= kit.instances.len());
    assert_congruence(&kit);
}

fn tilekit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tilekit"))
}

#[test]
fn kit_refuses_a_non_empty_folder_and_leaves_nothing_half_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("kit");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/window-wall.stl");
    let run = crate::common::run_kit(&model, &out, &["--quiet"]);
    // A place the user must change: exit 2, as for other input to fix.
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("not empty") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "mine"
    );
    // A bad printer stops before anything is written, and no staging folder stays.
    let fresh = dir.path().join("fresh");
    let run = crate::common::run_kit(&model, &fresh, &["--printer", "no-such-printer", "--quiet"]);
    assert_ne!(run.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&run.stderr).contains("no-such-printer"));
    assert!(!fresh.exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty());
}

/// The bridge repeats its arch four times: by default each middle arch is a slab
/// of one type and the two ends another (4 slabs of 2 types); with
/// `--no-period-slabs` the kit is cut along the pair's own two planes only, into 3
/// slabs, none alike. kit.json says which.
#[test]
fn period_slabs_are_one_type_and_the_flag_turns_them_off() {
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/bridge.stl");
    for (flag, slabs, types, on) in [(None, 4, 2, true), (Some("--no-period-slabs"), 3, 3, false)] {
        let out = dir.path().join(if on { "periods" } else { "plain" });
        let mut args = vec!["--segments", "8", "--quiet"];
        args.extend(flag);
        let run = crate::common::run_kit(&model, &out, &args);
        assert_eq!(
            run.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let kit: serde_json::Value = crate::common::read_json(&out.join("kit.json"));
        assert_eq!(kit["config"]["period_slabs"], on);
        assert_eq!(
            kit["instances"].as_array().unwrap().len(),
            slabs,
            "{flag:?}"
        );
        assert_eq!(kit["types"].as_array().unwrap().len(), types, "{flag:?}");
        assert_eq!(kit["pairs"].as_array().unwrap().len(), 1);
        assert_eq!(kit["planes"].as_array().unwrap().len(), slabs - 1);
    }
}

/// `--cuts 1` keeps one cut pair, as its help says, even where the search leaves
/// two alive because nothing kills them (the house's x and z periods), so the
/// house's kit is 24 window frames and 3 wall slabs, 27 printed parts, instead of
/// 24 and 12.
#[test]
fn kit_cuts_along_no_more_pairs_than_asked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("house");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/house.stl");
    let run = crate::common::run_kit(
        &model,
        &out,
        &["--cuts", "1", "--segments", "12", "--quiet"],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    let kit: serde_json::Value = crate::common::read_json(&out.join("kit.json"));
    let pairs = kit["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 1, "{pairs:?}");
    assert_eq!(kit["slippable_variants"], 2);
    assert_eq!(kit["instances"].as_array().unwrap().len(), 27);
}

/// The tower's grammar counts two perpendicular cut pairs. By default the kit is
/// cut along one, since without the other it passes with fewer printed parts and
/// fewer types, and report.json says which pair was left out and what it came to;
/// `--every-pair` cuts along both.
#[test]
fn kit_leaves_out_a_pair_that_only_adds_parts_unless_every_pair() {
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/tower.stl");
    let mut figures = Vec::new();
    for every in [false, true] {
        let out = dir.path().join(format!("tower-{every}"));
        let mut args = vec!["--segments", "12", "--quiet"];
        if every {
            args.push("--every-pair");
        }
        let run = crate::common::run_kit(&model, &out, &args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(0), "{stderr}");
        let kit: serde_json::Value = crate::common::read_json(&out.join("kit.json"));
        let report: serde_json::Value = crate::common::read_json(&out.join("report.json"));
        assert_eq!(report["passed"], true);
        assert_eq!(kit["config"]["pairs_by_parts"], !every);
        let parts = report["checks"]["assembly_parts"].as_array().unwrap().len();
        let types = kit["types"].as_array().unwrap().len();
        let pairs: Vec<u64> = kit["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["pair"].as_u64().unwrap())
            .collect();
        figures.push((parts, types, pairs, report["cut_pairs_left_out"].clone()));
    }
    let (parts, types, pairs, left_out) = &figures[0];
    let (all_parts, all_types, all_pairs, none_left_out) = &figures[1];
    assert_eq!(all_pairs.len(), 2, "{all_pairs:?}");
    assert_eq!(pairs.len(), 1, "{pairs:?}");
    assert!(all_pairs.contains(&pairs[0]));
    assert!(
        parts < all_parts && types <= all_types,
        "{parts}/{types} against {all_parts}/{all_types}"
    );
    assert_eq!(none_left_out.as_array().unwrap().len(), 0);
    let left_out = left_out.as_array().unwrap();
    assert_eq!(left_out.len(), 1, "{left_out:?}");
    let gone = left_out[0]["pair"].as_u64().unwrap();
    assert!(all_pairs.contains(&gone) && gone != pairs[0]);
    assert_eq!(left_out[0]["why"], "fewer-parts");
    assert_eq!(
        left_out[0]["with"],
        serde_json::json!([all_parts, all_types])
    );
    assert_eq!(left_out[0]["without"], serde_json::json!([parts, types]));
}

/// `--radius-rel auto` cuts a kit at every candidate and keeps the best by the
/// documented order: passed, then most cut pairs, then fewest printed parts, then
/// fewest types. On the bridge, r = 1.5 % gives one part and no cut pair, 3 % four
/// parts along one pair: the pair wins over the parts. A candidate that cannot be
/// cut (r above half the model) is reported and passed over. The kit kept is the
/// kit that `--radius-rel` at the kept fraction makes.
#[test]
fn kit_chooses_its_radius_by_pairs_then_parts_and_reports_every_candidate() {
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/bridge.stl");
    let auto = dir.path().join("auto");
    let run = crate::common::run_kit(
        &model,
        &auto,
        &[
            "--radius-rel",
            "auto",
            "--radius-candidates",
            "0.015,0.9,0.03",
            "--segments",
            "12",
        ],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("radius 3/3"), "{stderr}");
    let report: serde_json::Value = crate::common::read_json(&auto.join("report.json"));
    let choice = &report["radius_choice"];
    let tried = choice["tried"].as_array().unwrap();
    let fractions: Vec<f64> = tried
        .iter()
        .map(|t| t["radius_rel"].as_f64().unwrap())
        .collect();
    assert_eq!(fractions, [0.015, 0.9, 0.03]);
    assert!(tried[1]["passed"].is_null());
    let error = tried[1]["error"].as_str().unwrap();
    assert!(error.contains("more than half"), "{error}");
    // The order, recomputed from the rows.
    let key = |t: &serde_json::Value| {
        let n = |f: &str| t[f].as_u64().unwrap();
        (
            !t["passed"].as_bool().unwrap(),
            u64::MAX - n("cut_pairs"),
            n("printed_parts"),
            n("types"),
        )
    };
    let best = [&tried[0], &tried[2]]
        .into_iter()
        .min_by_key(|t| key(t))
        .unwrap();
    assert_eq!(choice["chosen"], best["radius_rel"]);
    assert_eq!(choice["chosen"], 0.03, "{choice}");
    assert_eq!(tried[0]["cut_pairs"], 0, "{choice}");
    assert!(
        tried[0]["printed_parts"].as_u64() < tried[2]["printed_parts"].as_u64(),
        "{choice}"
    );
    let diagonal = report["radius"].as_f64().unwrap() / 0.03;
    assert!((tried[0]["radius"].as_f64().unwrap() - 0.015 * diagonal).abs() < 1e-9);
    // The kit kept is the one the fixed fraction makes.
    let fixed = dir.path().join("fixed");
    let run = crate::common::run_kit(
        &model,
        &fixed,
        &["--radius-rel", "0.03", "--segments", "12", "--quiet"],
    );
    assert_eq!(run.status.code(), Some(0));
    let fixed_report: serde_json::Value = crate::common::read_json(&fixed.join("report.json"));
    assert!(fixed_report["radius_choice"].is_null());
    assert_eq!(fixed_report["radius"], report["radius"]);
    assert_eq!(fixed_report["kit"], report["kit"]);
    assert_eq!(
        fixed_report["checks"]["assembly_parts"]
            .as_array()
            .unwrap()
            .len() as u64,
        best["printed_parts"].as_u64().unwrap()
    );
    // No candidate that can be cut: the first one's error, and nothing written.
    let none = dir.path().join("none");
    let run = crate::common::run_kit(
        &model,
        &none,
        &["--radius-rel", "auto", "--radius-candidates", "0.9", "-q"],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_ne!(run.status.code(), Some(0));
    assert!(stderr.contains("more than half the model"), "{stderr}");
    assert!(!none.exists());
    // Neither a fraction nor `auto`: clap's usage error names the value.
    let run = crate::common::run_kit(&model, &none, &["--radius-rel", "big"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("`big` is neither"), "{stderr}");
}

/// A kit whose checks fail writes nothing, unless `--keep-failed`, and then into
/// DIR-failed: a folder named DIR always holds a kit that passed.
#[test]
fn a_failing_kit_is_written_only_when_asked_and_named_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tower");
    let failed = dir.path().join("tower-failed");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/tower.stl");
    // A printer whose build volume is a 12 mm cube: even split along the four more
    // planes `kit` may add for the printer, the tower's slabs fit it in no
    // orientation (a 40 mm cube took one such split, at 31.5 mm up, and passed).
    let printer = dir.path().join("small.toml");
    std::fs::write(
        &printer,
        "name = \"Small\"\nprotocol = \"marlin\"\nbaud = 115200\n\
         build_volume = [12.0, 12.0, 12.0]\nnozzle_diameter = 0.4\n\
         filament_diameter = 1.75\nheated_bed = true\nclearance = 0.15\n",
    )
    .unwrap();
    let kit = |extra: &[&str]| {
        tilekit()
            .arg("kit")
            .arg(&model)
            .arg("-o")
            .arg(&out)
            .arg("--printer")
            .arg(&printer)
            .args(["--segments", "12", "--quiet"])
            .args(extra)
            .output()
            .unwrap()
    };
    let run = kit(&[]);
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("no kit written") && stderr.contains("--keep-failed"),
        "{stderr}"
    );
    assert!(
        stderr.contains("fits the build volume in no orientation"),
        "{stderr}"
    );
    assert!(!out.exists() && !failed.exists());
    let run = kit(&["--keep-failed"]);
    assert_eq!(run.status.code(), Some(1));
    assert!(!out.exists());
    let report: serde_json::Value = crate::common::read_json(&failed.join("report.json"));
    assert_eq!(report["passed"], false);
    // A second failing run does not replace it unasked: refused before any work
    // (exit 2, a place to change), not after the whole run.
    let run = kit(&["--keep-failed"]);
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("not empty"));
    assert!(failed.join("report.json").is_file());
    let leftovers = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .count();
    assert_eq!(leftovers, 0);
}

#[test]
fn kit_writes_a_folder_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("kit");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/window-wall.stl");
    let run = crate::common::run_kit(&model, &out, &["--segments", "12", "--quiet"]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("partition:"), "{stdout}");
    for file in ["kit.json", "report.json", "model.stl"] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let (kit, model_mesh, source) = tilekit::blocks::folder::read_kit(&out).expect("reads back");
    assert!(source.unwrap().ends_with("window-wall.stl"));
    assert!(!model_mesh.triangles.is_empty());
    for t in &kit.types {
        assert!(out.join("pieces").join(format!("{}.stl", t.name)).is_file());
        // The STL holds the printed solid: same volume as recorded.
        let v = t.solid.signed_volume();
        assert!(
            (v - t.volume).abs() < 1e-3 * t.volume.max(1.0),
            "{}: {v} vs {}",
            t.name,
            t.volume
        );
    }
    let report: serde_json::Value = crate::common::read_json(&out.join("report.json"));
    assert_eq!(report["format"], "tilekit-report");
    assert_eq!(
        report["kit"]["rigid_pieces"].as_u64().unwrap() as usize,
        kit.count_instances(BlockKind::Rigid)
    );
    // Exit status agrees with the report.
    assert_eq!(run.status.success(), report["passed"].as_bool().unwrap());
    // The builder's figures: every printed copy is on a plate, and the largest
    // part's print time and filament come from slicing it (a 20 % infill part takes
    // less filament than its volume, and some time per layer).
    let builder = &report["builder"];
    let on_plates: u64 = builder["parts_per_plate"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(on_plates as usize, kit.instances.len());
    let largest = kit
        .types
        .iter()
        .max_by(|a, b| a.volume.total_cmp(&b.volume))
        .unwrap();
    assert_eq!(builder["largest_part"]["name"], largest.name.as_str());
    let estimate = &builder["largest_part"]["estimate"];
    let filament = estimate["filament_mm3"].as_f64().unwrap();
    assert!(
        filament > 0.1 * largest.volume && filament < largest.volume,
        "{filament} mm³ of filament for {} mm³",
        largest.volume
    );
    let layers = estimate["layers"].as_u64().unwrap() as f64;
    assert!(estimate["seconds"].as_f64().unwrap() > layers);
    assert!(stdout.contains("largest part: "), "{stdout}");
}

/// The stages before the blocks, at the model's default radius and grammar settings,
/// kept for a [`tilekit::blocks::KitInput`].
struct Stages {
    features: tilekit::features::Features,
    graph: tilekit::tiles::TileGraph,
    cuts: tilekit::cuts::GlobalCuts,
    grammar: tilekit::grammar::Grammar,
}

impl Stages {
    fn of(model: &Model) -> Stages {
        let analysis =
            tilekit::pipeline::analyze(model, model.tolerances.radius).expect("analysis");
        let graph = analysis.tiling.graph;
        // The kit's search: the paper's cost and our printability term.
        let mut config = GrammarConfig::default();
        config.cost.alpha_p = 1.0;
        config.cost.min_material = 30.0;
        let (cuts, grammar) =
            tilekit::pipeline::simplify(model, &analysis.features, &graph, config)
                .expect("grammar");
        Stages {
            features: analysis.features,
            graph,
            cuts,
            grammar,
        }
    }

    fn input<'a>(&'a self, model: &'a Model) -> tilekit::blocks::KitInput<'a> {
        tilekit::blocks::KitInput {
            mesh: &model.mesh,
            features: &self.features,
            graph: &self.graph,
            cuts: &self.cuts,
            simplified: &self.grammar.best,
        }
    }
}

/// The kit as `tilekit kit` makes and checks it (`pipeline::cut_and_check`, with the
/// default resolution and a common printer): no failed check, and every printed
/// part goes in by a straight motion.
fn assert_every_check_passes(name: &str) -> Kit {
    assert_every_check_passes_with_grammars(name).0
}

/// Progress that goes nowhere.
struct Quiet;

impl tilekit::pipeline::KitRounds for Quiet {
    fn begin(&mut self, _: &'static str) {}
    fn step(&mut self, _: &str, _: usize, _: usize) {}
    fn end(&mut self, _: &'static str, _: &str) {}
    fn again(&mut self, _: &str) {}
}

/// `pipeline::cut_and_check` on a fixture's stages, with the growth rounds'
/// simplifier made as `tilekit kit` makes it.
fn cut_and_check_fixture(
    model: &Model,
    stages: &Stages,
    config: &BlockConfig,
    check: &tilekit::check::CheckConfig,
) -> tilekit::pipeline::CheckedKit {
    let input = stages.input(model);
    let matcher = tilekit::pipeline::surface_matcher(model, &stages.features, &stages.graph);
    let material = tilekit::pipeline::tile_material(model, &stages.graph);
    let grower = tilekit::pipeline::simplifier_for(
        &stages.graph,
        &stages.cuts,
        &matcher,
        stages.grammar.config.clone(),
        Some(&material),
    )
    .expect("simplifier");
    tilekit::pipeline::cut_and_check(&input, config, check, Some(&grower), &mut Quiet).expect("kit")
}

/// [`assert_every_check_passes`], with the search's grammar and the one the kit was
/// cut from.
fn assert_every_check_passes_with_grammars(
    name: &str,
) -> (
    Kit,
    tilekit::grammar::Simplified,
    tilekit::grammar::Simplified,
) {
    let model = fixture(name);
    let stages = Stages::of(&model);
    let config = tilekit::check::CheckConfig::for_printer(0.4, [220.0, 220.0, 250.0]);
    let checked = cut_and_check_fixture(&model, &stages, &BlockConfig::default(), &config);
    let (kit, report, cut_from) = (checked.kit, checked.report, checked.grammar);
    assert!(report.failures.is_empty(), "{name}: {:#?}", report.failures);
    // Issue 14: at least one alive cut pair on every fixture.
    assert!(!kit.pairs.is_empty(), "{name}: no cut pair");
    assert_eq!(report.assembly_parts.len(), printed_parts(&kit), "{name}");
    let order = report.assembly.as_ref().expect("assembly computed");
    assert!(order.complete());
    // Every printed part is placed exactly once.
    let mut placed: Vec<usize> = order.steps.iter().map(|s| s.piece).collect();
    placed.sort_unstable();
    assert_eq!(placed, (0..report.assembly_parts.len()).collect::<Vec<_>>());
    // And every instance has at least one part.
    let mut instances: Vec<usize> = report.assembly_parts.iter().map(|p| p.instance).collect();
    instances.dedup();
    assert_eq!(instances, (0..kit.instances.len()).collect::<Vec<_>>());
    // The pieces cover the whole model.
    assert!(
        (kit.volumes.pieces_exact - kit.volumes.model).abs() < 1e-5 * kit.volumes.model,
        "{:?} {} pieces {} types",
        kit.volumes,
        kit.instances.len(),
        kit.types.len()
    );
    (kit, stages.grammar.best, cut_from)
}

/// The kit's printed parts: each piece's connected bodies.
fn printed_parts(kit: &Kit) -> usize {
    kit.types
        .iter()
        .map(|t| tilekit::blocks::split_bodies(&t.solid).len() * t.instances.len())
        .sum()
}

/// The kit's rigid instances.
fn rigid_instances(kit: &Kit) -> Vec<&tilekit::blocks::Instance> {
    kit.instances
        .iter()
        .filter(|i| kit.types[i.block_type].kind == BlockKind::Rigid)
        .collect()
}

/// The kit stage keeps nubs in the slabs: rigid types whose parts keep the rule
/// but are each below three times its least volume, when the kit without them
/// passes too with fewer parts. No fixture's rigid types are that small at the
/// default 30 mm³ (the tower's merlons are 116 mm³), so the rule here asks 40 mm³:
/// the merlons still print, but are nubs (under 120), and the tower is its slabs
/// alone; with `nubs_by_parts` off they are cut out as before.
#[test]
fn nubs_stay_in_the_slabs_when_that_leaves_fewer_parts() {
    let model = fixture("tower");
    let stages = Stages::of(&model);
    let rule = tilekit::check::PrintRule {
        min_volume: 40.0,
        ..tilekit::check::PrintRule::for_nozzle(0.4)
    };
    let check =
        tilekit::check::CheckConfig::for_printer(0.4, [220.0, 220.0, 250.0]).with_rule(rule);
    let kit_with = |nubs_by_parts: bool| {
        let config = BlockConfig {
            print_rule: Some(rule),
            nubs_by_parts,
            ..BlockConfig::default()
        };
        cut_and_check_fixture(&model, &stages, &config, &check)
    };
    let kept = kit_with(false);
    let merged = kit_with(true);
    assert!(kept.report.passed() && merged.report.passed());
    // Cut out: the 8 merlons, 116 mm³ each, keep the rule at 40 mm³.
    let merlons: Vec<&tilekit::blocks::BlockType> = kept
        .kit
        .types
        .iter()
        .filter(|t| t.kind == BlockKind::Rigid)
        .collect();
    assert_eq!(merlons.len(), 1);
    assert_eq!(merlons[0].instances.len(), 8);
    assert!(
        (40.0..120.0).contains(&merlons[0].volume),
        "{}",
        merlons[0].volume
    );
    assert!(kept.config.nubs.is_empty());
    // Kept in: no rigid part, fewer parts, no more types, and the kit says why.
    assert_eq!(merged.kit.count_instances(BlockKind::Rigid), 0);
    assert!(merged.report.assembly_parts.len() < kept.report.assembly_parts.len());
    assert!(merged.kit.types.len() <= kept.kit.types.len());
    let grammar_type = merlons[0].grammar_type.expect("a grammar type");
    assert_eq!(merged.config.nubs, vec![grammar_type]);
    let absorbed = merged
        .kit
        .absorbed
        .iter()
        .find(|a| a.grammar_type == grammar_type)
        .expect("the merlons are listed as kept in");
    assert!(absorbed.nub && !absorbed.stuck && absorbed.pieces == 8);
    assert!(
        merged
            .recuts
            .iter()
            .any(|r| matches!(r, tilekit::pipeline::Recut::Nubs { .. }))
    );
    // The material is all there: the slabs took the merlons in.
    assert!(
        (merged.kit.volumes.pieces_exact - merged.kit.volumes.model).abs()
            < 1e-5 * merged.kit.volumes.model
    );
}

#[test]
fn the_fence_kit_passes_every_check() {
    assert_every_check_passes("fence");
}

/// The house's window corners alone are crumbs (22.6 mm³, walls of 0.01 mm): the
/// kit stage grows them along the windows' frames until each window is one piece,
/// and every window comes out the same type.
#[test]
fn the_house_kit_passes_every_check_with_whole_windows() {
    let (kit, searched, cut_from) = assert_every_check_passes_with_grammars("house");
    // The windows come from growing: more classes collapsed than the search chose.
    assert!(cut_from.collapsed_classes.len() > searched.collapsed_classes.len());
    for c in &searched.collapsed_classes {
        assert!(cut_from.collapsed_classes.contains(c));
    }
    let rigid = rigid_instances(&kit);
    // 24 windows (12 on each face), one type.
    assert_eq!(rigid.len(), 24);
    // Issue 14's bound: at most 30 printed parts. The search keeps the house's x
    // and z periods; cut along both, the walls are 12 slabs of 9 types (36 parts).
    // Without the z pair they are 4 columns, two of them alike: 28 parts of 4
    // types, and the x pair, along which the house repeats most, stays.
    assert_eq!(printed_parts(&kit), 28);
    assert_eq!(kit.pairs.len(), 1, "{:?}", kit.pairs);
    assert!(kit.pairs[0].normal.x.abs() > 0.999, "{:?}", kit.pairs);
    assert_eq!(kit.types.len(), 4);
    assert_eq!(
        kit.types
            .iter()
            .filter(|t| t.kind == BlockKind::Rigid)
            .count(),
        1
    );
    let model = fixture("house");
    let analysis = tilekit::pipeline::analyze(&model, model.tolerances.radius).unwrap();
    let corners = &analysis.features.corners;
    let graph = &analysis.tiling.graph;
    for instance in rigid {
        // Its corners are the 8 of one window: 4 on the face, 4 at the recess
        // bottom, within the window's 10 × 15 mm opening.
        let positions: Vec<glam::DVec3> = instance
            .members
            .iter()
            .filter_map(|&m| match graph.nodes[m as usize].source {
                Some(tilekit::tiles::TileSource::Corner { corner, .. }) => {
                    Some(corners[corner as usize].position)
                }
                _ => None,
            })
            .collect();
        assert_eq!(positions.len(), 8, "{:?}", instance.members);
        let lo = positions
            .iter()
            .fold(glam::DVec3::INFINITY, |a, p| a.min(*p));
        let hi = positions
            .iter()
            .fold(glam::DVec3::NEG_INFINITY, |a, p| a.max(*p));
        let size = hi - lo;
        assert!(
            (size.x - 10.0).abs() < 1e-6 && (size.z - 15.0).abs() < 1e-6,
            "{size}"
        );
        assert!((size.y - 1.5).abs() < 1e-6, "{size}");
    }
}

/// The tower's merlons are flush with its wall: grown, each is a frame of its edges
/// (rods 0.7–1.4 mm across), and filled it is the merlon itself, cut off from the
/// wall by the plane through its foot corners.
#[test]
fn the_tower_kit_passes_every_check_with_whole_merlons() {
    let (kit, searched, cut_from) = assert_every_check_passes_with_grammars("tower");
    // The octagon repeats along x, y and both diagonals. The grammar counts
    // pairs of perpendicular directions only (a period inserted along x would
    // shear a diagonal slab apart): two pairs, at right angles. The kit without
    // one of them passes with 11 printed parts of 4 types, against 17 of 7, so it
    // is cut along one (`kit --every-pair` cuts along both).
    assert_eq!(
        cut_from.counted_pairs.len(),
        2,
        "{:?}",
        cut_from.counted_pairs
    );
    assert_eq!(kit.pairs.len(), 1, "{:?}", kit.pairs);
    assert!(cut_from.counted_pairs.contains(&kit.pairs[0].pair));
    assert!(cut_from.collapsed_classes.len() > searched.collapsed_classes.len());
    let rigid = rigid_instances(&kit);
    // 8 merlons, one type (the paper's tower: 8 rigid pieces).
    assert_eq!(rigid.len(), 8);
    let rigid_types: Vec<_> = kit
        .types
        .iter()
        .filter(|t| t.kind == BlockKind::Rigid)
        .collect();
    assert_eq!(rigid_types.len(), 1);
    // Each is the merlon's block: its corners are the merlon's 4 top corners, and it
    // stands on the wall's top (the model's highest level below them), holding
    // nothing of the wall below.
    let model = fixture("tower");
    let top = model.mesh.bounding_box().unwrap().max.z;
    let wall_top = model
        .mesh
        .positions
        .iter()
        .map(|p| p.z)
        .filter(|&z| z < top - 1e-6)
        .fold(f64::NEG_INFINITY, f64::max);
    let analysis = tilekit::pipeline::analyze(&model, model.tolerances.radius).unwrap();
    let corners = &analysis.features.corners;
    let graph = &analysis.tiling.graph;
    for instance in &rigid {
        let corner_heights: Vec<f64> = instance
            .members
            .iter()
            .filter_map(|&m| match graph.nodes[m as usize].source {
                Some(tilekit::tiles::TileSource::Corner { corner, .. }) => {
                    Some(corners[corner as usize].position.z)
                }
                _ => None,
            })
            .collect();
        assert_eq!(corner_heights.len(), 4, "{:?}", instance.members);
        assert!(corner_heights.iter().all(|&z| (z - top).abs() < 1e-6));
        let bounds = instance.exact.bounding_box().unwrap();
        assert!(
            (bounds.min.z - wall_top).abs() < 1e-3,
            "{} {wall_top}",
            bounds.min.z
        );
        assert!((bounds.max.z - top).abs() < 1e-6);
        // A solid block (the merlon is a box), not a frame of its edges.
        let solid = tilekit::csg::Solid::from_mesh(&instance.exact).unwrap();
        let hull = solid.hull().volume();
        assert!(
            solid.volume() > 0.999 * hull,
            "{} of {hull}",
            solid.volume()
        );
        assert!(hull > 4.0 * 4.0 * (top - wall_top) * 0.99, "{hull}");
    }
    assert!(rigid_types[0].volume >= 30.0, "{}", rigid_types[0].volume);
}

/// A later cut of the same input takes the rigid pieces from the cache, and the kit
/// is the one a fresh cut makes.
#[test]
fn a_recut_reusing_the_rigid_pieces_is_a_fresh_cut() {
    let model = fixture("fence");
    let stages = Stages::of(&model);
    let input = stages.input(&model);
    let grammar = &stages.grammar;
    let first = coarse();
    let pair = *grammar.best.counted_pairs.first().expect("a cut pair");
    let second = BlockConfig {
        skip_pairs: vec![pair],
        ..coarse()
    };
    let ignore = &mut tilekit::progress::ignore;
    let mut cache = tilekit::blocks::RigidCache::default();
    tilekit::blocks::build_kit_reusing(&input, &first, ignore, &mut cache).unwrap();
    let reused = tilekit::blocks::build_kit_reusing(&input, &second, ignore, &mut cache).unwrap();
    let fresh = tilekit::blocks::build_kit(&input, &second, ignore).unwrap();
    assert!(reused.pairs.iter().all(|p| p.pair != pair));
    assert_eq!(reused.types.len(), fresh.types.len());
    assert_eq!(reused.instances.len(), fresh.instances.len());
    for (a, b) in reused.types.iter().zip(&fresh.types) {
        assert_eq!(
            (&a.name, a.kind, a.instances.len()),
            (&b.name, b.kind, b.instances.len())
        );
        assert!((a.volume - b.volume).abs() <= 1e-9 * b.volume.max(1.0));
    }
    assert_partition(&reused);
}

/// A rigid type named in `absorb` (what the kit stage does with types stuck in the
/// assembly) is not cut out: its pieces' material goes to the slabs, the partition
/// still adds up, and the kit says so.
#[test]
fn an_absorbed_type_stays_in_the_slabs() {
    let model = fixture("fence");
    let every = kit_of(&model, &coarse());
    let rigid_types: Vec<u32> = every
        .types
        .iter()
        .filter(|t| t.kind == BlockKind::Rigid)
        .filter_map(|t| t.grammar_type)
        .collect();
    assert!(rigid_types.len() >= 2);
    let gone = rigid_types[0];
    let pieces = every
        .instances
        .iter()
        .filter(|i| every.types[i.block_type].grammar_type == Some(gone))
        .count();
    let kit = kit_of(
        &model,
        &BlockConfig {
            absorb: vec![gone],
            ..coarse()
        },
    );
    assert_partition(&kit);
    assert_congruence(&kit);
    assert!(kit.types.iter().all(|t| t.grammar_type != Some(gone)));
    assert_eq!(
        kit.count_instances(BlockKind::Rigid),
        every.count_instances(BlockKind::Rigid) - pieces
    );
    assert_eq!(kit.absorbed.len(), 1);
    let a = &kit.absorbed[0];
    assert!(a.stuck && a.violations.is_empty());
    assert_eq!((a.grammar_type, a.pieces), (gone, pieces));
}

/// Today's rigid pieces are crumbs: the check fails them when they are cut, and by
/// default they stay in the slabs, so that no printed part breaks the rule. The
/// house's 104 corner nubs (22.6 mm³, walls down to 0.01 mm) were reported "ok".
#[test]
fn crumbs_fail_the_check_and_stay_in_the_slabs() {
    let model = fixture("house");
    let config = tilekit::check::CheckConfig::for_printer(0.4, [220.0, 220.0, 250.0]);
    let every = kit_of(
        &model,
        &BlockConfig {
            print_rule: None,
            ..BlockConfig::default()
        },
    );
    let cut = tilekit::check::check_kit(&every, &config, &mut tilekit::progress::ignore);
    let rigid: Vec<&str> = every
        .types
        .iter()
        .filter(|t| t.kind == BlockKind::Rigid)
        .map(|t| t.name.as_str())
        .collect();
    assert!(!rigid.is_empty());
    for name in &rigid {
        assert!(
            cut.failures
                .iter()
                .any(|f| f.starts_with(&format!("{name}:")) && f.contains("not printable")),
            "{name} passes: {:#?}",
            cut.failures
        );
    }
    let kit = kit_of(&model, &BlockConfig::default());
    assert_partition(&kit);
    assert_congruence(&kit);
    // The absorbed types are the crumbs, with all their pieces.
    let absorbed: usize = kit.absorbed.iter().map(|a| a.pieces).sum();
    assert_eq!(absorbed, every.count_instances(BlockKind::Rigid));
    assert!(kit.absorbed.iter().all(|a| !a.violations.is_empty()));
    assert_eq!(kit.count_instances(BlockKind::Rigid), 0);
    // Types settled before cutting by the box their pieces lie within: cut after
    // all (in `every`), each piece is no wider and holds no more than that box.
    let mut boxed = 0;
    for a in &kit.absorbed {
        for v in &a.violations {
            if let tilekit::check::PrintViolation::BoxTooSmall { extent, volume, .. } = *v {
                for inst in every
                    .instances
                    .iter()
                    .filter(|i| every.types[i.block_type].grammar_type == Some(a.grammar_type))
                {
                    let size = inst.exact.bounding_box().unwrap().size();
                    assert!(
                        size.min_element() <= extent + 1e-6,
                        "{}: {size} in {extent}",
                        a.name
                    );
                    assert!(
                        inst.exact_volume <= volume,
                        "{}: {} in {volume}",
                        a.name,
                        inst.exact_volume
                    );
                    boxed += 1;
                }
            }
        }
    }
    assert!(boxed > 0, "no type of the house was settled by its box");
    // Every printed part, body by body, keeps the rule.
    let rule = tilekit::check::PrintRule::for_nozzle(0.4);
    let mut parts = 0;
    for t in &kit.types {
        for body in tilekit::blocks::split_bodies(&t.solid) {
            let p = tilekit::check::assess(&body, &rule, 1500).unwrap();
            assert!(p.holds(), "{}: {:?}", t.name, p.violations);
            parts += t.instances.len();
        }
    }
    // Issue 14's bound for the house.
    assert!(parts <= 30, "{parts} printed parts");
    let report = tilekit::check::check_kit(&kit, &config, &mut tilekit::progress::ignore);
    assert!(report.failures.is_empty(), "{:#?}", report.failures);
}

#[test]
fn the_bridge_kit_passes_every_check() {
    assert_every_check_passes("bridge");
}

#[test]
fn the_window_wall_kit_passes_every_check() {
    assert_every_check_passes("window-wall");
}

#[test]
fn the_castle_kit_passes_every_check_with_its_wall_merlons() {
    let kit = assert_every_check_passes("castle");
    // Its wall merlons are pieces of one type, each a solid block (its volume is
    // its convex hull's, within the 0.01 mm that its faces on the surface are moved
    // out by), the model's merlon of 5 × 8 × 5 mm: the 34 not next to a tower at
    // least, and at most all 42 (whether the search also frees some of the 8 next
    // to a tower depends on its path: 4 of them since the chains cool on the scale
    // of their moves).
    let rigid = rigid_instances(&kit);
    assert!((34..=42).contains(&rigid.len()), "{} merlons", rigid.len());
    assert_eq!(kit.count_types(BlockKind::Rigid), 1);
    for instance in &rigid {
        let solid = tilekit::csg::Solid::from_mesh(&instance.exact).unwrap();
        let hull = solid.hull().volume();
        assert!(solid.volume() > 0.99 * hull, "{} of {hull}", solid.volume());
        assert!((solid.volume() - 200.0).abs() < 1.0, "{}", solid.volume());
    }
    // Issue 14's bound for the castle: at most 150 printed parts of 15 types.
    assert!(kit.instances.len() <= 150 && kit.types.len() <= 15);
    // Both wall directions stay cut: without the short walls' pair the kit has 46
    // parts of 4 types, but one of them is three walls and their towers, more
    // than half the castle; the long walls' pair is the one the castle repeats
    // along most, which always stays.
    assert_eq!(kit.pairs.len(), 2, "{:?}", kit.pairs);
    // Its walls repeat a merlon period on beyond the cut pairs' own planes: the kit
    // is cut one period further out on both walls of each pair, and every period
    // cell holds slabs of the same types (the pair's own cell's), several of them.
    for pair in &kit.pairs {
        let mut offsets: Vec<f64> = kit
            .planes
            .iter()
            .filter(|p| p.normal == pair.normal)
            .map(|p| p.offset)
            .collect();
        offsets.sort_by(f64::total_cmp);
        let period = pair.offsets[1] - pair.offsets[0];
        let cells: Vec<std::collections::BTreeSet<usize>> = offsets
            .windows(2)
            .filter(|w| (w[1] - w[0] - period).abs() < 1e-6)
            .map(|w| slab_types_between(&kit, pair.normal, w[0], w[1]))
            .collect();
        assert!(cells.len() >= 3, "{offsets:?}, period {period}");
        let own = slab_types_between(&kit, pair.normal, pair.offsets[0], pair.offsets[1]);
        assert!(!own.is_empty());
        for cell in &cells {
            assert_eq!(cell, &own, "{offsets:?}");
        }
    }
}

/// The types of the slippable pieces lying between two offsets along `normal`.
fn slab_types_between(
    kit: &Kit,
    normal: glam::DVec3,
    from: f64,
    to: f64,
) -> std::collections::BTreeSet<usize> {
    let margin = kit.config.clearance + 1e-3;
    kit.instances
        .iter()
        .filter(|i| kit.types[i.block_type].kind != BlockKind::Rigid)
        .filter(|i| {
            i.exact.positions.iter().all(|p| {
                let h = normal.dot(*p);
                h >= from - margin && h <= to + margin
            })
        })
        .map(|i| i.block_type)
        .collect()
}

/// The same model gives the same kit, bit for bit, even while another thread cuts
/// too. Manifold numbers its meshes from one process-wide counter and its booleans
/// depend on those numbers: two threads cutting at once gave the house's exact
/// pieces 0.01–10 mm³ apart from run to run, which failed the volume identity above
/// now and then (`csg`'s lock, and one thread in the blocks stage, keep every
/// result a function of its inputs; without the lock this test failed 1 run in 2).
#[test]
fn two_kits_cut_at_once_are_the_same() {
    let (a, b) = std::thread::scope(|scope| {
        let a = scope.spawn(|| assert_every_check_passes("house"));
        let b = scope.spawn(|| assert_every_check_passes("house"));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(a.instances.len(), b.instances.len());
    for (x, y) in a.instances.iter().zip(&b.instances) {
        assert_eq!(x.exact.positions, y.exact.positions, "{:?}", x.members);
        assert_eq!(x.exact.triangles, y.exact.triangles, "{:?}", x.members);
        assert_eq!(x.solid.positions, y.solid.positions, "{:?}", x.members);
    }
    assert_eq!(a.volumes.pieces_exact, b.volumes.pieces_exact);
}
