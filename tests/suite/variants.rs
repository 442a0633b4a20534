//! Shape variations of a kit (paper Sec. 4.5, 6): each chosen cut pair lengthened and
//! shortened by one period from the kit's own types, against the geometric variant
//! cut from the model; swaps of rigid types; the command's refusal of a non-kit.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;

use tilekit::blocks::variants::{self, Side, Variant, VariantKind, Variants};
use tilekit::blocks::{self, BlockConfig, Kit};
use tilekit::grammar::{CostConfig, GrammarConfig, Operations, SearchKind};
use tilekit::mesh::{self, Mesh};
use tilekit::pipeline;

struct Case {
    kit: Kit,
    model: Mesh,
    found: Variants,
}

/// The kit `tilekit kit` makes of a fixture (default options but `--segments 8`),
/// and its variants
/// lengthened by one period: built once per test run.
fn build(name: &str) -> Case {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
    let model = mesh::load_model(&path, &Default::default()).expect("fixture loads");
    let radius = model.tolerances.radius;
    let config = GrammarConfig {
        cost: CostConfig {
            alpha_r: 1.0,
            alpha_sa: 0.05,
            n_target: 2,
            overlap: true,
            cuts: true,
            ..CostConfig::default()
        },
        operations: Operations {
            replace: true,
            merge_same_type: false,
            collapse_cycles: false,
            collapse_lines: false,
            collapse_spans: 0.0,
        },
        search: SearchKind::Anneal,
        seed: 1,
        keep: 5,
        series: None,
        time_limit: None,
        max_evaluations: None,
        min_period: 0.0,
    };
    // 8 segments instead of 16 around the balls and cylinders: the same pieces,
    // coarser, cut about twice as fast (the tests run at opt-level 1).
    let block_config = BlockConfig {
        resolution: blocks::shape::Resolution { segments: 8 },
        ..BlockConfig::default()
    };
    let kit = pipeline::kit(&model, radius, config, &block_config)
        .expect("kit")
        .kit;
    let found = variants::variants(&kit, &model.mesh, 1, &mut |_| {}).expect("variants");
    Case {
        kit,
        model: model.mesh,
        found,
    }
}

fn bridge() -> &'static Case {
    static CASE: OnceLock<Case> = OnceLock::new();
    CASE.get_or_init(|| build("bridge"))
}

fn fence() -> &'static Case {
    static CASE: OnceLock<Case> = OnceLock::new();
    CASE.get_or_init(|| build("fence"))
}

fn house() -> &'static Case {
    static CASE: OnceLock<Case> = OnceLock::new();
    CASE.get_or_init(|| build("house"))
}

fn variant<'a>(case: &'a Case, name: &str) -> &'a Variant {
    case.found
        .variants
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variant {name}"))
}

/// Extent of a mesh along a direction.
fn extent(mesh: &Mesh, n: glam::DVec3) -> f64 {
    let d: Vec<f64> = mesh.positions.iter().map(|p| n.dot(*p)).collect();
    d.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - d.iter().cloned().fold(f64::INFINITY, f64::min)
}

fn counts(types: impl Iterator<Item = usize>) -> HashMap<usize, usize> {
    let mut out = HashMap::new();
    for t in types {
        *out.entry(t).or_default() += 1;
    }
    out
}

/// Every chosen pair: lengthened by one it is the kit plus one copy of each instance
/// in the period, its volume is the model's plus the period's, its box is longer by
/// the period along the normal, it is one closed solid, and every placement uses a
/// kit type; shortened by one it has the period's instances removed.
fn check_periods(case: &Case) {
    let kit = &case.kit;
    assert!(!kit.pairs.is_empty(), "the fixture has chosen cut pairs");
    let model_volume = case.model.signed_volume();
    for (pair, p) in kit.pairs.iter().enumerate() {
        let sides = variants::classify(kit, pair).expect("no instance straddles a plane");
        let kit_counts = counts(kit.instances.iter().map(|i| i.block_type));
        let m_counts = counts(
            kit.instances
                .iter()
                .zip(&sides)
                .filter(|(_, s)| **s == Side::Between)
                .map(|(i, _)| i.block_type),
        );
        assert!(!m_counts.is_empty(), "pair {pair}: the period holds pieces");
        let step = p.translation.dot(p.normal);
        // On these fixtures the period is along the normal: n·T = |T|.
        assert!(
            (p.translation.length() - step).abs() < 1e-9,
            "pair {pair}: {p:?}"
        );

        let longer = variant(case, &format!("pair{pair}-longer-1"));
        assert!(
            longer.checks.passed(),
            "{}: {:?}",
            longer.name,
            longer.checks.problems
        );
        assert_eq!(longer.checks.bodies, 1);
        assert!(longer.checks.closed_manifold && longer.checks.consistently_oriented);
        assert!(
            longer
                .placements
                .iter()
                .all(|pl| pl.block_type < kit.types.len())
        );
        let got = counts(longer.placements.iter().map(|pl| pl.block_type));
        for t in 0..kit.types.len() {
            let want =
                kit_counts.get(&t).copied().unwrap_or(0) + m_counts.get(&t).copied().unwrap_or(0);
            assert_eq!(
                got.get(&t).copied().unwrap_or(0),
                want,
                "{}: type {t}",
                longer.name
            );
            assert_eq!(
                longer.counts[t].extra,
                m_counts.get(&t).copied().unwrap_or(0) as i64
            );
        }
        let VariantKind::Period { offsets, .. } = &longer.kind else {
            panic!("a period variant")
        };
        let [o1, o2] = *offsets;
        let slab = tilekit::csg::Solid::from_mesh(&case.model)
            .unwrap()
            .trim_by_plane(p.normal, o1)
            .trim_by_plane(-p.normal, -o2)
            .volume();
        let want = model_volume + slab;
        assert!(
            (longer.volumes.solid - want).abs() <= 1e-3 * want,
            "{}: {} vs {want}",
            longer.name,
            longer.volumes.solid
        );
        let grown = extent(&longer.solid, p.normal) - extent(&case.model, p.normal);
        assert!(
            (grown - step).abs() <= 1e-3 * step.max(1.0),
            "{}: longer by {grown} mm, period {step} mm",
            longer.name
        );

        let shorter = variant(case, &format!("pair{pair}-shorter-1"));
        assert!(
            shorter.checks.passed(),
            "{}: {:?}",
            shorter.name,
            shorter.checks.problems
        );
        let got = counts(shorter.placements.iter().map(|pl| pl.block_type));
        for t in 0..kit.types.len() {
            let want =
                kit_counts.get(&t).copied().unwrap_or(0) - m_counts.get(&t).copied().unwrap_or(0);
            assert_eq!(
                got.get(&t).copied().unwrap_or(0),
                want,
                "{}: type {t}",
                shorter.name
            );
        }
        let want = model_volume - slab;
        assert!((shorter.volumes.solid - want).abs() <= 1e-3 * want);
        let shrunk = extent(&case.model, p.normal) - extent(&shorter.solid, p.normal);
        assert!(
            (shrunk - step).abs() <= 1e-3 * step.max(1.0),
            "shorter by {shrunk}"
        );
    }
}

/// Any swap found passes its checks and replaces every instance of its type.
fn check_swaps(case: &Case) {
    for v in &case.found.variants {
        if let VariantKind::Swap { from, to, .. } = &v.kind {
            assert!(v.checks.passed(), "{}: {:?}", v.name, v.checks.problems);
            let c = |name: &str| v.counts.iter().find(|c| c.name == name).unwrap().clone();
            assert_eq!(c(from).variant, 0);
            assert_eq!(c(to).extra, c(from).kit as i64);
        }
    }
}

#[test]
fn bridge_period_variants_add_and_remove_one_period() {
    check_periods(bridge());
}

#[test]
fn bridge_swaps_pass_their_checks() {
    check_swaps(bridge());
}

/// The fence's rails give three z pairs: below the upper rail, above the lower
/// one, and the two together. The third's shorter variant had both rails gone and
/// fell apart into its five posts: a sum of two kept periods is not cut along
/// (the kit keeps 3 pairs, not 4), and every variant left is one solid.
#[test]
fn fence_period_variants_add_and_remove_one_period() {
    assert_eq!(fence().kit.pairs.len(), 3, "{:?}", fence().kit.pairs);
    check_periods(fence());
}

#[test]
fn house_period_variants_add_and_remove_one_period() {
    check_periods(house());
}

#[test]
fn house_swaps_pass_their_checks() {
    check_swaps(house());
}

#[test]
fn variants_refuses_a_folder_that_is_not_a_kit() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args(["variants", &dir.path().display().to_string()])
        .output()
        .expect("tilekit runs");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("is not a kit folder"), "{stderr}");
    assert!(stderr.contains("kit.json is missing"), "{stderr}");
    // Nothing was written.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

    let file = dir.path().join("model.stl");
    std::fs::write(&file, b"solid x\nendsolid x\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args(["variants", &file.display().to_string()])
        .output()
        .expect("tilekit runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not a folder"));
}

#[test]
fn variants_command_writes_the_bridge_variants_and_names_a_missing_piece() {
    let case = bridge();
    let dir = tempfile::tempdir().unwrap();
    let kit_dir = dir.path().join("kit");
    std::fs::create_dir(&kit_dir).unwrap();
    blocks::folder::write_kit_files(&kit_dir, &case.kit, &case.model, None).unwrap();
    // Without a check report the folder is not a finished kit.
    let refused = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args(["variants", &kit_dir.display().to_string()])
        .output()
        .expect("tilekit runs");
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("not a finished kit"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    std::fs::write(
        kit_dir.join("report.json"),
        r#"{"format": "tilekit-report", "version": 1, "passed": true}"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args([
            "variants",
            &kit_dir.display().to_string(),
            "--max-periods",
            "1",
        ])
        .output()
        .expect("tilekit runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("pair0-longer-1"), "{stdout}");
    let written = kit_dir.join("variants");
    for name in ["pair0-shorter-1", "pair0-longer-1"] {
        assert!(written.join(format!("{name}.stl")).is_file(), "{name}.stl");
        assert!(written.join(format!("{name}.png")).is_file(), "{name}.png");
    }
    let json: serde_json::Value = crate::common::read_json(&written.join("variants.json"));
    assert_eq!(json["format"], "tilekit-variants");
    assert_eq!(
        json["variants"].as_array().unwrap().len(),
        case.found.variants.len()
    );
    // No staging folder is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&kit_dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        .collect();
    assert!(leftovers.is_empty());

    let piece = kit_dir
        .join("pieces")
        .join("exact")
        .join(format!("{}.stl", case.kit.types[0].name));
    std::fs::remove_file(&piece).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args(["variants", &kit_dir.display().to_string(), "-o"])
        .arg(dir.path().join("again"))
        .output()
        .expect("tilekit runs");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&piece.display().to_string()), "{stderr}");
    assert!(!dir.path().join("again").exists());
}
