//! Grammar simplification figures for docs/results.md and docs/performance.md:
//! a Table-1 row per fixture, greedy vs random vs anneal (median cost and time over
//! five seeds), and α_R sweeps (Fig. 19 style) on the castle and the house.
//! Run: `cargo bench --bench simplify`.

use std::path::Path;
use std::time::Instant;

use tilekit::cuts::{self, CutConfig, GlobalCuts};
use tilekit::grammar::{
    ApproxTolerances, Grammar, GrammarConfig, Operations, SearchKind, Simplifier, SurfaceMatcher,
};
use tilekit::mesh::Model;
use tilekit::{mesh, pipeline};

const FIXTURES: [&str; 7] = [
    "fence",
    "tower",
    "bridge",
    "house",
    "window-wall",
    "window-wall-flawed",
    "castle",
];

/// One fixture analysed at one radius, with its cuts.
struct Prepared {
    model: Model,
    analysis: pipeline::Analysis,
    cuts: GlobalCuts,
    cut_seconds: f64,
    radius: f64,
}

fn prepare(name: &str, radius_rel: Option<f64>) -> Prepared {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
    let model = mesh::load_model(&path, &Default::default()).expect("fixture");
    let radius = radius_rel.map_or(model.tolerances.radius, |f| f * model.tolerances.diagonal);
    let analysis = pipeline::analyze(&model, radius).expect("analysis");
    let started = Instant::now();
    let cuts = cuts::find_cuts(
        &model.mesh,
        &analysis.features,
        &analysis.tiling.graph,
        &model.tolerances,
        &CutConfig::with_radius(radius),
    );
    Prepared {
        cut_seconds: started.elapsed().as_secs_f64(),
        model,
        analysis,
        cuts,
        radius,
    }
}

struct Run<'a> {
    p: &'a Prepared,
    matcher: SurfaceMatcher<'a>,
}

impl<'a> Run<'a> {
    fn new(p: &'a Prepared) -> Run<'a> {
        let matcher = SurfaceMatcher::new(
            &p.model.mesh,
            &p.analysis.features,
            p.radius,
            ApproxTolerances::for_diagonal(p.model.tolerances.diagonal),
        );
        Run { p, matcher }
    }

    fn simplify(
        &self,
        search: SearchKind,
        seed: u64,
        operations: Operations,
        alpha_r: f64,
        alpha_sa: f64,
    ) -> (Grammar, f64) {
        let mut config = GrammarConfig {
            search,
            seed,
            operations,
            ..Default::default()
        };
        config.cost.alpha_r = alpha_r;
        config.cost.alpha_sa = alpha_sa;
        let started = Instant::now();
        let g = Simplifier::new(
            &self.p.analysis.tiling.graph,
            &self.p.cuts,
            Some(&self.matcher),
            config,
        )
        .expect("simplifier")
        .run();
        (g, started.elapsed().as_secs_f64())
    }

    /// Rows of an α_R sweep without the α_SA floor, under which C_R sits on the
    /// fixtures (their rigid tiles are small next to their walls).
    fn sweep(&self, operations: Operations, label: &str, out: &mut Vec<String>) {
        for alpha_r in [64.0, 16.0, 4.0, 1.0, 0.25] {
            let (g, _) = self.simplify(SearchKind::Anneal, 1, operations, alpha_r, 0.0);
            let b = &g.best.summary;
            out.push(format!(
                "| {label} | {alpha_r:.2} | {:.3} | {:.3} | {:.3} | {} | {} |",
                b.cost.redundancy, b.cost.complexity, b.cost.total, b.rigid_pieces, b.rigid_types
            ));
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let unsafe_ops = Operations {
        merge_same_type: true,
        collapse_cycles: true,
        collapse_lines: true,
        collapse_spans: 0.0,
        ..Default::default()
    };
    let mut table1 = Vec::new();
    let mut searches = Vec::new();
    let mut sweep = Vec::new();
    for name in FIXTURES {
        let prepared = prepare(name, None);
        let run = Run::new(&prepared);
        for (ops_name, ops) in [("safe", Operations::default()), ("unsafe", unsafe_ops)] {
            let (g, seconds) = run.simplify(SearchKind::Anneal, 1, ops, 1.0, 0.05);
            let (i, b) = (&g.initial.summary, &g.best.summary);
            table1.push(format!(
                "| {name} | {ops_name} | {} | {} | {:.1}× | {} | {} | {:.1}× | {:.2} | {:.2} | {:.1}× | {:.3}/{:.3}/{:.3}/{:.0} | {} → {} | {:.3} s |",
                i.rigid_pieces,
                b.rigid_pieces,
                i.rigid_pieces as f64 / b.rigid_pieces.max(1) as f64,
                i.rigid_types,
                b.rigid_types,
                i.rigid_types as f64 / b.rigid_types.max(1) as f64,
                i.cost.total,
                b.cost.total,
                i.cost.total / b.cost.total,
                b.cost.redundancy,
                b.cost.complexity,
                b.cost.overlap,
                b.cost.cuts,
                i.n_cuts,
                b.n_cuts,
                seconds + prepared.cut_seconds,
            ));
            let mut row = format!("| {name} | {ops_name} |");
            let mut random_costs = Vec::new();
            let mut to_match = Vec::new();
            for search in [SearchKind::Greedy, SearchKind::Random, SearchKind::Anneal] {
                let (costs, times): (Vec<f64>, Vec<f64>) = (1..=5)
                    .map(|seed| {
                        let (g, s) = run.simplify(search, seed, ops, 1.0, 0.05);
                        if search == SearchKind::Random {
                            random_costs.push(g.best.summary.cost.total);
                        }
                        if search == SearchKind::Anneal {
                            // How soon anneal was as good as random with the same seed.
                            let target = random_costs[seed as usize - 1] + 1e-12;
                            to_match.push(
                                g.search
                                    .trajectory
                                    .iter()
                                    .find(|&&(_, c)| c <= target)
                                    .map_or(f64::INFINITY, |&(t, _)| t),
                            );
                        }
                        (g.best.summary.cost.total, s)
                    })
                    .unzip();
                row.push_str(&format!(" {:.3} | {:.3} s |", median(costs), median(times)));
            }
            row.push_str(&format!(" {:.3} s |", median(to_match)));
            searches.push(row);
        }
        if name == "castle" {
            run.sweep(unsafe_ops, "castle, r = 2 %", &mut sweep);
        }
        if name == "house" {
            // At the default r the house's window corners meet only through
            // stretches; at r = 4 % they are rigid neighbours and can merge.
            let wider = prepare(name, Some(0.04));
            Run::new(&wider).sweep(unsafe_ops, "house, r = 4 %", &mut sweep);
        }
        eprintln!("{name} done");
    }
    println!("## Table 1 (anneal, seed 1)\n");
    println!(
        "| fixture | operations | rigid pieces init | opt | red. | rigid types init | opt | red. | cost init | opt | red. | C_R/C_C/C_O/C_GC opt | n_cuts | time (cuts + search) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &table1 {
        println!("{r}");
    }
    println!("\n## Searches (median over seeds 1–5)\n");
    println!(
        "| fixture | operations | greedy cost | time | random cost | time | anneal cost | time | anneal at random's cost after |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in &searches {
        println!("{r}");
    }
    println!("\n## α_R sweep (unsafe operations, α_SA = 0, anneal, seed 1)\n");
    println!("| model | α_R | C_R | C_C | cost | rigid pieces | rigid types |");
    println!("|---|---|---|---|---|---|---|");
    for r in &sweep {
        println!("{r}");
    }
}
