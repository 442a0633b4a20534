//! STL reading (ASCII and binary, parsed by `stl_io`) and binary STL writing.
//!
//! `stl_io` 0.11 decides "ASCII" from the first line alone and trusts the binary
//! triangle count, so this module decides the flavour itself from the file length and
//! content and checks the length against the count before `stl_io` sees the data.

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};

use glam::DVec3;

use super::{FileFormat, ReadError, WriteError};
use crate::mesh::Mesh;

const HEADER: usize = 80;
const PREFIX: u64 = 84;
const RECORD: u64 = 50;

/// Parse an ASCII or binary STL. Bit-identical vertices are shared.
pub fn read(bytes: &[u8]) -> Result<Mesh, ReadError> {
    if bytes.is_empty() {
        return Err(ReadError::Empty);
    }
    // An exact length match is decisive: many binary exporters put "solid" in the header.
    if binary_length_matches(bytes) {
        return read_binary(bytes);
    }
    if let Some(text) = ascii_text(bytes) {
        return read_ascii(text);
    }
    read_binary(bytes)
}

fn triangle_count(bytes: &[u8]) -> Option<u32> {
    let count = bytes.get(HEADER..HEADER + 4)?;
    Some(u32::from_le_bytes([count[0], count[1], count[2], count[3]]))
}

fn needed_length(count: u32) -> u64 {
    PREFIX + RECORD * u64::from(count)
}

fn binary_length_matches(bytes: &[u8]) -> bool {
    triangle_count(bytes).is_some_and(|n| needed_length(n) == bytes.len() as u64)
}

/// The file as ASCII STL text (without a leading BOM or blank space), when it starts
/// with `solid` and its beginning contains no binary control bytes.
fn ascii_text(bytes: &[u8]) -> Option<&[u8]> {
    let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let start = text.iter().position(|b| !b.is_ascii_whitespace())?;
    let text = &text[start..];
    let keyword = text.strip_prefix(b"solid")?;
    if keyword.first().is_some_and(|b| !b.is_ascii_whitespace()) {
        return None;
    }
    // Binary data (count field, float bits) almost always holds bytes like these.
    let probe = &text[..text.len().min(1024)];
    let binary = probe
        .iter()
        .any(|&b| b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r' | 0x0c));
    (!binary).then_some(text)
}

fn read_binary(bytes: &[u8]) -> Result<Mesh, ReadError> {
    let actual = bytes.len() as u64;
    let Some(triangles) = triangle_count(bytes) else {
        return Err(ReadError::StlTooShort { actual });
    };
    let needed = needed_length(triangles);
    if actual < needed {
        return Err(ReadError::StlTruncated {
            triangles,
            needed,
            actual,
        });
    }
    if actual > needed {
        return Err(ReadError::StlTrailingBytes {
            triangles,
            needed,
            actual,
        });
    }
    // stl_io takes the ASCII path for a header starting with "solid "; hide it.
    let data: Cow<[u8]> = if bytes.starts_with(b"solid") {
        let mut owned = bytes.to_vec();
        owned[..5].copy_from_slice(b"SOLID");
        Cow::Owned(owned)
    } else {
        Cow::Borrowed(bytes)
    };
    // The length check above bounds this by the file size.
    let mut mesh = SharedVertices::with_capacity(triangles as usize);
    guarded(|| {
        let mut cursor = Cursor::new(&data[..]);
        let reader = stl_io::create_stl_reader(&mut cursor).map_err(|e| ReadError::Malformed {
            format: FileFormat::Stl,
            message: format!("binary STL header: {e}"),
        })?;
        for (facet, triangle) in reader.enumerate() {
            // Cannot fail after the length check; report it sensibly anyway.
            let triangle = triangle.map_err(|e| ReadError::Malformed {
                format: FileFormat::Stl,
                message: format!("binary STL, facet {}: {e}", facet + 1),
            })?;
            mesh.push(&triangle);
        }
        Ok(())
    })?;
    Ok(mesh.mesh)
}

/// ASCII STL; several `solid … endsolid` blocks in one file are read one after another
/// (stl_io stops at the first `endsolid`).
fn read_ascii(text: &[u8]) -> Result<Mesh, ReadError> {
    let mut mesh = SharedVertices::with_capacity(0);
    for (index, block) in solid_blocks(text).into_iter().enumerate() {
        let solid = index + 1;
        // stl_io insists on "solid " with a space; a bare "solid" line is legal too.
        let block: Cow<[u8]> = if block.get(5) == Some(&b' ') {
            Cow::Borrowed(block)
        } else {
            let mut owned = Vec::with_capacity(block.len() + 1);
            owned.extend_from_slice(b"solid ");
            owned.extend_from_slice(block.get(5..).unwrap_or_default());
            Cow::Owned(owned)
        };
        guarded(|| {
            let mut cursor = Cursor::new(&block[..]);
            let reader =
                stl_io::create_stl_reader(&mut cursor).map_err(|e| ReadError::Malformed {
                    format: FileFormat::Stl,
                    message: format!("ASCII STL, solid {solid}: first line: {e}"),
                })?;
            for (facet, triangle) in reader.enumerate() {
                let triangle = triangle.map_err(|e| ReadError::StlAscii {
                    solid,
                    facet: facet + 1,
                    message: e.to_string(),
                })?;
                mesh.push(&triangle);
            }
            Ok(())
        })?;
    }
    Ok(mesh.mesh)
}

/// Split the text at every line that starts with the keyword `solid`.
fn solid_blocks(text: &[u8]) -> Vec<&[u8]> {
    let mut starts = vec![0];
    for (i, &b) in text.iter().enumerate() {
        if b == b'\n' {
            let line_start = i + 1;
            let rest = &text[line_start..];
            let indent = rest
                .iter()
                .take_while(|b| matches!(b, b' ' | b'\t'))
                .count();
            let rest = &rest[indent..];
            if let Some(after) = rest.strip_prefix(b"solid")
                && after.first().is_none_or(|b| b.is_ascii_whitespace())
            {
                starts.push(line_start + indent);
            }
        }
    }
    starts
        .iter()
        .zip(starts.iter().skip(1).chain(std::iter::once(&text.len())))
        .map(|(&a, &b)| &text[a..b])
        .collect()
}

/// STL repeats every vertex once per facet; bit-identical copies become one vertex
/// here (a third of the memory, and welding later has less to do). Nearly equal
/// vertices are left to the weld, which knows ε.
struct SharedVertices {
    mesh: Mesh,
    index: HashMap<[u32; 3], u32>,
}

impl SharedVertices {
    fn with_capacity(triangles: usize) -> Self {
        SharedVertices {
            mesh: Mesh {
                positions: Vec::with_capacity(triangles / 2),
                triangles: Vec::with_capacity(triangles),
            },
            index: HashMap::with_capacity(triangles / 2),
        }
    }

    fn push(&mut self, triangle: &stl_io::Triangle) {
        let corners = triangle.vertices.map(|v| {
            let next = self.mesh.positions.len() as u32;
            *self.index.entry(v.0.map(f32::to_bits)).or_insert_with(|| {
                self.mesh.positions.push(DVec3::new(
                    f64::from(v.0[0]),
                    f64::from(v.0[1]),
                    f64::from(v.0[2]),
                ));
                next
            })
        });
        self.mesh.triangles.push(corners);
    }
}

/// Run a parse step that calls into `stl_io`. The checks above should keep it from
/// panicking, but a reader must never take the program down on bad input.
fn guarded(step: impl FnOnce() -> Result<(), ReadError>) -> Result<(), ReadError> {
    catch_unwind(AssertUnwindSafe(step)).unwrap_or_else(|_| {
        Err(ReadError::Malformed {
            format: FileFormat::Stl,
            message: "the STL parser failed on this input".to_owned(),
        })
    })
}

/// Binary STL with a zero header; the normal is computed from the winding.
pub fn write(mesh: &Mesh) -> Result<Vec<u8>, WriteError> {
    super::check_writable(mesh)?;
    if u32::try_from(mesh.triangles.len()).is_err() {
        return Err(WriteError::TooManyTriangles {
            triangles: mesh.triangles.len(),
        });
    }
    let to_f32 = |p: DVec3| stl_io::Vector::new([p.x as f32, p.y as f32, p.z as f32]);
    let triangles = (0..mesh.triangles.len()).map(|t| {
        let corners = mesh.corners(t);
        stl_io::Triangle {
            normal: to_f32(mesh.triangle_normal(t)),
            vertices: corners.map(to_f32),
        }
    });
    let mut out = Vec::with_capacity(84 + 50 * mesh.triangles.len());
    stl_io::write_stl(&mut out, triangles).map_err(|e| WriteError::Package {
        message: format!("STL serialization failed: {e}"),
    })?;
    Ok(out)
}
