//! The sliver pass at load (issue 13): real CGAL output, OpenSCAD renders made here,
//! and slivers inserted into bundled fixtures all load without `--repair`, with a
//! note, the same volume and the same features; `--repair` never leaves behind the
//! defect it removed.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tilekit::features;
use tilekit::fixtures;
use tilekit::mesh::slivers::remove_slivers;
use tilekit::mesh::validate::{self, ValidationTolerances};
use tilekit::mesh::{DefectKind, LoadOptions, Mesh, Model, io, load_model, model_from_mesh, weld};

use crate::common::cube;

/// The architectural corpus next to the crate (`../shared/corpus`). Missing is a
/// failure, not a skip: these are the models the pass exists for.
pub fn corpus() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("corpus folder {} missing: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "stl"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no STL files in {}", dir.display());
    files
}

/// Volume and body count of each file by trimesh (default processing). Required:
/// the comparison is the point of the test.
fn trimesh_measures(files: &[PathBuf]) -> Vec<(f64, usize)> {
    let script = "import sys, trimesh\n\
                  for f in sys.argv[1:]:\n    \
                  m = trimesh.load(f)\n    \
                  print(repr(float(m.volume)), len(m.split(only_watertight=False)))\n";
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(files)
        .output()
        .expect("python3 with trimesh is needed for this test");
    assert!(
        out.status.success(),
        "trimesh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|line| {
            let mut parts = line.split_whitespace();
            let volume = parts.next().unwrap().parse().unwrap();
            let bodies = parts.next().unwrap().parse().unwrap();
            (volume, bodies)
        })
        .collect()
}

/// Every directed edge used once and its reverse once: closed and oriented.
fn closed_and_oriented(mesh: &Mesh) -> bool {
    let mut half: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            *half.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    half.iter()
        .all(|(&(a, b), &n)| n == 1 && half.get(&(b, a)) == Some(&1))
}

fn sliver_note(model: &Model) -> &str {
    model
        .notes
        .iter()
        .find(|n| n.contains("sliver"))
        .map(String::as_str)
        .unwrap_or_else(|| panic!("no sliver note in {:?}", model.notes))
}

fn tolerances_of(mesh: &Mesh) -> ValidationTolerances {
    let diagonal = mesh.bounding_box().unwrap().diagonal();
    ValidationTolerances {
        epsilon: LoadOptions::default().tolerances.epsilon_rel * diagonal,
    }
}

#[test]
fn every_corpus_model_loads_by_default_with_trimesh_volume_and_bodies() {
    let files = corpus();
    let reference = trimesh_measures(&files);
    assert_eq!(reference.len(), files.len());
    for (file, &(volume, bodies)) in files.iter().zip(&reference) {
        let model = load_model(file, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{} refused: {e}", file.display()));
        assert!(model.repairs.is_empty());
        assert!(closed_and_oriented(&model.mesh), "{}", file.display());
        assert_eq!(model.bodies.len(), bodies, "{}", file.display());
        // The weld moves vertices by less than ε; the volume follows within 1e-4.
        assert!(
            (model.volume() - volume).abs() <= 1e-4 * volume,
            "{}: volume {} against trimesh {volume}",
            file.display(),
            model.volume()
        );
        // No sliver is left behind.
        let tol = tolerances_of(&model.mesh);
        assert!(
            validate::degenerate_triangles(&model.mesh, &tol).is_empty(),
            "{}",
            file.display()
        );
        // --repair has nothing more to do and gives the same solid.
        let options = LoadOptions {
            repair: true,
            ..Default::default()
        };
        let repaired = load_model(file, &options).unwrap();
        assert_eq!(repaired.mesh.triangles.len(), model.mesh.triangles.len());
    }
}

#[test]
fn the_pass_itself_keeps_the_volume_of_every_corpus_model() {
    for file in corpus() {
        let raw = io::read_file(&file).unwrap();
        let tol = tolerances_of(&raw);
        let (mut welded, _) = weld::weld(&raw, tol.epsilon);
        let before = welded.signed_volume();
        let had = validate::degenerate_triangles(&welded, &tol).len();
        let report = remove_slivers(&mut welded, &tol);
        let after = welded.signed_volume();
        // A cap's T-vertex lies within ε/100 of its long edge, not on it: the split
        // moves the surface by that much over the cap, which for these single-
        // precision files stays below 1e-6 of the volume (the tower's 13 caps: 1.5e-7).
        assert!(
            (after - before).abs() <= 1e-6 * before,
            "{}: {before} became {after}",
            file.display()
        );
        assert!(report.total() <= had, "{}: {report:?}", file.display());
    }
}

/// A tapered leg through horizontal beams: CGAL puts the beams' corners on the leg's
/// slanted edges and closes each T-junction there with a zero-area cap.
const TAPERED_LEG: &str = "union() {\n  \
    linear_extrude(height = 50, scale = 0.5) square([6, 4], center = true);\n  \
    for (z = [5:7:45]) translate([-10, -1, z]) cube([20, 2, 2]);\n}\n";

/// The leg is a frustum (24 mm² to 6 mm² over 50 mm); each 20 × 2 × 2 beam overlaps
/// it in 2 mm × (6 s) × 2 mm with s = 1 − z/100.
fn tapered_leg_volume() -> f64 {
    let frustum = 50.0 / 3.0 * (24.0 + 6.0 + (24.0f64 * 6.0).sqrt());
    let beams: f64 = (5..=45)
        .step_by(7)
        .map(|z0| {
            let z0 = z0 as f64;
            80.0 - 12.0 * (2.0 - ((z0 + 2.0).powi(2) - z0 * z0) / 200.0)
        })
        .sum();
    frustum + beams
}

#[test]
fn openscad_render_with_t_junction_caps_loads_with_the_note() {
    let dir = std::env::temp_dir().join(format!("tilekit-slivers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scad = dir.join("leg.scad");
    let stl = dir.join("leg.stl");
    std::fs::write(&scad, TAPERED_LEG).unwrap();
    let out = Command::new("openscad")
        .arg("-o")
        .arg(&stl)
        .arg(&scad)
        .output()
        .expect("openscad is needed for this test (.ci/run installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The render really has slivers before the pass.
    let raw = io::read_file(&stl).unwrap();
    let tol = tolerances_of(&raw);
    let (welded, _) = weld::weld(&raw, tol.epsilon);
    let slivers = validate::degenerate_triangles(&welded, &tol).len();
    assert!(slivers > 0, "OpenSCAD made no sliver this time");

    let model = load_model(&stl, &LoadOptions::default()).unwrap();
    let note = sliver_note(&model);
    assert!(
        note.starts_with(&format!("removed {slivers} sliver")),
        "{note}"
    );
    assert!(closed_and_oriented(&model.mesh));
    let expected = tapered_leg_volume();
    // ASCII STL keeps about seven digits.
    assert!(
        (model.volume() - expected).abs() <= 1e-6 * expected,
        "{} against {expected}",
        model.volume()
    );
    let (trimesh, bodies) = trimesh_measures(std::slice::from_ref(&stl))[0];
    assert_eq!(bodies, 1);
    assert!((model.volume() - trimesh).abs() <= 1e-6 * trimesh);
    std::fs::remove_dir_all(&dir).ok();
}

/// Undirected edges of a closed mesh with their two triangles.
fn edge_triangles(mesh: &Mesh) -> Vec<((u32, u32), [usize; 2])> {
    let mut map: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            map.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    let mut edges: Vec<_> = map
        .into_iter()
        .filter(|(_, ts)| ts.len() == 2)
        .map(|(e, ts)| (e, [ts[0], ts[1]]))
        .collect();
    edges.sort_unstable();
    edges
}

/// How far the weld may move the surface when it merges a needle's end: the
/// offset of [`insert_slivers`]'s needles, times the area, per needle.
fn weld_allowance(mesh: &Mesh, inserted: &Inserted) -> f64 {
    let diagonal = mesh.bounding_box().unwrap().diagonal();
    inserted.needles as f64 * 1e-9 * diagonal * mesh.surface_area()
}

/// What [`insert_slivers`] put in.
#[derive(Debug, Default)]
struct Inserted {
    caps: usize,
    needles: usize,
}

/// Insert T-junction caps and needles the way CGAL leaves them, keeping the mesh
/// closed and oriented: a new vertex m on edge a–b splits the triangle on one side
/// into two, and the other side is closed by the zero-area cap (a, b, m). A needle
/// is the same with m within 1e-9 of the diagonal from a, and the other side split
/// too, so welding collapses a–m into two needles.
fn insert_slivers(mesh: &Mesh, count: usize, rng: &mut StdRng) -> (Mesh, Inserted) {
    let mut out = mesh.clone();
    let diagonal = mesh.bounding_box().unwrap().diagonal();
    let mut edges = edge_triangles(mesh);
    let mut touched = vec![false; mesh.triangles.len()];
    let mut inserted = Inserted::default();
    let mut extra = Vec::new();
    for _ in 0..count {
        // An edge whose two triangles are untouched so far.
        let free: Vec<usize> = (0..edges.len())
            .filter(|&i| edges[i].1.iter().all(|&t| !touched[t]))
            .collect();
        if free.is_empty() {
            break;
        }
        let ((u, v), [t1, t2]) = edges.swap_remove(free[rng.random_range(0..free.len())]);
        touched[t1] = true;
        touched[t2] = true;
        // Orient: t1 runs a → b along the shared edge, t2 runs b → a.
        let tri = out.triangles[t1];
        let k = (0..3)
            .find(|&k| {
                let (p, q) = (tri[k], tri[(k + 1) % 3]);
                (p.min(q), p.max(q)) == (u, v)
            })
            .unwrap();
        let (a, b, x) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
        let (pa, pb) = (out.positions[a as usize], out.positions[b as usize]);
        let needle = rng.random_bool(0.3);
        let f = if needle {
            1e-9 * diagonal / pa.distance(pb)
        } else {
            rng.random_range(0.2..0.8)
        };
        let m = out.positions.len() as u32;
        out.positions.push(pa + (pb - pa) * f);
        out.triangles[t1] = [a, m, x];
        extra.push([m, b, x]);
        if needle {
            let t2v = out.triangles[t2];
            let j = (0..3).find(|&j| t2v[j] == b).unwrap();
            let y = t2v[(j + 2) % 3];
            out.triangles[t2] = [b, m, y];
            extra.push([m, a, y]);
            inserted.needles += 1;
        } else {
            extra.push([a, b, m]);
            inserted.caps += 1;
        }
    }
    out.triangles.extend(extra);
    // Shuffle the triangle order so slivers are not all at the end.
    for i in (1..out.triangles.len()).rev() {
        let j = rng.random_range(0..=i);
        out.triangles.swap(i, j);
    }
    (out, inserted)
}

#[test]
fn inserted_caps_and_needles_leave_the_features_of_every_fixture_unchanged() {
    let mut rng = StdRng::seed_from_u64(13);
    for name in ["castle", "window-wall", "tower"] {
        let clean = fixtures::build(name).unwrap();
        let base = model_from_mesh(clean.clone(), &LoadOptions::default()).unwrap();
        let base_features = features::extract(&base.mesh, &base.tolerances);
        let (mesh, inserted) = insert_slivers(&clean, 40, &mut rng);
        assert!(inserted.caps > 10 && inserted.needles > 3, "{inserted:?}");
        // Refused before this pass; now loaded, with the note.
        let model = model_from_mesh(mesh, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let note = sliver_note(&model);
        let total = inserted.caps + 2 * inserted.needles;
        assert!(
            note.starts_with(&format!("removed {total} slivers")),
            "{name}: {note}"
        );
        assert!(closed_and_oriented(&model.mesh));
        let allowed = 1e-9 * base.volume() + weld_allowance(&clean, &inserted);
        assert!((model.volume() - base.volume()).abs() <= allowed);
        let f = features::extract(&model.mesh, &model.tolerances);
        assert_eq!(
            (f.regions.len(), f.lines.len(), f.corners.len()),
            (
                base_features.regions.len(),
                base_features.lines.len(),
                base_features.corners.len()
            ),
            "{name}: (regions, lines, corners) changed by the slivers"
        );
    }
}

#[test]
fn random_slivers_keep_the_solid_closed_oriented_and_its_volume() {
    let clean = fixtures::build("window-wall").unwrap();
    let expected = model_from_mesh(clean.clone(), &LoadOptions::default())
        .unwrap()
        .volume();
    for seed in 0..30 {
        let mut rng = StdRng::seed_from_u64(seed);
        let count = rng.random_range(1..60);
        let (mesh, inserted) = insert_slivers(&clean, count, &mut rng);
        let model = model_from_mesh(mesh, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert!(closed_and_oriented(&model.mesh), "seed {seed}");
        let allowed = 1e-9 * expected + weld_allowance(&clean, &inserted);
        assert!(
            (model.volume() - expected).abs() <= allowed,
            "seed {seed}: {} against {expected}",
            model.volume()
        );
        let total = inserted.caps + 2 * inserted.needles;
        if total > 0 {
            assert!(sliver_note(&model).starts_with(&format!("removed {total} sliver")));
        }
    }
}

/// The cube with a T-vertex 8 on the front diagonal 0–5, the front triangle (0, 5, 4)
/// split there, and the zero-area cap (0, 5, 8) closing the other side.
fn capped_cube() -> Mesh {
    let mut mesh = cube(1.0);
    mesh.positions.push(DVec3::new(0.5, 0.0, 0.5));
    let t = mesh.triangles.iter().position(|&t| t == [0, 5, 4]).unwrap();
    mesh.triangles[t] = [0, 8, 4];
    mesh.triangles.push([8, 5, 4]);
    mesh.triangles.push([0, 5, 8]);
    mesh
}

#[test]
fn a_cap_loads_and_removing_it_is_a_hole_that_repair_fills_without_a_sliver() {
    let model = model_from_mesh(capped_cube(), &LoadOptions::default()).unwrap();
    assert!((model.volume() - 1.0).abs() < 1e-12);
    assert_eq!(
        sliver_note(&model),
        "removed 1 sliver (zero-area triangles: 1 caps split into their neighbours)"
    );

    // Without the cap, the hole is three collinear vertices: refused by default...
    let mut holed = capped_cube();
    holed.triangles.pop();
    let error = model_from_mesh(holed.clone(), &LoadOptions::default()).unwrap_err();
    let kinds: Vec<DefectKind> = error.defects().iter().map(|d| d.kind).collect();
    assert_eq!(kinds, vec![DefectKind::BoundaryEdge], "{error}");
    // ... and --repair closes it without leaving the zero-area fill behind.
    let options = LoadOptions {
        repair: true,
        ..Default::default()
    };
    let repaired = model_from_mesh(holed, &options).unwrap();
    assert!(
        repaired
            .repairs
            .iter()
            .any(|r| r.contains("filled 1 holes"))
    );
    sliver_note(&repaired);
    let tol = tolerances_of(&repaired.mesh);
    assert!(validate::degenerate_triangles(&repaired.mesh, &tol).is_empty());
    assert!(closed_and_oriented(&repaired.mesh));
    assert!((repaired.volume() - 1.0).abs() < 1e-12);
}

#[test]
fn repair_of_broken_fixtures_is_a_valid_solid_or_says_what_and_where() {
    let mut rng = StdRng::seed_from_u64(5);
    for &name in fixtures::NAMES {
        let clean = fixtures::build(name).unwrap();
        let expected = model_from_mesh(clean.clone(), &LoadOptions::default())
            .unwrap()
            .volume();
        for round in 0..4 {
            let (mut mesh, _) = insert_slivers(&clean, 10, &mut rng);
            // Break it: remove a triangle, flip another, and on odd rounds drop a cap
            // too (a hole on collinear vertices).
            let t = rng.random_range(0..mesh.triangles.len());
            mesh.triangles.remove(t);
            let t = rng.random_range(0..mesh.triangles.len());
            mesh.triangles[t].swap(1, 2);
            if round % 2 == 1 {
                let tol = tolerances_of(&mesh);
                if let Some(&c) = validate::degenerate_triangles(&mesh, &tol).first() {
                    mesh.triangles.remove(c as usize);
                }
            }
            let options = LoadOptions {
                repair: true,
                ..Default::default()
            };
            match model_from_mesh(mesh, &options) {
                Ok(model) => {
                    let tol = tolerances_of(&model.mesh);
                    assert!(validate::degenerate_triangles(&model.mesh, &tol).is_empty());
                    assert!(closed_and_oriented(&model.mesh), "{name} round {round}");
                    // Filling a removed triangle's hole flat can only restore it
                    // approximately where the hole was not flat.
                    assert!(
                        (model.volume() - expected).abs() <= 0.05 * expected,
                        "{name} round {round}: {} against {expected}",
                        model.volume()
                    );
                }
                Err(error) => {
                    assert!(!error.defects().is_empty(), "{name}: {error}");
                    assert!(
                        error.defects().iter().all(|d| d.location.is_some()),
                        "{name}: {error}"
                    );
                    assert!(error.to_string().contains("first at ("), "{error}");
                }
            }
        }
    }
}
