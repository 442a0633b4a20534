//! The assembly booklet (`src/instructions`, issue 17): the castle's and the
//! house's kits, made once as `tilekit kit` makes them (not timed: the search with
//! the printability term, `pipeline::cut_and_check` with the growth rounds), then
//! per fixture, median of 3 runs, in ms: planning the booklet (the parts split
//! into bodies, the steps and their support tests), the variants it shows
//! (`blocks::variants`, one period either way), the build plates, and drawing and
//! writing the PDF (every picture and the document), with the pages, the PDF's
//! size and the least picture resolution. Prints a markdown table.
//! Run: `cargo bench --bench instructions`.

use std::path::Path;
use std::time::Instant;

use tilekit::blocks::BlockConfig;
use tilekit::check::CheckConfig;
use tilekit::grammar::GrammarConfig;
use tilekit::instructions::{self, BookInput, Paper};
use tilekit::printer::profile;
use tilekit::{mesh, pipeline};

const FIXTURES: [&str; 2] = ["castle", "house"];
const RUNS: usize = 3;

struct Quiet;

impl pipeline::KitRounds for Quiet {
    fn begin(&mut self, _: &'static str) {}
    fn step(&mut self, _: &str, _: usize, _: usize) {}
    fn end(&mut self, _: &'static str, _: &str) {}
    fn again(&mut self, _: &str) {}
}

/// Median wall time of `RUNS` calls of `f`, ms, and the last result.
fn median_ms<T>(mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::with_capacity(RUNS);
    let mut last = None;
    for _ in 0..RUNS {
        let started = Instant::now();
        last = Some(f());
        times.push(started.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    (times[RUNS / 2], last.expect("at least one run"))
}

fn main() {
    let printer = profile::load("marlin-generic", &profile::default_dir()).expect("profile");
    let font = instructions::pdf::find_font().expect("the booklet's font (fonts-dejavu-core)");
    println!(
        "| fixture | printed parts | steps | pages | plan | variants | plates | draw + write | whole booklet | PDF | least dpi |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for name in FIXTURES {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
        let model = mesh::load_model(&path, &Default::default()).expect("fixture loads");
        let analysis = pipeline::analyze(&model, model.tolerances.radius).expect("analysis");
        let graph = analysis.tiling.graph;
        let mut config = GrammarConfig::default();
        config.cost.alpha_p = 1.0;
        config.cost.min_material = printer.print_rule().min_volume;
        let material = pipeline::tile_material(&model, &graph);
        let (cuts, grammar) = pipeline::simplify_with_progress(
            &model,
            &analysis.features,
            &graph,
            config,
            Some(&material),
            &mut tilekit::progress::ignore,
            &|_| {},
        )
        .expect("grammar");
        let matcher = pipeline::surface_matcher(&model, &analysis.features, &graph);
        let grower = pipeline::simplifier_for(
            &graph,
            &cuts,
            &matcher,
            grammar.config.clone(),
            Some(&material),
        )
        .expect("simplifier");
        let input = tilekit::blocks::KitInput {
            mesh: &model.mesh,
            features: &analysis.features,
            graph: &graph,
            cuts: &cuts,
            simplified: &grammar.best,
        };
        let block_config = BlockConfig {
            print_rule: Some(printer.print_rule()),
            clearance: printer.clearance,
            ..BlockConfig::default()
        };
        let check = CheckConfig::for_printer(printer.nozzle_diameter, printer.build_volume)
            .with_rule(printer.print_rule());
        let checked =
            pipeline::cut_and_check(&input, &block_config, &check, Some(&grower), &mut Quiet)
                .expect("kit");
        assert!(
            checked.report.passed(),
            "{name}: {:?}",
            checked.report.failures
        );
        let (kit, report) = (checked.kit, checked.report);

        let started = Instant::now();
        let (variants_ms, variants) = median_ms(|| {
            tilekit::blocks::variants::variants(&kit, &model.mesh, 1, &mut |_| {})
                .expect("variants")
                .variants
        });
        let types = tilekit::plate::kit_pieces(&kit);
        let (plates_ms, plan) =
            median_ms(|| tilekit::plate::plan(&types, printer.build_volume, 5.0).expect("plates"));
        let book = BookInput {
            title: name,
            kit: &kit,
            report: &report,
            plates: Some(&plan),
            gcode: vec![None; plan.packing.plates],
            printer: &printer.name,
            clearance: kit.config.clearance,
            variants: &variants,
        };
        let (plan_ms, booklet) = median_ms(|| instructions::plan(&book).expect("plan"));
        let (draw_ms, (bytes, figures)) = median_ms(|| {
            instructions::write_pdf(
                &book,
                &booklet,
                Paper::A4,
                &font,
                &mut tilekit::progress::ignore,
            )
            .expect("pdf")
        });
        let whole = started.elapsed().as_secs_f64() * 1e3 / RUNS as f64;
        println!(
            "| {name} | {} | {} | {} | {plan_ms:.0} ms | {variants_ms:.0} ms | {plates_ms:.0} ms | {draw_ms:.0} ms | {whole:.0} ms | {:.1} MB | {:.0} |",
            report.assembly_parts.len(),
            booklet.steps.len(),
            figures.pages,
            bytes.len() as f64 / 1e6,
            figures.min_dpi
        );
    }
}
