//! 3MF reading and writing (zip package + XML, core specification; the production
//! extension's `path` attribute on components and build items is followed too).
//!
//! The output of reading is every build item's object, its components resolved, with
//! all transforms applied and converted to millimetres.

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::{Cursor, Read, Write};
use std::panic::{AssertUnwindSafe, catch_unwind};

use glam::{DAffine3, DMat3, DVec3};
use quick_xml::XmlVersion;
use quick_xml::events::{BytesStart, Event};

use super::{ReadError, WriteError};
use crate::mesh::Mesh;

const MODEL_RELATIONSHIP: &str = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel";
const DEFAULT_MODEL_PART: &str = "/3D/3dmodel.model";
const RELS_PART: &str = "/_rels/.rels";
/// Largest part we decompress: a zip bomb must not exhaust memory.
const MAX_PART_BYTES: u64 = 1 << 30;
/// Components can multiply geometry exponentially; refuse absurd totals up front,
/// counted before anything is expanded. A loaded triangle costs about 100 bytes
/// through welding and validation, so this keeps a model near a gigabyte (the
/// corpus' largest has 16 208 triangles).
const MAX_TRIANGLES: u64 = 10_000_000;
/// Object instances (mesh or component) the build may expand to, empty ones included.
const MAX_INSTANCES: u64 = 1_000_000;
/// Deeper component nesting than this is refused instead of risking stack overflow.
const MAX_DEPTH: usize = 256;

/// Parse a 3MF package: every build item in one mesh.
pub fn read(bytes: &[u8]) -> Result<Mesh, ReadError> {
    let mut mesh = Mesh::default();
    for item in read_items(bytes)? {
        mesh.append(&item);
    }
    Ok(mesh)
}

/// Parse a 3MF package: one mesh per build item (a plate's placed objects).
pub fn read_items(bytes: &[u8]) -> Result<Vec<Mesh>, ReadError> {
    if bytes.is_empty() {
        return Err(ReadError::Empty);
    }
    // The zip and XML crates parse untrusted data; a panic in them must become an error.
    catch_unwind(AssertUnwindSafe(|| read_package(bytes))).unwrap_or_else(|_| {
        Err(ReadError::ThreeMfPart {
            part: "?".to_owned(),
            message: "the zip/XML parser failed on this input".to_owned(),
        })
    })
}

type Archive<'a> = zip::ZipArchive<Cursor<&'a [u8]>>;

fn read_package(bytes: &[u8]) -> Result<Vec<Mesh>, ReadError> {
    let mut archive =
        zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| ReadError::ThreeMfNotZip {
            message: e.to_string(),
        })?;
    let root = root_part_name(&mut archive)?;
    let mut parts: HashMap<String, Part> = HashMap::new();
    let mut pending = vec![(root.clone(), None::<String>)];
    // Load the root part and every part that components or items point to.
    while let Some((name, referrer)) = pending.pop() {
        if parts.contains_key(&name) {
            continue;
        }
        let xml = match read_part(&mut archive, &name)? {
            Some(xml) => xml,
            None => {
                let reason = match referrer {
                    Some(r) => format!("referenced from {r}"),
                    None => "named by /_rels/.rels".to_owned(),
                };
                return Err(ReadError::ThreeMfMissingPart { part: name, reason });
            }
        };
        let part = parse_model(&name, &xml)?;
        for path in part.referenced_paths() {
            if !parts.contains_key(&path) {
                pending.push((path, Some(name.clone())));
            }
        }
        parts.insert(name, part);
    }

    let root_part = &parts[&root];
    // Check references, cycles and the output size before building anything.
    let mut memo = HashMap::new();
    let mut total: u64 = 0;
    let mut instances: u64 = 0;
    for item in &root_part.build {
        let key = (
            item.path.clone().unwrap_or_else(|| root.clone()),
            item.object,
        );
        let referrer = format!("build item (line {})", item.line);
        let (t, i) = count_triangles(&parts, &root, &key, &referrer, &mut Vec::new(), &mut memo)?;
        total = total.saturating_add(t);
        instances = instances.saturating_add(i);
    }
    if total > MAX_TRIANGLES || instances > MAX_INSTANCES {
        return Err(ReadError::ThreeMfPart {
            part: root,
            message: format!(
                "the build expands to {total} triangles in {instances} object instances, more \
                 than the {MAX_TRIANGLES} triangles or {MAX_INSTANCES} instances supported"
            ),
        });
    }

    let mut items = Vec::with_capacity(root_part.build.len());
    for item in &root_part.build {
        let part = item.path.clone().unwrap_or_else(|| root.clone());
        let kind = parts.get(&part).and_then(|p| p.objects.get(&item.object));
        if kind.is_some_and(|o| o.kind == "support") {
            // Support geometry is not part of the solid to be cut into a kit.
            continue;
        }
        let mut mesh = Mesh::default();
        emit(&parts, &part, item.object, item.transform, &mut mesh);
        // Parts reached through a production-extension path are taken in the root's unit.
        if root_part.unit_scale != 1.0 {
            mesh = mesh.scaled(root_part.unit_scale);
        }
        items.push(mesh);
    }
    Ok(items)
}

/// The model part named by the package relationships, or the conventional default.
fn root_part_name(archive: &mut Archive) -> Result<String, ReadError> {
    let Some(xml) = read_part(archive, RELS_PART)? else {
        return if find_entry(archive, DEFAULT_MODEL_PART).is_some() {
            Ok(DEFAULT_MODEL_PART.to_owned())
        } else {
            Err(ReadError::ThreeMfMissingPart {
                part: DEFAULT_MODEL_PART.to_owned(),
                reason: "there is no /_rels/.rels naming another one".to_owned(),
            })
        };
    };
    let mut reader = quick_xml::Reader::from_reader(&xml[..]);
    loop {
        let position = reader.buffer_position();
        let event = reader
            .read_event()
            .map_err(|e| xml_error(RELS_PART, &xml, reader.error_position(), e))?;
        match event {
            Event::Start(e) | Event::Empty(e) if e.local_name().into_inner() == "Relationship" => {
                let [kind, target] = attributes(RELS_PART, &xml, position, &e, ["Type", "Target"])?;
                if kind.as_deref().map(str::trim) == Some(MODEL_RELATIONSHIP) {
                    let target = target.ok_or_else(|| ReadError::ThreeMfMissingAttribute {
                        part: RELS_PART.to_owned(),
                        line: line_of(&xml, position),
                        element: "Relationship",
                        attribute: "Target",
                    })?;
                    return Ok(resolve_path("/", target.trim()));
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if find_entry(archive, DEFAULT_MODEL_PART).is_some() {
        Ok(DEFAULT_MODEL_PART.to_owned())
    } else {
        Err(ReadError::ThreeMfMissingPart {
            part: DEFAULT_MODEL_PART.to_owned(),
            reason: "/_rels/.rels has no 3D model relationship".to_owned(),
        })
    }
}

/// Zip entry index of a part name ("/3D/x.model"); OPC part names are case-insensitive.
fn find_entry(archive: &Archive, part: &str) -> Option<usize> {
    let name = part.trim_start_matches('/');
    archive.index_for_name(name).or_else(|| {
        (0..archive.len()).find(|&i| {
            archive
                .name_for_index(i)
                .is_some_and(|n| n.is_ok_and(|n| n.eq_ignore_ascii_case(name)))
        })
    })
}

fn read_part(archive: &mut Archive, part: &str) -> Result<Option<Vec<u8>>, ReadError> {
    let Some(index) = find_entry(archive, part) else {
        return Ok(None);
    };
    let fail = |message: String| ReadError::ThreeMfPart {
        part: part.to_owned(),
        message,
    };
    let file = archive
        .by_index(index)
        .map_err(|e| fail(format!("cannot open zip entry: {e}")))?;
    let declared = file.size();
    if declared > MAX_PART_BYTES {
        return Err(fail(format!(
            "uncompressed size {declared} bytes exceeds the {MAX_PART_BYTES}-byte limit"
        )));
    }
    let mut data = Vec::with_capacity(declared.min(1 << 24) as usize);
    file.take(MAX_PART_BYTES + 1)
        .read_to_end(&mut data)
        .map_err(|e| fail(format!("cannot decompress: {e}")))?;
    if data.len() as u64 > MAX_PART_BYTES {
        return Err(fail(format!(
            "uncompressed data exceeds the {MAX_PART_BYTES}-byte limit"
        )));
    }
    Ok(Some(data))
}

/// Absolute part name of `target` relative to the part or folder `base`.
fn resolve_path(base: &str, target: &str) -> String {
    if target.starts_with('/') {
        return target.to_owned();
    }
    let dir = base.rsplit_once('/').map_or("", |(dir, _)| dir);
    format!("{dir}/{target}")
}

/// One parsed model part.
struct Part {
    /// Millimetres per model unit.
    unit_scale: f64,
    objects: HashMap<u32, Object>,
    build: Vec<Reference>,
}

impl Part {
    fn referenced_paths(&self) -> Vec<String> {
        let components = self.objects.values().flat_map(|o| &o.components);
        components
            .chain(&self.build)
            .filter_map(|r| r.path.clone())
            .collect()
    }
}

struct Object {
    kind: String,
    line: usize,
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    components: Vec<Reference>,
}

/// A component or a build item: an object (maybe in another part) and its transform.
struct Reference {
    object: u32,
    path: Option<String>,
    transform: DAffine3,
    line: usize,
}

#[derive(Clone, Copy, PartialEq)]
enum Element {
    Model,
    Resources,
    Object,
    Mesh,
    Vertices,
    Triangles,
    Components,
    Build,
    Other,
}

fn parse_model(part: &str, xml: &[u8]) -> Result<Part, ReadError> {
    let mut reader = quick_xml::Reader::from_reader(xml);
    let mut stack: Vec<Element> = Vec::new();
    let mut result = Part {
        unit_scale: 1.0,
        objects: HashMap::new(),
        build: Vec::new(),
    };
    let mut seen_model = false;
    let mut current: Option<(u32, Object)> = None;
    // Every object and reference keeps its line for later messages: counted on from
    // the last element, not from the start (100 000 build items took minutes).
    let mut lines = LineCounter::default();
    loop {
        let position = reader.buffer_position();
        let event = reader
            .read_event()
            .map_err(|e| xml_error(part, xml, reader.error_position(), e))?;
        let (element, is_empty) = match event {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                if stack.pop() == Some(Element::Object) {
                    finish_object(part, &mut result, current.take())?;
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let at = Location {
            part,
            xml,
            position,
        };
        let name = element.local_name().into_inner();
        let kind = match (stack.last(), name) {
            (None, "model") if !seen_model => {
                seen_model = true;
                let [unit] = attributes(part, xml, position, &element, ["unit"])?;
                if let Some(unit) = unit {
                    result.unit_scale =
                        unit_scale(unit.trim()).ok_or_else(|| ReadError::ThreeMfPart {
                            part: part.to_owned(),
                            message: format!(
                                "line {}: unknown unit {unit:?} (expected micron, millimeter, \
                                 centimeter, inch, foot or meter)",
                                at.line()
                            ),
                        })?;
                }
                Element::Model
            }
            (None, _) => {
                return Err(ReadError::ThreeMfPart {
                    part: part.to_owned(),
                    message: format!(
                        "line {}: expected the <model> element, found <{name}>",
                        at.line()
                    ),
                });
            }
            (Some(Element::Model), "resources") => Element::Resources,
            (Some(Element::Model), "build") => Element::Build,
            (Some(Element::Resources), "object") => {
                let [id, kind] = attributes(part, xml, position, &element, ["id", "type"])?;
                let id = parse_id(&at, "object", "id", id)?;
                current = Some((
                    id,
                    Object {
                        kind: kind.map_or_else(|| "model".to_owned(), |k| k.trim().to_owned()),
                        line: lines.at(xml, position),
                        vertices: Vec::new(),
                        triangles: Vec::new(),
                        components: Vec::new(),
                    },
                ));
                if is_empty {
                    finish_object(part, &mut result, current.take())?;
                }
                Element::Object
            }
            (Some(Element::Object), "mesh") => Element::Mesh,
            (Some(Element::Object), "components") => Element::Components,
            (Some(Element::Mesh), "vertices") => Element::Vertices,
            (Some(Element::Mesh), "triangles") => Element::Triangles,
            (Some(Element::Vertices), "vertex") => {
                let [x, y, z] = attributes(part, xml, position, &element, ["x", "y", "z"])?;
                let v = DVec3::new(
                    parse_number(&at, "vertex", "x", x)?,
                    parse_number(&at, "vertex", "y", y)?,
                    parse_number(&at, "vertex", "z", z)?,
                );
                if let Some((_, object)) = &mut current {
                    object.vertices.push(v);
                }
                Element::Other
            }
            (Some(Element::Triangles), "triangle") => {
                let [a, b, c] = attributes(part, xml, position, &element, ["v1", "v2", "v3"])?;
                let t = [
                    parse_id(&at, "triangle", "v1", a)?,
                    parse_id(&at, "triangle", "v2", b)?,
                    parse_id(&at, "triangle", "v3", c)?,
                ];
                if let Some((_, object)) = &mut current {
                    object.triangles.push(t);
                }
                Element::Other
            }
            (Some(Element::Components), "component") | (Some(Element::Build), "item") => {
                let element_name = if name == "item" { "item" } else { "component" };
                let [object, transform, path] = attributes(
                    part,
                    xml,
                    position,
                    &element,
                    ["objectid", "transform", "path"],
                )?;
                let reference = Reference {
                    object: parse_id(&at, element_name, "objectid", object)?,
                    path: path.map(|p| resolve_path(part, p.trim())),
                    transform: match transform {
                        Some(t) => parse_transform(&at, element_name, &t)?,
                        None => DAffine3::IDENTITY,
                    },
                    line: lines.at(xml, position),
                };
                if name == "item" {
                    result.build.push(reference);
                } else if let Some((_, object)) = &mut current {
                    object.components.push(reference);
                }
                Element::Other
            }
            _ => Element::Other,
        };
        if !is_empty {
            stack.push(kind);
        }
    }
    if !stack.is_empty() {
        return Err(ReadError::ThreeMfXml {
            part: part.to_owned(),
            line: line_of(xml, xml.len() as u64),
            message: "unexpected end of the document: elements are not closed".to_owned(),
        });
    }
    if !seen_model {
        return Err(ReadError::ThreeMfPart {
            part: part.to_owned(),
            message: "no <model> element".to_owned(),
        });
    }
    Ok(result)
}

fn finish_object(
    part: &str,
    result: &mut Part,
    current: Option<(u32, Object)>,
) -> Result<(), ReadError> {
    let Some((id, object)) = current else {
        return Ok(());
    };
    let vertices = object.vertices.len();
    for (triangle, t) in object.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= vertices) {
            return Err(ReadError::ThreeMfIndexOutOfRange {
                part: part.to_owned(),
                object: id,
                triangle,
                index,
                vertices,
            });
        }
    }
    if result.objects.contains_key(&id) {
        return Err(ReadError::ThreeMfObject {
            part: part.to_owned(),
            object: id,
            message: format!("object id defined a second time (line {})", object.line),
        });
    }
    result.objects.insert(id, object);
    Ok(())
}

type Key = (String, u32);

/// Triangles and object instances `key` expands to, checking that every referenced object exists, that
/// components do not form a cycle and that nesting is bounded.
fn count_triangles(
    parts: &HashMap<String, Part>,
    part: &str,
    key: &Key,
    referrer: &str,
    stack: &mut Vec<Key>,
    memo: &mut HashMap<Key, (u64, u64)>,
) -> Result<(u64, u64), ReadError> {
    if let Some(&n) = memo.get(key) {
        return Ok(n);
    }
    if let Some(start) = stack.iter().position(|k| k == key) {
        let cycle: Vec<String> = stack[start..]
            .iter()
            .chain(std::iter::once(key))
            .map(|(_, id)| id.to_string())
            .collect();
        return Err(ReadError::ThreeMfComponentCycle {
            part: key.0.clone(),
            cycle: cycle.join(" → "),
        });
    }
    let object = parts
        .get(&key.0)
        .and_then(|p| p.objects.get(&key.1))
        .ok_or_else(|| ReadError::ThreeMfUnknownObject {
            part: part.to_owned(),
            object: key.1,
            referrer: referrer.to_owned(),
        })?;
    if stack.len() >= MAX_DEPTH {
        return Err(ReadError::ThreeMfObject {
            part: key.0.clone(),
            object: key.1,
            message: format!("components are nested more than {MAX_DEPTH} levels deep"),
        });
    }
    stack.push(key.clone());
    let mut n = (object.triangles.len() as u64, 1u64);
    for c in &object.components {
        let child = (c.path.clone().unwrap_or_else(|| key.0.clone()), c.object);
        let referrer = format!("a component of object {} (line {})", key.1, c.line);
        let (t, i) = count_triangles(parts, &key.0, &child, &referrer, stack, memo)?;
        n = (n.0.saturating_add(t), n.1.saturating_add(i));
    }
    stack.pop();
    memo.insert(key.clone(), n);
    Ok(n)
}

/// Append object `id` of `part` with `transform` applied; references were checked by
/// [`count_triangles`].
fn emit(parts: &HashMap<String, Part>, part: &str, id: u32, transform: DAffine3, out: &mut Mesh) {
    let Some(object) = parts.get(part).and_then(|p| p.objects.get(&id)) else {
        return;
    };
    if !object.triangles.is_empty() {
        let mesh = Mesh {
            positions: object.vertices.clone(),
            triangles: object.triangles.clone(),
        };
        // `transformed` also reverses triangles under a mirror, keeping them outward.
        out.append(&mesh.transformed(transform.matrix3, transform.translation));
    }
    for c in &object.components {
        let child_part = c.path.as_deref().unwrap_or(part);
        emit(parts, child_part, c.object, transform * c.transform, out);
    }
}

/// What a valid value of a numeric 3MF attribute looks like, for error messages.
pub(crate) fn expected_value(attribute: &str) -> &'static str {
    match attribute {
        "transform" => "transform (12 finite numbers)",
        "id" | "objectid" | "v1" | "v2" | "v3" => "non-negative integer",
        _ => "finite number",
    }
}

fn unit_scale(unit: &str) -> Option<f64> {
    Some(match unit {
        "micron" => 0.001,
        "millimeter" => 1.0,
        "centimeter" => 10.0,
        "inch" => 25.4,
        "foot" => 304.8,
        "meter" => 1000.0,
        _ => return None,
    })
}

/// Where an element starts, for error messages.
struct Location<'a> {
    part: &'a str,
    xml: &'a [u8],
    position: u64,
}

impl Location<'_> {
    fn line(&self) -> usize {
        line_of(self.xml, self.position)
    }

    fn missing(&self, element: &'static str, attribute: &'static str) -> ReadError {
        ReadError::ThreeMfMissingAttribute {
            part: self.part.to_owned(),
            line: self.line(),
            element,
            attribute,
        }
    }

    fn bad(&self, element: &'static str, attribute: &'static str, value: &str) -> ReadError {
        ReadError::ThreeMfBadNumber {
            part: self.part.to_owned(),
            line: self.line(),
            element,
            attribute,
            value: value.chars().take(40).collect(),
        }
    }
}

fn parse_number(
    at: &Location,
    element: &'static str,
    attribute: &'static str,
    value: Option<Cow<str>>,
) -> Result<f64, ReadError> {
    let value = value.ok_or_else(|| at.missing(element, attribute))?;
    match value.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(at.bad(element, attribute, &value)),
    }
}

fn parse_id(
    at: &Location,
    element: &'static str,
    attribute: &'static str,
    value: Option<Cow<str>>,
) -> Result<u32, ReadError> {
    let value = value.ok_or_else(|| at.missing(element, attribute))?;
    value
        .trim()
        .parse::<u32>()
        .map_err(|_| at.bad(element, attribute, &value))
}

/// 3MF transforms are 12 numbers `m00 m01 m02 m10 … m32` for row vectors:
/// p' = [x y z 1]·M. The first nine, read column by column, are glam's column-major
/// 3×3 matrix for column vectors; the last three are the translation.
fn parse_transform(
    at: &Location,
    element: &'static str,
    value: &str,
) -> Result<DAffine3, ReadError> {
    let bad = || at.bad(element, "transform", value);
    let mut m = [0.0; 12];
    let mut words = value.split_whitespace();
    for slot in &mut m {
        *slot = words
            .next()
            .and_then(|w| w.parse::<f64>().ok())
            .filter(|x| x.is_finite())
            .ok_or_else(bad)?;
    }
    if words.next().is_some() {
        return Err(bad());
    }
    let linear = DMat3::from_cols_array(&[m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]]);
    Ok(DAffine3::from_mat3_translation(
        linear,
        DVec3::new(m[9], m[10], m[11]),
    ))
}

/// The values of the attributes with the given local names (namespace prefixes are
/// ignored, as 3MF producers vary in how they declare them).
fn attributes<'a, const N: usize>(
    part: &str,
    xml: &[u8],
    position: u64,
    element: &'a BytesStart<'a>,
    names: [&str; N],
) -> Result<[Option<Cow<'a, str>>; N], ReadError> {
    let mut values: [Option<Cow<'a, str>>; N] = std::array::from_fn(|_| None);
    for attribute in element.attributes() {
        let attribute = attribute.map_err(|e| ReadError::ThreeMfXml {
            part: part.to_owned(),
            line: line_of(xml, position),
            message: e.to_string(),
        })?;
        let key = attribute.key.local_name().into_inner();
        if let Some(i) = names.iter().position(|&n| n == key) {
            let value = attribute
                .normalized_value(XmlVersion::Implicit1_0)
                .map_err(|e| ReadError::ThreeMfXml {
                    part: part.to_owned(),
                    line: line_of(xml, position),
                    message: e.to_string(),
                })?;
            values[i] = Some(value);
        }
    }
    Ok(values)
}

fn xml_error(part: &str, xml: &[u8], position: u64, error: quick_xml::Error) -> ReadError {
    ReadError::ThreeMfXml {
        part: part.to_owned(),
        line: line_of(xml, position),
        message: error.to_string(),
    }
}

/// Line numbers of increasing byte positions, each counted from the last one.
#[derive(Default)]
struct LineCounter {
    position: usize,
    line: usize,
}

impl LineCounter {
    /// 1-based line of byte `position` (positions must not decrease; one that does
    /// is counted from the start).
    fn at(&mut self, xml: &[u8], position: u64) -> usize {
        let end = usize::try_from(position)
            .unwrap_or(usize::MAX)
            .min(xml.len());
        if end < self.position {
            return line_of(xml, position);
        }
        self.line += xml[self.position..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.position = end;
        1 + self.line
    }
}

/// 1-based line number of byte `position`.
fn line_of(xml: &[u8], position: u64) -> usize {
    let end = usize::try_from(position)
        .unwrap_or(usize::MAX)
        .min(xml.len());
    1 + xml[..end].iter().filter(|&&b| b == b'\n').count()
}

/// A 3MF package with one object and build item per `(name, mesh)`, unit millimetre.
pub fn write_objects(objects: &[(&str, &Mesh)]) -> Result<Vec<u8>, WriteError> {
    let objects: Vec<PackageObject> = objects
        .iter()
        .map(|&(name, mesh)| PackageObject::new(name, mesh))
        .collect();
    let items: Vec<BuildItem> = (0..objects.len())
        .map(|object| BuildItem {
            object,
            transform: None,
        })
        .collect();
    write_package(&objects, &items)
}

/// Namespace of tilekit's own metadata names (`tilekit:count`). The core
/// specification requires names that are not among its well-known ones to be
/// namespace-qualified; the URN only has to be unique, not resolvable.
pub const TILEKIT_NAMESPACE: &str = "urn:x-tilekit:kit:2026";

/// One object of a package written by [`write_package`].
#[derive(Debug, Clone)]
pub struct PackageObject<'a> {
    pub name: &'a str,
    pub mesh: &'a Mesh,
    /// Object metadata (a core `metadatagroup`): names under the `tilekit:` prefix
    /// ([`TILEKIT_NAMESPACE`]), e.g. `("count", "16")` for `tilekit:count`.
    pub metadata: Vec<(String, String)>,
    /// Display colour, sRGB: one `base` of the package's `basematerials` group.
    pub colour: Option<[u8; 3]>,
}

impl<'a> PackageObject<'a> {
    pub fn new(name: &'a str, mesh: &'a Mesh) -> PackageObject<'a> {
        PackageObject {
            name,
            mesh,
            metadata: Vec::new(),
            colour: None,
        }
    }
}

/// A build item: an object (index into the objects) placed by `transform`
/// (identity when `None`).
#[derive(Debug, Clone, Copy)]
pub struct BuildItem {
    pub object: usize,
    pub transform: Option<DAffine3>,
}

/// XML 1.0 cannot carry most control characters, even escaped.
fn xml_text(text: &str) -> String {
    let clean: String = text
        .chars()
        .filter(|c| !c.is_control() || *c == '\t')
        .collect();
    quick_xml::escape::escape(clean.as_str()).into_owned()
}

/// The 3MF `transform` attribute of `m`: 3MF multiplies row vectors from the left,
/// p' = [x y z 1]·M with M 4×3, so its rows are the images of the axes and then the
/// translation, i.e. glam's columns (the inverse of [`parse_transform`]).
pub fn transform_attribute(m: &DAffine3) -> String {
    let a = m.matrix3;
    let t = m.translation;
    [
        a.x_axis.x, a.x_axis.y, a.x_axis.z, a.y_axis.x, a.y_axis.y, a.y_axis.z, a.z_axis.x,
        a.z_axis.y, a.z_axis.z, t.x, t.y, t.z,
    ]
    .iter()
    // + 0.0 turns -0 into 0: the same number, written plainly.
    .map(|v| format!("{}", v + 0.0))
    .collect::<Vec<_>>()
    .join(" ")
}

/// A 3MF package of `objects` and `items`, unit millimetre. Objects with a colour
/// reference one `basematerials` group (core specification, chapter 5), which
/// slicers and viewers show as the object's colour.
pub fn write_package(
    objects: &[PackageObject],
    items: &[BuildItem],
) -> Result<Vec<u8>, WriteError> {
    for o in objects {
        super::check_writable(o.mesh)?;
    }
    use std::fmt::Write as _;
    let metadata = objects.iter().any(|o| !o.metadata.is_empty());
    let mut model = String::new();
    model.push_str(concat!(
        r#"<?xml version="1.0" encoding="UTF-8"?>"#,
        "\n",
        r#"<model unit="millimeter" xml:lang="en-US" xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02""#,
    ));
    if metadata {
        let _ = write!(model, r#" xmlns:tilekit="{TILEKIT_NAMESPACE}""#);
    }
    model.push_str(concat!(
        ">\n",
        r#" <metadata name="Application">tilekit</metadata>"#,
        "\n <resources>\n"
    ));
    // Materials first: a resource may only reference resources defined before it.
    let coloured: Vec<usize> = (0..objects.len())
        .filter(|&i| objects[i].colour.is_some())
        .collect();
    let materials_id = objects.len() + 1;
    if !coloured.is_empty() {
        let _ = writeln!(model, r#"  <basematerials id="{materials_id}">"#);
        for &i in &coloured {
            let [r, g, b] = objects[i].colour.expect("coloured");
            let _ = writeln!(
                model,
                r##"   <base name="{}" displaycolor="#{r:02X}{g:02X}{b:02X}FF"/>"##,
                xml_text(objects[i].name)
            );
        }
        model.push_str("  </basematerials>\n");
    }
    for (index, o) in objects.iter().enumerate() {
        let _ = write!(
            model,
            r#"  <object id="{}" name="{}" type="model""#,
            index + 1,
            xml_text(o.name)
        );
        if let Some(k) = coloured.iter().position(|&c| c == index) {
            let _ = write!(model, r#" pid="{materials_id}" pindex="{k}""#);
        }
        model.push_str(">\n");
        if !o.metadata.is_empty() {
            model.push_str("   <metadatagroup>\n");
            for (name, value) in &o.metadata {
                let _ = writeln!(
                    model,
                    r#"    <metadata name="tilekit:{}" type="xs:string">{}</metadata>"#,
                    xml_text(name),
                    xml_text(value)
                );
            }
            model.push_str("   </metadatagroup>\n");
        }
        model.push_str("   <mesh>\n    <vertices>\n");
        for p in &o.mesh.positions {
            // `{}` prints the shortest decimal that reads back to the same f64.
            let _ = writeln!(
                model,
                r#"     <vertex x="{}" y="{}" z="{}"/>"#,
                p.x, p.y, p.z
            );
        }
        model.push_str("    </vertices>\n    <triangles>\n");
        for [a, b, c] in &o.mesh.triangles {
            let _ = writeln!(model, r#"     <triangle v1="{a}" v2="{b}" v3="{c}"/>"#);
        }
        model.push_str("    </triangles>\n   </mesh>\n  </object>\n");
    }
    model.push_str(" </resources>\n <build>\n");
    for item in items {
        let _ = write!(model, r#"  <item objectid="{}""#, item.object + 1);
        if let Some(m) = &item.transform {
            let _ = write!(model, r#" transform="{}""#, transform_attribute(m));
        }
        model.push_str("/>\n");
    }
    model.push_str(" </build>\n</model>\n");

    let content_types = concat!(
        r#"<?xml version="1.0" encoding="UTF-8"?>"#,
        "\n",
        r#"<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">"#,
        r#"<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>"#,
        r#"<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>"#,
        "</Types>\n"
    );
    let rels = concat!(
        r#"<?xml version="1.0" encoding="UTF-8"?>"#,
        "\n",
        r#"<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">"#,
        r#"<Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>"#,
        "</Relationships>\n"
    );
    let package_error = |e: &dyn std::fmt::Display| WriteError::Package {
        message: e.to_string(),
    };
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (name, data) in [
        ("[Content_Types].xml", content_types.as_bytes()),
        ("_rels/.rels", rels.as_bytes()),
        ("3D/3dmodel.model", model.as_bytes()),
    ] {
        zip.start_file(name, options)
            .map_err(|e| package_error(&e))?;
        zip.write_all(data).map_err(|e| package_error(&e))?;
    }
    let cursor = zip.finish().map_err(|e| package_error(&e))?;
    Ok(cursor.into_inner())
}
