//! Mesh files built in code (STL, 3MF packages) and the test meshes they hold.

use std::io::{Cursor, Write};

use glam::DVec3;
use tilekit::mesh::Mesh;

/// Unit cube [0,1]³, 12 triangles, counter-clockwise seen from outside.
pub fn cube() -> Mesh {
    let positions = (0..8)
        .map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
        .collect();
    let triangles = vec![
        [0, 2, 1],
        [1, 2, 3], // z = 0, normal -z
        [4, 5, 6],
        [5, 7, 6], // z = 1, normal +z
        [0, 1, 4],
        [1, 5, 4], // y = 0, normal -y
        [2, 6, 3],
        [3, 6, 7], // y = 1, normal +y
        [0, 4, 2],
        [2, 4, 6], // x = 0, normal -x
        [1, 3, 5],
        [3, 7, 5], // x = 1, normal +x
    ];
    Mesh::new(positions, triangles)
}

/// ASCII STL text of `mesh` with the given first line.
pub fn ascii_stl(mesh: &Mesh, first_line: &str) -> String {
    let mut s = format!("{first_line}\n");
    for t in 0..mesh.triangles.len() {
        let n = mesh.triangle_normal(t);
        s += &format!("  facet normal {} {} {}\n    outer loop\n", n.x, n.y, n.z);
        for p in mesh.corners(t) {
            s += &format!("      vertex {} {} {}\n", p.x, p.y, p.z);
        }
        s += "    endloop\n  endfacet\n";
    }
    s + "endsolid\n"
}

/// Binary STL of `mesh` with `header` (padded to 80 bytes).
pub fn binary_stl(mesh: &Mesh, header: &[u8]) -> Vec<u8> {
    let mut out = header.to_vec();
    out.resize(80, b' ');
    out.extend_from_slice(&(mesh.triangles.len() as u32).to_le_bytes());
    for t in 0..mesh.triangles.len() {
        let n = mesh.triangle_normal(t);
        for p in std::iter::once(n).chain(mesh.corners(t)) {
            for c in p.to_array() {
                out.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&[0, 0]);
    }
    out
}

/// A zip archive with the given (name, content) entries.
pub fn zip(entries: &[(&str, &[u8])]) -> Vec<u8> {
    let mut zip = ::zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = ::zip::write::SimpleFileOptions::default()
        .compression_method(::zip::CompressionMethod::Deflated);
    for (name, data) in entries {
        zip.start_file(*name, options).unwrap();
        zip.write_all(data).unwrap();
    }
    zip.finish().unwrap().into_inner()
}

pub const RELS: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>"#;

pub const CONTENT_TYPES: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types"><Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/><Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>"#;

/// A 3MF package whose model part is `model` (at the default path).
pub fn threemf(model: &str) -> Vec<u8> {
    zip(&[
        ("[Content_Types].xml", CONTENT_TYPES.as_bytes()),
        ("_rels/.rels", RELS.as_bytes()),
        ("3D/3dmodel.model", model.as_bytes()),
    ])
}

/// `<object>` XML with `mesh` as its mesh.
pub fn object_xml(id: u32, mesh: &Mesh) -> String {
    let mut s = format!("<object id=\"{id}\" type=\"model\"><mesh><vertices>\n");
    for p in &mesh.positions {
        s += &format!("<vertex x=\"{}\" y=\"{}\" z=\"{}\"/>\n", p.x, p.y, p.z);
    }
    s += "</vertices><triangles>\n";
    for [a, b, c] in &mesh.triangles {
        s += &format!("<triangle v1=\"{a}\" v2=\"{b}\" v3=\"{c}\"/>\n");
    }
    s + "</triangles></mesh></object>\n"
}

/// A full model document from resources and build XML.
pub fn model_xml(unit: &str, resources: &str, build: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<model unit=\"{unit}\" \
         xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\">\n\
         <resources>\n{resources}</resources>\n<build>\n{build}</build>\n</model>\n"
    )
}
