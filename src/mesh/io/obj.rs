//! Wavefront OBJ reading (parsed by `tobj`) and writing (plain `v`/`f` lines).
//!
//! A pre-pass over the text checks vertex lines and face indices with line numbers,
//! because `tobj` reports errors without a location and can overflow on wild indices.

use std::borrow::Cow;
use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};

use glam::DVec3;

use super::ReadError;
use crate::mesh::Mesh;

/// Parse an OBJ file. Polygons are fan-triangulated in their own winding; all objects
/// and groups end up in one mesh. Points and polylines are ignored; materials too.
pub fn read(bytes: &[u8]) -> Result<Mesh, ReadError> {
    if bytes.is_empty() {
        return Err(ReadError::Empty);
    }
    let text = std::str::from_utf8(bytes).map_err(|e| ReadError::ObjLine {
        line: line_of(bytes, e.valid_up_to()),
        message: format!("not valid UTF-8 text ({e})"),
    })?;
    let text = check(text)?;

    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // The pre-pass rules out the inputs known to make tobj panic; this is the backstop.
    let loaded = catch_unwind(AssertUnwindSafe(|| {
        let mut reader = Cursor::new(text.as_bytes());
        tobj::load_obj_buf(&mut reader, &options, |_| Ok(Default::default()))
    }))
    .map_err(|_| ReadError::Obj {
        message: "the OBJ parser failed on this input".to_owned(),
    })?;
    let (models, _materials) = loaded.map_err(|e| ReadError::Obj {
        message: e.to_string(),
    })?;

    let mut mesh = Mesh::default();
    for model in &models {
        let m = &model.mesh;
        let vertices = m.positions.len() / 3;
        let positions = m
            .positions
            .chunks_exact(3)
            .map(|p| DVec3::new(p[0], p[1], p[2]))
            .collect();
        let mut triangles = Vec::with_capacity(m.indices.len() / 3);
        for t in m.indices.chunks_exact(3) {
            if let Some(&bad) = t.iter().find(|&&i| i as usize >= vertices) {
                return Err(ReadError::Obj {
                    message: format!(
                        "object {:?}: triangle refers to vertex {bad} of {vertices}",
                        model.name
                    ),
                });
            }
            triangles.push([t[0], t[1], t[2]]);
        }
        mesh.append(&Mesh::new(positions, triangles));
    }
    Ok(mesh)
}

/// 1-based line number of byte `offset`.
fn line_of(bytes: &[u8], offset: usize) -> usize {
    1 + bytes[..offset.min(bytes.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Check `v`/`vt`/`vn` lines parse and every face index refers to an element defined
/// earlier (the OBJ rule; negative indices count back from the latest). Returns the
/// text with polyline (`l`) statements blanked: tobj would read `l a b c` as a face.
fn check(text: &str) -> Result<Cow<'_, str>, ReadError> {
    let mut counts = [0usize; 3]; // v, vt, vn
    let mut has_lines = false;
    for (number, line) in text.lines().enumerate() {
        let line_no = number + 1;
        let bad = |message: String| ReadError::ObjLine {
            line: line_no,
            message,
        };
        let mut words = line.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        let (slot, needed) = match keyword {
            "v" => (0, 3),
            "vt" => (1, 2),
            "vn" => (2, 3),
            "f" => {
                check_face(words, &counts, line_no)?;
                continue;
            }
            "l" => {
                has_lines = true;
                continue;
            }
            _ => continue,
        };
        let values: Vec<&str> = words.collect();
        if values.len() < needed {
            return Err(bad(format!(
                "\"{keyword}\" needs {needed} numbers, found {}",
                values.len()
            )));
        }
        if let Some(word) = values.iter().find(|w| w.parse::<f64>().is_err()) {
            return Err(bad(format!("\"{keyword}\": {word:?} is not a number")));
        }
        if keyword == "v" && values.len() == 4 && values[3].parse::<f64>() == Ok(0.0) {
            return Err(bad("vertex has weight w = 0".to_owned()));
        }
        counts[slot] += 1;
    }
    if !has_lines {
        return Ok(Cow::Borrowed(text));
    }
    let blanked: Vec<&str> = text
        .lines()
        .map(|line| match line.split_whitespace().next() {
            Some("l") => "#",
            _ => line,
        })
        .collect();
    Ok(Cow::Owned(blanked.join("\n")))
}

fn check_face<'a>(
    words: impl Iterator<Item = &'a str>,
    counts: &[usize; 3],
    line: usize,
) -> Result<(), ReadError> {
    const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];
    for word in words {
        let parts: Vec<&str> = word.split('/').collect();
        if parts.len() > 3 || parts[0].is_empty() {
            return Err(ReadError::ObjLine {
                line,
                message: format!("face corner {word:?} is not v, v/vt, v//vn or v/vt/vn"),
            });
        }
        for (slot, part) in parts.iter().enumerate() {
            if part.is_empty() {
                continue;
            }
            let index: i64 = part.parse().map_err(|_| ReadError::ObjLine {
                line,
                message: format!("face corner {word:?}: {part:?} is not an integer index"),
            })?;
            let defined = counts[slot];
            let in_range = match index {
                0 => false,
                i if i > 0 => (i as u64) <= defined as u64,
                i => i.unsigned_abs() <= defined as u64,
            };
            if !in_range {
                return Err(ReadError::ObjIndexOutOfRange {
                    line,
                    kind: KINDS[slot],
                    index,
                    defined,
                });
            }
        }
    }
    Ok(())
}

/// Plain OBJ: one `v` line per position, one 1-based `f` line per triangle.
pub fn write(mesh: &Mesh) -> Vec<u8> {
    use std::fmt::Write;
    let mut out = String::with_capacity(32 * (mesh.positions.len() + mesh.triangles.len()));
    out.push_str("# written by tilekit\n");
    for p in &mesh.positions {
        // `{}` prints the shortest decimal that reads back to the same f64.
        let _ = writeln!(out, "v {} {} {}", p.x, p.y, p.z);
    }
    for [a, b, c] in &mesh.triangles {
        let _ = writeln!(out, "f {} {} {}", a + 1, b + 1, c + 1);
    }
    out.into_bytes()
}
