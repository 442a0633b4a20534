//! The tiles stage: r-microtiles and the tile graph on every fixture — exact counts
//! from the fixtures' geometry, the area partition, invariance under motion,
//! scaling and re-triangulation, and the JSON round trip.

use tilekit::config::Tolerances;
use tilekit::fixtures;
use tilekit::mesh::{LoadOptions, Mesh, model_from_mesh, remesh};
use tilekit::symmetry;
use tilekit::tiles::{self, TileGraph, TileKind};

/// The tile graph of a mesh, with tolerances (and so r) fixed from `diagonal`, so
/// that a rotated copy, whose axis-aligned box differs, gets the same r.
fn tile_graph(mesh: &Mesh, diagonal: f64) -> (TileGraph, symmetry::Symmetry) {
    let mut model = model_from_mesh(mesh.clone(), &LoadOptions::default()).expect("valid solid");
    model.tolerances = Tolerances::for_diagonal(diagonal, &Default::default());
    let analysis = tilekit::pipeline::analyze(&model, model.tolerances.radius).unwrap();
    (analysis.tiling.graph, analysis.symmetry)
}

fn welded(name: &str) -> (Mesh, f64) {
    let model = model_from_mesh(fixtures::build(name).unwrap(), &LoadOptions::default()).unwrap();
    (model.mesh, model.tolerances.diagonal)
}

/// (rigid tiles, rigid types, 1-slippable tiles, 1-slippable types, 2-slippable tiles)
fn counts(g: &TileGraph) -> (usize, usize, usize, usize, usize) {
    (
        g.count_nodes(TileKind::Rigid),
        g.count_types(TileKind::Rigid),
        g.count_nodes(TileKind::OneSlippable),
        g.count_types(TileKind::OneSlippable),
        g.count_nodes(TileKind::TwoSlippable),
    )
}

#[test]
fn every_fixture_has_its_known_tiles() {
    let expected = [
        // 104 corners. Types: the 40 post-box corners all see a clean trihedral corner
        // (2r = 8.7 < post width 10), the 64 rail–post junction corners fall into two
        // mirror-image classes. Stretches: 4 vertical edges of a middle post are each
        // cut in 3 by the junction corners' balls (12), 2 of an end post (6 + 2), 8
        // horizontal post edges (10 − 2r = 1.3 left each), 4 per rail segment × 8: 124;
        // types: plain post edge, rail edge (the 4-thick rail is within r of its
        // neighbour edge). Parts: per middle post 2 front/back + 2 × 3 side pieces
        // between rails, per end post 2 + 3 + 1; the 1.3 × 1.3 post tops and bottoms
        // are below (r/2)² and join their neighbours: 3 × 8 + 2 × 6 = 36.
        ("fence", (104, 3, 124, 2, 36)),
        // 200 corners in 3 classes: 96 window-face corners, 96 recess-bottom corners, 8
        // box corners. Stretches: 4 rim + 4 bottom lines per window (the 1.5 deep jamb
        // lines are shorter than 2r) × 24 + 12 box edges; 3 profiles. Parts: 6 box
        // faces + 24 recess bottoms (10 × 15 less r all round).
        ("house", (200, 3, 204, 3, 30)),
        // As the house's front, on a 6 mm slab: the 4 slab edges 6 long are shorter
        // than 2r (no stretch), 8 box stretches + 12 × 8; parts: front, back, 12
        // recess bottoms.
        ("window-wall", (104, 3, 104, 3, 14)),
        // The flawed window's 4 affected corners (2 face, 2 recess, at its tilted right
        // jamb) are 4 classes of their own.
        ("window-wall-flawed", (104, 7, 104, 3, 14)),
        // r = 1.74 (the smallest enclosing ball is 87.1 across), so 2r = 3.48 is less
        // than the 4 mm wall. Stretches: 120 along the sides, rings and door, and the
        // 4 mm edges across the wall now leave 0.52 between balls: per merlon 2 on top
        // and 2 at its base (32), and the door's 2 jamb–lintel and 2 jamb–sill edges:
        // 156. Parts: 8 outer and 8 inner faces, the ground and the floor (with the
        // door sill), and the 4 mm faces less r each side: 8 merlon tops, 16 merlon
        // sides (0.52 × 1.52 > (r/2)²), 8 wall-top strips between merlons, 2 jambs
        // and the lintel: 53.
        ("tower", (104, 6, 156, 4, 53)),
        // Parts: the 2 T-shaped ends, the deck top, the 2 wall faces, 5 pier bottoms
        // and 8 arch jambs; deck edges, overhangs and arch facets (3.9 wide) are too
        // narrow.
        ("bridge", (104, 11, 84, 4, 18)),
    ];
    for (name, want) in expected {
        let (mesh, diagonal) = welded(name);
        let (g, _) = tile_graph(&mesh, diagonal);
        assert_eq!(counts(&g), want, "{name}");
    }
    // The castle: one rigid tile per corner (710 ≥ 600); its type count is a
    // regression value (48 classes: 8-fold tower rings, 4 walls, the gate).
    let (mesh, diagonal) = welded("castle");
    let (g, s) = tile_graph(&mesh, diagonal);
    assert_eq!(g.count_nodes(TileKind::Rigid), 710);
    assert_eq!(g.count_types(TileKind::Rigid), s.classes.len());
    assert_eq!(counts(&g), (710, 48, 102, 4, 48));
}

#[test]
fn tiles_partition_the_surface_area() {
    for name in fixtures::NAMES {
        let (mesh, diagonal) = welded(name);
        let (g, _) = tile_graph(&mesh, diagonal);
        let area = mesh.surface_area();
        assert!(
            (g.total_area() - area).abs() <= 1e-9 * area,
            "{name}: tile areas do not add up"
        );
        assert!(
            g.nodes.iter().all(|n| n.area > 0.0),
            "{name}: a tile without area"
        );
        // Rigid tiles of one type have the same shape, and their areas are computed
        // exactly (ball ∩ Voronoi cell, the ball's sections as equal-area 96-gons):
        // they agree up to the single-precision noise of the STL-born coordinates.
        for (t, ty) in g
            .types
            .iter()
            .enumerate()
            .filter(|(_, ty)| ty.kind == TileKind::Rigid)
        {
            let areas: Vec<f64> = g
                .nodes
                .iter()
                .filter(|n| n.tile_type as usize == t)
                .map(|n| n.area)
                .collect();
            let (lo, hi) = areas.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &a| {
                (lo.min(a), hi.max(a))
            });
            assert!(
                hi - lo <= 1e-4 * hi,
                "{name}: type {} areas from {lo} to {hi}",
                ty.label
            );
        }
    }
}

#[test]
fn a_free_box_corner_tile_is_three_quarter_disks() {
    // The house's 8 box corners see three orthogonal faces and nothing else within
    // 2r: their tile is three quarter disks of radius r.
    let (mesh, diagonal) = welded("house");
    let (g, s) = tile_graph(&mesh, diagonal);
    let r = s.radius;
    let box_type = g
        .types
        .iter()
        .position(|t| t.kind == TileKind::Rigid && t.instances == 8)
        .unwrap();
    let expected = 3.0 * std::f64::consts::PI * r * r / 4.0;
    assert!(
        (g.types[box_type].area - expected).abs() < 1e-6 * expected,
        "{} vs {expected}",
        g.types[box_type].area
    );
}

#[test]
fn tile_counts_and_classes_are_invariant() {
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    for name in fixtures::NAMES {
        let (mesh, diagonal) = welded(name);
        let (base, base_symmetry) = tile_graph(&mesh, diagonal);
        // A random proper rotation and translation (seeded), a new one per fixture.
        let (rotation, offset) = crate::features::random_motion(&mut rng);
        let variants: Vec<(&str, Mesh, f64)> = vec![
            (
                "a rigid motion",
                mesh.transformed(rotation, offset),
                diagonal,
            ),
            ("scaling by 3.7", mesh.scaled(3.7), diagonal * 3.7),
            (
                "centroid splits",
                remesh::split_at_centroids(&mesh),
                diagonal,
            ),
            (
                "midpoint splits",
                remesh::split_at_midpoints(&mesh),
                diagonal,
            ),
            (
                "diagonal flips",
                remesh::flip_planar_diagonals(&mesh, 0.5f64.to_radians().cos()),
                diagonal,
            ),
            ("shuffling", remesh::shuffle(&mesh, &mut rng), diagonal),
        ];
        for (what, variant, d) in variants {
            let (g, s) = tile_graph(&variant, d);
            assert_eq!(
                counts(&g),
                counts(&base),
                "{name}: tile counts changed after {what}"
            );
            assert_eq!(
                s.class_sizes(),
                base_symmetry.class_sizes(),
                "{name}: corner classes changed after {what}"
            );
            assert_eq!(
                g.edges.len(),
                base.edges.len(),
                "{name}: edge count changed after {what}"
            );
            assert_eq!(
                g.connection_class_sizes(),
                base.connection_class_sizes(),
                "{name}: connection classes changed after {what}"
            );
        }
    }
}

#[test]
fn house_windows_share_one_set_of_classes() {
    // Every window of the house contributes the same rigid types, in the same numbers.
    let (mesh, diagonal) = welded("house");
    let (g, _) = tile_graph(&mesh, diagonal);
    let mut per_type = vec![0usize; g.types.len()];
    for n in &g.nodes {
        per_type[n.tile_type as usize] += 1;
    }
    let rigid: Vec<usize> = g
        .types
        .iter()
        .enumerate()
        .filter(|(_, t)| t.kind == TileKind::Rigid)
        .map(|(k, _)| per_type[k])
        .collect();
    let mut sorted = rigid.clone();
    sorted.sort_unstable();
    // 24 windows × 4 corners in each of two classes, and the box's 8.
    assert_eq!(sorted, vec![8, 96, 96]);
}

#[test]
fn analysed_graph_round_trips_through_json() {
    let (mesh, diagonal) = welded("tower");
    let (g, _) = tile_graph(&mesh, diagonal);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tower-tiles.json");
    tiles::json::write_tile_graph(&path, &g).unwrap();
    let back = tiles::json::read_tile_graph(&path).unwrap();
    assert_eq!(back, g);
}
