//! The bundled fixtures have the structure `fixtures/README.md` states, the committed
//! STL files are what `tilekit fixture` builds, and every fixture's features survive
//! every re-triangulation, motion and reordering (the metamorphic tests).

use std::path::Path;

use tilekit::features::Features;
use tilekit::fixtures::{self, BridgeParams, FenceParams, HouseParams, TowerParams, WindowGrid};
use tilekit::mesh::{LoadOptions, io, model_from_mesh};

use crate::features::{check_invariance, features_of};

fn counts(f: &Features) -> (usize, usize, usize) {
    (f.regions.len(), f.lines.len(), f.corners.len())
}

fn committed(name: &str) -> tilekit::mesh::Mesh {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(format!("{name}.stl"));
    io::read_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_fixture_has_its_known_feature_counts() {
    // (regions, lines, corners) with the reasoning of fixtures/README.md:
    let expected = [
        // 5 posts × 6 faces + 8 rail segments × 4 faces; 5 × 12 post edges + 8 × (4
        // along the rail + 2 × 4 where it meets a post); 8 per post + 4 per rail end.
        ("fence", (62, 156, 8 * 5 + 16 * 4)),
        // 8 outer + 8 inner sides, bottom, floor, 8 crenel floors, 8 × 3 merlon faces,
        // 3 door faces; corners 12 per side + 8 for the door.
        ("tower", (53, 156, 12 * 8 + 8)),
        // 2 T-shaped ends, deck top, 2 deck undersides, 2 deck sides, 2 wall faces,
        // 5 pier bottoms, 4 openings × (2 jambs + 8 arch facets); 31 lines per
        // opening + 32 others; corners 16 + 4 openings × 2 faces × 11.
        ("bridge", (54, 156, 16 + 4 * 2 * 11)),
        // Box: 6 regions, 12 lines, 8 corners; each of 24 recesses 5, 12, 8.
        ("house", (6 + 24 * 5, 12 + 24 * 12, 8 + 24 * 8)),
        // The wall's front face is one region with 12 holes: 6 + 12 × 5.
        ("window-wall", (6 + 12 * 5, 12 + 12 * 12, 8 + 12 * 8)),
        ("window-wall-flawed", (6 + 12 * 5, 12 + 12 * 12, 8 + 12 * 8)),
    ];
    for (name, (regions, lines, corners)) in expected {
        let f = features_of(&fixtures::build(name).unwrap());
        assert_eq!(counts(&f), (regions, lines, corners), "{name}");
    }
    // Castle: per tower 8 bottom + 8 top + 8 × 8 merlon corners, 4 at each of the 8
    // wall–tower junctions, 8 per wall merlon (2 × 12 + 2 × 9 = 42) and 22 at the gate.
    let castle = features_of(&fixtures::build("castle").unwrap());
    assert_eq!(
        castle.corners.len(),
        4 * (8 + 8 + 8 * 8) + 8 * 4 + 8 * 42 + 22
    );
    assert!(castle.corners.len() >= 600);
}

#[test]
fn committed_stl_files_are_what_the_fixture_command_builds() {
    for name in fixtures::NAMES {
        let built =
            model_from_mesh(fixtures::build(name).unwrap(), &LoadOptions::default()).unwrap();
        let file = model_from_mesh(committed(name), &LoadOptions::default()).unwrap();
        assert_eq!(
            file.mesh.triangles.len(),
            built.mesh.triangles.len(),
            "{name}: regenerate fixtures/{name}.stl"
        );
        assert!(
            (file.volume() - built.volume()).abs() <= 1e-5 * built.volume(),
            "{name}: volume differs"
        );
        let (a, b) = (
            tilekit::features::extract(&file.mesh, &file.tolerances),
            tilekit::features::extract(&built.mesh, &built.tolerances),
        );
        assert_eq!(
            counts(&a),
            counts(&b),
            "{name}: features differ between file and build"
        );
        assert_eq!(file.bodies.len(), 1, "{name}: one body");
    }
}

#[test]
fn every_fixture_is_invariant_under_retriangulation_motion_scaling_and_shuffling() {
    for (seed, name) in fixtures::NAMES.iter().enumerate() {
        check_invariance(name, &committed(name), 100 + seed as u64);
    }
}

#[test]
fn corner_counts_follow_the_parameters() {
    for (columns, floors) in [(1, 1), (2, 3), (5, 2)] {
        let params = HouseParams {
            windows: WindowGrid {
                columns,
                floors,
                ..HouseParams::default().windows
            },
            ..Default::default()
        };
        let f = features_of(&fixtures::house(&params).unwrap());
        // Windows on the front and the back.
        assert_eq!(
            f.corners.len(),
            8 + 8 * 2 * columns * floors,
            "house {columns}×{floors}"
        );
    }
    for posts in [2, 3, 7] {
        let f = features_of(
            &fixtures::fence(&FenceParams {
                posts,
                ..Default::default()
            })
            .unwrap(),
        );
        assert_eq!(
            f.corners.len(),
            8 * posts + 16 * (posts - 1),
            "fence with {posts} posts"
        );
    }
    for sides in [6, 8, 12] {
        let f = features_of(
            &fixtures::tower(&TowerParams {
                sides,
                ..Default::default()
            })
            .unwrap(),
        );
        assert_eq!(f.corners.len(), 12 * sides + 8, "tower with {sides} sides");
    }
    for arches in [1, 3, 6] {
        let f = features_of(
            &fixtures::bridge(&BridgeParams {
                arches,
                ..Default::default()
            })
            .unwrap(),
        );
        assert_eq!(
            f.corners.len(),
            16 + arches * 2 * (16 / 2 + 3),
            "bridge with {arches} arches"
        );
    }
}

#[test]
fn the_flaw_changes_one_window_only() {
    let clean = features_of(&fixtures::build("window-wall").unwrap());
    let flawed = features_of(&fixtures::build("window-wall-flawed").unwrap());
    // Same counts; the region areas differ only in the flawed window's recess (its
    // tilted jamb, top and bottom) and the front face around it.
    let (a, b) = (clean.sorted_region_areas(), flawed.sorted_region_areas());
    let mut unmatched = b.clone();
    for x in &a {
        if let Some(k) = unmatched.iter().position(|y| (x - y).abs() < 1e-6) {
            unmatched.remove(k);
        }
    }
    assert!(
        !unmatched.is_empty() && unmatched.len() <= 4,
        "{unmatched:?}"
    );
}
