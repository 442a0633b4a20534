//! The assembly booklet (issue 17), read back with poppler (pdfinfo, pdftotext,
//! pdftoppm; Debian's poppler-utils, which .ci/run installs): its pages are the
//! ones the kit calls for, its text names every type and count, no page is blank,
//! and its steps add up to the kit, rest on what is below them and show every new
//! part.

use std::path::{Path, PathBuf};
use std::process::Command;

use tilekit::blocks::folder;
use tilekit::check::KitReport;
use tilekit::instructions::{self, BookInput, Booklet, BookletFigures, Paper};

/// An outside tool the booklet tests read with; missing, the test fails and says
/// what to install.
fn tool(name: &str) -> Command {
    let found = Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {name}"))
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        found,
        "{name} is not installed: the booklet tests read PDFs with poppler (Debian: apt-get install poppler-utils; .ci/run installs it)"
    );
    Command::new(name)
}

/// The kit of a fixture, made by `tilekit kit` (which writes its booklet too).
fn kit_of(fixture: &str, dir: &Path) -> PathBuf {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{fixture}.stl"));
    let out = dir.join(fixture);
    let run = crate::common::run_kit(&model, &out, &["--quiet"]);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out
}

fn checks_of(dir: &Path) -> KitReport {
    let report = crate::common::read_json(&dir.join("report.json"));
    serde_json::from_value(report["checks"].clone()).unwrap()
}

/// The booklet planned and drawn by the library, as the kit's stage does.
fn booklet_of(
    dir: &Path,
) -> (
    tilekit::blocks::Kit,
    KitReport,
    Booklet,
    BookletFigures,
    usize,
    usize,
) {
    let (kit, model, _) = folder::read_kit(dir).unwrap();
    let report = checks_of(dir);
    let plates: serde_json::Value = crate::common::read_json(&dir.join("plates/report.json"));
    let plate_count = plates["plates"].as_u64().unwrap() as usize;
    let types = tilekit::plate::kit_pieces(&kit);
    let printer = tilekit::printer::profile::load(
        "marlin-generic",
        &tilekit::printer::profile::default_dir(),
    )
    .unwrap();
    let plan = tilekit::plate::plan(&types, printer.build_volume, 5.0).unwrap();
    assert_eq!(plan.packing.plates, plate_count);
    let variants = tilekit::blocks::variants::variants(&kit, &model, 1, &mut |_| {})
        .unwrap()
        .variants;
    let passed_variants = variants.iter().filter(|v| v.checks.passed()).count();
    let input = BookInput {
        title: "test",
        kit: &kit,
        report: &report,
        plates: Some(&plan),
        gcode: vec![None; plate_count],
        printer: "test printer",
        clearance: kit.config.clearance,
        variants: &variants,
    };
    let font = instructions::pdf::find_font().expect("the booklet's font");
    let (booklet, _, figures) = instructions::booklet_pdf(&input, Paper::A4, &font).unwrap();
    drop(input);
    (kit, report, booklet, figures, plate_count, passed_variants)
}

fn pdf_pages(pdf: &Path) -> usize {
    let out = tool("pdfinfo").arg(pdf).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .find_map(|l| l.strip_prefix("Pages:"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no page count in {text}"))
}

fn pdf_text(pdf: &Path) -> String {
    let out = tool("pdftotext")
        .args(["-layout"])
        .arg(pdf)
        .arg("-")
        .output()
        .unwrap();
    assert!(out.status.success());
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Every page as grey pixels at `dpi`: (width, height, pixels).
fn pdf_pixels(pdf: &Path, dpi: u32, dir: &Path) -> Vec<(usize, usize, Vec<u8>)> {
    let prefix = dir.join("page");
    let out = tool("pdftoppm")
        .args(["-gray", "-r", &dpi.to_string()])
        .arg(pdf)
        .arg(&prefix)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "pgm"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            let bytes = std::fs::read(f).unwrap();
            // P5: "P5\n<w> <h>\n255\n" and the bytes.
            let mut fields = Vec::new();
            let mut at = 0;
            while fields.len() < 4 {
                while bytes[at].is_ascii_whitespace() {
                    at += 1;
                }
                let start = at;
                while !bytes[at].is_ascii_whitespace() {
                    at += 1;
                }
                fields.push(String::from_utf8_lossy(&bytes[start..at]).into_owned());
            }
            assert_eq!(fields[0], "P5");
            let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
            let pixels = bytes[at + 1..].to_vec();
            assert_eq!(pixels.len(), w * h);
            (w, h, pixels)
        })
        .collect()
}

/// The house fixture's booklet: 24 windows that go in sideways, on both faces.
#[test]
fn the_house_booklet_has_the_pages_text_and_steps_its_kit_calls_for() {
    let dir = tempfile::tempdir().unwrap();
    let kit_dir = kit_of("house", dir.path());
    let pdf = kit_dir.join("instructions.pdf");
    assert!(pdf.is_file(), "tilekit kit wrote no instructions.pdf");
    let (kit, report, booklet, figures, plates, variants) = booklet_of(&kit_dir);

    // Pages: cover + print sheets + parts pages + steps + variants (the house
    // repeats along x: one period shorter and one longer).
    let parts_pages = kit.types.len().div_ceil(instructions::TYPES_PER_PAGE);
    assert_eq!(variants, 2);
    let expected = 1 + plates + parts_pages + booklet.steps.len() + variants;
    assert_eq!(pdf_pages(&pdf), expected);
    assert_eq!(figures.pages, expected);
    assert_eq!(booklet.pages.len(), expected);

    // The text: every type label and count, every step.
    let text = pdf_text(&pdf);
    for t in &kit.types {
        assert!(text.contains(&t.name), "{} missing:\n{text}", t.name);
        assert!(
            text.contains(&format!("× {}", t.instances.len())),
            "count of {} missing:\n{text}",
            t.name
        );
    }
    let steps = booklet.steps.len();
    for k in 1..=steps {
        assert!(text.contains(&format!("Step {k} of {steps}")), "step {k}");
    }
    assert!(text.contains(&format!("{} printed parts", report.assembly_parts.len())));
    assert!(
        text.contains("Variant: one period shorter along x"),
        "{text}"
    );
    assert!(
        text.contains("Variant: one period longer along x"),
        "{text}"
    );

    // Steps: every printed part once, at most 8 a step, the counts per type add
    // up to the kit's, and every new part rests on the ground or an earlier step.
    let mut placed: Vec<usize> = booklet.steps.iter().flat_map(|s| s.parts.clone()).collect();
    placed.sort_unstable();
    assert_eq!(placed, (0..report.assembly_parts.len()).collect::<Vec<_>>());
    assert!(
        booklet
            .steps
            .iter()
            .all(|s| s.parts.len() <= instructions::MAX_PARTS_PER_STEP)
    );
    for (t, ty) in kit.types.iter().enumerate() {
        let in_steps: usize = booklet.step_counts.iter().map(|c| c[t]).sum();
        let parts = report
            .assembly_parts
            .iter()
            .filter(|p| kit.instances[p.instance].block_type == t)
            .count();
        assert_eq!(in_steps, parts, "{}", ty.name);
        assert!(parts >= ty.instances.len());
    }
    for (k, s) in booklet.steps.iter().enumerate() {
        assert!(
            s.supported.iter().all(|&b| b),
            "step {}: {:?}",
            k + 1,
            s.supported
        );
    }
    // The windows: 24 pieces of one type that go in sideways, each with an arrow,
    // and each shown in its step's picture although half are on the back.
    let windows = &kit.types[0];
    assert_eq!(windows.instances.len(), 24, "{}", windows.name);
    assert!(figures.arrows >= 24, "{} arrows", figures.arrows);
    for (k, shown) in figures.shown.iter().enumerate() {
        assert!(shown.iter().all(|&b| b), "step {}: {shown:?}", k + 1);
    }
    assert!(
        figures.cameras.iter().any(|c| c.len() == 2),
        "no step turned the house round: {:?}",
        figures.cameras
    );
    assert!(
        figures.min_dpi >= instructions::MIN_DPI,
        "{}",
        figures.min_dpi
    );

    // No page is blank: below its heading, every page has drawing on it.
    let pages = pdf_pixels(&pdf, 20, dir.path());
    assert_eq!(pages.len(), expected);
    for (k, (w, h, pixels)) in pages.iter().enumerate() {
        let below = &pixels[(h / 5) * w..];
        let inked = below.iter().filter(|&&g| g < 200).count();
        assert!(
            inked as f64 > 0.01 * below.len() as f64,
            "page {} is blank below its heading ({inked} dark pixels)",
            k + 1
        );
    }
}

/// What `tilekit instructions` refuses: a folder without a kit, a kit that failed
/// its checks, a file that exists (without --force), a place it cannot write; it
/// writes nothing then. On a kit it writes the PDF, on Letter paper when asked.
#[test]
fn instructions_refuse_what_is_not_a_passed_kit_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let kit_dir = kit_of("bridge", dir.path());
    let run = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_tilekit"))
            .arg("instructions")
            .args(args)
            .output()
            .unwrap()
    };
    let os = |s: &Path| s.as_os_str().to_owned();
    // A folder that is not a kit.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let out = run(&[os(&empty).as_os_str()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0));
    assert!(stderr.contains("not a kit folder"), "{stderr}");
    assert!(!empty.join("instructions.pdf").exists());
    // A kit that failed its checks.
    let failed = dir.path().join("failed");
    copy_dir(&kit_dir, &failed);
    let report_path = failed.join("report.json");
    let text = std::fs::read_to_string(&report_path).unwrap();
    std::fs::write(
        &report_path,
        text.replacen("\"passed\": true", "\"passed\": false", 1),
    )
    .unwrap();
    std::fs::remove_file(failed.join("instructions.pdf")).unwrap();
    let out = run(&[os(&failed).as_os_str()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0));
    assert!(stderr.contains("failed its checks"), "{stderr}");
    assert!(!failed.join("instructions.pdf").exists());
    // The kit's own booklet exists: not replaced without --force.
    let out = run(&[os(&kit_dir).as_os_str()]);
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    // A folder that does not exist.
    let nowhere = dir.path().join("no/such/dir/book.pdf");
    let out = run(&[
        os(&kit_dir).as_os_str(),
        "-o".as_ref(),
        os(&nowhere).as_os_str(),
    ]);
    assert_ne!(out.status.code(), Some(0));
    assert!(!nowhere.exists());
    // Letter paper: 612 × 792 pt.
    let letter = dir.path().join("letter.pdf");
    let out = run(&[
        os(&kit_dir).as_os_str(),
        "-o".as_ref(),
        os(&letter).as_os_str(),
        "--paper".as_ref(),
        "letter".as_ref(),
        "-q".as_ref(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info = tool("pdfinfo").arg(&letter).output().unwrap();
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(info.contains("612 x 792"), "{info}");
    assert_eq!(
        pdf_pages(&letter),
        pdf_pages(&kit_dir.join("instructions.pdf"))
    );

    // One variant's booklet: its own counts, no variant pages; an unknown name is
    // refused with the names there are.
    let (kit, model, _) = folder::read_kit(&kit_dir).unwrap();
    let variants = tilekit::blocks::variants::variants(&kit, &model, 2, &mut |_| {})
        .unwrap()
        .variants;
    let longer = variants
        .iter()
        .find(|v| v.name == "pair0-longer-1")
        .expect("the bridge lengthens along its pair");
    let book = dir.path().join("longer.pdf");
    let out = run(&[
        os(&kit_dir).as_os_str(),
        "-o".as_ref(),
        os(&book).as_os_str(),
        "--variant".as_ref(),
        "pair0-longer-1".as_ref(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = pdf_text(&book);
    assert!(text.contains("pair0-longer-1"), "{text}");
    assert!(!text.contains("Variant:"), "{text}");
    for c in &longer.counts {
        if c.variant > 0 {
            assert!(
                text.contains(&format!("× {}", c.variant)),
                "{} × {}:\n{text}",
                c.name,
                c.variant
            );
        }
    }
    let pieces: usize = longer.counts.iter().map(|c| c.variant).sum();
    assert!(text.contains(&format!("{pieces} pieces")), "{text}");
    let out = run(&[
        os(&kit_dir).as_os_str(),
        "-o".as_ref(),
        os(&dir.path().join("none.pdf")).as_os_str(),
        "--variant".as_ref(),
        "pair9-longer-1".as_ref(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0));
    assert!(stderr.contains("pair0-longer-1"), "{stderr}");
    assert!(!dir.path().join("none.pdf").exists());
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}
