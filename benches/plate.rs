//! Build-plate packing (`src/plate`): every fixture's kit (built once through
//! `pipeline::kit`, not timed) and a seeded set of 200 synthetic pieces (boxes,
//! L-shaped prisms and 3- to 32-sided prisms, 5–60 mm, in random poses), on the
//! plates of the Prusa i3 MK3S (250 × 210 mm) and the MakerBot Replicator 2
//! (285 × 153 mm), 5 mm apart (`tilekit plate`'s default). Per set and printer:
//! pieces, plates used, the lower bound ⌈Σ footprint area / plate area⌉,
//! utilization (footprints over the plates used), the same for the pieces' bounding
//! rectangles, the bound the rectangles grown by the spacing give
//! (⌈Σ (w + s)(h + s) / ((W + s)(H + s))⌉: no packing of those rectangles, turned
//! only by quarter turns, does better), and in ms: orienting every type
//! (`plate::orient`, median of 3), packing (`plate::pack`, median of 15) and the
//! whole `plate::plan` (median of 5).
//! Every packing is checked: each rectangle inside its plate, any two on one plate
//! at least the spacing apart. Prints a markdown table.
//! `TILEKIT_BENCH_FIXTURES=fence,tower` picks fixtures (`none`: the synthetic set only);
//! `TILEKIT_BENCH_DETAIL=1` also lists each type's orientation and rectangle (stderr).
//! Run: `cargo bench --bench plate`.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use glam::{DMat3, DVec2, DVec3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tilekit::blocks::BlockConfig;
use tilekit::csg::Solid;
use tilekit::grammar::GrammarConfig;
use tilekit::plate::{self, Item, PieceType, PlatePlan};
use tilekit::printer::profile::{self, Profile};
use tilekit::{mesh, pipeline};

const FIXTURES: [&str; 6] = ["fence", "tower", "bridge", "window-wall", "house", "castle"];
const PRINTERS: [&str; 2] = ["prusa-i3-mk3s", "makerbot-replicator-2"];
/// `tilekit plate --spacing` unless told otherwise.
const SPACING: f64 = 5.0;
const SYNTHETIC_PIECES: usize = 200;
const SEED: u64 = 20261214;
const ORIENT_RUNS: usize = 3;
const PACK_RUNS: usize = 15;
const PLAN_RUNS: usize = 5;

/// Median wall time of `runs` calls of `f`, ms.
fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let started = Instant::now();
            f();
            started.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// The kit of fixture `name`, as `tilekit kit` hands it to the plate step: every
/// type's printed solid, as many copies as it has instances.
fn kit_pieces(name: &str) -> Vec<PieceType> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
    let model = mesh::load_model(&path, &Default::default()).expect("fixture loads");
    let run = pipeline::kit(
        &model,
        model.tolerances.radius,
        GrammarConfig::default(),
        &BlockConfig::default(),
    )
    .expect("kit");
    plate::kit_pieces(&run.kit)
}

/// `count` pieces, one copy each, from a seeded generator: a third each (on average)
/// of boxes, L-shaped prisms and prisms over regular polygons (cylinders at 24 and 32
/// sides), every size between 5 and 60 mm, each turned and moved at random so that
/// orientation has to find its resting face.
fn synthetic(count: usize, seed: u64) -> Vec<PieceType> {
    const SIDES: [u32; 8] = [3, 4, 5, 6, 8, 12, 24, 32];
    let mut rng = StdRng::seed_from_u64(seed);
    (0..count)
        .map(|k| {
            let (kind, solid) = match rng.random_range(0..3) {
                0 => {
                    let size = DVec3::new(
                        rng.random_range(5.0..=60.0),
                        rng.random_range(5.0..=60.0),
                        rng.random_range(5.0..=60.0),
                    );
                    ("box", Solid::cuboid(size))
                }
                1 => {
                    // Legs of w and d along x and y, both t thick, h high.
                    let w: f64 = rng.random_range(15.0..=60.0);
                    let d: f64 = rng.random_range(15.0..=60.0);
                    let t = rng.random_range(5.0..=w.min(d) / 2.0);
                    let h = rng.random_range(5.0..=60.0);
                    let outline = vec![
                        DVec2::ZERO,
                        DVec2::new(w, 0.0),
                        DVec2::new(w, t),
                        DVec2::new(t, t),
                        DVec2::new(t, d),
                        DVec2::new(0.0, d),
                    ];
                    ("L", Solid::extrude(&[outline], h))
                }
                _ => {
                    let radius = rng.random_range(2.5..=30.0);
                    let h = rng.random_range(5.0..=60.0);
                    let sides = SIDES[rng.random_range(0..SIDES.len())];
                    ("prism", Solid::cylinder(radius, radius, h, sides))
                }
            };
            let axis = DVec3::new(
                rng.random_range(-1.0..=1.0),
                rng.random_range(-1.0..=1.0),
                rng.random_range(-1.0..=1.0),
            )
            .normalize_or(DVec3::Z);
            let turn = DMat3::from_axis_angle(axis, rng.random_range(0.0..std::f64::consts::TAU));
            let shift = DVec3::new(
                rng.random_range(-100.0..=100.0),
                rng.random_range(-100.0..=100.0),
                rng.random_range(-100.0..=100.0),
            );
            PieceType {
                name: format!("{kind}{k}"),
                mesh: solid.to_mesh().transformed(turn, shift),
                count: 1,
            }
        })
        .collect()
}

/// The packed items' boxes (plate, min, max) as placed: for a packing of bounding
/// rectangles, each one's rectangle.
fn placed_boxes(plan: &PlatePlan) -> Vec<(usize, DVec2, DVec2)> {
    plan.packing
        .placements
        .iter()
        .map(|p| {
            let footprint = &plan.types[plan.item_types[p.item]].orientation.footprint;
            footprint.iter().map(|&q| p.place(q)).fold(
                (
                    p.plate,
                    DVec2::splat(f64::INFINITY),
                    DVec2::splat(f64::NEG_INFINITY),
                ),
                |(plate, lo, hi), q| (plate, lo.min(q), hi.max(q)),
            )
        })
        .collect()
}

/// What is wrong with the packing, if anything: a box outside its plate (less the
/// edge margin), two boxes on one plate closer than the spacing, an item not
/// placed exactly once.
fn problems(plan: &PlatePlan) -> Vec<String> {
    let mut out = Vec::new();
    let mut seen = vec![0usize; plan.item_types.len()];
    for p in &plan.packing.placements {
        seen[p.item] += 1;
    }
    if let Some(item) = seen.iter().position(|&n| n != 1) {
        out.push(format!("item {item} placed {} times", seen[item]));
    }
    let boxes = placed_boxes(plan);
    let size = plan.plate_size;
    let slack = 1e-6;
    for (k, &(plate, lo, hi)) in boxes.iter().enumerate() {
        if plate >= plan.packing.plates {
            out.push(format!(
                "item {k} on plate {plate} of {}",
                plan.packing.plates
            ));
        }
        let margin = plate::EDGE_MARGIN - slack;
        if lo.x < margin || lo.y < margin || hi.x > size.x - margin || hi.y > size.y - margin {
            out.push(format!("item {k} leaves plate {plate}: {lo} – {hi}"));
        }
        for (j, &(other, lo2, hi2)) in boxes.iter().enumerate().skip(k + 1) {
            let gap = SPACING - slack;
            let apart = other != plate
                || lo2.x - hi.x >= gap
                || lo.x - hi2.x >= gap
                || lo2.y - hi.y >= gap
                || lo.y - hi2.y >= gap;
            if !apart {
                out.push(format!(
                    "items {k} and {j} closer than {SPACING} mm on plate {plate}"
                ));
            }
        }
    }
    out
}

/// Per type: copies, height, overhang, footprint and its packed rectangle, and the
/// plates its copies went to.
fn detail(set: &str, printer: &str, plan: &PlatePlan, boxes: &[(usize, DVec2, DVec2)]) {
    eprintln!("{set} on {printer}:");
    for (k, t) in plan.types.iter().enumerate() {
        let mine: Vec<&(usize, DVec2, DVec2)> = plan
            .packing
            .placements
            .iter()
            .filter(|p| plan.item_types[p.item] == k)
            .map(|p| &boxes[p.item])
            .collect();
        let Some(&&(_, lo, hi)) = mine.first() else {
            continue;
        };
        let mut plates: Vec<usize> = mine.iter().map(|b| b.0 + 1).collect();
        plates.sort_unstable();
        plates.dedup();
        let d = hi - lo;
        eprintln!(
            "  {:<10} ×{:<3} height {:6.1} overhang {:8.1} footprint {:8.1} mm² ({} corners), \
             rectangle {:5.1} × {:5.1} ({:3.0} % filled), plates {plates:?}",
            t.name,
            t.count,
            t.orientation.height,
            t.orientation.overhang_area,
            t.orientation.footprint_area(),
            t.orientation.footprint.len(),
            d.x,
            d.y,
            100.0 * t.orientation.footprint_area() / (d.x * d.y),
        );
    }
}

struct Row {
    set: String,
    printer: String,
    plate: DVec2,
    types: usize,
    pieces: usize,
    plates: usize,
    lower_bound: usize,
    utilization: f64,
    rectangles: f64,
    grown_bound: usize,
    orient_ms: f64,
    pack_ms: f64,
    plan_ms: f64,
}

fn measure(set: &str, types: &[PieceType], printers: &[Profile], rows: &mut Vec<Row>) {
    // Orientation does not depend on the printer: once per set.
    let orient_ms = median_ms(ORIENT_RUNS, || {
        for t in types {
            black_box(plate::orient(&t.name, &t.mesh).expect("orientation"));
        }
    });
    for printer in printers {
        let plan = plate::plan(types, printer.build_volume, SPACING)
            .unwrap_or_else(|e| panic!("{set} on {}: {e}", printer.name));
        let plan_ms = median_ms(PLAN_RUNS, || {
            black_box(plate::plan(types, printer.build_volume, SPACING).expect("plan"));
        });
        let items: Vec<Item> = plan
            .item_types
            .iter()
            .map(|&t| Item {
                name: plan.types[t].name.clone(),
                footprint: plan.types[t].orientation.footprint.clone(),
            })
            .collect();
        // `plan` packs inside the edge margin and then moves the pieces in by it.
        let inner = plan.plate_size - DVec2::splat(2.0 * plate::EDGE_MARGIN);
        let packing = plate::pack(&items, inner, SPACING).expect("packing");
        assert_eq!(
            packing.plates, plan.packing.plates,
            "{set}: packing the same items again"
        );
        for (a, b) in packing.placements.iter().zip(&plan.packing.placements) {
            let moved = b.offset - a.offset - DVec2::splat(plate::EDGE_MARGIN);
            assert!(
                a.item == b.item && a.plate == b.plate && moved.length() < 1e-9,
                "{set}: packing the same items again"
            );
        }
        let pack_ms = median_ms(PACK_RUNS, || {
            black_box(plate::pack(&items, inner, SPACING).expect("packing"));
        });
        let wrong = problems(&plan);
        for w in wrong.iter().take(10) {
            eprintln!("{set} on {}: {w}", printer.name);
        }
        assert!(
            wrong.is_empty(),
            "{set} on {}: invalid packing",
            printer.name
        );
        let used_area = plan.packing.plates as f64 * plan.plate_size.x * plan.plate_size.y;
        let boxes = placed_boxes(&plan);
        let rectangle_area: f64 = boxes
            .iter()
            .map(|&(_, lo, hi)| (hi - lo).x * (hi - lo).y)
            .sum();
        // Grown by the spacing on one side in x and y, the rectangles of a packing
        // are disjoint inside the plate grown the same way.
        let grown = |d: DVec2| (d.x + SPACING) * (d.y + SPACING);
        let grown_area: f64 = boxes.iter().map(|&(_, lo, hi)| grown(hi - lo)).sum();
        let grown_bound = (grown_area / grown(plan.plate_size) - 1e-9).ceil() as usize;
        if std::env::var_os("TILEKIT_BENCH_DETAIL").is_some() {
            detail(set, &printer.name, &plan, &boxes);
        }
        rows.push(Row {
            set: set.to_owned(),
            printer: printer.name.clone(),
            plate: plan.plate_size,
            types: plan.types.len(),
            pieces: plan.item_types.len(),
            plates: plan.packing.plates,
            lower_bound: plan.packing.lower_bound,
            utilization: plan.packing.utilization,
            rectangles: rectangle_area / used_area,
            grown_bound,
            orient_ms,
            pack_ms,
            plan_ms,
        });
    }
}

fn main() {
    let printers: Vec<Profile> = PRINTERS
        .iter()
        .map(|name| profile::load(name, &profile::default_dir()).expect("printer profile"))
        .collect();
    let chosen: Vec<String> = match std::env::var("TILEKIT_BENCH_FIXTURES") {
        Ok(list) if list == "none" => Vec::new(),
        Ok(list) => list.split(',').map(str::to_owned).collect(),
        Err(_) => FIXTURES.iter().map(|s| s.to_string()).collect(),
    };
    let mut rows = Vec::new();
    for name in &chosen {
        let started = Instant::now();
        let types = kit_pieces(name);
        eprintln!(
            "{name}: kit built in {:.1} s",
            started.elapsed().as_secs_f64()
        );
        measure(name, &types, &printers, &mut rows);
    }
    let types = synthetic(SYNTHETIC_PIECES, SEED);
    measure(
        &format!("synthetic {SYNTHETIC_PIECES}"),
        &types,
        &printers,
        &mut rows,
    );

    println!(
        "| set | printer (plate mm) | types | pieces | plates | lower bound | utilization | rectangles | bound, grown rectangles | orient (ms) | pack (ms) | plan (ms) |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        println!(
            "| {} | {} ({} × {}) | {} | {} | {} | {} | {:.1} % | {:.1} % | {} | {:.1} | {:.3} | {:.1} |",
            r.set,
            r.printer,
            r.plate.x,
            r.plate.y,
            r.types,
            r.pieces,
            r.plates,
            r.lower_bound,
            r.utilization * 100.0,
            r.rectangles * 100.0,
            r.grown_bound,
            r.orient_ms,
            r.pack_ms,
            r.plan_ms
        );
    }
}
