//! The kit exports (src/blocks/export.rs): assembly.3mf and kit.3mf read back by an
//! independent reader (Python trimesh), the 3MF transform convention against our own
//! reader, and kit.scad evaluated by an independent CSG engine (OpenSCAD 2021) on the
//! small fixtures, piece by piece, against Manifold's exact cuts.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Instant;

use glam::{DAffine3, DMat3, DVec3};
use tilekit::blocks::{BlockConfig, BlockKind, Kit, export, folder};
use tilekit::grammar::GrammarConfig;
use tilekit::mesh::io::threemf::{self, BuildItem, PackageObject};
use tilekit::mesh::{self, Mesh};
use tilekit::pipeline;

use crate::common::cube;

/// A fixture's kit, built as `tilekit kit` builds it (default parameters), and its
/// folder written once per test run with the exports.
struct Built {
    kit: Kit,
    model: Mesh,
    dir: PathBuf,
    _keep: tempfile::TempDir,
}

fn build(name: &str) -> Built {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
    let model = mesh::load_model(&path, &Default::default()).expect("fixture loads");
    let kit = pipeline::kit(
        &model,
        model.tolerances.radius,
        GrammarConfig::default(),
        &BlockConfig::default(),
    )
    .expect("kit")
    .kit;
    let keep = tempfile::tempdir().unwrap();
    let dir = keep.path().join("kit");
    std::fs::create_dir_all(&dir).unwrap();
    folder::write_kit_files(&dir, &kit, &model.mesh, None).unwrap();
    export::write_exports(&dir, &kit, &model.mesh).unwrap();
    Built {
        kit,
        model: model.mesh.clone(),
        dir,
        _keep: keep,
    }
}

/// Both tests of a fixture share one build (tests run in parallel; the first to
/// ask builds, the other waits).
fn fence() -> &'static Built {
    static KIT: OnceLock<Built> = OnceLock::new();
    KIT.get_or_init(|| build("fence"))
}

fn tower() -> &'static Built {
    static KIT: OnceLock<Built> = OnceLock::new();
    KIT.get_or_init(|| build("tower"))
}

/// Whether Python's trimesh is there (CI installs it); the checks through it are
/// skipped, with a note, where it is not.
pub fn have_trimesh() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import trimesh"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        println!("NOTE: skipping the trimesh check: python3 with trimesh is not available");
    }
    ok
}

fn python(script: &str, args: &[&Path]) -> String {
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn threemf_item_transforms_follow_the_row_vector_convention() {
    // A quarter turn about z and a shift, written as a build item and read back by
    // our reader (which follows the specification's p' = [x y z 1]·M).
    let rotation = DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z);
    let shift = DVec3::new(10.0, 20.0, 30.0);
    let m = DAffine3::from_mat3_translation(rotation, shift);
    let c = cube(1.0);
    let bytes = threemf::write_package(
        &[PackageObject {
            metadata: vec![("count".to_owned(), "3".to_owned())],
            colour: Some([200, 10, 30]),
            ..PackageObject::new("c ×3", &c)
        }],
        &[BuildItem {
            object: 0,
            transform: Some(m),
        }],
    )
    .unwrap();
    let back = mesh::io::read_bytes(&bytes, mesh::io::FileFormat::ThreeMf).unwrap();
    let bb = back.bounding_box().unwrap();
    // [0,1]³ turned a quarter about z is [-1,0]×[0,1]×[0,1].
    assert!(
        (bb.min - DVec3::new(9.0, 20.0, 30.0)).length() < 1e-12,
        "{bb:?}"
    );
    assert!(
        (bb.max - DVec3::new(10.0, 21.0, 31.0)).length() < 1e-12,
        "{bb:?}"
    );
    assert_eq!(
        threemf::transform_attribute(&m),
        "0 1 0 -1 0 0 0 0 1 10 20 30"
    );
}

#[test]
fn assembly_3mf_is_the_kit_assembled_for_trimesh() {
    if !have_trimesh() {
        return;
    }
    let b = fence();
    let script = "\
import sys, trimesh
scene = trimesh.load(sys.argv[1], force='scene')
nodes = scene.graph.nodes_geometry
volume = sum(scene.geometry[scene.graph[n][1]].volume for n in nodes)
print(len(nodes), '%.9f' % volume)
print(' '.join('%.9f' % x for x in scene.bounds.flatten()))
";
    let out = python(script, &[&b.dir.join("assembly.3mf")]);
    let lines: Vec<&str> = out.lines().collect();
    let first: Vec<&str> = lines[0].split_whitespace().collect();
    assert_eq!(first[0].parse::<usize>().unwrap(), b.kit.instances.len());
    let volume: f64 = first[1].parse().unwrap();
    let expected: f64 = (0..b.kit.instances.len())
        .map(|i| b.kit.placed(i).signed_volume())
        .sum();
    assert!(
        (volume - expected).abs() <= 1e-3 * expected,
        "trimesh {volume} against ours {expected}"
    );
    let bounds: Vec<f64> = lines[1]
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    let model = b.model.bounding_box().unwrap();
    for k in 0..3 {
        assert!(bounds[k] >= model.min[k] - 1.0, "{bounds:?} {model:?}");
        assert!(bounds[k + 3] <= model.max[k] + 1.0, "{bounds:?} {model:?}");
    }
}

#[test]
fn kit_3mf_names_counts_and_lays_out_every_type() {
    if !have_trimesh() {
        return;
    }
    let b = fence();
    // Names and placed boxes from trimesh, metadata from the XML itself.
    let script = "\
import sys, re, zipfile, trimesh
scene = trimesh.load(sys.argv[1], force='scene')
for n in scene.graph.nodes_geometry:
    m, g = scene.graph[n]
    lo, hi = trimesh.transform_points(scene.geometry[g].bounds, m)
    print('box', g.replace(' ', '_'), *('%.6f' % v for v in list(lo) + list(hi)))
xml = zipfile.ZipFile(sys.argv[1]).read('3D/3dmodel.model').decode()
for t, c in re.findall(r'tilekit:type\" type=\"xs:string\">([^<]*)<.*?tilekit:count\" type=\"xs:string\">([^<]*)<', xml, re.S):
    print('count', t, c)
";
    let out = python(script, &[&b.dir.join("kit.3mf")]);
    let mut boxes = Vec::new();
    let mut counts = Vec::new();
    for line in out.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words[0] {
            "box" => {
                let v: Vec<f64> = words[2..].iter().map(|w| w.parse().unwrap()).collect();
                boxes.push((words[1].to_owned(), v));
            }
            "count" => counts.push((words[1].to_owned(), words[2].parse::<usize>().unwrap())),
            _ => {}
        }
    }
    assert_eq!(boxes.len(), b.kit.types.len());
    assert_eq!(counts.len(), b.kit.types.len());
    for (t, ty) in b.kit.types.iter().enumerate() {
        let name = format!("{}_×{}", ty.name, ty.instances.len());
        assert!(boxes.iter().any(|(n, _)| *n == name), "no object {name}");
        assert_eq!(counts[t], (ty.name.clone(), ty.instances.len()));
    }
    for (i, (_, a)) in boxes.iter().enumerate() {
        assert!(a[2].abs() < 1e-4, "on the bed: {a:?}");
        for (_, c) in &boxes[i + 1..] {
            let apart = (0..2).any(|k| a[k + 3] <= c[k] || c[k + 3] <= a[k]);
            assert!(apart, "overlapping on the bed: {a:?} {c:?}");
        }
    }
    for ty in &b.kit.types {
        assert!(
            b.dir
                .join("pieces")
                .join(format!("{}.png", ty.name))
                .is_file()
        );
    }
    assert!(b.dir.join("assembly.png").is_file());
}

/// The types OpenSCAD rebuilds: every rigid type and the three largest slippable
/// ones (OpenSCAD 2021's CGAL takes seconds per piece with a few dozen primitives).
fn checked_types(kit: &Kit) -> Vec<usize> {
    let mut rigid: Vec<usize> = (0..kit.types.len())
        .filter(|&t| kit.types[t].kind == BlockKind::Rigid)
        .collect();
    let mut slippable: Vec<usize> = (0..kit.types.len())
        .filter(|&t| matches!(kit.types[t].kind, BlockKind::Bar | BlockKind::Plate))
        .collect();
    let volume = |t: usize| kit.types[t].exact.signed_volume();
    slippable.sort_by(|&a, &b| volume(b).total_cmp(&volume(a)));
    rigid.extend(slippable.into_iter().take(3));
    rigid
}

fn openscad_agrees(b: &Built, fixture: &str) {
    let have = Command::new("openscad")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        println!("NOTE: skipping the OpenSCAD cross-check: openscad is not installed");
        return;
    }
    for t in checked_types(&b.kit) {
        let ty = &b.kit.types[t];
        let out = b.dir.join(format!("openscad-{}.stl", ty.name));
        let started = Instant::now();
        let run = Command::new("openscad")
            .current_dir(&b.dir)
            .arg("-o")
            .arg(&out)
            .arg("-D")
            .arg(format!("piece=\"{}\"", ty.name))
            .args(["-D", "exact=true", "kit.scad"])
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{fixture} {}: openscad failed: {}",
            ty.name,
            String::from_utf8_lossy(&run.stderr)
        );
        let theirs = mesh::io::read_file(&out).expect("openscad wrote an STL");
        let ours = &ty.exact;
        let (v, w) = (theirs.signed_volume(), ours.signed_volume());
        println!(
            "{fixture} {}: OpenSCAD {v:.3} mm³, Manifold {w:.3} mm³ ({:.2} s)",
            ty.name,
            started.elapsed().as_secs_f64()
        );
        assert!(
            (v - w).abs() <= 0.01 * w,
            "{fixture} {}: volume {v} (OpenSCAD) against {w} (Manifold)",
            ty.name
        );
        // Our exact cuts can carry sheets of no volume (pairs of coincident,
        // opposite triangles: tower P54 has 15 such pairs reaching 0.7 mm below its
        // solid); OpenSCAD's CGAL drops them. Our box is taken without them.
        let (p, q) = (theirs.bounding_box().unwrap(), solid_box(ours, fixture));
        let size = q.size().max_element();
        for k in 0..3 {
            for (a, c) in [(p.min[k], q.min[k]), (p.max[k], q.max[k])] {
                assert!(
                    (a - c).abs() <= 0.01 * size,
                    "{fixture} {}: box {p:?} (OpenSCAD) against {q:?} (Manifold)",
                    ty.name
                );
            }
        }
    }
}

/// The box of `mesh` without its sheets: pairs of coincident triangles of opposite
/// orientation, which enclose no volume.
fn solid_box(mesh: &Mesh, fixture: &str) -> tilekit::mesh::BoundingBox {
    let key = |t: usize| {
        let mut corners = mesh
            .corners(t)
            .map(|p| (p * 1e5).round().as_i64vec3().to_array());
        corners.sort();
        corners
    };
    let mut count = std::collections::HashMap::new();
    for t in 0..mesh.triangles.len() {
        *count.entry(key(t)).or_insert(0usize) += 1;
    }
    let kept: Vec<usize> = (0..mesh.triangles.len())
        .filter(|&t| count[&key(t)] == 1)
        .collect();
    if kept.len() < mesh.triangles.len() {
        println!(
            "{fixture}: {} triangles of zero-volume sheets left out of the box",
            mesh.triangles.len() - kept.len()
        );
    }
    let points: Vec<DVec3> = kept.iter().flat_map(|&t| mesh.corners(t)).collect();
    let (mut min, mut max) = (points[0], points[0]);
    for p in &points {
        min = min.min(*p);
        max = max.max(*p);
    }
    tilekit::mesh::BoundingBox { min, max }
}

#[test]
fn kit_scad_rebuilds_the_fence_pieces_in_openscad() {
    openscad_agrees(fence(), "fence");
}

#[test]
fn kit_scad_rebuilds_the_tower_pieces_in_openscad() {
    openscad_agrees(tower(), "tower");
}
