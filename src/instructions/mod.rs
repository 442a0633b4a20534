//! Stage 12 (DESIGN.md "Instructions"; issue 17): the assembly booklet, a PDF a
//! person builds the model from, laid out as LEGO books are: a cover with the
//! assembled model and the kit's counts, a print sheet per build plate, the parts
//! list (every type drawn alone, with its label, count, size and print
//! orientation, and the spares), then numbered steps in the kit's checked
//! assembly order, each with a callout of the parts it needs and the model so far
//! (placed parts grey, new ones in their type's colour, arrows where a part does
//! not drop straight down).
//!
//! [`plan`] turns a kit and its check report into a [`Booklet`] (plain data: the
//! steps and the page list); [`write_pdf`] draws it.

pub mod pdf;
pub mod pictures;
pub mod steps;

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};
use serde::Serialize;
use thiserror::Error;

use crate::blocks::Kit;
use crate::blocks::variants::{Variant, VariantKind};
use crate::check::KitReport;
use crate::mesh::Mesh;
use crate::plate::PlatePlan;
use crate::progress::{self, Progress};
use crate::render::{Image, RenderError, palette};
pub use pdf::Paper;
pub use steps::{MAX_PARTS_PER_STEP, Step};

#[derive(Debug, Error)]
pub enum InstructionsError {
    #[error("the kit has no assembly order: its check report was written without one")]
    NoAssembly,
    #[error(
        "the check report does not fit the kit: {what} (was report.json written for another kit?)"
    )]
    Mismatch { what: String },
    #[error(
        "no font for the booklet: none of {tried} exists (Debian: apt-get install fonts-dejavu-core; or set TILEKIT_FONT to a .ttf file)"
    )]
    NoFont { tried: String },
    #[error("font {path}: {problem}")]
    FontFile { path: PathBuf, problem: String },
    #[error("cannot draw a picture")]
    Render(#[from] RenderError),
    #[error("cannot write the PDF: {0}")]
    Pdf(String),
}

/// Parts-list cells per page: two columns of three.
pub const TYPES_PER_PAGE: usize = 6;

/// Pictures are drawn at least this sharp at their printed size.
pub const MIN_DPI: f64 = 200.0;

/// Small parts get lost: one spare per this many pieces of a type whose part
/// is smaller than [`SPARE_VOLUME`].
pub const SPARE_EVERY: usize = 10;
/// mm³: 1 cm³, a part that fits in a fingertip.
pub const SPARE_VOLUME: f64 = 1000.0;

/// The print time estimate without sliced plates: a 0.4 mm nozzle at 0.2 mm
/// layers lays about this much plastic a second, mm³/s.
pub const ESTIMATE_RATE: f64 = 5.0;

/// What the booklet is made from.
pub struct BookInput<'a> {
    /// The model's name, for the cover.
    pub title: &'a str,
    pub kit: &'a Kit,
    pub report: &'a KitReport,
    /// The build plates (none: the kit has none, and the print sheets say so).
    pub plates: Option<&'a PlatePlan>,
    /// Per plate, its G-code file's name when it has been sliced.
    pub gcode: Vec<Option<String>>,
    /// The printer profile's name.
    pub printer: &'a str,
    /// The kit's clearance per side, mm (for what counts as resting on a part).
    pub clearance: f64,
    /// The variants the kit builds (`blocks::variants`); those that failed their
    /// checks get no page.
    pub variants: &'a [Variant],
}

/// One page of the booklet.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "page", rename_all = "kebab-case")]
pub enum PageKind {
    Cover,
    /// The print sheet of one plate.
    PrintSheet {
        plate: usize,
    },
    /// Parts-list page with these types.
    Parts {
        types: Vec<usize>,
    },
    Step {
        step: usize,
    },
    /// A variant's page (index into the input's variants).
    Variant {
        variant: usize,
    },
}

/// The booklet, planned.
pub struct Booklet {
    pub steps: Vec<Step>,
    /// Per step, its new parts per kit type.
    pub step_counts: Vec<Vec<usize>>,
    /// Per type, the spares to print.
    pub spares: Vec<usize>,
    pub pages: Vec<PageKind>,
    /// The printed parts (`report.assembly_parts`) in their final places.
    pub parts: Vec<Mesh>,
    /// The kit type of each printed part.
    pub part_types: Vec<usize>,
}

/// What drawing the booklet came to, for tests and the command's summary.
#[derive(Debug, Clone, Serialize)]
pub struct BookletFigures {
    pub pages: usize,
    /// The least resolution of a picture at its printed size, dots per inch.
    pub min_dpi: f64,
    /// Per step: each new part's visible pixels in the view that shows it best
    /// (the id pass of [`pictures::step_picture`]; 0 when no view shows it).
    pub visible_pixels: Vec<Vec<usize>>,
    /// Per step: whether each new part shows in one of its pictures.
    pub shown: Vec<Vec<bool>>,
    /// Per step, each panel's camera azimuth and elevation, degrees.
    pub cameras: Vec<Vec<(f64, f64)>>,
    /// Parts with an arrow (not lowered straight down).
    pub arrows: usize,
}

/// Plan the booklet: the parts in place, the steps, the spares and the pages.
pub fn plan(input: &BookInput) -> Result<Booklet, InstructionsError> {
    let kit = input.kit;
    let report = input.report;
    let order = report
        .assembly
        .as_ref()
        .ok_or(InstructionsError::NoAssembly)?;
    // Every instance's bodies, as the check counted them.
    let mut bodies: Vec<Option<Vec<Mesh>>> = vec![None; kit.instances.len()];
    let mut parts = Vec::with_capacity(report.assembly_parts.len());
    let mut part_types = Vec::with_capacity(report.assembly_parts.len());
    for (k, p) in report.assembly_parts.iter().enumerate() {
        let mismatch = |what: String| InstructionsError::Mismatch { what };
        if p.instance >= kit.instances.len() {
            return Err(mismatch(format!(
                "printed part {k} is of instance {}, but the kit has {} instances",
                p.instance,
                kit.instances.len()
            )));
        }
        let of_instance = bodies[p.instance]
            .get_or_insert_with(|| crate::blocks::split_bodies(&kit.placed(p.instance)));
        let body = of_instance.get(p.body).ok_or_else(|| {
            mismatch(format!(
                "printed part {k} is body {} of instance {}, which has {}",
                p.body,
                p.instance,
                of_instance.len()
            ))
        })?;
        parts.push(body.clone());
        part_types.push(kit.instances[p.instance].block_type);
    }
    if let Some(s) = order.steps.iter().find(|s| s.piece >= parts.len()) {
        return Err(InstructionsError::Mismatch {
            what: format!(
                "the assembly order places part {}, but there are {} printed parts",
                s.piece,
                parts.len()
            ),
        });
    }
    let support = steps::Support::for_parts(&parts, input.clearance);
    let steps = steps::group_steps(order, &parts, support);
    let type_of_instance: Vec<usize> = kit.instances.iter().map(|i| i.block_type).collect();
    let step_counts = steps::type_counts(
        &steps,
        &report.assembly_parts,
        &type_of_instance,
        kit.types.len(),
    );
    let spares = kit
        .types
        .iter()
        .map(|t| {
            if t.volume < SPARE_VOLUME {
                t.instances.len().div_ceil(SPARE_EVERY)
            } else {
                0
            }
        })
        .collect();
    let mut pages = vec![PageKind::Cover];
    let plates = input.plates.map_or(0, |p| p.packing.plates);
    pages.extend((0..plates).map(|plate| PageKind::PrintSheet { plate }));
    let all: Vec<usize> = (0..kit.types.len()).collect();
    pages.extend(
        all.chunks(TYPES_PER_PAGE)
            .map(|c| PageKind::Parts { types: c.to_vec() }),
    );
    pages.extend((0..steps.len()).map(|step| PageKind::Step { step }));
    pages.extend(
        input
            .variants
            .iter()
            .enumerate()
            .filter(|(_, v)| v.checks.passed())
            .map(|(variant, _)| PageKind::Variant { variant }),
    );
    Ok(Booklet {
        steps,
        step_counts,
        spares,
        pages,
        parts,
        part_types,
    })
}

/// Pixels for a picture `mm` long at [`MIN_DPI`].
fn pixels(mm: f64) -> u32 {
    (mm / 25.4 * MIN_DPI).ceil() as u32
}

const INK: [u8; 3] = [30, 30, 30];
const MUTED: [u8; 3] = [105, 105, 105];
const RULE: [u8; 3] = [190, 190, 190];
const ARROW: [u8; 3] = [200, 30, 30];
const MARGIN: f64 = 15.0;

/// Draw the booklet into a PDF's bytes, with `font` (a TrueType file).
pub fn write_pdf(
    input: &BookInput,
    booklet: &Booklet,
    paper: Paper,
    font: &Path,
    progress: Progress,
) -> Result<(Vec<u8>, BookletFigures), InstructionsError> {
    let kit = input.kit;
    // One strong colour per type, as on the plates' pictures (the kit's own
    // pictures draw slabs grey, which would not stand out from placed parts).
    let colours: Vec<[u8; 3]> = (0..kit.types.len()).map(palette::type_colour).collect();
    let mut writer = pdf::Writer::new(paper, font)?;
    let page = paper.size_mm();
    let width = page.x - 2.0 * MARGIN;
    let mut figures = BookletFigures {
        pages: 0,
        min_dpi: f64::INFINITY,
        visible_pixels: Vec::new(),
        shown: Vec::new(),
        cameras: Vec::new(),
        arrows: 0,
    };
    let note_dpi = |least: &mut f64, image: &Image, placed: [f64; 4]| {
        let dpi = f64::from(image.width()) / (placed[2] / 25.4);
        *least = least.min(dpi);
    };
    let total = booklet.pages.len();

    // The parts' pictures, once each: the parts list and every step's callout.
    let cell = DVec2::new((width - 8.0) / 2.0, 58.0);
    let mut type_pictures = Vec::with_capacity(kit.types.len());
    for (t, ty) in kit.types.iter().enumerate() {
        progress("drawing the parts", t, kit.types.len());
        type_pictures.push(pictures::type_picture(
            &ty.solid,
            colours[t],
            pixels(cell.x * 0.55),
            pixels(cell.y - 8.0),
        )?);
    }
    let plates = input.plates.map_or(0, |p| p.packing.plates);
    let parts_total = input.report.assembly_parts.len();

    for (k, kind) in booklet.pages.iter().enumerate() {
        progress("drawing the pages", k, total);
        match kind {
            PageKind::Cover => {
                let picture_box = DVec2::new(width, page.y * 0.55);
                let placed: Vec<(&Mesh, [u8; 3])> = booklet
                    .parts
                    .iter()
                    .zip(&booklet.part_types)
                    .map(|(m, &t)| (m, colours[t]))
                    .collect();
                let image =
                    pictures::model_picture(&placed, pixels(picture_box.x), pixels(picture_box.y))?;
                let volume: f64 = kit
                    .types
                    .iter()
                    .map(|t| t.volume * t.instances.len() as f64)
                    .sum();
                let seconds = volume / ESTIMATE_RATE;
                let minutes = (seconds / 60.0).round() as u64;
                let mut placed_at = [0.0; 4];
                writer.page(|s| {
                    s.text(MARGIN, MARGIN + 12.0, 28.0, INK, input.title);
                    s.text(
                        MARGIN,
                        MARGIN + 21.0,
                        12.0,
                        MUTED,
                        "Construction kit — assembly instructions",
                    );
                    placed_at = s.image(
                        &image,
                        MARGIN,
                        MARGIN + 28.0,
                        picture_box.x,
                        picture_box.y,
                    );
                    let mut y = MARGIN + 28.0 + picture_box.y + 12.0;
                    let lines = [
                        format!(
                            "{} types · {} pieces · {} printed parts · {} plate{}",
                            kit.types.len(),
                            kit.instances.len(),
                            parts_total,
                            plates,
                            if plates == 1 { "" } else { "s" }
                        ),
                        format!("Printer: {}", input.printer),
                        format!(
                            "Filament: {:.1} cm³ · print time about {}h{:02} (estimated from the volume at {} mm³/s)",
                            volume / 1000.0,
                            minutes / 60,
                            minutes % 60,
                            ESTIMATE_RATE
                        ),
                        format!(
                            "{} steps · at most {} new parts a step",
                            booklet.steps.len(),
                            MAX_PARTS_PER_STEP
                        ),
                    ];
                    for line in lines.iter().flat_map(|l| wrap(l, width, 12.0)) {
                        s.text(MARGIN, y, 12.0, INK, &line);
                        y += 7.5;
                    }
                })?;
                note_dpi(&mut figures.min_dpi, &image, placed_at);
            }
            PageKind::PrintSheet { plate } => {
                let plan = input.plates.expect("print sheets only with plates");
                let picture_box = DVec2::new(width, width);
                let (image, labels) =
                    crate::plate::plate_picture_unlabelled(plan, *plate, pixels(picture_box.x))?;
                let mut counts = vec![0usize; plan.types.len()];
                for p in plan.on_plate(*plate) {
                    counts[plan.item_types[p.item]] += 1;
                }
                let mut placed_at = [0.0; 4];
                writer.page(|s| {
                    heading(s, &format!("Print sheet: plate {} of {plates}", plate + 1));
                    placed_at =
                        s.image(&image, MARGIN, MARGIN + 16.0, picture_box.x, picture_box.y);
                    // Every part's label, as text on a white tag at its place.
                    let per_pixel = placed_at[2] / f64::from(image.width());
                    for (at, t) in &labels {
                        let name = &plan.types[*t].name;
                        let x = placed_at[0] + at.x * per_pixel;
                        let y = placed_at[1] + at.y * per_pixel;
                        let w = 1.6 * name.chars().count() as f64 + 1.0;
                        s.fill_rect(x - w / 2.0, y - 1.6, w, 3.2, [255, 255, 255]);
                        s.text(x - w / 2.0 + 0.5, y + 1.0, 6.0, INK, name);
                    }
                    let mut y = MARGIN + 16.0 + placed_at[3] + 10.0;
                    let on_plate: Vec<String> = counts
                        .iter()
                        .enumerate()
                        .filter(|(_, n)| **n > 0)
                        .map(|(t, n)| format!("{} × {n}", plan.types[t].name))
                        .collect();
                    s.text(
                        MARGIN,
                        y,
                        12.0,
                        INK,
                        &format!(
                            "On this plate: {} ({} parts)",
                            on_plate.join(", "),
                            counts.iter().sum::<usize>()
                        ),
                    );
                    y += 7.5;
                    let file = input.gcode.get(*plate).cloned().flatten();
                    s.text(
                        MARGIN,
                        y,
                        11.0,
                        MUTED,
                        &match file {
                            Some(f) => format!("G-code: {f}"),
                            None => format!(
                                "Not sliced yet: tilekit slice plates/plate-{}.3mf",
                                plate + 1
                            ),
                        },
                    );
                })?;
                note_dpi(&mut figures.min_dpi, &image, placed_at);
            }
            PageKind::Parts { types } => {
                let last = types.last() == Some(&(kit.types.len() - 1));
                let orientation = |t: usize| {
                    input
                        .plates
                        .and_then(|p| p.types.get(t))
                        .map(|tp| tp.orientation.height)
                };
                let mut placed_all = Vec::new();
                writer.page(|s| {
                    heading(s, "Parts");
                    for (n, &t) in types.iter().enumerate() {
                        let ty = &kit.types[t];
                        let x = MARGIN + (n % 2) as f64 * (cell.x + 8.0);
                        let y = MARGIN + 18.0 + (n / 2) as f64 * (cell.y + 8.0);
                        s.stroke_rect(x, y, cell.x, cell.y, RULE, 0.3);
                        let at = s.image(
                            &type_pictures[t],
                            x + 2.0,
                            y + 4.0,
                            cell.x * 0.55,
                            cell.y - 8.0,
                        );
                        placed_all.push((t, at));
                        let tx = x + cell.x * 0.58;
                        s.fill_rect(tx, y + 5.0, 5.0, 5.0, colours[t]);
                        s.text(tx + 7.0, y + 10.0, 18.0, INK, &ty.name);
                        s.text(
                            tx,
                            y + 20.0,
                            14.0,
                            INK,
                            &format!("× {}", ty.instances.len()),
                        );
                        s.text(
                            tx,
                            y + 28.0,
                            9.0,
                            MUTED,
                            &format!("{:.1} × {:.1} × {:.1} mm", ty.size.x, ty.size.y, ty.size.z),
                        );
                        s.text(
                            tx,
                            y + 34.0,
                            9.0,
                            MUTED,
                            &format!("{:.1} cm³", ty.volume / 1000.0),
                        );
                        if let Some(h) = orientation(t) {
                            s.text(tx, y + 40.0, 9.0, MUTED, &format!("prints {h:.1} mm tall"));
                        }
                    }
                    if last {
                        let spare: Vec<String> = booklet
                            .spares
                            .iter()
                            .enumerate()
                            .filter(|(_, n)| **n > 0)
                            .map(|(t, n)| format!("{} × {n}", kit.types[t].name))
                            .collect();
                        let y = MARGIN + 18.0 + 3.0 * (cell.y + 8.0) + 4.0;
                        let text = if spare.is_empty() {
                            "Spares: none needed (no part is small enough to get lost)".to_owned()
                        } else {
                            format!(
                                "Spares (small parts get lost; one more per {SPARE_EVERY}): {}",
                                spare.join(", ")
                            )
                        };
                        s.text(MARGIN, y.min(page.y - MARGIN), 11.0, INK, &text);
                    }
                })?;
                for (t, at) in placed_all {
                    note_dpi(&mut figures.min_dpi, &type_pictures[t], at);
                }
            }
            PageKind::Step { step } => {
                let st = &booklet.steps[*step];
                let earlier: Vec<&Mesh> = booklet.steps[..*step]
                    .iter()
                    .flat_map(|s| s.parts.iter().map(|&p| &booklet.parts[p]))
                    .collect();
                let new: Vec<(&Mesh, [u8; 3])> = st
                    .parts
                    .iter()
                    .map(|&p| (&booklet.parts[p], colours[booklet.part_types[p]]))
                    .collect();
                let callout_h = 34.0;
                let picture_box = DVec2::new(width, page.y - 2.0 * MARGIN - 16.0 - callout_h - 6.0);
                let picture = pictures::step_picture(
                    &earlier,
                    &new,
                    pixels(picture_box.x),
                    pixels(picture_box.y),
                )?;
                let counts = &booklet.step_counts[*step];
                let mut placed_at: Vec<[f64; 4]> = Vec::new();
                let mut arrows = 0;
                let steps_total = booklet.steps.len();
                writer.page(|s| {
                    heading(s, &format!("Step {} of {steps_total}", step + 1));
                    // The callout: what this step needs.
                    let top = MARGIN + 16.0;
                    s.stroke_rect(MARGIN, top, width, callout_h, RULE, 0.4);
                    let mut x = MARGIN + 3.0;
                    for (t, &n) in counts.iter().enumerate() {
                        if n == 0 {
                            continue;
                        }
                        if x + 34.0 > MARGIN + width {
                            break;
                        }
                        s.image(&type_pictures[t], x, top + 3.0, 20.0, callout_h - 12.0);
                        s.text(x + 21.0, top + 14.0, 12.0, INK, &format!("× {n}"));
                        s.text(x, top + callout_h - 3.0, 11.0, INK, &kit.types[t].name);
                        x += 36.0;
                    }
                    let y0 = top + callout_h + 6.0;
                    let panel_h = picture_box.y / picture.panels.len() as f64;
                    for (n, panel) in picture.panels.iter().enumerate() {
                        let y = y0 + n as f64 * panel_h;
                        let at = s.image(&panel.image, MARGIN, y, picture_box.x, panel_h);
                        if let Some(caption) = panel.caption {
                            s.line(
                                DVec2::new(MARGIN, y),
                                DVec2::new(MARGIN + width, y),
                                RULE,
                                0.3,
                            );
                            s.text(MARGIN, y + 6.0, 10.0, MUTED, caption);
                        }
                        placed_at.push(at);
                        arrows += draw_arrows(s, st, booklet, panel, at);
                    }
                })?;
                for (panel, at) in picture.panels.iter().zip(&placed_at) {
                    note_dpi(&mut figures.min_dpi, &panel.image, *at);
                }
                let parts = st.parts.len();
                figures.visible_pixels.push(
                    (0..parts)
                        .map(|k| {
                            picture
                                .panels
                                .iter()
                                .filter(|p| p.shows(k))
                                .map(|p| p.visible_pixels[k])
                                .max()
                                .unwrap_or(0)
                        })
                        .collect(),
                );
                figures.shown.push(picture.shown());
                figures
                    .cameras
                    .push(picture.panels.iter().map(|p| p.camera).collect());
                figures.arrows += arrows;
            }
            PageKind::Variant { variant } => {
                let v = &input.variants[*variant];
                let picture_box = DVec2::new(width, page.y * 0.5);
                let meshes: Vec<Mesh> = v
                    .placements
                    .iter()
                    .map(|p| {
                        kit.types[p.block_type]
                            .solid
                            .transformed(p.pose.rotation, p.pose.translation)
                    })
                    .collect();
                let placed: Vec<(&Mesh, [u8; 3])> = meshes
                    .iter()
                    .zip(&v.placements)
                    .map(|(m, p)| (m, colours[p.block_type]))
                    .collect();
                let image =
                    pictures::model_picture(&placed, pixels(picture_box.x), pixels(picture_box.y))?;
                let lines = variant_lines(v, booklet, input);
                let mut placed_at = [0.0; 4];
                writer.page(|s| {
                    heading(s, &format!("Variant: {}", variant_title(v)));
                    s.text(MARGIN, MARGIN + 17.0, 10.0, MUTED, &v.name);
                    placed_at =
                        s.image(&image, MARGIN, MARGIN + 22.0, picture_box.x, picture_box.y);
                    let mut y = MARGIN + 22.0 + picture_box.y + 10.0;
                    for line in lines.iter().flat_map(|l| wrap(l, width, 11.0)) {
                        s.text(MARGIN, y, 11.0, INK, &line);
                        y += 6.0;
                    }
                })?;
                note_dpi(&mut figures.min_dpi, &image, placed_at);
            }
        }
    }
    progress("drawing the pages", total, total);
    figures.pages = writer.pages();
    if !figures.min_dpi.is_finite() {
        figures.min_dpi = 0.0;
    }
    let bytes = writer.finish()?;
    Ok((bytes, figures))
}

/// A page's heading, at its top left.
fn heading(s: &mut pdf::Sheet, text: &str) {
    s.text(MARGIN, MARGIN + 10.0, 20.0, INK, text);
}

/// `text` in lines no wider than `width` mm at `size` pt, broken at spaces (an
/// average DejaVu Sans letter is about 0.55 em wide).
fn wrap(text: &str, width: f64, size: f64) -> Vec<String> {
    let per_line = (width / (0.55 * size * 25.4 / 72.0)).floor().max(10.0) as usize;
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > per_line {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// A variant in words: "one period longer along x".
fn variant_title(v: &Variant) -> String {
    match &v.kind {
        VariantKind::Period {
            periods, normal, ..
        } => {
            let along = crate::pipeline::direction_text(*normal);
            match *periods {
                -1 => format!("one period shorter along {along}"),
                1 => format!("one period longer along {along}"),
                k => format!("{k} periods longer along {along}"),
            }
        }
        VariantKind::Swap { from, to, .. } => format!("{to} in place of every {from}"),
    }
}

/// A variant's parts against the kit, and where they go in the steps: the kit
/// instances it repeats or leaves out, by the steps that place them.
fn variant_lines(v: &Variant, booklet: &Booklet, input: &BookInput) -> Vec<String> {
    let change: Vec<String> = v
        .counts
        .iter()
        .filter(|c| c.extra != 0)
        .map(|c| format!("{:+} × {}", c.extra, c.name))
        .collect();
    let mut lines = vec![if change.is_empty() {
        "The same parts as the kit.".to_owned()
    } else {
        format!("Parts against the kit: {}", change.join(", "))
    }];
    // The step each kit instance's parts are placed in.
    let mut step_of = vec![None; input.kit.instances.len()];
    for (k, st) in booklet.steps.iter().enumerate() {
        for &p in &st.parts {
            let instance = input.report.assembly_parts[p].instance;
            step_of[instance].get_or_insert(k + 1);
        }
    }
    let mut uses = vec![0usize; input.kit.instances.len()];
    for p in &v.placements {
        if let Some(u) = uses.get_mut(p.instance) {
            *u += 1;
        }
    }
    let steps_of = |pick: &dyn Fn(usize) -> bool| -> Vec<usize> {
        let mut steps: Vec<usize> = (0..uses.len())
            .filter(|&i| pick(uses[i]))
            .filter_map(|i| step_of[i])
            .collect();
        steps.sort_unstable();
        steps.dedup();
        steps
    };
    let list = |steps: &[usize]| {
        steps
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match &v.kind {
        VariantKind::Period { periods, .. } if *periods > 0 => {
            let repeated = steps_of(&|u| u > 1);
            if !repeated.is_empty() {
                lines.push(format!(
                    "Build it as the kit, and where steps {} place the repeated period, place {} more of it beside it.",
                    list(&repeated),
                    periods
                ));
            }
        }
        VariantKind::Period { .. } => {
            let left_out = steps_of(&|u| u == 0);
            if !left_out.is_empty() {
                lines.push(format!(
                    "Build it as the kit, leaving out one period: the parts steps {} place there.",
                    list(&left_out)
                ));
            }
        }
        VariantKind::Swap { from, to, .. } => lines.push(format!(
            "Build it as the kit, with a {to} wherever the steps place a {from}."
        )),
    }
    lines
}

/// Arrows on one panel of a step, for the new parts it shows that do not drop
/// straight down: along the insertion direction, ending short of the part's
/// centre. `at`: where the panel's picture went on the page. Returns how many.
fn draw_arrows(
    s: &mut pdf::Sheet,
    step: &Step,
    booklet: &Booklet,
    panel: &pictures::Panel,
    at: [f64; 4],
) -> usize {
    let per_pixel = at[2] / f64::from(panel.image.width());
    let mut drawn = 0;
    for (k, &d) in step.directions.iter().enumerate() {
        if d.dot(DVec3::NEG_Z) > 0.999 || !panel.shows(k) {
            continue;
        }
        let centre = booklet.parts[step.parts[k]]
            .bounding_box()
            .map_or(DVec3::ZERO, |b| (b.min + b.max) * 0.5);
        let (Some(a), Some(b)) = (panel.view.project(centre), panel.view.project(centre + d))
        else {
            continue;
        };
        let on_screen = DVec2::new(b.x - a.x, b.y - a.y).normalize_or_zero();
        if on_screen == DVec2::ZERO {
            continue;
        }
        let tip = DVec2::new(at[0] + a.x * per_pixel, at[1] + a.y * per_pixel) - on_screen * 3.0;
        s.arrow(tip - on_screen * 18.0, tip, ARROW, 0.8);
        drawn += 1;
    }
    drawn
}

/// [`plan`] and [`write_pdf`] without progress.
pub fn booklet_pdf(
    input: &BookInput,
    paper: Paper,
    font: &Path,
) -> Result<(Booklet, Vec<u8>, BookletFigures), InstructionsError> {
    let booklet = plan(input)?;
    let (bytes, figures) = write_pdf(input, &booklet, paper, font, &mut progress::ignore)?;
    Ok((booklet, bytes, figures))
}
