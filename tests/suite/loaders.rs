//! Mesh readers and writers: valid files of every format, write→read round trips,
//! an independent 3MF check with Python trimesh, and one error per malformed input.

use std::path::Path;

use glam::DVec3;
use tilekit::mesh::Mesh;
use tilekit::mesh::io::{self, FileFormat, ReadError};

use crate::files::*;

fn read(bytes: &[u8], format: FileFormat) -> Mesh {
    io::read_bytes(bytes, format).unwrap_or_else(|e| panic!("read failed: {e}"))
}

fn read_err(bytes: &[u8], format: FileFormat) -> ReadError {
    match io::read_bytes(bytes, format) {
        Ok(mesh) => panic!("expected an error, got {} triangles", mesh.triangles.len()),
        Err(e) => e,
    }
}

/// Every triangle of `got` has the same corners, in the same order, as in `want`.
fn assert_same_corners(got: &Mesh, want: &Mesh, tolerance: f64) {
    assert_eq!(got.triangles.len(), want.triangles.len(), "triangle count");
    for t in 0..want.triangles.len() {
        for (a, b) in got.corners(t).iter().zip(want.corners(t)) {
            assert!(
                (*a - b).abs().max_element() <= tolerance,
                "triangle {t}: {a} vs {b}"
            );
        }
    }
}

fn close(a: DVec3, b: DVec3) -> bool {
    (a - b).abs().max_element() < 1e-9
}

/// Corner positions of all triangles, sorted, for comparing meshes up to order.
fn sorted_corners(mesh: &Mesh) -> Vec<[i64; 3]> {
    let mut v: Vec<[i64; 3]> = (0..mesh.triangles.len())
        .flat_map(|t| mesh.corners(t))
        .map(|p| (p * 1e6).round().as_i64vec3().to_array())
        .collect();
    v.sort();
    v
}

// ---------------------------------------------------------------- STL

#[test]
fn ascii_stl_is_read_with_winding() {
    let cube = cube();
    let mesh = read(ascii_stl(&cube, "solid cube").as_bytes(), FileFormat::Stl);
    // Bit-identical corners are shared (8 of the 36 facet corners remain); nearly
    // equal ones are left to the weld.
    assert_eq!(mesh.positions.len(), 8);
    assert_same_corners(&mesh, &cube, 0.0);
    assert!((mesh.signed_volume() - 1.0).abs() < 1e-9);
}

#[test]
fn ascii_stl_with_bare_solid_line() {
    let mesh = read(ascii_stl(&cube(), "solid").as_bytes(), FileFormat::Stl);
    assert_eq!(mesh.triangles.len(), 12);
    let crlf = ascii_stl(&cube(), "solid").replace('\n', "\r\n");
    assert_eq!(read(crlf.as_bytes(), FileFormat::Stl).triangles.len(), 12);
}

#[test]
fn ascii_stl_with_several_solids() {
    let two =
        ascii_stl(&cube(), "solid a") + &ascii_stl(&cube().translated(DVec3::X * 3.0), "solid b");
    let mesh = read(two.as_bytes(), FileFormat::Stl);
    assert_eq!(mesh.triangles.len(), 24);
    assert!((mesh.signed_volume() - 2.0).abs() < 1e-9);
}

#[test]
fn binary_stl_is_read_with_winding() {
    let cube = cube().translated(DVec3::new(0.5, -2.25, 10.0));
    let mesh = read(&binary_stl(&cube, b"exported"), FileFormat::Stl);
    assert_same_corners(&mesh, &cube, 0.0);
    assert!((mesh.signed_volume() - 1.0).abs() < 1e-9);
}

#[test]
fn binary_stl_whose_header_starts_with_solid() {
    let cube = cube();
    for header in [&b"solid cube"[..], b"solid", b"solid \n facet normal"] {
        let mesh = read(&binary_stl(&cube, header), FileFormat::Stl);
        assert_same_corners(&mesh, &cube, 0.0);
    }
}

// ---------------------------------------------------------------- OBJ

/// A cube of quads and a hexagonal prism with hexagon caps, in two objects and a group.
const OBJ_POLYGONS: &str = "\
# quads and n-gons
o cube
v 0 0 0
v 1 0 0
v 0 1 0
v 1 1 0
v 0 0 1
v 1 0 1
v 0 1 1
v 1 1 1
f 1 3 4 2
f 5 6 8 7
f 1 2 6 5
f 3 7 8 4
f 1 5 7 3
f 2 4 8 6
o prism
g caps
v 10 0 0
v 11 0 0
v 11.5 0.8660254037844386 0
v 11 1.7320508075688772 0
v 10 1.7320508075688772 0
v 9.5 0.8660254037844386 0
v 10 0 2
v 11 0 2
v 11.5 0.8660254037844386 2
v 11 1.7320508075688772 2
v 10 1.7320508075688772 2
v 9.5 0.8660254037844386 2
f -12 -7 -8 -9 -10 -11
f 15 16 17 18 19 20
g sides
f 9 10 16 15
f 10 11 17 16
f 11 12 18 17
f 12 13 19 18
f 13 14 20 19
f 14 9 15 20
";

#[test]
fn obj_quads_and_ngons_become_triangles_with_their_winding() {
    let mesh = read(OBJ_POLYGONS.as_bytes(), FileFormat::Obj);
    // 6 quads → 12; 2 hexagons → 8; 6 quads → 12.
    assert_eq!(mesh.triangles.len(), 32);
    let hexagon_area = 1.5 * 3f64.sqrt();
    let volume = mesh.signed_volume();
    assert!(
        (volume - (1.0 + 2.0 * hexagon_area)).abs() < 1e-9,
        "a flipped triangle changes the volume: {volume}"
    );
    // Every position the faces use appears in the file.
    let used: Vec<DVec3> = (0..mesh.triangles.len())
        .flat_map(|t| mesh.corners(t))
        .collect();
    assert!(
        used.iter()
            .any(|&p| close(p, DVec3::new(11.5, 0.8660254037844386, 2.0)))
    );
    assert!(
        used.iter()
            .all(|p| (p.x <= 1.0 && p.z <= 1.0) || p.x >= 9.5)
    );
    // Normals: the cube's top quad faces +z, the prism's bottom hexagon faces -z.
    for t in 0..mesh.triangles.len() {
        let c = mesh.corners(t);
        let n = mesh.triangle_normal(t);
        if c.iter().all(|p| p.z == 1.0 && p.x <= 1.0) {
            assert!(close(n, DVec3::Z), "cube top normal {n}");
        }
        if c.iter().all(|p| p.z == 0.0 && p.x >= 9.5) {
            assert!(close(n, -DVec3::Z), "prism bottom normal {n}");
        }
    }
}

#[test]
fn obj_polylines_and_points_are_not_faces() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\np 1\nf 1 2 3\n";
    assert_eq!(read(text.as_bytes(), FileFormat::Obj).triangles.len(), 1);
}

// ---------------------------------------------------------------- 3MF

#[test]
fn threemf_two_objects_and_build_transforms() {
    let cube = cube();
    let model = model_xml(
        "millimeter",
        &(object_xml(1, &cube) + &object_xml(2, &cube)),
        "<item objectid=\"1\" transform=\"1 0 0 0 1 0 0 0 1 10 0 0\"/>\n\
         <item objectid=\"2\" transform=\"0 1 0 -1 0 0 0 0 1 5 6 7\"/>\n",
    );
    let mesh = read(&threemf(&model), FileFormat::ThreeMf);
    assert_eq!(mesh.triangles.len(), 24);
    assert_eq!(mesh.positions.len(), 16);
    // Item 1 is translated by +10 in x.
    assert!(close(mesh.positions[1], DVec3::new(11.0, 0.0, 0.0)));
    // Item 2, row vectors: x' = 5 - y, y' = x + 6, z' = z + 7.
    assert!(
        close(mesh.positions[8 + 1], DVec3::new(5.0, 7.0, 7.0)),
        "{}",
        mesh.positions[9]
    );
    assert!(
        close(mesh.positions[8 + 2], DVec3::new(4.0, 6.0, 7.0)),
        "{}",
        mesh.positions[10]
    );
    assert!(
        close(mesh.positions[8 + 7], DVec3::new(4.0, 7.0, 8.0)),
        "{}",
        mesh.positions[15]
    );
    assert!(
        (mesh.signed_volume() - 2.0).abs() < 1e-9,
        "rotation keeps orientation"
    );
}

#[test]
fn threemf_mirror_transform_keeps_triangles_outward() {
    let model = model_xml(
        "millimeter",
        &object_xml(1, &cube()),
        "<item objectid=\"1\" transform=\"-1 0 0 0 1 0 0 0 1 0 0 0\"/>\n",
    );
    let mesh = read(&threemf(&model), FileFormat::ThreeMf);
    assert!((mesh.signed_volume() - 1.0).abs() < 1e-9);
}

#[test]
fn threemf_nested_components_compose_transforms() {
    let resources = object_xml(1, &cube())
        + "<object id=\"3\" type=\"model\"><components>\
             <component objectid=\"1\" transform=\"2 0 0 0 2 0 0 0 2 1 0 0\"/>\
             <component objectid=\"1\"/>\
           </components></object>\n\
           <object id=\"4\" type=\"model\"><components>\
             <component objectid=\"3\" transform=\"1 0 0 0 1 0 0 0 1 0 0 100\"/>\
           </components></object>\n";
    let model = model_xml(
        "millimeter",
        &resources,
        "<item objectid=\"4\" transform=\"1 0 0 0 1 0 0 0 1 0 50 0\"/>\n",
    );
    let mesh = read(&threemf(&model), FileFormat::ThreeMf);
    assert_eq!(mesh.triangles.len(), 24);
    // First component: scale 2, +1 x; then object 4: +100 z; then the item: +50 y.
    assert!(
        close(mesh.positions[7], DVec3::new(3.0, 52.0, 102.0)),
        "{}",
        mesh.positions[7]
    );
    // Second component: identity, then +100 z, +50 y.
    assert!(close(mesh.positions[8 + 7], DVec3::new(1.0, 51.0, 101.0)));
    assert!((mesh.signed_volume() - 9.0).abs() < 1e-9);
}

#[test]
fn threemf_units_prefixes_and_relationship_target() {
    // A prefixed core namespace, unit inch, and the model part at a non-default path.
    let body = model_xml("inch", &object_xml(7, &cube()), "<item objectid=\"7\"/>\n")
        .replace(
            "<model ",
            "<m:model xmlns:m=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\" ",
        )
        .replace("</model>", "</m:model>")
        .replace(
            "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\"",
            "",
        );
    let body = [
        "resources",
        "object",
        "mesh",
        "vertices",
        "vertex",
        "triangles",
        "triangle",
        "build",
        "item",
    ]
    .iter()
    .fold(body, |b, n| {
        b.replace(&format!("<{n} "), &format!("<m:{n} "))
            .replace(&format!("<{n}>"), &format!("<m:{n}>"))
            .replace(&format!("</{n}>"), &format!("</m:{n}>"))
    });
    let rels = RELS.replace("/3D/3dmodel.model", "/3D/other.model");
    let package = zip(&[
        ("[Content_Types].xml", CONTENT_TYPES.as_bytes()),
        ("_rels/.rels", rels.as_bytes()),
        ("3D/other.model", body.as_bytes()),
    ]);
    let mesh = read(&package, FileFormat::ThreeMf);
    assert_eq!(mesh.triangles.len(), 12);
    assert!(close(mesh.positions[7], DVec3::splat(25.4)));
}

// ---------------------------------------------------------------- round trips

fn shape() -> Mesh {
    // Coordinates that are not exact in f32, to exercise precision.
    let mut mesh = cube().scaled(1.1).translated(DVec3::new(0.1, -7.3, 1e-3));
    mesh.append(&cube().translated(DVec3::splat(3.7)));
    mesh
}

#[test]
fn round_trip_stl_obj_3mf() {
    let dir = tempfile::tempdir().unwrap();
    let original = shape();
    for (name, tolerance) in [("m.stl", 1e-5), ("m.obj", 0.0), ("m.3mf", 0.0)] {
        let path = dir.path().join(name);
        io::write_file(&path, &original).unwrap();
        let back = io::read_file(&path).unwrap();
        assert_same_corners(&back, &original, tolerance);
        if name == "m.3mf" {
            assert_eq!(back.positions, original.positions, "{name}: positions");
            assert_eq!(back.triangles, original.triangles, "{name}: triangles");
        }
        if name == "m.obj" {
            // tobj numbers vertices by first use, so compare the sets.
            let key = |m: &Mesh| {
                let mut v: Vec<[u64; 3]> = m
                    .positions
                    .iter()
                    .map(|p| p.to_array().map(f64::to_bits))
                    .collect();
                v.sort();
                v
            };
            assert_eq!(key(&back), key(&original), "{name}: positions");
        }
    }
    // Nothing else (no temporary files) is left in the directory.
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["m.3mf", "m.obj", "m.stl"]);
}

#[test]
fn stl_round_trip_keeps_f32_precision() {
    let original = shape();
    let bytes = io::write_bytes(&original, FileFormat::Stl).unwrap();
    let back = read(&bytes, FileFormat::Stl);
    for t in 0..original.triangles.len() {
        for (a, b) in back.corners(t).iter().zip(original.corners(t)) {
            assert_eq!(*a, b.as_vec3().as_dvec3());
        }
    }
}

#[test]
fn several_named_objects_in_one_3mf() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kit.3mf");
    let a = cube();
    let b = cube().translated(DVec3::X * 5.0);
    io::write_3mf_objects(&path, &[("part <a> & \"b\"", &a), ("part b", &b)]).unwrap();
    let back = io::read_file(&path).unwrap();
    assert_eq!(back.triangles.len(), 24);
    assert_eq!(sorted_corners(&back), {
        let mut both = a.clone();
        both.append(&b);
        sorted_corners(&both)
    });
    let bytes = std::fs::read(&path).unwrap();
    let text = unzip_model(&bytes);
    assert!(
        text.contains("name=\"part &lt;a&gt; &amp; &quot;b&quot;\""),
        "{text}"
    );
    assert_eq!(text.matches("<item ").count(), 2);
}

fn unzip_model(bytes: &[u8]) -> String {
    use std::io::Read;
    let mut archive = ::zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    let mut s = String::new();
    archive
        .by_name("3D/3dmodel.model")
        .unwrap()
        .read_to_string(&mut s)
        .unwrap();
    s
}

#[test]
fn failed_write_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/m.stl");
    assert!(io::write_file(&missing, &cube()).is_err());
    let mut bad = cube();
    bad.positions[0].x = f64::NAN;
    let path = dir.path().join("bad.obj");
    let e = io::write_file(&path, &bad).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    assert!(io::write_file(&dir.path().join("m.ply"), &cube()).is_err());
    let mut dangling = cube();
    dangling.triangles[3][1] = 99;
    for format in [FileFormat::Stl, FileFormat::Obj, FileFormat::ThreeMf] {
        let e = io::write_bytes(&dangling, format).unwrap_err();
        assert!(e.to_string().contains("vertex index 99"), "{e}");
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn threemf_written_by_us_is_read_by_trimesh() {
    let python = std::process::Command::new("python3")
        .args(["-c", "import trimesh"])
        .output();
    if !python.is_ok_and(|o| o.status.success()) {
        println!("NOTE: skipping the trimesh check: python3 with trimesh is not available");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kit.3mf");
    let a = cube();
    let b = cube().scaled(2.0).translated(DVec3::new(5.0, 0.0, 0.0));
    io::write_3mf_objects(&path, &[("a", &a), ("b", &b)]).unwrap();
    let script = "\
import sys, trimesh
scene = trimesh.load(sys.argv[1], force='scene')
meshes = list(scene.dump()) if hasattr(scene, 'dump') else [scene]
print(len(meshes), sum(len(m.faces) for m in meshes), '%.6f' % sum(m.volume for m in meshes))
print(' '.join('%.6f' % x for x in scene.bounds.flatten()))
";
    let out = std::process::Command::new("python3")
        .args(["-c", script, path.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "trimesh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "2 24 9.000000", "objects, faces, volume");
    assert_eq!(
        lines[1],
        "0.000000 0.000000 0.000000 7.000000 2.000000 2.000000"
    );
}

// ---------------------------------------------------------------- malformed inputs

fn message(e: &ReadError) -> String {
    e.to_string()
}

#[test]
fn empty_file_is_empty_for_every_format() {
    for format in [FileFormat::Stl, FileFormat::Obj, FileFormat::ThreeMf] {
        assert!(matches!(read_err(b"", format), ReadError::Empty));
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e.stl");
    std::fs::write(&path, b"").unwrap();
    assert!(matches!(io::read_file(&path), Err(ReadError::Empty)));
    assert!(matches!(
        io::read_file(Path::new("x.ply")),
        Err(ReadError::UnknownFormat { .. })
    ));
}

#[test]
fn truncated_binary_stl() {
    let mut bytes = binary_stl(&cube(), b"solid but binary");
    bytes.truncate(600);
    let e = read_err(&bytes, FileFormat::Stl);
    assert!(matches!(
        e,
        ReadError::StlTruncated {
            triangles: 12,
            needed: 684,
            actual: 600
        }
    ));
    assert_eq!(
        message(&e),
        "truncated binary STL: header says 12 triangles (needs 684 bytes), file has 600 bytes"
    );
    // A huge count in a short file is an error, not an allocation.
    let mut bytes = binary_stl(&cube(), b"");
    bytes[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        read_err(&bytes, FileFormat::Stl),
        ReadError::StlTruncated { .. }
    ));
}

#[test]
fn binary_stl_with_trailing_bytes() {
    let mut bytes = binary_stl(&cube(), b"");
    bytes.extend_from_slice(&[0; 7]);
    let e = read_err(&bytes, FileFormat::Stl);
    assert!(message(&e).contains("trailing bytes"), "{e}");
    assert!(message(&e).contains("691 bytes"), "{e}");
}

#[test]
fn garbage_ascii_stl() {
    let text = ascii_stl(&cube(), "solid cube").replacen("vertex 0 0 0", "vertex 0 zero 0", 2);
    let e = read_err(text.as_bytes(), FileFormat::Stl);
    assert!(matches!(e, ReadError::StlAscii { facet: 1, .. }), "{e}");
    assert!(
        message(&e).contains("ASCII STL") && message(&e).contains("facet 1"),
        "{e}"
    );
    let e = read_err(b"solid x\nthis is not an STL\n", FileFormat::Stl);
    assert!(message(&e).contains("invalid facet header"), "{e}");
    let e = read_err(
        b"solid x\nfacet normal 0 0 1\nouter loop\n",
        FileFormat::Stl,
    );
    assert!(message(&e).contains("EOF"), "{e}");
    let e = read_err(b"hello, world", FileFormat::Stl);
    assert!(matches!(e, ReadError::StlTooShort { actual: 12 }), "{e}");
}

#[test]
fn obj_index_out_of_range() {
    let e = read_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", FileFormat::Obj);
    assert!(matches!(
        e,
        ReadError::ObjIndexOutOfRange {
            line: 4,
            index: 4,
            defined: 3,
            ..
        }
    ));
    assert!(
        message(&e).contains("line 4") && message(&e).contains("vertex 4"),
        "{e}"
    );
    let e = read_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", FileFormat::Obj);
    assert!(
        matches!(e, ReadError::ObjIndexOutOfRange { index: -4, .. }),
        "{e}"
    );
    let e = read_err(
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1\n",
        FileFormat::Obj,
    );
    assert!(message(&e).contains("texture coordinate 1"), "{e}");
    let e = read_err(b"v 0 0 0\nf 0 1 1\n", FileFormat::Obj);
    assert!(
        matches!(e, ReadError::ObjIndexOutOfRange { index: 0, .. }),
        "{e}"
    );
    // Huge indices must neither panic nor allocate.
    let e = read_err(
        b"v 0 0 0\nvt 0 0\nf 1/-99999999999 1/1 1/1\n",
        FileFormat::Obj,
    );
    assert!(matches!(e, ReadError::ObjIndexOutOfRange { .. }), "{e}");
}

#[test]
fn obj_bad_lines() {
    let e = read_err(b"v 0 0 0\nv 1 x 0\n", FileFormat::Obj);
    assert!(
        message(&e).contains("line 2") && message(&e).contains("\"x\""),
        "{e}"
    );
    let e = read_err(b"v 0 0\n", FileFormat::Obj);
    assert!(message(&e).contains("needs 3 numbers"), "{e}");
    let e = read_err(b"v 0 0 0\nf 1 a 1\n", FileFormat::Obj);
    assert!(message(&e).contains("not an integer index"), "{e}");
    let e = read_err(b"v 0 0 0\n\xff\n", FileFormat::Obj);
    assert!(
        message(&e).contains("line 2") && message(&e).contains("UTF-8"),
        "{e}"
    );
}

#[test]
fn threemf_not_a_zip() {
    let e = read_err(b"PK this is not a zip at all", FileFormat::ThreeMf);
    assert!(matches!(e, ReadError::ThreeMfNotZip { .. }));
    assert!(message(&e).contains("not a zip"), "{e}");
}

#[test]
fn threemf_without_model_part() {
    let package = zip(&[("[Content_Types].xml", CONTENT_TYPES.as_bytes())]);
    let e = read_err(&package, FileFormat::ThreeMf);
    assert!(matches!(e, ReadError::ThreeMfMissingPart { .. }), "{e}");
    assert!(
        message(&e).contains("no model part /3D/3dmodel.model"),
        "{e}"
    );
    // The relationship names a part that is not in the package.
    let package = zip(&[(
        "_rels/.rels",
        RELS.replace("3dmodel.model", "gone.model").as_bytes(),
    )]);
    let e = read_err(&package, FileFormat::ThreeMf);
    assert!(message(&e).contains("/3D/gone.model"), "{e}");
}

fn threemf_err(resources: &str, build: &str) -> String {
    let e = read_err(
        &threemf(&model_xml("millimeter", resources, build)),
        FileFormat::ThreeMf,
    );
    message(&e)
}

#[test]
fn threemf_bad_number() {
    let resources = object_xml(1, &cube()).replacen("x=\"1\"", "x=\"1.0.0\"", 1);
    let m = threemf_err(&resources, "<item objectid=\"1\"/>");
    assert!(
        m.contains("x=\"1.0.0\"") && m.contains("not a valid finite number"),
        "{m}"
    );
    assert!(
        m.contains("/3D/3dmodel.model") && m.contains("line 6"),
        "{m}"
    );
    let m = threemf_err(
        &object_xml(1, &cube()),
        "<item objectid=\"1\" transform=\"1 0 0 1\"/>",
    );
    assert!(m.contains("transform") && m.contains("12"), "{m}");
    let resources = object_xml(1, &cube()).replacen("v1=\"0\"", "v1=\"-1\"", 1);
    let m = threemf_err(&resources, "<item objectid=\"1\"/>");
    assert!(m.contains("v1=\"-1\""), "{m}");
}

#[test]
fn threemf_missing_attribute() {
    let resources = object_xml(1, &cube()).replacen(" z=\"0\"", "", 1);
    let m = threemf_err(&resources, "<item objectid=\"1\"/>");
    assert!(
        m.contains("<vertex> is missing required attribute \"z\""),
        "{m}"
    );
    let m = threemf_err(&object_xml(1, &cube()), "<item/>");
    assert!(
        m.contains("<item> is missing required attribute \"objectid\""),
        "{m}"
    );
}

#[test]
fn threemf_triangle_index_out_of_range() {
    let resources = object_xml(5, &cube()).replacen("v3=\"1\"", "v3=\"8\"", 1);
    let m = threemf_err(&resources, "<item objectid=\"5\"/>");
    assert!(
        m.contains("object 5") && m.contains("vertex 8") && m.contains("only 8 vertices"),
        "{m}"
    );
}

#[test]
fn threemf_unknown_object_id() {
    let m = threemf_err(&object_xml(1, &cube()), "<item objectid=\"9\"/>");
    assert!(
        m.contains("object id 9") && m.contains("not defined"),
        "{m}"
    );
    let resources =
        "<object id=\"2\"><components><component objectid=\"3\"/></components></object>";
    let m = threemf_err(resources, "<item objectid=\"2\"/>");
    assert!(
        m.contains("component of object 2") && m.contains("object id 3"),
        "{m}"
    );
}

#[test]
fn threemf_component_cycle() {
    let resources = "<object id=\"1\"><components><component objectid=\"2\"/></components></object>\
                     <object id=\"2\"><components><component objectid=\"1\"/></components></object>";
    let m = threemf_err(resources, "<item objectid=\"1\"/>");
    assert!(m.contains("cycle") && m.contains("1 → 2 → 1"), "{m}");
    let selfref = "<object id=\"4\"><components><component objectid=\"4\"/></components></object>";
    let m = threemf_err(selfref, "<item objectid=\"4\"/>");
    assert!(m.contains("4 → 4"), "{m}");
}

#[test]
fn threemf_broken_xml_and_unit() {
    let model = model_xml(
        "millimeter",
        &object_xml(1, &cube()),
        "<item objectid=\"1\"/>",
    );
    let cut = &model[..model.len() / 2];
    let e = read_err(&threemf(cut), FileFormat::ThreeMf);
    assert!(message(&e).contains("XML"), "{e}");
    let e = read_err(
        &threemf(&model.replace("</vertices>", "</vertex>")),
        FileFormat::ThreeMf,
    );
    assert!(message(&e).contains("line"), "{e}");
    let e = read_err(
        &threemf(&model.replace("millimeter", "parsec")),
        FileFormat::ThreeMf,
    );
    assert!(message(&e).contains("unknown unit \"parsec\""), "{e}");
}
