//! The versioned on-disk tile-graph format (`docs/formats.md`, "The tile-graph JSON").
//!
//! The file structs below are the schema; they are deliberately separate from the
//! in-memory [`TileGraph`] so that the format stays stable and readable whatever
//! happens to the internal types: every entry carries its `id`, rotations are 3×3
//! row-major arrays, vectors `[x, y, z]`, boxes `{"min": …, "max": …}`.
//!
//! The same format holds abstract grammars (paper Sec. 3.2, Fig. 12): `model`
//! absent, types given by label, nodes with `type`, `area` and `box` only, and edges
//! without `class`, in which case the loader derives one connection class per
//! unordered pair of types.
//!
//! Policies (documented for users in `docs/formats.md`):
//! - ids: optional on reading; when given, the entry's `id` must equal its position
//!   in its list (0, 1, 2, … in file order). References (`type`, `a`, `b`, `class`,
//!   `type_a`, `type_b`) are positions. Nothing is renumbered.
//! - counts (`instances` of a type, `edges` of a class): optional on reading and
//!   always recomputed; a count that is given must agree, otherwise the file is
//!   refused (a disagreeing count means the file was edited inconsistently).
//! - validation reports every problem it finds, each naming the type, node, edge or
//!   class by id, in one [`TileGraphError::Invalid`].

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::graph::{
    ConnectionClass, GraphModel, TileEdge, TileGraph, TileKind, TileNode, TileSource, TileType,
};
use crate::mesh::BoundingBox;
use crate::symmetry::RigidMotion;

/// The value of the `format` key.
pub const FORMAT: &str = "tilekit-tile-graph";
/// The version this code writes.
pub const VERSION: u32 = 1;
/// The versions this code reads.
pub const SUPPORTED_VERSIONS: &[u32] = &[1];
/// Placeholder for a reference the loader could not resolve (and has reported).
const UNRESOLVED: u32 = u32::MAX;
/// Tolerance for a proper rotation: |det − 1| and every entry of RᵀR − I.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

// ---------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------

#[derive(Debug, Error)]
pub enum TileGraphError {
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Any error from a file, prefixed with its path.
    #[error("{}: {error}", path.display())]
    InFile {
        path: PathBuf,
        error: Box<TileGraphError>,
    },
    #[error("not JSON: {message} (line {line}, column {column})")]
    NotJson {
        line: usize,
        column: usize,
        message: String,
    },
    #[error("not a tile-graph file: \"format\" is {found}, expected \"{FORMAT}\"")]
    WrongFormat { found: String },
    #[error(
        "unsupported tile-graph version {found}: this tilekit reads version {}",
        supported_list()
    )]
    UnsupportedVersion { found: String, supported: Vec<u32> },
    #[error("does not follow the tile-graph schema: {message} (line {line}, column {column})")]
    Schema {
        line: usize,
        column: usize,
        message: String,
    },
    #[error("invalid tile graph, {}:{}", plural(issues.len(), "problem"), issue_lines(issues))]
    Invalid { issues: Vec<GraphIssue> },
}

impl TileGraphError {
    /// The error without the file-path wrapper.
    pub fn inner(&self) -> &TileGraphError {
        match self {
            TileGraphError::InFile { error, .. } => error.inner(),
            other => other,
        }
    }

    /// The validation problems (empty for other errors).
    pub fn issues(&self) -> &[GraphIssue] {
        match self.inner() {
            TileGraphError::Invalid { issues } => issues,
            _ => &[],
        }
    }
}

fn supported_list() -> String {
    let v: Vec<String> = SUPPORTED_VERSIONS.iter().map(u32::to_string).collect();
    v.join(", ")
}

fn plural(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}

fn issue_lines(issues: &[GraphIssue]) -> String {
    issues.iter().map(|i| format!("\n  {i}")).collect()
}

/// What a validation problem is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Subject {
    /// The whole file (e.g. classes listed while no edge names one).
    File,
    Model,
    Type(u32),
    Node(u32),
    Edge(u32),
    Class(u32),
}

impl fmt::Display for Subject {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Subject::File => write!(f, "file"),
            Subject::Model => write!(f, "model"),
            Subject::Type(id) => write!(f, "type {id}"),
            Subject::Node(id) => write!(f, "node {id}"),
            Subject::Edge(id) => write!(f, "edge {id}"),
            Subject::Class(id) => write!(f, "class {id}"),
        }
    }
}

/// One validation problem: its subject and what is wrong.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{subject}: {problem}")]
pub struct GraphIssue {
    pub subject: Subject,
    pub problem: Problem,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum Problem {
    #[error("id used twice, by entries {first} and {second} of \"{list}\"")]
    DuplicateId {
        list: &'static str,
        first: usize,
        second: usize,
    },
    #[error(
        "listed as entry {entry} of \"{list}\"; ids must be 0, 1, 2, … in file order \
         (this entry must have id {entry})"
    )]
    IdNotPosition { list: &'static str, entry: usize },
    #[error("{field} {tile_type} is not defined ({})", count_range(*types, "types"))]
    UndefinedType {
        field: &'static str,
        tile_type: u32,
        types: usize,
    },
    #[error("{field} \"{label}\" is not the label of any type")]
    UnknownLabel { field: &'static str, label: String },
    #[error("{field} \"{label}\" is ambiguous: types {first} and {second} have this label")]
    AmbiguousLabel {
        field: &'static str,
        label: String,
        first: u32,
        second: u32,
    },
    #[error("endpoint {endpoint} = {node} is not a node ({})", count_range(*nodes, "nodes"))]
    UndefinedNode {
        endpoint: &'static str,
        node: u32,
        nodes: usize,
    },
    #[error("connects node {node} to itself")]
    SelfLoop { node: u32 },
    #[error("duplicates edge {first}: both connect nodes {a} and {b}")]
    DuplicateEdge { first: u32, a: u32, b: u32 },
    #[error("class {class} is not defined ({})", count_range(*classes, "connection classes"))]
    UndefinedClass { class: u32, classes: usize },
    #[error(
        "has no \"class\" while other edges (first: edge {example}) have one; give every \
         edge a class, or none and let the loader derive them"
    )]
    MissingClass { example: u32 },
    #[error(
        "lists {classes} connection classes but no edge names a class; give edges \
         \"class\" ids, or drop \"connection_classes\" and let the loader derive them"
    )]
    UnusedClassList { classes: usize },
    #[error(
        "class {class} connects types {class_a} and {class_b}, but the edge's nodes \
         {a} and {b} have types {type_a} and {type_b}"
    )]
    ClassTypeMismatch {
        class: u32,
        class_a: u32,
        class_b: u32,
        a: u32,
        b: u32,
        type_a: u32,
        type_b: u32,
    },
    #[error("{field} is {value}; it must be a finite number ≥ 0")]
    BadNumber { field: &'static str, value: f64 },
    #[error("{field} is not finite: {value:?}")]
    NonFinite {
        field: &'static str,
        value: [f64; 3],
    },
    #[error("box is invalid: min {min:?}, max {max:?} ({reason})")]
    BadBox {
        min: [f64; 3],
        max: [f64; 3],
        reason: &'static str,
    },
    #[error("{field}.rotation is not a proper rotation: {reason}")]
    BadRotation { field: &'static str, reason: String },
    #[error("\"{field}\" says {given}, but there are {actual}")]
    CountMismatch {
        field: &'static str,
        given: usize,
        actual: usize,
    },
}

fn count_range(n: usize, what: &str) -> String {
    match n {
        0 => format!("there are no {what}"),
        1 => format!("{what}: 0"),
        _ => format!("{what}: 0..{}", n - 1),
    }
}

// ---------------------------------------------------------------------------------
// File structs: the schema
// ---------------------------------------------------------------------------------

/// The whole file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TileGraphFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`] when written.
    pub version: u32,
    /// Free text for people; ignored on reading, never written.
    #[serde(default, skip_serializing)]
    pub comment: Option<String>,
    /// Absent for abstract grammars.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<ModelFile>,
    pub types: Vec<TypeEntry>,
    pub nodes: Vec<NodeFile>,
    #[serde(default)]
    pub edges: Vec<EdgeFile>,
    #[serde(default)]
    pub connection_classes: Vec<ClassFile>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Bounding-box diagonal, mm.
    pub diagonal: f64,
    /// Matching tolerance ε, mm.
    pub epsilon: f64,
    /// Neighbourhood radius r, mm.
    pub radius: f64,
    /// Total surface area N_V, mm².
    pub area: f64,
}

/// A type: a full object, or (abstract grammars) just its label.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum TypeEntry {
    Label(String),
    Full(TypeFile),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TypeFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    #[serde(default, skip_serializing)]
    pub comment: Option<String>,
    /// Default `rigid`.
    #[serde(default = "rigid")]
    pub kind: TileKind,
    /// Default `T<id>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// Area of one instance, mm²; default: mean area of its nodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub area: Option<f64>,
    /// Number of nodes of this type; checked when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instances: Option<usize>,
    /// Rigid types from a mesh: rotations about the representative's corner that map
    /// its context onto itself, identity first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub self_symmetries: Vec<PoseFile>,
}

fn rigid() -> TileKind {
    TileKind::Rigid
}

/// A reference to a type: its id, or its label.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum TypeRef {
    Id(u32),
    Label(String),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    #[serde(default, skip_serializing)]
    pub comment: Option<String>,
    #[serde(rename = "type")]
    pub tile_type: TypeRef,
    /// mm².
    pub area: f64,
    #[serde(rename = "box")]
    pub bounds: BoxFile,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<SourceFile>,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxFile {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// p ↦ R·p + t, R given row by row.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseFile {
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "element", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SourceFile {
    Corner {
        corner: u32,
        position: [f64; 3],
    },
    LineStretch {
        line: u32,
        start: [f64; 3],
        end: [f64; 3],
    },
    RegionPart {
        region: u32,
    },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    #[serde(default, skip_serializing)]
    pub comment: Option<String>,
    pub a: u32,
    pub b: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<u32>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    #[serde(default, skip_serializing)]
    pub comment: Option<String>,
    pub type_a: TypeRef,
    pub type_b: TypeRef,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_pose: Option<PoseFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attachment: Option<[f64; 3]>,
    /// With `attachment`: the perpendicular from a's element to b's line or plane, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<[f64; 3]>,
    /// Number of edges of this class; checked when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edges: Option<usize>,
}

// Hand-written deserializers for the two "either … or …" values, so that errors say
// what was expected and keep serde_json's line and column.

impl<'de> Deserialize<'de> for TypeRef {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = TypeRef;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a type id (integer ≥ 0) or a type label (string)")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<TypeRef, E> {
                u32::try_from(v)
                    .map(TypeRef::Id)
                    .map_err(|_| E::invalid_value(de::Unexpected::Unsigned(v), &self))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<TypeRef, E> {
                u64::try_from(v)
                    .map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
                    .and_then(|v| self.visit_u64(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<TypeRef, E> {
                Ok(TypeRef::Label(v.to_owned()))
            }
        }
        deserializer.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for TypeEntry {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = TypeEntry;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a type object or a type label (string)")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<TypeEntry, E> {
                Ok(TypeEntry::Label(v.to_owned()))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<TypeEntry, A::Error> {
                TypeFile::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(TypeEntry::Full)
            }
        }
        deserializer.deserialize_any(V)
    }
}

// ---------------------------------------------------------------------------------
// Conversions
// ---------------------------------------------------------------------------------

fn pose_to_file(m: &RigidMotion) -> PoseFile {
    // DMat3 stores columns; the file stores rows.
    let r = m.rotation.transpose();
    PoseFile {
        rotation: [
            r.x_axis.to_array(),
            r.y_axis.to_array(),
            r.z_axis.to_array(),
        ],
        translation: m.translation.to_array(),
    }
}

fn pose_from_file(p: &PoseFile) -> RigidMotion {
    let rows = DMat3::from_cols(
        DVec3::from_array(p.rotation[0]),
        DVec3::from_array(p.rotation[1]),
        DVec3::from_array(p.rotation[2]),
    );
    RigidMotion {
        rotation: rows.transpose(),
        translation: DVec3::from_array(p.translation),
    }
}

fn source_to_file(s: &TileSource) -> SourceFile {
    match *s {
        TileSource::Corner { corner, position } => SourceFile::Corner {
            corner,
            position: position.to_array(),
        },
        TileSource::LineStretch { line, start, end } => SourceFile::LineStretch {
            line,
            start: start.to_array(),
            end: end.to_array(),
        },
        TileSource::RegionPart { region } => SourceFile::RegionPart { region },
    }
}

fn source_from_file(s: &SourceFile) -> TileSource {
    match *s {
        SourceFile::Corner { corner, position } => TileSource::Corner {
            corner,
            position: DVec3::from_array(position),
        },
        SourceFile::LineStretch { line, start, end } => TileSource::LineStretch {
            line,
            start: DVec3::from_array(start),
            end: DVec3::from_array(end),
        },
        SourceFile::RegionPart { region } => TileSource::RegionPart { region },
    }
}

fn id(i: usize) -> Option<u32> {
    u32::try_from(i).ok()
}

impl TileGraphFile {
    /// The file for `graph`: every id, count and optional value that is present.
    pub fn from_graph(graph: &TileGraph) -> TileGraphFile {
        TileGraphFile {
            format: FORMAT.to_owned(),
            version: VERSION,
            comment: None,
            model: graph.model.as_ref().map(|m| ModelFile {
                file: m.file.clone(),
                diagonal: m.diagonal,
                epsilon: m.epsilon,
                radius: m.radius,
                area: m.area,
            }),
            types: (graph.types.iter().enumerate())
                .map(|(i, t)| {
                    TypeEntry::Full(TypeFile {
                        id: id(i),
                        comment: None,
                        kind: t.kind,
                        label: Some(t.label.clone()),
                        area: Some(t.area),
                        instances: Some(t.instances),
                        self_symmetries: t.self_symmetries.iter().map(pose_to_file).collect(),
                    })
                })
                .collect(),
            nodes: (graph.nodes.iter().enumerate())
                .map(|(i, n)| NodeFile {
                    id: id(i),
                    comment: None,
                    tile_type: TypeRef::Id(n.tile_type),
                    area: n.area,
                    bounds: BoxFile {
                        min: n.bounds.min.to_array(),
                        max: n.bounds.max.to_array(),
                    },
                    pose: n.pose.as_ref().map(pose_to_file),
                    source: n.source.as_ref().map(source_to_file),
                })
                .collect(),
            edges: (graph.edges.iter().enumerate())
                .map(|(i, e)| EdgeFile {
                    id: id(i),
                    comment: None,
                    a: e.a,
                    b: e.b,
                    class: Some(e.class),
                })
                .collect(),
            connection_classes: (graph.connection_classes.iter().enumerate())
                .map(|(i, c)| ClassFile {
                    id: id(i),
                    comment: None,
                    type_a: TypeRef::Id(c.type_a),
                    type_b: TypeRef::Id(c.type_b),
                    relative_pose: c.relative_pose.as_ref().map(pose_to_file),
                    attachment: c.attachment.map(|v| v.to_array()),
                    offset: c.offset.map(|v| v.to_array()),
                    edges: Some(c.edges),
                })
                .collect(),
        }
    }

    /// The graph this file describes, after checking everything; all problems found
    /// are reported together.
    pub fn into_graph(self) -> Result<TileGraph, TileGraphError> {
        let mut issues = Vec::new();
        let mut reported = Vec::new();
        let graph = self.build(&mut issues, &mut reported);
        // The file-level pass leaves references it could not resolve (an unknown label,
        // a missing class) out of range and lists them in `reported`; it has already
        // said what is wrong with them. Counts are recomputed. So nothing is said twice.
        let already = |issue: &GraphIssue| match issue.problem {
            Problem::UndefinedType { field, .. } => reported.contains(&(issue.subject, field)),
            Problem::UndefinedClass { .. } => reported.contains(&(issue.subject, "class")),
            _ => false,
        };
        issues.extend(graph_issues(&graph).into_iter().filter(|i| !already(i)));
        if issues.is_empty() {
            Ok(graph)
        } else {
            Err(TileGraphError::Invalid { issues })
        }
    }

    /// Resolve labels, check ids and given counts, derive classes; problems of the
    /// file's own conventions go to `issues`. The graph is then checked as a graph.
    fn build(
        self,
        issues: &mut Vec<GraphIssue>,
        reported: &mut Vec<(Subject, &'static str)>,
    ) -> TileGraph {
        let mut push = |subject, problem| issues.push(GraphIssue { subject, problem });

        // Ids: optional, and when given equal to the position.
        check_ids(
            "types",
            self.types.iter().map(|t| match t {
                TypeEntry::Full(t) => t.id,
                TypeEntry::Label(_) => None,
            }),
            Subject::Type,
            &mut push,
        );
        check_ids(
            "nodes",
            self.nodes.iter().map(|n| n.id),
            Subject::Node,
            &mut push,
        );
        check_ids(
            "edges",
            self.edges.iter().map(|e| e.id),
            Subject::Edge,
            &mut push,
        );
        check_ids(
            "connection_classes",
            self.connection_classes.iter().map(|c| c.id),
            Subject::Class,
            &mut push,
        );

        // Types, and the labels they can be referred to by.
        let mut types: Vec<(TileType, Option<f64>, Option<usize>)> = (self.types.iter())
            .enumerate()
            .map(|(i, t)| match t {
                TypeEntry::Label(label) => (
                    TileType {
                        kind: TileKind::Rigid,
                        label: label.clone(),
                        area: 0.0,
                        instances: 0,
                        self_symmetries: Vec::new(),
                    },
                    None,
                    None,
                ),
                TypeEntry::Full(t) => (
                    TileType {
                        kind: t.kind,
                        label: t.label.clone().unwrap_or_else(|| format!("T{i}")),
                        area: 0.0,
                        instances: 0,
                        self_symmetries: t.self_symmetries.iter().map(pose_from_file).collect(),
                    },
                    t.area,
                    t.instances,
                ),
            })
            .collect();
        let mut labels: HashMap<&str, (u32, Option<u32>)> = HashMap::new();
        for (i, (t, _, _)) in types.iter().enumerate() {
            let i = i as u32;
            labels
                .entry(t.label.as_str())
                .and_modify(|e| {
                    e.1.get_or_insert(i);
                })
                .or_insert((i, None));
        }
        let mut resolve = |r: &TypeRef, subject: Subject, field: &'static str| -> u32 {
            match r {
                TypeRef::Id(i) => *i,
                TypeRef::Label(label) => match labels.get(label.as_str()) {
                    Some(&(first, None)) => first,
                    Some(&(first, Some(second))) => {
                        push(
                            subject,
                            Problem::AmbiguousLabel {
                                field,
                                label: label.clone(),
                                first,
                                second,
                            },
                        );
                        first
                    }
                    None => {
                        push(
                            subject,
                            Problem::UnknownLabel {
                                field,
                                label: label.clone(),
                            },
                        );
                        reported.push((subject, field));
                        UNRESOLVED
                    }
                },
            }
        };
        let nodes: Vec<TileNode> = (self.nodes.iter().enumerate())
            .map(|(i, n)| TileNode {
                tile_type: resolve(&n.tile_type, Subject::Node(i as u32), "type"),
                area: n.area,
                bounds: BoundingBox {
                    min: DVec3::from_array(n.bounds.min),
                    max: DVec3::from_array(n.bounds.max),
                },
                pose: n.pose.as_ref().map(pose_from_file),
                source: n.source.as_ref().map(source_from_file),
            })
            .collect();
        let mut classes: Vec<(ConnectionClass, Option<usize>)> =
            (self.connection_classes.iter().enumerate())
                .map(|(i, c)| {
                    let subject = Subject::Class(i as u32);
                    (
                        ConnectionClass {
                            type_a: resolve(&c.type_a, subject, "type_a"),
                            type_b: resolve(&c.type_b, subject, "type_b"),
                            relative_pose: c.relative_pose.as_ref().map(pose_from_file),
                            attachment: c.attachment.map(DVec3::from_array),
                            offset: c.offset.map(DVec3::from_array),
                            edges: 0,
                        },
                        c.edges,
                    )
                })
                .collect();

        // Edge classes: all given, or none (then derived per unordered type pair).
        let with_class = self.edges.iter().position(|e| e.class.is_some());
        let without_class = self.edges.iter().position(|e| e.class.is_none());
        let mut edges: Vec<TileEdge> = Vec::with_capacity(self.edges.len());
        match (with_class, without_class) {
            (Some(example), Some(_)) => {
                for (i, e) in self.edges.iter().enumerate() {
                    if e.class.is_none() {
                        push(
                            Subject::Edge(i as u32),
                            Problem::MissingClass {
                                example: example as u32,
                            },
                        );
                        reported.push((Subject::Edge(i as u32), "class"));
                    }
                }
                edges.extend(self.edges.iter().map(|e| TileEdge {
                    a: e.a,
                    b: e.b,
                    class: e.class.unwrap_or(UNRESOLVED),
                }));
            }
            (None, Some(_)) if !classes.is_empty() => {
                // Their "edges" counts would all disagree; one message says it.
                classes.iter_mut().for_each(|(_, given)| *given = None);
                push(
                    Subject::File,
                    Problem::UnusedClassList {
                        classes: classes.len(),
                    },
                );
            }
            (None, Some(_)) => {
                // Derive: one class per unordered pair of node types, numbered in order
                // of first appearance, with type_a ≤ type_b. Edges whose endpoints or
                // types are broken get no class; those problems are reported anyway.
                let mut pairs: HashMap<(u32, u32), u32> = HashMap::new();
                for (i, e) in self.edges.iter().enumerate() {
                    let type_of = |n: u32| nodes.get(n as usize).map(|n| n.tile_type);
                    let class = match (type_of(e.a), type_of(e.b)) {
                        (Some(ta), Some(tb))
                            if (ta as usize) < types.len() && (tb as usize) < types.len() =>
                        {
                            let key = (ta.min(tb), ta.max(tb));
                            *pairs.entry(key).or_insert_with(|| {
                                classes.push((
                                    ConnectionClass {
                                        type_a: key.0,
                                        type_b: key.1,
                                        relative_pose: None,
                                        attachment: None,
                                        offset: None,
                                        edges: 0,
                                    },
                                    None,
                                ));
                                (classes.len() - 1) as u32
                            })
                        }
                        // Broken endpoints or types, reported by the graph check.
                        _ => {
                            reported.push((Subject::Edge(i as u32), "class"));
                            UNRESOLVED
                        }
                    };
                    edges.push(TileEdge {
                        a: e.a,
                        b: e.b,
                        class,
                    });
                }
            }
            (_, None) => {
                edges.extend(self.edges.iter().map(|e| TileEdge {
                    a: e.a,
                    b: e.b,
                    class: e.class.unwrap_or(UNRESOLVED),
                }));
            }
        }

        // Counts: recomputed; given ones must agree.
        let mut instances = vec![0usize; types.len()];
        let mut node_area = vec![0.0f64; types.len()];
        for n in &nodes {
            if let Some(t) = instances.get_mut(n.tile_type as usize) {
                *t += 1;
                node_area[n.tile_type as usize] += n.area;
            }
        }
        for (i, (t, area, given)) in types.iter_mut().enumerate() {
            t.instances = instances[i];
            // Abstract types without an area: the mean area of their nodes.
            t.area = area.unwrap_or(if instances[i] > 0 {
                node_area[i] / instances[i] as f64
            } else {
                0.0
            });
            if let Some(given) = *given
                && given != t.instances
            {
                push(
                    Subject::Type(i as u32),
                    Problem::CountMismatch {
                        field: "instances",
                        given,
                        actual: t.instances,
                    },
                );
            }
        }
        for e in &edges {
            if let Some((c, _)) = classes.get_mut(e.class as usize) {
                c.edges += 1;
            }
        }
        for (i, (c, given)) in classes.iter().enumerate() {
            if let Some(given) = *given
                && given != c.edges
            {
                push(
                    Subject::Class(i as u32),
                    Problem::CountMismatch {
                        field: "edges",
                        given,
                        actual: c.edges,
                    },
                );
            }
        }

        TileGraph {
            model: self.model.map(|m| GraphModel {
                file: m.file,
                diagonal: m.diagonal,
                epsilon: m.epsilon,
                radius: m.radius,
                area: m.area,
            }),
            types: types.into_iter().map(|(t, _, _)| t).collect(),
            nodes,
            edges,
            connection_classes: classes.into_iter().map(|(c, _)| c).collect(),
        }
    }
}

fn check_ids(
    list: &'static str,
    ids: impl Iterator<Item = Option<u32>>,
    subject: fn(u32) -> Subject,
    push: &mut impl FnMut(Subject, Problem),
) {
    let mut seen: HashMap<u32, usize> = HashMap::new();
    for (entry, id) in ids.enumerate() {
        let Some(id) = id else { continue };
        if let Some(&first) = seen.get(&id) {
            push(
                subject(id),
                Problem::DuplicateId {
                    list,
                    first,
                    second: entry,
                },
            );
            continue;
        }
        seen.insert(id, entry);
        if id as usize != entry {
            push(subject(id), Problem::IdNotPosition { list, entry });
        }
    }
}

// ---------------------------------------------------------------------------------
// Graph validation
// ---------------------------------------------------------------------------------

/// Check a graph for everything a tile-graph file must satisfy (references, self
/// loops, duplicate edges, class types, numbers, boxes, rotations, counts). Empty when
/// the graph is valid. [`write_tile_graph`] refuses a graph with problems.
pub fn graph_issues(graph: &TileGraph) -> Vec<GraphIssue> {
    let mut issues = Vec::new();
    let mut push = |subject, problem| issues.push(GraphIssue { subject, problem });
    let n_types = graph.types.len();
    let n_nodes = graph.nodes.len();
    let n_classes = graph.connection_classes.len();

    if let Some(m) = &graph.model {
        for (field, value) in [
            ("diagonal", m.diagonal),
            ("epsilon", m.epsilon),
            ("radius", m.radius),
            ("area", m.area),
        ] {
            check_number(Subject::Model, field, value, &mut push);
        }
    }
    let mut instances = vec![0usize; n_types];
    for (i, t) in graph.types.iter().enumerate() {
        check_number(Subject::Type(i as u32), "area", t.area, &mut push);
        for m in &t.self_symmetries {
            check_motion(Subject::Type(i as u32), "self_symmetries", m, &mut push);
        }
    }
    for (i, n) in graph.nodes.iter().enumerate() {
        let subject = Subject::Node(i as u32);
        match instances.get_mut(n.tile_type as usize) {
            Some(count) => *count += 1,
            None => push(
                subject,
                Problem::UndefinedType {
                    field: "type",
                    tile_type: n.tile_type,
                    types: n_types,
                },
            ),
        }
        check_number(subject, "area", n.area, &mut push);
        check_box(subject, &n.bounds, &mut push);
        if let Some(pose) = &n.pose {
            check_motion(subject, "pose", pose, &mut push);
        }
        match &n.source {
            Some(TileSource::Corner { position, .. }) => {
                check_vector(subject, "source.position", *position, &mut push)
            }
            Some(TileSource::LineStretch { start, end, .. }) => {
                check_vector(subject, "source.start", *start, &mut push);
                check_vector(subject, "source.end", *end, &mut push);
            }
            Some(TileSource::RegionPart { .. }) | None => {}
        }
    }
    for (i, t) in graph.types.iter().enumerate() {
        if t.instances != instances[i] {
            push(
                Subject::Type(i as u32),
                Problem::CountMismatch {
                    field: "instances",
                    given: t.instances,
                    actual: instances[i],
                },
            );
        }
    }

    for (i, c) in graph.connection_classes.iter().enumerate() {
        let subject = Subject::Class(i as u32);
        for (field, t) in [("type_a", c.type_a), ("type_b", c.type_b)] {
            if t as usize >= n_types {
                push(
                    subject,
                    Problem::UndefinedType {
                        field,
                        tile_type: t,
                        types: n_types,
                    },
                );
            }
        }
        if let Some(pose) = &c.relative_pose {
            check_motion(subject, "relative_pose", pose, &mut push);
        }
        if let Some(v) = c.attachment {
            check_vector(subject, "attachment", v, &mut push);
        }
        if let Some(v) = c.offset {
            check_vector(subject, "offset", v, &mut push);
        }
    }

    let mut class_edges = vec![0usize; n_classes];
    let mut pairs: HashMap<(u32, u32), u32> = HashMap::new();
    for (i, e) in graph.edges.iter().enumerate() {
        let subject = Subject::Edge(i as u32);
        let mut endpoints_ok = true;
        for (endpoint, node) in [("a", e.a), ("b", e.b)] {
            if node as usize >= n_nodes {
                endpoints_ok = false;
                push(
                    subject,
                    Problem::UndefinedNode {
                        endpoint,
                        node,
                        nodes: n_nodes,
                    },
                );
            }
        }
        if e.a == e.b {
            push(subject, Problem::SelfLoop { node: e.a });
        } else if let Some(&first) = pairs.get(&(e.a.min(e.b), e.a.max(e.b))) {
            push(
                subject,
                Problem::DuplicateEdge {
                    first,
                    a: e.a,
                    b: e.b,
                },
            );
        } else {
            pairs.insert((e.a.min(e.b), e.a.max(e.b)), i as u32);
        }
        let Some(class) = graph.connection_classes.get(e.class as usize) else {
            push(
                subject,
                Problem::UndefinedClass {
                    class: e.class,
                    classes: n_classes,
                },
            );
            continue;
        };
        class_edges[e.class as usize] += 1;
        if !endpoints_ok {
            continue;
        }
        let (ta, tb) = (
            graph.nodes[e.a as usize].tile_type,
            graph.nodes[e.b as usize].tile_type,
        );
        let valid = |t: u32| (t as usize) < n_types;
        if !(valid(ta) && valid(tb) && valid(class.type_a) && valid(class.type_b)) {
            continue; // reported with the node or the class
        }
        let fits =
            (class.type_a, class.type_b) == (ta, tb) || (class.type_a, class.type_b) == (tb, ta);
        if !fits {
            push(
                subject,
                Problem::ClassTypeMismatch {
                    class: e.class,
                    class_a: class.type_a,
                    class_b: class.type_b,
                    a: e.a,
                    b: e.b,
                    type_a: ta,
                    type_b: tb,
                },
            );
        }
    }
    for (i, c) in graph.connection_classes.iter().enumerate() {
        if c.edges != class_edges[i] {
            push(
                Subject::Class(i as u32),
                Problem::CountMismatch {
                    field: "edges",
                    given: c.edges,
                    actual: class_edges[i],
                },
            );
        }
    }
    issues
}

fn check_number(
    subject: Subject,
    field: &'static str,
    value: f64,
    push: &mut impl FnMut(Subject, Problem),
) {
    if !(value.is_finite() && value >= 0.0) {
        push(subject, Problem::BadNumber { field, value });
    }
}

fn check_vector(
    subject: Subject,
    field: &'static str,
    v: DVec3,
    push: &mut impl FnMut(Subject, Problem),
) {
    if !v.is_finite() {
        push(
            subject,
            Problem::NonFinite {
                field,
                value: v.to_array(),
            },
        );
    }
}

fn check_box(subject: Subject, b: &BoundingBox, push: &mut impl FnMut(Subject, Problem)) {
    let reason = if !(b.min.is_finite() && b.max.is_finite()) {
        Some("not finite")
    } else if b.min.cmpgt(b.max).any() {
        Some("min > max")
    } else {
        None
    };
    if let Some(reason) = reason {
        push(
            subject,
            Problem::BadBox {
                min: b.min.to_array(),
                max: b.max.to_array(),
                reason,
            },
        );
    }
}

fn check_motion(
    subject: Subject,
    field: &'static str,
    m: &RigidMotion,
    push: &mut impl FnMut(Subject, Problem),
) {
    let r = m.rotation;
    let entries = r.to_cols_array();
    let reason = if entries.iter().any(|x| !x.is_finite()) {
        Some("entries not finite".to_owned())
    } else {
        let rtr = r.transpose() * r - DMat3::IDENTITY;
        let off = rtr
            .to_cols_array()
            .iter()
            .fold(0.0f64, |m, x| m.max(x.abs()));
        let det = r.determinant();
        if off > ROTATION_TOLERANCE {
            Some(format!(
                "not orthonormal (largest entry of RᵀR − I is {off:.3e}, tolerance \
                 {ROTATION_TOLERANCE:e})"
            ))
        } else if (det - 1.0).abs() > ROTATION_TOLERANCE {
            Some(format!("determinant is {det}, not 1 (a mirroring)"))
        } else {
            None
        }
    };
    if let Some(reason) = reason {
        push(subject, Problem::BadRotation { field, reason });
    }
    if !m.translation.is_finite() {
        push(
            subject,
            Problem::NonFinite {
                field: if field == "pose" {
                    "pose.translation"
                } else {
                    "relative_pose.translation"
                },
                value: m.translation.to_array(),
            },
        );
    }
}

// ---------------------------------------------------------------------------------
// Reading and writing
// ---------------------------------------------------------------------------------

/// Parse a tile-graph file's text: JSON syntax, `format`, `version`, the schema,
/// then every validation check.
pub fn parse_tile_graph(text: &str) -> Result<TileGraph, TileGraphError> {
    // First the header alone, so that a wrong format or version is reported as such
    // and not as a schema mismatch further down. Only the two fields are kept; the
    // rest is skipped without building a tree (that tree cost half the load time of
    // a corpus graph).
    #[derive(Deserialize)]
    struct Header {
        format: Option<serde_json::Value>,
        version: Option<serde_json::Value>,
    }
    if !text.trim_start().starts_with('{') {
        // Broken JSON is reported as such; valid JSON that is no object as that.
        serde_json::from_str::<de::IgnoredAny>(text).map_err(json_error)?;
        return Err(TileGraphError::Schema {
            line: 1,
            column: 1,
            message: "the file is not a JSON object".to_owned(),
        });
    }
    let header: Header = serde_json::from_str(text).map_err(json_error)?;
    match &header.format {
        Some(serde_json::Value::String(s)) if s == FORMAT => {}
        Some(other) => {
            return Err(TileGraphError::WrongFormat {
                found: other.to_string(),
            });
        }
        None => {
            return Err(TileGraphError::WrongFormat {
                found: "missing".to_owned(),
            });
        }
    }
    let version = header.version.as_ref();
    let supported = version
        .and_then(serde_json::Value::as_u64)
        .is_some_and(|v| SUPPORTED_VERSIONS.iter().any(|&s| s as u64 == v));
    if !supported {
        return Err(TileGraphError::UnsupportedVersion {
            found: version.map_or_else(|| "missing".to_owned(), |v| v.to_string()),
            supported: SUPPORTED_VERSIONS.to_vec(),
        });
    }
    let file: TileGraphFile = serde_json::from_str(text).map_err(json_error)?;
    file.into_graph()
}

fn json_error(e: serde_json::Error) -> TileGraphError {
    use serde_json::error::Category;
    let (line, column) = (e.line(), e.column());
    // serde_json's message ends in " at line L column C"; keep ours uniform.
    let full = e.to_string();
    let message = match full.rfind(" at line ") {
        Some(at) if line > 0 => full[..at].to_owned(),
        _ => full,
    };
    match e.classify() {
        Category::Data => TileGraphError::Schema {
            line,
            column,
            message,
        },
        Category::Syntax | Category::Eof | Category::Io => TileGraphError::NotJson {
            line,
            column,
            message,
        },
    }
}

/// Read and check a tile-graph file. Errors name the path.
pub fn read_tile_graph(path: impl AsRef<Path>) -> Result<TileGraph, TileGraphError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| TileGraphError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_tile_graph(&text).map_err(|error| TileGraphError::InFile {
        path: path.to_path_buf(),
        error: Box::new(error),
    })
}

/// The file text for `graph`: pretty, with short arrays and objects on one line.
/// Writes whatever it is given; [`write_tile_graph`] checks the graph first.
pub fn to_json_string(graph: &TileGraph) -> String {
    let file = TileGraphFile::from_graph(graph);
    // Serializing plain structs of numbers and strings to a String cannot fail.
    let compact = serde_json::to_string(&file).unwrap_or_default();
    let mut out = String::with_capacity(compact.len() * 2);
    match layout::parse(&compact) {
        Some(tree) => layout::render(&tree, 0, 0, &mut out),
        None => out = serde_json::to_string_pretty(&file).unwrap_or(compact),
    }
    out.push('\n');
    out
}

/// Check `graph` and write it to `path`: to a temporary file in the same directory,
/// then renamed over `path`, so a failed write leaves nothing half-written (the
/// temporary file is removed).
pub fn write_tile_graph(path: impl AsRef<Path>, graph: &TileGraph) -> Result<(), TileGraphError> {
    let path = path.as_ref();
    let issues = graph_issues(graph);
    if !issues.is_empty() {
        return Err(TileGraphError::InFile {
            path: path.to_path_buf(),
            error: Box::new(TileGraphError::Invalid { issues }),
        });
    }
    crate::files::write_atomically(path, to_json_string(graph).as_bytes()).map_err(|source| {
        TileGraphError::Write {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// Line layout of compact JSON text: a value goes on one line when it fits in
/// [`layout::WIDTH`] columns, otherwise its members go one per line. serde_json's
/// own pretty printer puts every number on its own line.
mod layout {
    pub const WIDTH: usize = 96;

    pub enum Tree<'a> {
        Leaf(&'a str),
        Array(Vec<Tree<'a>>),
        Object(Vec<(&'a str, Tree<'a>)>),
    }

    /// Parse serde_json's compact output (no whitespace). `None` if it is not that.
    pub fn parse(text: &str) -> Option<Tree<'_>> {
        let mut at = 0;
        let tree = value(text, &mut at)?;
        (at == text.len()).then_some(tree)
    }

    fn value<'a>(text: &'a str, at: &mut usize) -> Option<Tree<'a>> {
        let bytes = text.as_bytes();
        match *bytes.get(*at)? {
            b'[' => {
                *at += 1;
                let mut items = Vec::new();
                if bytes.get(*at) == Some(&b']') {
                    *at += 1;
                    return Some(Tree::Array(items));
                }
                loop {
                    items.push(value(text, at)?);
                    match bytes.get(*at)? {
                        b',' => *at += 1,
                        b']' => {
                            *at += 1;
                            return Some(Tree::Array(items));
                        }
                        _ => return None,
                    }
                }
            }
            b'{' => {
                *at += 1;
                let mut members = Vec::new();
                if bytes.get(*at) == Some(&b'}') {
                    *at += 1;
                    return Some(Tree::Object(members));
                }
                loop {
                    let key = string(text, at)?;
                    if bytes.get(*at) != Some(&b':') {
                        return None;
                    }
                    *at += 1;
                    members.push((key, value(text, at)?));
                    match bytes.get(*at)? {
                        b',' => *at += 1,
                        b'}' => {
                            *at += 1;
                            return Some(Tree::Object(members));
                        }
                        _ => return None,
                    }
                }
            }
            b'"' => string(text, at).map(Tree::Leaf),
            _ => {
                let start = *at;
                while let Some(&c) = bytes.get(*at) {
                    if matches!(c, b',' | b']' | b'}') {
                        break;
                    }
                    *at += 1;
                }
                (*at > start).then(|| Tree::Leaf(&text[start..*at]))
            }
        }
    }

    /// A string token including its quotes.
    fn string<'a>(text: &'a str, at: &mut usize) -> Option<&'a str> {
        let bytes = text.as_bytes();
        if bytes.get(*at) != Some(&b'"') {
            return None;
        }
        let start = *at;
        *at += 1;
        loop {
            match *bytes.get(*at)? {
                b'\\' => *at += 2,
                b'"' => {
                    *at += 1;
                    return text.get(start..*at);
                }
                _ => *at += 1,
            }
        }
    }

    fn flat(tree: &Tree, out: &mut String) {
        match tree {
            Tree::Leaf(s) => out.push_str(s),
            Tree::Array(items) => {
                out.push('[');
                for (i, item) in items.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    flat(item, out);
                }
                out.push(']');
            }
            Tree::Object(members) => {
                out.push('{');
                for (i, (key, value)) in members.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    out.push_str(key);
                    out.push_str(": ");
                    flat(value, out);
                }
                out.push('}');
            }
        }
    }

    /// Render `tree` at `indent`, with `used` columns of the current line already
    /// taken (the key). The top level is always expanded.
    pub fn render(tree: &Tree, indent: usize, used: usize, out: &mut String) {
        let mut line = String::new();
        flat(tree, &mut line);
        if indent > 0 && indent + used + line.len() <= WIDTH {
            out.push_str(&line);
            return;
        }
        let pad = " ".repeat(indent + 2);
        match tree {
            Tree::Leaf(s) => out.push_str(s),
            Tree::Array(items) if items.is_empty() => out.push_str("[]"),
            Tree::Object(members) if members.is_empty() => out.push_str("{}"),
            Tree::Array(items) => {
                out.push_str("[\n");
                for (i, item) in items.iter().enumerate() {
                    out.push_str(&pad);
                    render(item, indent + 2, 0, out);
                    out.push_str(if i + 1 < items.len() { ",\n" } else { "\n" });
                }
                out.push_str(&" ".repeat(indent));
                out.push(']');
            }
            Tree::Object(members) => {
                out.push_str("{\n");
                for (i, (key, value)) in members.iter().enumerate() {
                    out.push_str(&pad);
                    out.push_str(key);
                    out.push_str(": ");
                    render(value, indent + 2, key.len() + 2, out);
                    out.push_str(if i + 1 < members.len() { ",\n" } else { "\n" });
                }
                out.push_str(&" ".repeat(indent));
                out.push('}');
            }
        }
    }
}
