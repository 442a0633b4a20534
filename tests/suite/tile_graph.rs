//! The tile-graph JSON format (`src/tiles/json.rs`, docs/formats.md): round trips,
//! abstract grammars with derived classes, one test per validation problem, the
//! documentation's examples, and bounded fuzzing.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use glam::{DMat3, DQuat, DVec3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde_json::{Value, json};
use tilekit::mesh::BoundingBox;
use tilekit::symmetry::RigidMotion;
use tilekit::tiles::json::{
    GraphIssue, Subject, TileGraphError, graph_issues, parse_tile_graph, read_tile_graph,
    to_json_string, write_tile_graph,
};
use tilekit::tiles::{
    ConnectionClass, GraphModel, TileEdge, TileGraph, TileKind, TileNode, TileSource, TileType,
};

fn fixture_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/abstract-fig12.json")
}

fn turn(axis: DVec3, angle: f64, t: DVec3) -> RigidMotion {
    RigidMotion {
        rotation: DMat3::from_quat(DQuat::from_axis_angle(axis.normalize(), angle)),
        translation: t,
    }
}

fn bbox(min: [f64; 3], max: [f64; 3]) -> BoundingBox {
    BoundingBox {
        min: DVec3::from_array(min),
        max: DVec3::from_array(max),
    }
}

/// A small mesh-like graph with all three kinds, poses (with awkward floats) and
/// sources: rigid corners 0 and 1 (type R0), a line stretch 2 (L0), a region part 3
/// (P).
fn sample_graph() -> TileGraph {
    let types = vec![
        TileType {
            kind: TileKind::Rigid,
            label: "R0".into(),
            area: 12.345678901234567,
            instances: 2,
            self_symmetries: vec![
                RigidMotion::IDENTITY,
                RigidMotion {
                    rotation: DMat3::from_rotation_z(std::f64::consts::PI),
                    translation: DVec3::new(2.0, 0.0, 0.0),
                },
            ],
        },
        TileType {
            kind: TileKind::OneSlippable,
            label: "L0".into(),
            area: 30.1,
            instances: 1,
            self_symmetries: Vec::new(),
        },
        TileType {
            kind: TileKind::TwoSlippable,
            label: "P \"quoted\" ü".into(),
            area: 1.0 / 3.0,
            instances: 1,
            self_symmetries: Vec::new(),
        },
    ];
    let p0 = DVec3::new(0.1, 0.2, 0.3);
    let p1 = DVec3::new(10.0 / 3.0, -2.5, 7.0);
    let nodes = vec![
        TileNode {
            tile_type: 0,
            area: 12.345678901234567,
            bounds: bbox([-1.0, -1.0, -1.0], [1.2, 1.3, 1.4]),
            pose: Some(RigidMotion::IDENTITY),
            source: Some(TileSource::Corner {
                corner: 0,
                position: p0,
            }),
        },
        TileNode {
            tile_type: 0,
            area: 12.345678901234567,
            bounds: bbox([2.0, -3.5, 6.0], [4.6, -1.5, 8.0]),
            pose: Some(turn(DVec3::new(1.0, 2.0, 3.0), 0.7, p1 - p0)),
            source: Some(TileSource::Corner {
                corner: 7,
                position: p1,
            }),
        },
        TileNode {
            tile_type: 1,
            area: 30.1,
            bounds: bbox([0.0, 0.0, 0.0], [3.4, 0.5, 0.5]),
            pose: Some(turn(DVec3::Z, std::f64::consts::FRAC_PI_2, DVec3::X)),
            source: Some(TileSource::LineStretch {
                line: 3,
                start: DVec3::new(0.1, 0.0, 0.0),
                end: DVec3::new(3.3, 0.0, 0.0),
            }),
        },
        TileNode {
            tile_type: 2,
            area: 1e-7,
            bounds: bbox([0.0, 0.0, 0.0], [5.0, 5.0, 0.0]),
            pose: None,
            source: Some(TileSource::RegionPart { region: 12 }),
        },
    ];
    let edge = |a, b, class| TileEdge { a, b, class };
    let edges = vec![
        edge(0, 1, 0),
        edge(0, 2, 1),
        edge(2, 1, 1),
        edge(2, 3, 2),
        edge(3, 0, 3),
    ];
    let class = |type_a, type_b, relative_pose, attachment: Option<DVec3>, edges| ConnectionClass {
        type_a,
        type_b,
        relative_pose,
        attachment,
        // Exercise the offset field wherever there is an attachment.
        offset: attachment.map(|a| a * 2.5),
        edges,
    };
    let connection_classes = vec![
        class(
            0,
            0,
            Some(turn(DVec3::Y, -2.0, DVec3::new(3.0, 0.0, 0.1))),
            None,
            1,
        ),
        class(0, 1, None, Some(DVec3::new(0.6, 0.8, 0.0)), 2),
        class(1, 2, None, Some(DVec3::Z), 1),
        class(2, 0, None, Some(DVec3::NEG_Z), 1),
    ];
    TileGraph {
        model: Some(GraphModel {
            file: Some("fixtures/some model.stl".into()),
            diagonal: 190.07,
            epsilon: 0.019007,
            radius: 3.8014,
            area: 71920.0,
        }),
        types,
        nodes,
        edges,
        connection_classes,
    }
}

fn sample_value() -> Value {
    serde_json::from_str(&to_json_string(&sample_graph())).unwrap()
}

/// Parse a JSON value as a tile graph; the validation issues (panics on another error).
fn issues_of(value: &Value) -> Vec<GraphIssue> {
    match parse_tile_graph(&value.to_string()) {
        Ok(_) => panic!("accepted an invalid graph"),
        Err(TileGraphError::Invalid { issues }) => issues,
        Err(e) => panic!("expected validation issues, got: {e}"),
    }
}

/// There is an issue about `subject` whose message contains the subject and `fragment`.
#[track_caller]
fn assert_issue(issues: &[GraphIssue], subject: Subject, fragment: &str) {
    let found = issues.iter().any(|i| {
        let message = i.to_string();
        i.subject == subject
            && message.starts_with(&format!("{subject}: "))
            && message.contains(fragment)
    });
    let all: Vec<String> = issues.iter().map(|i| i.to_string()).collect();
    assert!(
        found,
        "no issue about {subject} with {fragment:?} among {all:#?}"
    );
}

/// Exactly one issue, about `subject`, mentioning `fragment`.
#[track_caller]
fn assert_only_issue(value: &Value, subject: Subject, fragment: &str) {
    let issues = issues_of(value);
    assert_issue(&issues, subject, fragment);
    assert_eq!(issues.len(), 1, "{issues:#?}");
}

// ---------------------------------------------------------------------------------
// Round trips and layout
// ---------------------------------------------------------------------------------

#[test]
fn round_trip_through_a_file_is_exact() {
    let graph = sample_graph();
    assert!(
        graph_issues(&graph).is_empty(),
        "{:?}",
        graph_issues(&graph)
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("graph.json");
    write_tile_graph(&path, &graph).unwrap();
    let back = read_tile_graph(&path).unwrap();
    assert_eq!(back, graph);
    // Written again, the text is the same; and no temporary file is left behind.
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        to_json_string(&back)
    );
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

#[test]
fn written_file_is_versioned_and_readable() {
    let text = to_json_string(&sample_graph());
    let value: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(value["format"], "tilekit-tile-graph");
    assert_eq!(value["version"], 1);
    // Explicit ids everywhere, kinds in kebab case, rows of rotations, boxes.
    for list in ["types", "nodes", "edges", "connection_classes"] {
        for (i, entry) in value[list].as_array().unwrap().iter().enumerate() {
            assert_eq!(entry["id"], i, "{list} entry {i}");
        }
    }
    let kinds: Vec<&str> = (value["types"].as_array().unwrap().iter())
        .map(|t| t["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["rigid", "one-slippable", "two-slippable"]);
    let pose = &value["nodes"][2]["pose"];
    // A quarter turn about z: rows (0, −1, 0), (1, 0, 0), (0, 0, 1).
    let row0: Vec<f64> = (pose["rotation"][0].as_array().unwrap().iter())
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (row0[1] + 1.0).abs() < 1e-12 && row0[0].abs() < 1e-12,
        "{row0:?}"
    );
    assert_eq!(value["nodes"][0]["box"]["max"], json!([1.2, 1.3, 1.4]));
    assert_eq!(value["nodes"][2]["source"]["element"], "line-stretch");
    assert_eq!(value["model"]["file"], "fixtures/some model.stl");
    // Short values stay on one line: a node's box, a whole edge.
    assert!(text.contains("\"box\": {\"min\": [-1.0, -1.0, -1.0], \"max\": [1.2, 1.3, 1.4]}"));
    assert!(text.contains("{\"id\": 0, \"a\": 0, \"b\": 1, \"class\": 0}"));
    assert!(text.lines().all(|l| l.len() <= 100), "{text}");
    // Absent optional values are omitted, not null.
    assert!(!text.contains("null"));
}

#[test]
fn abstract_graph_round_trips_without_model() {
    let graph = read_tile_graph(fixture_path()).unwrap();
    let text = to_json_string(&graph);
    assert!(!text.contains("\"model\""));
    assert_eq!(parse_tile_graph(&text).unwrap(), graph);
}

#[test]
fn writing_refuses_an_invalid_graph_and_leaves_nothing() {
    let mut graph = sample_graph();
    graph.nodes[1].area = f64::NAN;
    graph.nodes[2].bounds.max.x = f64::INFINITY;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.json");
    let e = write_tile_graph(&path, &graph).unwrap_err();
    assert_issue(e.issues(), Subject::Node(1), "area is NaN");
    assert_issue(e.issues(), Subject::Node(2), "not finite");
    assert!(e.to_string().contains("bad.json"), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn writing_into_a_missing_directory_names_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-such-dir/graph.json");
    let e = write_tile_graph(&path, &sample_graph()).unwrap_err();
    assert!(matches!(e, TileGraphError::Write { .. }), "{e:?}");
    assert!(e.to_string().contains("no-such-dir/graph.json"), "{e}");
}

#[test]
fn reading_a_missing_file_names_the_path() {
    let e = read_tile_graph("/nonexistent/dir/graph.json").unwrap_err();
    assert!(matches!(e, TileGraphError::Read { .. }), "{e:?}");
    assert!(e.to_string().contains("/nonexistent/dir/graph.json"), "{e}");
}

#[test]
fn errors_in_a_file_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.json");
    std::fs::write(
        &path,
        "{\"format\": \"tilekit-tile-graph\", \"version\": 1, \"types\": [",
    )
    .unwrap();
    let e = read_tile_graph(&path).unwrap_err();
    assert!(e.to_string().contains("broken.json"), "{e}");
    assert!(matches!(e.inner(), TileGraphError::NotJson { .. }), "{e:?}");
}

// ---------------------------------------------------------------------------------
// Abstract grammars
// ---------------------------------------------------------------------------------

#[test]
fn abstract_fig12_example_has_the_documented_structure() {
    let g = read_tile_graph(fixture_path()).unwrap();
    assert!(g.model.is_none());
    assert_eq!(g.nodes.len(), 18);
    assert_eq!(g.types.len(), 5);
    assert_eq!(g.edges.len(), 27);
    assert_eq!(g.connection_classes.len(), 10);
    let labels: Vec<&str> = g.types.iter().map(|t| t.label.as_str()).collect();
    assert_eq!(labels, ["corner", "wall", "pier", "window", "window-b"]);
    let instances: Vec<usize> = g.types.iter().map(|t| t.instances).collect();
    assert_eq!(instances, [4, 8, 2, 2, 2]);
    assert!(g.types.iter().all(|t| t.kind == TileKind::Rigid));
    assert_eq!(g.count_nodes(TileKind::Rigid), 18);
    // Type areas are not given: the mean of their nodes.
    let areas: Vec<f64> = g.types.iter().map(|t| t.area).collect();
    assert_eq!(areas, [600.0, 500.0, 500.0, 475.0, 474.9]);
    assert!(
        (g.total_area() - (4.0 * 600.0 + 10.0 * 500.0 + 2.0 * 475.0 + 2.0 * 474.9)).abs() < 1e-9
    );
    // Derived classes: one per unordered pair of types, in order of first appearance.
    let pairs: Vec<(u32, u32, usize)> = (g.connection_classes.iter())
        .map(|c| (c.type_a, c.type_b, c.edges))
        .collect();
    assert_eq!(
        pairs,
        [
            (0, 1, 4),
            (1, 1, 6),
            (2, 3, 1),
            (3, 3, 1),
            (3, 4, 1),
            (4, 4, 1),
            (2, 4, 1),
            (0, 2, 4),
            (1, 3, 4),
            (1, 4, 4)
        ]
    );
    assert_eq!(g.connection_class_sizes(), [6, 4, 4, 4, 4, 1, 1, 1, 1, 1]);
    assert!(
        g.connection_classes
            .iter()
            .all(|c| c.relative_pose.is_none())
    );
    for e in &g.edges {
        let c = &g.connection_classes[e.class as usize];
        let (ta, tb) = (
            g.nodes[e.a as usize].tile_type,
            g.nodes[e.b as usize].tile_type,
        );
        assert_eq!((ta.min(tb), ta.max(tb)), (c.type_a, c.type_b));
        // Neighbours' boxes overlap a little (1 mm strips), as C_O expects.
        let (p, q) = (&g.nodes[e.a as usize].bounds, &g.nodes[e.b as usize].bounds);
        let overlap = p.max.min(q.max) - p.min.max(q.min);
        assert!(overlap.min_element() > 0.0 && overlap.min_element() <= 1.0 + 1e-9);
    }
    // The near-duplicates differ by far less than 10 % in area (Sec. 4.2.2).
    assert!((g.types[3].area - g.types[4].area).abs() / g.types[3].area < 0.01);
}

#[test]
fn minimal_abstract_file_with_bare_labels() {
    let text = r#"{
      "format": "tilekit-tile-graph", "version": 1,
      "types": ["post", "rail"],
      "nodes": [
        {"type": "post", "area": 100, "box": {"min": [0, 0, 0], "max": [10, 10, 60]}},
        {"type": "rail", "area": 50, "box": {"min": [9, 3, 15], "max": [51, 7, 21]}},
        {"type": "post", "area": 100, "box": {"min": [50, 0, 0], "max": [60, 10, 60]}}
      ],
      "edges": [{"a": 0, "b": 1}, {"a": 1, "b": 2}]
    }"#;
    let g = parse_tile_graph(text).unwrap();
    assert_eq!(g.types[0].label, "post");
    assert_eq!(g.types[1].kind, TileKind::Rigid);
    assert_eq!(g.types[0].instances, 2);
    assert_eq!(g.connection_classes.len(), 1);
    assert_eq!(g.connection_classes[0].edges, 2);
    assert_eq!(
        (
            g.connection_classes[0].type_a,
            g.connection_classes[0].type_b
        ),
        (0, 1)
    );
    assert!(
        g.nodes
            .iter()
            .all(|n| n.pose.is_none() && n.source.is_none())
    );
}

#[test]
fn explicit_classes_by_label_in_abstract_files() {
    // Two classes between the same pair of types: only explicit classes can say so.
    let text = r#"{
      "format": "tilekit-tile-graph", "version": 1,
      "types": [{"label": "a", "kind": "two-slippable", "area": 7}, "b"],
      "nodes": [
        {"id": 0, "type": 0, "area": 1, "box": {"min": [0, 0, 0], "max": [1, 1, 1]}},
        {"id": 1, "type": "b", "area": 1, "box": {"min": [1, 0, 0], "max": [2, 1, 1]}},
        {"id": 2, "type": "b", "area": 1, "box": {"min": [0, 1, 0], "max": [1, 2, 1]}}
      ],
      "edges": [{"a": 0, "b": 1, "class": 0}, {"a": 2, "b": 0, "class": 1}],
      "connection_classes": [
        {"id": 0, "type_a": "a", "type_b": "b", "comment": "side by side"},
        {"id": 1, "type_a": "b", "type_b": 0, "edges": 1}
      ]
    }"#;
    let g = parse_tile_graph(text).unwrap();
    assert_eq!(g.types[0].kind, TileKind::TwoSlippable);
    assert_eq!(g.types[0].area, 7.0);
    assert_eq!(g.connection_classes.len(), 2);
    assert_eq!(g.connection_classes[1].type_a, 1);
    assert_eq!(g.connection_class_sizes(), [1, 1]);
}

/// Every complete tile-graph example in docs/formats.md parses.
#[test]
fn documentation_examples_parse() {
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/formats.md"))
            .unwrap();
    let mut examples = 0;
    for block in doc.split("```json").skip(1) {
        let block = block.split("```").next().unwrap();
        if block.contains("\"tilekit-tile-graph\"") {
            let graph = parse_tile_graph(block).unwrap_or_else(|e| {
                panic!("example in docs/formats.md does not parse: {e}\n{block}")
            });
            // What the page says about its examples.
            if graph.model.is_some() {
                assert_eq!((graph.nodes.len(), graph.edges.len()), (4, 5));
                assert_eq!(graph.connection_class_sizes(), [2, 2, 1]);
            } else {
                assert_eq!(graph.types[0].label, "post");
                assert_eq!(graph.connection_class_sizes(), [2, 1]);
                assert_eq!(graph.types[1].area, 1160.0);
            }
            examples += 1;
        }
    }
    assert_eq!(examples, 2, "tile-graph examples in docs/formats.md");
}

// ---------------------------------------------------------------------------------
// Errors before validation: JSON, format, version, schema
// ---------------------------------------------------------------------------------

#[test]
fn not_json_says_where() {
    let e = parse_tile_graph("{\n  \"format\": \"tilekit-tile-graph\",\n  \"version\": 1,,\n}")
        .unwrap_err();
    match &e {
        TileGraphError::NotJson { line, column, .. } => assert_eq!((*line, *column), (3, 16)),
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("line 3, column 16"), "{e}");
    assert!(matches!(
        parse_tile_graph(""),
        Err(TileGraphError::NotJson { .. })
    ));
}

#[test]
fn wrong_format_is_named() {
    let mut v = sample_value();
    v["format"] = json!("tilekit-kit");
    let e = parse_tile_graph(&v.to_string()).unwrap_err();
    assert!(matches!(e, TileGraphError::WrongFormat { .. }), "{e:?}");
    assert!(e.to_string().contains("\"tilekit-kit\""), "{e}");
    v.as_object_mut().unwrap().remove("format");
    let e = parse_tile_graph(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("missing"), "{e}");
    // A JSON document that is not an object at all.
    let e = parse_tile_graph("[1, 2]").unwrap_err();
    assert!(matches!(e, TileGraphError::Schema { .. }), "{e:?}");
}

#[test]
fn unsupported_version_says_which_are_supported() {
    let mut v = sample_value();
    v["version"] = json!(2);
    let e = parse_tile_graph(&v.to_string()).unwrap_err();
    match &e {
        TileGraphError::UnsupportedVersion { found, supported } => {
            assert_eq!(found, "2");
            assert_eq!(supported, &[1]);
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("version 2"), "{e}");
    assert!(e.to_string().contains("reads version 1"), "{e}");
    v["version"] = json!("1");
    assert!(matches!(
        parse_tile_graph(&v.to_string()),
        Err(TileGraphError::UnsupportedVersion { .. })
    ));
}

#[test]
fn schema_errors_say_where() {
    let mut v = sample_value();
    v["nodes"][1].as_object_mut().unwrap().remove("area");
    let text = serde_json::to_string_pretty(&v).unwrap();
    let e = parse_tile_graph(&text).unwrap_err();
    match &e {
        TileGraphError::Schema { line, message, .. } => {
            assert!(*line > 1);
            assert!(message.contains("missing field `area`"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    // A misspelt key is refused rather than ignored.
    let mut v = sample_value();
    v["nodes"][0]["bbox"] = v["nodes"][0]["box"].clone();
    let e = parse_tile_graph(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("unknown field `bbox`"), "{e}");
    // Kinds are the three names.
    let mut v = sample_value();
    v["types"][0]["kind"] = json!("floppy");
    let e = parse_tile_graph(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("one-slippable"), "{e}");
    // A negative type id.
    let mut v = sample_value();
    v["nodes"][0]["type"] = json!(-1);
    let e = parse_tile_graph(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("type id"), "{e}");
}

// ---------------------------------------------------------------------------------
// Validation: one test per problem, each naming the offending id
// ---------------------------------------------------------------------------------

#[test]
fn duplicate_ids() {
    let mut v = sample_value();
    v["nodes"][3]["id"] = json!(2);
    assert_only_issue(&v, Subject::Node(2), "entries 2 and 3");
    let mut v = sample_value();
    v["connection_classes"][1]["id"] = json!(0);
    assert_only_issue(&v, Subject::Class(0), "entries 0 and 1");
}

#[test]
fn ids_must_follow_file_order() {
    let mut v = sample_value();
    v["types"][2]["id"] = json!(7);
    assert_only_issue(&v, Subject::Type(7), "entry 2");
    let mut v = sample_value();
    v["edges"][4]["id"] = json!(5);
    assert_only_issue(&v, Subject::Edge(5), "entry 4");
}

#[test]
fn node_type_not_defined() {
    let mut v = sample_value();
    v["nodes"][1]["type"] = json!(9);
    let issues = issues_of(&v);
    assert_issue(
        &issues,
        Subject::Node(1),
        "type 9 is not defined (types: 0..2)",
    );
    // Its edges' classes no longer fit, but that is not reported twice; the count is.
    assert_issue(
        &issues,
        Subject::Type(0),
        "\"instances\" says 2, but there are 1",
    );
    // The largest id is not special.
    let mut v = sample_value();
    v["nodes"][3]["type"] = json!(u32::MAX);
    v["types"][2]["instances"] = json!(0);
    assert_only_issue(&v, Subject::Node(3), "type 4294967295 is not defined");
    let mut v = sample_value();
    v["edges"][3]["class"] = json!(u32::MAX);
    v["connection_classes"][2]["edges"] = json!(0);
    assert_only_issue(&v, Subject::Edge(3), "class 4294967295 is not defined");
}

#[test]
fn node_type_label_not_defined_or_ambiguous() {
    let mut v = sample_value();
    v["nodes"][3]["type"] = json!("R1");
    let issues = issues_of(&v);
    assert_issue(&issues, Subject::Node(3), "\"R1\" is not the label");
    let mut v = sample_value();
    v["types"][1]["label"] = json!("R0");
    v["nodes"][3]["type"] = json!("R0");
    let issues = issues_of(&v);
    assert_issue(
        &issues,
        Subject::Node(3),
        "\"R0\" is ambiguous: types 0 and 1",
    );
}

#[test]
fn edge_endpoint_not_a_node() {
    let mut v = sample_value();
    v["edges"][2]["b"] = json!(99);
    let issues = issues_of(&v);
    assert_issue(
        &issues,
        Subject::Edge(2),
        "endpoint b = 99 is not a node (nodes: 0..3)",
    );
    assert_eq!(issues.len(), 1, "{issues:#?}");
}

#[test]
fn self_loop() {
    let mut v = sample_value();
    v["edges"][0]["b"] = json!(0);
    assert_only_issue(&v, Subject::Edge(0), "connects node 0 to itself");
}

#[test]
fn duplicate_edge_in_either_direction() {
    let mut v = sample_value();
    let edges = v["edges"].as_array_mut().unwrap();
    edges.push(json!({"id": 5, "a": 1, "b": 0, "class": 0}));
    v["connection_classes"][0]["edges"] = json!(2);
    assert_only_issue(&v, Subject::Edge(5), "duplicates edge 0");
}

#[test]
fn edge_class_not_defined() {
    let mut v = sample_value();
    v["edges"][3]["class"] = json!(42);
    let issues = issues_of(&v);
    assert_issue(&issues, Subject::Edge(3), "class 42 is not defined");
    assert_issue(
        &issues,
        Subject::Class(2),
        "\"edges\" says 1, but there are 0",
    );
}

#[test]
fn edges_must_all_have_a_class_or_none() {
    let mut v = sample_value();
    v["edges"][1].as_object_mut().unwrap().remove("class");
    let issues = issues_of(&v);
    assert_issue(
        &issues,
        Subject::Edge(1),
        "has no \"class\" while other edges (first: edge 0)",
    );
    let mut v = sample_value();
    for e in v["edges"].as_array_mut().unwrap() {
        e.as_object_mut().unwrap().remove("class");
    }
    assert_only_issue(
        &v,
        Subject::File,
        "lists 4 connection classes but no edge names a class",
    );
}

#[test]
fn class_types_must_match_the_edge() {
    // Class 1 is (R0, L0); edges 1 (0–2) and 2 (2–1, the other order) use it.
    let mut v = sample_value();
    v["connection_classes"][1]["type_b"] = json!(2);
    let issues = issues_of(&v);
    assert_issue(&issues, Subject::Edge(1), "class 1 connects types 0 and 2");
    assert_issue(
        &issues,
        Subject::Edge(2),
        "nodes 2 and 1 have types 1 and 0",
    );
    assert_eq!(issues.len(), 2);
    // A class type that does not exist.
    let mut v = sample_value();
    v["connection_classes"][3]["type_a"] = json!(3);
    assert_only_issue(&v, Subject::Class(3), "type_a 3 is not defined");
}

#[test]
fn negative_area() {
    let mut v = sample_value();
    v["nodes"][2]["area"] = json!(-0.5);
    assert_only_issue(&v, Subject::Node(2), "area is -0.5");
    let mut v = sample_value();
    v["types"][1]["area"] = json!(-1);
    assert_only_issue(&v, Subject::Type(1), "area is -1");
    let mut v = sample_value();
    v["model"]["radius"] = json!(-3);
    assert_only_issue(&v, Subject::Model, "radius is -3");
}

#[test]
fn nan_area_and_non_finite_values_in_memory() {
    // JSON has no NaN or infinity (1e999 is refused by the parser), so these come
    // from graphs built in code.
    let mut g = sample_graph();
    g.types[2].area = f64::NAN;
    g.nodes[0].pose.as_mut().unwrap().translation.y = f64::INFINITY;
    g.connection_classes[2].attachment = Some(DVec3::new(f64::NAN, 0.0, 1.0));
    let issues = graph_issues(&g);
    assert_issue(&issues, Subject::Type(2), "area is NaN");
    assert_issue(&issues, Subject::Node(0), "pose.translation is not finite");
    assert_issue(&issues, Subject::Class(2), "attachment is not finite");
    assert_eq!(issues.len(), 3);
    let text = to_json_string(&sample_graph());
    assert!(text.contains("\"area\": 30.1"));
    let e = parse_tile_graph(&text.replacen("\"area\": 30.1", "\"area\": 1e999", 1)).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
}

#[test]
fn box_with_min_above_max() {
    let mut v = sample_value();
    v["nodes"][1]["box"]["min"][2] = json!(9.0);
    assert_only_issue(&v, Subject::Node(1), "min > max");
}

#[test]
fn rotations_must_be_proper() {
    // A mirror: orthonormal, determinant −1.
    let mut v = sample_value();
    v["nodes"][0]["pose"]["rotation"] = json!([[1, 0, 0], [0, 1, 0], [0, 0, -1]]);
    assert_only_issue(&v, Subject::Node(0), "determinant is -1");
    // Not orthonormal: a 1 % scaling.
    let mut v = sample_value();
    v["nodes"][2]["pose"]["rotation"] = json!([[1.01, 0, 0], [0, 1, 0], [0, 0, 1]]);
    assert_only_issue(
        &v,
        Subject::Node(2),
        "pose.rotation is not a proper rotation",
    );
    // Within 1e-6 is fine: rounded to 8 digits.
    let mut v = sample_value();
    let c = (0.7f64).cos();
    let s = (0.7f64).sin();
    let r = |x: f64| (x * 1e8).round() / 1e8;
    v["nodes"][0]["pose"]["rotation"] = json!([[r(c), r(-s), 0], [r(s), r(c), 0], [0, 0, 1]]);
    parse_tile_graph(&v.to_string()).unwrap();
    // Also relative poses of classes.
    let mut v = sample_value();
    v["connection_classes"][0]["relative_pose"]["rotation"] =
        json!([[0, 1, 0], [1, 0, 0], [0, 0, 1]]);
    assert_only_issue(&v, Subject::Class(0), "relative_pose.rotation");
}

#[test]
fn counts_that_disagree_are_refused() {
    let mut v = sample_value();
    v["types"][0]["instances"] = json!(5);
    assert_only_issue(
        &v,
        Subject::Type(0),
        "\"instances\" says 5, but there are 2",
    );
    let mut v = sample_value();
    v["connection_classes"][1]["edges"] = json!(1);
    assert_only_issue(&v, Subject::Class(1), "\"edges\" says 1, but there are 2");
    // Omitted counts are computed.
    let mut v = sample_value();
    v["types"][0].as_object_mut().unwrap().remove("instances");
    v["connection_classes"][1]
        .as_object_mut()
        .unwrap()
        .remove("edges");
    assert_eq!(parse_tile_graph(&v.to_string()).unwrap(), sample_graph());
    // In memory too.
    let mut g = sample_graph();
    g.connection_classes[3].edges = 9;
    assert_issue(
        &graph_issues(&g),
        Subject::Class(3),
        "says 9, but there are 1",
    );
}

#[test]
fn all_problems_are_reported_together() {
    let mut v = sample_value();
    v["nodes"][3]["id"] = json!(0); // duplicate id
    v["nodes"][1]["area"] = json!(-2); // negative area
    v["nodes"][2]["box"]["max"][0] = json!(-5); // min > max
    v["edges"][0]["a"] = json!(1); // self-loop 1–1
    v["edges"][4]["class"] = json!(8); // undefined class
    v["types"][1]["instances"] = json!(0); // count
    let issues = issues_of(&v);
    let e = TileGraphError::Invalid {
        issues: issues.clone(),
    };
    let message = e.to_string();
    assert!(
        message.starts_with("invalid tile graph, 7 problems:"),
        "{message}"
    );
    assert_issue(&issues, Subject::Node(0), "entries 0 and 3");
    assert_issue(&issues, Subject::Node(1), "area is -2");
    assert_issue(&issues, Subject::Node(2), "min > max");
    assert_issue(&issues, Subject::Edge(0), "connects node 1 to itself");
    assert_issue(&issues, Subject::Edge(4), "class 8 is not defined");
    assert_issue(
        &issues,
        Subject::Type(1),
        "\"instances\" says 0, but there are 1",
    );
    // Class 3 lost its only edge.
    assert_issue(
        &issues,
        Subject::Class(3),
        "\"edges\" says 1, but there are 0",
    );
    assert_eq!(issues.len(), 7, "{message}");
    // One line per problem.
    assert_eq!(message.lines().count(), 8);
}

// ---------------------------------------------------------------------------------
// Fuzzing
// ---------------------------------------------------------------------------------

/// Cases per seed file; `TILEKIT_FUZZ_CASES` runs more.
fn fuzz_cases() -> usize {
    std::env::var("TILEKIT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

/// Text edits: delete or duplicate a run of characters, swap two numbers, replace a
/// number by an extreme one.
fn mutate_text(rng: &mut StdRng, text: &str) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for _ in 0..rng.random_range(1..=4) {
        let len = chars.len();
        if len == 0 {
            break;
        }
        match rng.random_range(0..4) {
            0 => {
                let at = rng.random_range(0..len);
                let end = (at + rng.random_range(1..8)).min(len);
                chars.drain(at..end);
            }
            1 => {
                let at = rng.random_range(0..len);
                let end = (at + rng.random_range(1..8)).min(len);
                let copy: Vec<char> = chars[at..end].to_vec();
                chars.splice(at..at, copy);
            }
            2 | 3 => {
                // Number tokens (start, end).
                let mut numbers = Vec::new();
                let mut i = 0;
                while i < len {
                    if chars[i].is_ascii_digit() || chars[i] == '-' {
                        let start = i;
                        while i < len && "0123456789.eE+-".contains(chars[i]) {
                            i += 1;
                        }
                        numbers.push((start, i));
                    } else {
                        i += 1;
                    }
                }
                if numbers.is_empty() {
                    continue;
                }
                let (s1, e1) = numbers[rng.random_range(0..numbers.len())];
                let replacement: Vec<char> = if rng.random_range(0..2) == 0 {
                    let (s2, e2) = numbers[rng.random_range(0..numbers.len())];
                    chars[s2..e2].to_vec()
                } else {
                    let extremes = ["0", "-1", "4294967295", "4294967296", "1e308", "-0.0", "3"];
                    extremes[rng.random_range(0..extremes.len())]
                        .chars()
                        .collect()
                };
                chars.splice(s1..e1, replacement);
            }
            _ => unreachable!(),
        }
    }
    chars.into_iter().collect()
}

/// Structural edits: remove a random key anywhere, or a random array element.
fn mutate_value(rng: &mut StdRng, value: &mut Value) {
    for _ in 0..rng.random_range(1..=3) {
        let mut at = &mut *value;
        // Walk down a random path, sometimes stopping early.
        loop {
            let stop = rng.random_range(0..4) == 0;
            match at {
                Value::Object(map) if !map.is_empty() => {
                    let key = map
                        .keys()
                        .nth(rng.random_range(0..map.len()))
                        .unwrap()
                        .clone();
                    if stop || !map[&key].is_object() && !map[&key].is_array() {
                        map.remove(&key);
                        break;
                    }
                    at = map.get_mut(&key).unwrap();
                }
                Value::Array(items) if !items.is_empty() => {
                    let i = rng.random_range(0..items.len());
                    if stop || !items[i].is_object() && !items[i].is_array() {
                        items.remove(i);
                        break;
                    }
                    at = &mut items[i];
                }
                _ => break,
            }
        }
    }
}

/// Every case must return Ok or Err without panicking; what is accepted must be a
/// valid graph that round-trips.
fn fuzz(seed_text: &str, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let seed_value: Value = serde_json::from_str(seed_text).unwrap();
    let (mut ok, mut err, mut panics) = (0, 0, Vec::new());
    for i in 0..fuzz_cases() {
        let input = if rng.random_range(0..3) == 0 {
            let mut v = seed_value.clone();
            mutate_value(&mut rng, &mut v);
            v.to_string()
        } else {
            mutate_text(&mut rng, seed_text)
        };
        match catch_unwind(AssertUnwindSafe(|| parse_tile_graph(&input))) {
            Ok(Ok(graph)) => {
                ok += 1;
                assert!(
                    graph_issues(&graph).is_empty(),
                    "case {i}: accepted an invalid graph"
                );
                let again = parse_tile_graph(&to_json_string(&graph))
                    .unwrap_or_else(|e| panic!("case {i}: does not round-trip: {e}"));
                assert_eq!(again, graph, "case {i}");
            }
            Ok(Err(e)) => {
                err += 1;
                assert!(!e.to_string().is_empty());
            }
            Err(_) => panics.push(i),
        }
    }
    println!("{ok} accepted, {err} refused, {} panics", panics.len());
    assert!(panics.is_empty(), "panicked on cases {panics:?}");
    assert!(
        err > 0 && ok > 0,
        "{ok} accepted, {err} refused: the mutations are too weak or too strong"
    );
}

#[test]
fn fuzz_mesh_graph_never_panics() {
    fuzz(&to_json_string(&sample_graph()), 0x7113_6a5a);
}

#[test]
fn fuzz_abstract_graph_never_panics() {
    fuzz(
        &std::fs::read_to_string(fixture_path()).unwrap(),
        0x0f16_0012,
    );
}
