//! Benchmark: the whole pipeline on the real models of the architectural corpus
//! (`../shared/corpus/*.stl`, relative to the crate root; see its README). Issue 13.
//!
//! Run with `cargo bench --bench corpus`. It prints Markdown tables for
//! docs/results.md ("Real models") and docs/performance.md ("Search speed-up on
//! real graphs"). In parts: `cargo bench --bench corpus -- --models fence-picket,castle`
//! (names or parts of names), `-- --skip-kit`, `-- --skip-old`, `-- --skip-search` (no
//! simplify runs, new or old), `-- --kit-timeout 600`.
//!
//! Every step runs the release binary as a child process (its own process group,
//! killed after a timeout) under GNU time, whose `%M` is the step's peak memory:
//!
//! - `tilekit inspect MODEL --json`: triangles and the load notes (slivers removed);
//! - `tilekit analyze MODEL -o tiles.json`: corners, rigid tiles and types, connection
//!   classes, the stage times (features + symmetry + tiles);
//! - `tilekit simplify tiles.json --model MODEL --search anneal|random -o g.json`
//!   (default time limit 60 s): evaluations, seconds, whether the limit stopped it;
//! - `tilekit kit MODEL -o DIR --quiet` (timeout 600 s, "> 600 s" when hit): the
//!   stage times, peak memory and the checks of `DIR/report.json`.
//!
//! The binary is `target/release/tilekit` under the crate root (benches do not get
//! `CARGO_BIN_EXE_*`); the bench first runs `cargo build --release --bin tilekit`,
//! which does nothing when it is up to date (if that build fails, an existing binary
//! is used with a warning).
//!
//! Speed-up against the old search: the search was rewritten in 3e522ee (incremental
//! state); the code before it is 19fcc3d. Both run on the same tile graph (made by the
//! new binary) in the same run. The old binary is set up once, if absent:
//!
//! ```text
//! git worktree add /tmp/tilekit-old 19fcc3d
//! cp -a target /tmp/tilekit-old-target      # only if absent: saves ~4 min of building
//! cargo build --release --bin tilekit --manifest-path /tmp/tilekit-old/Cargo.toml \
//!     --target-dir /tmp/tilekit-old-target
//! ```
//!
//! The old binary has no `--time-limit`: `OLD simplify tiles.json --model MODEL`
//! (anneal, its default) runs under a 120 s timeout ("> 120 s") and its printed
//! `search … N evaluations, T s` line is read. The old loader refuses models with
//! slivers, so when it refuses the corpus file it gets the mesh as the new loader
//! cleaned it (written to OBJ, which keeps f64 coordinates); if it refuses that
//! too, the row says "old loader refuses the model".

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use tilekit::mesh::{LoadOptions, io, load_model};

const MODELS: &[&str] = &[
    "castle-hex-fortress",
    "castle-keep-turrets",
    "tower-hex-keep-upper",
    "fence-picket",
    "fence-brick-base",
    "building-greek-temple",
    "building-warehouse",
    "building-tudor-house-body",
    "roof-pyramid-shingle",
    "bridge-baybridge-tower",
];

const OLD_COMMIT: &str = "19fcc3d";
const OLD_WORKTREE: &str = "/tmp/tilekit-old";
const OLD_TARGET: &str = "/tmp/tilekit-old-target";
const OLD_TIMEOUT: Duration = Duration::from_secs(120);
const STEP_TIMEOUT: Duration = Duration::from_secs(900);

/// One finished (or killed) child process.
struct Run {
    /// Exit code; `None` when it was killed (timeout) or died of a signal.
    code: Option<i32>,
    timed_out: bool,
    seconds: f64,
    peak_mib: f64,
    stdout: String,
    stderr: String,
}

impl Run {
    fn ok(&self) -> bool {
        self.code == Some(0)
    }

    /// The first line of stderr that says what went wrong.
    fn reason(&self) -> String {
        if self.timed_out {
            return format!("timed out after {:.0} s", self.seconds);
        }
        let text = self.stderr.trim();
        let line = text
            .lines()
            .find(|l| l.starts_with("error"))
            .or_else(|| text.lines().next())
            .unwrap_or("");
        format!("exit {:?}: {line}", self.code)
    }
}

/// Run `cmd` with stdout and stderr to files in `dir`, killing it (its whole process
/// group) after `timeout`. Peak memory comes from GNU time (`/usr/bin/time -f %M`):
/// the child's own `ru_maxrss` would also count this bench's resident set at the
/// fork. Without GNU time it falls back to that (an upper bound). The child is reaped
/// by `wait4`, not by `Child::wait`.
#[allow(clippy::zombie_processes)]
fn run(cmd: Command, dir: &Path, tag: &str, timeout: Duration) -> Run {
    let out_path = dir.join(format!("{tag}.stdout"));
    let err_path = dir.join(format!("{tag}.stderr"));
    let peak_path = dir.join(format!("{tag}.peak"));
    let gnu_time = Path::new("/usr/bin/time");
    let mut cmd = if gnu_time.exists() {
        let mut wrapped = Command::new(gnu_time);
        wrapped
            .args(["-f", "%M", "-o"])
            .arg(&peak_path)
            .arg(cmd.get_program())
            .args(cmd.get_args());
        wrapped
    } else {
        cmd
    };
    cmd.stdin(Stdio::null())
        .stdout(File::create(&out_path).expect("stdout file"))
        .stderr(File::create(&err_path).expect("stderr file"))
        .process_group(0);
    let start = Instant::now();
    let child = cmd
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: wait4 only writes into the status and rusage we pass.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let mut timed_out = false;
    loop {
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        assert!(r == 0, "wait4 failed for {tag}");
        if !timed_out && start.elapsed() > timeout {
            timed_out = true;
            // SAFETY: the child leads its own process group (not yet reaped, so the
            // group is still its own); this also ends the tilekit under GNU time.
            unsafe { libc::kill(-pid, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let seconds = start.elapsed().as_secs_f64();
    let code = if libc::WIFEXITED(status) {
        Some(libc::WEXITSTATUS(status))
    } else {
        None
    };
    let peak_kib = std::fs::read_to_string(&peak_path)
        .ok()
        .and_then(|t| t.lines().last().and_then(|l| l.trim().parse::<f64>().ok()))
        .unwrap_or(usage.ru_maxrss as f64);
    Run {
        code: if timed_out { None } else { code },
        timed_out,
        seconds,
        peak_mib: peak_kib / 1024.0,
        stdout: std::fs::read_to_string(&out_path).unwrap_or_default(),
        stderr: std::fs::read_to_string(&err_path).unwrap_or_default(),
    }
}

/// `cargo build --release --bin tilekit` for `manifest` into `target_dir`.
fn cargo_build(manifest: &Path, target_dir: &Path) -> bool {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    eprintln!(
        "building {} (cargo build --release --bin tilekit)…",
        manifest.display()
    );
    Command::new(cargo)
        .args(["build", "--release", "--bin", "tilekit", "--manifest-path"])
        .arg(manifest)
        .arg("--target-dir")
        .arg(target_dir)
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// The current release binary.
fn new_binary(root: &Path) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let bin = target.join("release/tilekit");
    if !cargo_build(&root.join("Cargo.toml"), &target) {
        assert!(
            bin.exists(),
            "`cargo build --release --bin tilekit` failed and there is no {}",
            bin.display()
        );
        eprintln!(
            "warning: the build failed; using the existing {}",
            bin.display()
        );
    }
    bin
}

/// The binary of the old search (19fcc3d), set up once.
fn old_binary(root: &Path) -> Option<PathBuf> {
    let bin = Path::new(OLD_TARGET).join("release/tilekit");
    if bin.exists() {
        return Some(bin);
    }
    let worktree = Path::new(OLD_WORKTREE);
    if !worktree.exists() {
        let ok = Command::new("git")
            .arg("-C")
            .arg(root)
            .args(["worktree", "add", OLD_WORKTREE, OLD_COMMIT])
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("warning: cannot add the worktree {OLD_WORKTREE}; no old search");
            return None;
        }
    }
    if !Path::new(OLD_TARGET).exists() {
        let _ = Command::new("cp")
            .arg("-a")
            .arg(root.join("target"))
            .arg(OLD_TARGET)
            .status();
    }
    if cargo_build(&worktree.join("Cargo.toml"), Path::new(OLD_TARGET)) && bin.exists() {
        Some(bin)
    } else {
        eprintln!("warning: cannot build the old binary; no old search");
        None
    }
}

/// The number after the last `label` in `line`-like text, e.g. `"313 corners"`.
fn number_before(text: &str, label: &str) -> Option<f64> {
    let at = text.find(label)?;
    text[..at].split_whitespace().last()?.parse().ok()
}

/// The line of `stdout` that starts (after spaces) with `key`, without it.
fn field<'a>(stdout: &'a str, key: &str) -> Option<&'a str> {
    stdout
        .lines()
        .find_map(|l| l.trim_start().strip_prefix(key))
        .map(str::trim)
}

#[derive(Default)]
struct Analysis {
    corners: Option<u64>,
    rigid_tiles: Option<u64>,
    rigid_types: Option<u64>,
    classes: Option<u64>,
    /// features + symmetry + tiles, seconds.
    seconds: Option<f64>,
}

fn parse_analyze(stdout: &str) -> Analysis {
    let mut a = Analysis::default();
    if let Some(f) = field(stdout, "features:") {
        a.corners = number_before(f, "corners").map(|x| x as u64);
    }
    if let Some(f) = field(stdout, "rigid tiles:") {
        let mut words = f.split_whitespace();
        a.rigid_tiles = words.next().and_then(|w| w.parse().ok());
        a.rigid_types = number_before(f, "types").map(|x| x as u64);
    }
    if let Some(f) = field(stdout, "edges:") {
        a.classes = number_before(f, "connection classes").map(|x| x as u64);
    }
    if let Some(f) = field(stdout, "time:") {
        let mut total = 0.0;
        for part in f.split(", ") {
            let words: Vec<&str> = part.split_whitespace().collect();
            if let [stage, value, "ms"] = words[..]
                && ["features", "symmetry", "tiles"].contains(&stage)
            {
                total += value.parse::<f64>().unwrap_or(0.0) / 1e3;
            }
        }
        a.seconds = Some(total);
    }
    a
}

/// `search … N evaluations, T s` from `simplify`'s table.
fn parse_search_line(stdout: &str) -> Option<(u64, f64)> {
    let line = field(stdout, "search")?;
    let evaluations = number_before(line, "evaluations")? as u64;
    let seconds = line
        .rsplit(", ")
        .next()?
        .trim_end_matches(" s")
        .parse()
        .ok()?;
    Some((evaluations, seconds))
}

struct Search {
    text: String,
    seconds: Option<f64>,
    evaluations: u64,
    peak_mib: f64,
}

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

fn simplify_new(bin: &Path, model: &Path, tiles: &Path, dir: &Path, search: &str) -> Search {
    let out = dir.join(format!("grammar-{search}.json"));
    let mut cmd = Command::new(bin);
    cmd.arg("simplify")
        .arg(tiles)
        .arg("--model")
        .arg(model)
        .args(["--search", search, "-o"])
        .arg(&out);
    let r = run(cmd, dir, &format!("simplify-{search}"), STEP_TIMEOUT);
    if !r.ok() {
        return Search {
            text: format!("failed ({})", r.reason()),
            seconds: None,
            evaluations: 0,
            peak_mib: r.peak_mib,
        };
    }
    let json = read_json(&out).unwrap_or(Value::Null);
    let s = &json["grammar"]["search"];
    let evaluations = s["evaluations"].as_u64().unwrap_or(0);
    let seconds = s["seconds"].as_f64().unwrap_or(f64::NAN);
    let limit = if s["timed_out"].as_bool() == Some(true) {
        " (time limit)"
    } else {
        ""
    };
    Search {
        text: format!("{seconds:.2} s / {evaluations}{limit}"),
        seconds: Some(seconds),
        evaluations,
        peak_mib: r.peak_mib,
    }
}

/// The old search on the new tile graph: `(old, "old s / evaluations")`.
fn simplify_old(
    old: &Path,
    model: &Path,
    tiles: &Path,
    dir: &Path,
) -> (Option<(f64, u64)>, String) {
    let attempt = |model: &Path, tag: &str| {
        let mut cmd = Command::new(old);
        cmd.arg("simplify")
            .arg(tiles)
            .arg("--model")
            .arg(model)
            .arg("-o")
            .arg(dir.join(format!("{tag}.json")));
        run(cmd, dir, tag, OLD_TIMEOUT)
    };
    let mut r = attempt(model, "old-simplify");
    let mut copy = "";
    if !r.ok() && !r.timed_out && r.stderr.contains("cannot load") {
        // The old loader refuses slivers: give it the mesh as the new loader cleaned it.
        let cleaned = dir.join("cleaned.obj");
        let written = load_model(model, &LoadOptions::default())
            .ok()
            .is_some_and(|m| io::write_file(&cleaned, &m.mesh).is_ok());
        if !written {
            return (None, "old loader refuses the model".to_owned());
        }
        r = attempt(&cleaned, "old-simplify-cleaned");
        if !r.ok() && !r.timed_out && r.stderr.contains("cannot load") {
            return (None, "old loader refuses the model".to_owned());
        }
        copy = " ‡";
    }
    if r.timed_out {
        return (None, format!("> {} s{copy}", OLD_TIMEOUT.as_secs()));
    }
    match parse_search_line(&r.stdout) {
        Some((evaluations, seconds)) if r.ok() => (
            Some((seconds, evaluations)),
            format!("{seconds:.2} s / {evaluations}{copy}"),
        ),
        _ => (None, format!("failed ({}){copy}", r.reason())),
    }
}

struct Kit {
    /// Stage times, e.g. "0.01 / 0.34 / 1.97 / 57.2 (3×) / 7.84 (3×) / 0.11".
    stages: String,
    peak_mib: f64,
    checks: String,
    failures: Vec<String>,
}

fn kit(bin: &Path, model: &Path, dir: &Path, timeout: Duration) -> Kit {
    let out = dir.join("kit");
    let mut cmd = Command::new(bin);
    // A kit whose checks fail is written only with --keep-failed, into DIR-failed.
    cmd.arg("kit")
        .arg(model)
        .arg("-o")
        .arg(&out)
        .arg("--quiet")
        .arg("--keep-failed");
    let r = run(cmd, dir, "kit", timeout);
    let failed_out = dir.join("kit-failed");
    if r.timed_out {
        return Kit {
            stages: format!("> {} s", timeout.as_secs()),
            peak_mib: r.peak_mib,
            checks: "not finished".to_owned(),
            failures: vec![],
        };
    }
    let Some(report) =
        read_json(&out.join("report.json")).or_else(|| read_json(&failed_out.join("report.json")))
    else {
        return Kit {
            stages: "—".to_owned(),
            peak_mib: r.peak_mib,
            checks: format!("no report ({})", r.reason()),
            failures: vec![r.reason()],
        };
    };
    // The blocks and check stages run once per round of the kit stage: summed per
    // stage, in order, with the rounds counted.
    let mut summed: Vec<(String, f64, usize)> = Vec::new();
    for stage in report["stages"].as_array().into_iter().flatten() {
        let name = stage["stage"].as_str().unwrap_or("?").to_owned();
        let seconds = stage["seconds"].as_f64().unwrap_or(f64::NAN);
        match summed.iter_mut().find(|(n, _, _)| *n == name) {
            Some((_, sum, rounds)) => {
                *sum += seconds;
                *rounds += 1;
            }
            None => summed.push((name, seconds, 1)),
        }
    }
    let stages: Vec<String> = summed
        .iter()
        .map(|(_, seconds, rounds)| {
            if *rounds > 1 {
                format!("{seconds:.2} ({rounds}×)")
            } else {
                format!("{seconds:.2}")
            }
        })
        .collect();
    let total: f64 = report["stages"]
        .as_array()
        .map(|a| a.iter().filter_map(|s| s["seconds"].as_f64()).sum())
        .unwrap_or(f64::NAN);
    let failures: Vec<String> = report["checks"]["failures"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|f| f.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    let checks = match report["passed"].as_bool() {
        Some(true) => "passed".to_owned(),
        Some(false) => {
            format!("failed: {}", failures.first().cloned().unwrap_or_default())
                + &if failures.len() > 1 {
                    format!(" (+{} more)", failures.len() - 1)
                } else {
                    String::new()
                }
        }
        None => "?".to_owned(),
    };
    Kit {
        stages: format!("{} = {total:.1} s", stages.join(" / ")),
        peak_mib: r.peak_mib,
        checks,
        failures,
    }
}

fn opt<T: std::fmt::Display>(x: Option<T>) -> String {
    x.map_or("—".to_owned(), |x| x.to_string())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let skip_kit = args.iter().any(|a| a == "--skip-kit");
    let skip_search = args.iter().any(|a| a == "--skip-search");
    let skip_old = skip_search || args.iter().any(|a| a == "--skip-old");
    let kit_timeout = Duration::from_secs(
        value("--kit-timeout")
            .map(|s| s.parse().expect("--kit-timeout SECONDS"))
            .unwrap_or(600),
    );
    let wanted: Option<Vec<String>> =
        value("--models").map(|s| s.split(',').map(str::to_owned).collect());

    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let corpus = root.join("../shared/corpus");
    assert!(
        corpus.is_dir(),
        "the corpus folder {} is missing: this bench needs the 10 models of \
         /work/shared/corpus (see its README) at ../shared/corpus relative to the crate root",
        corpus.display()
    );
    let models: Vec<&str> = MODELS
        .iter()
        .copied()
        .filter(|m| {
            wanted
                .as_ref()
                .is_none_or(|w| w.iter().any(|p| m.contains(p.as_str())))
        })
        .collect();
    assert!(!models.is_empty(), "--models matches no corpus model");
    for m in &models {
        let path = corpus.join(format!("{m}.stl"));
        assert!(path.is_file(), "corpus model {} is missing", path.display());
    }

    let bin = new_binary(&root);
    let old = if skip_old { None } else { old_binary(&root) };
    let commit = Command::new("git")
        .arg("-C")
        .arg(&root)
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .unwrap_or_default();
    eprintln!("tilekit at {commit}, {} model(s)", models.len());

    let work = tempfile::tempdir().expect("temp dir");
    let mut rows = Vec::new();
    let mut speed = Vec::new();
    let mut reasons = Vec::new();
    for name in &models {
        let model = corpus.join(format!("{name}.stl"));
        let dir = work.path().join(name);
        std::fs::create_dir_all(&dir).expect("model dir");
        eprintln!("{name}: inspect, analyze");

        let mut cmd = Command::new(&bin);
        cmd.arg("inspect").arg(&model).arg("--json");
        let inspect = run(cmd, &dir, "inspect", STEP_TIMEOUT);
        let info: Value = serde_json::from_str(&inspect.stdout).unwrap_or(Value::Null);
        let triangles = info["triangles"].as_u64();
        let notes: Vec<String> = info["notes"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|n| n.as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default();
        let slivers = notes
            .iter()
            .find_map(|n| n.strip_prefix("removed ").and_then(|r| r.split(' ').next()))
            .unwrap_or("0")
            .to_owned();
        for n in &notes {
            reasons.push(format!("{name} (load note): {n}"));
        }

        let tiles = dir.join("tiles.json");
        let mut cmd = Command::new(&bin);
        cmd.arg("analyze").arg(&model).arg("-o").arg(&tiles);
        let analyze = run(cmd, &dir, "analyze", STEP_TIMEOUT);
        let a = parse_analyze(&analyze.stdout);
        if !analyze.ok() {
            reasons.push(format!("{name}: analyze {}", analyze.reason()));
        }
        let mut peak = inspect.peak_mib.max(analyze.peak_mib);

        let (anneal, random, old_text, speedup) = if analyze.ok() && !skip_search {
            eprintln!("{name}: simplify (anneal, random)");
            let anneal = simplify_new(&bin, &model, &tiles, &dir, "anneal");
            let random = simplify_new(&bin, &model, &tiles, &dir, "random");
            peak = peak.max(anneal.peak_mib).max(random.peak_mib);
            let (old_seconds, old_text) = match &old {
                Some(old) => {
                    eprintln!("{name}: old simplify");
                    simplify_old(old, &model, &tiles, &dir)
                }
                None => (None, "not run".to_owned()),
            };
            // Wall-clock speed-up, and per evaluation (the two searches stop after
            // different numbers of evaluations).
            let speedup = match (old_seconds, anneal.seconds) {
                (Some((o, oe)), Some(n)) if n > 0.0 && oe > 0 && anneal.evaluations > 0 => {
                    let (po, pn) = (o / oe as f64, n / anneal.evaluations as f64);
                    format!(
                        "{:.1}× | {:.3} → {:.3} ms, {:.1}×",
                        o / n,
                        po * 1e3,
                        pn * 1e3,
                        po / pn
                    )
                }
                (None, Some(n)) if old_text.starts_with('>') => {
                    format!("> {:.0}× | —", OLD_TIMEOUT.as_secs_f64() / n)
                }
                _ => "— | —".to_owned(),
            };
            (anneal.text, random.text, old_text, speedup)
        } else {
            let no = "—".to_owned();
            (no.clone(), no.clone(), no, "— | —".to_owned())
        };

        let (stages, checks) = if skip_kit {
            ("skipped".to_owned(), "skipped".to_owned())
        } else {
            eprintln!("{name}: kit");
            let k = kit(&bin, &model, &dir, kit_timeout);
            peak = peak.max(k.peak_mib);
            for f in &k.failures {
                reasons.push(format!("{name}: {f}"));
            }
            (k.stages, k.checks)
        };

        let rigid = match (a.rigid_tiles, a.rigid_types) {
            (Some(t), Some(n)) => format!("{t} / {n}"),
            _ => "—".to_owned(),
        };
        let row = format!(
            "| {name} | {} | {slivers} | {} | {rigid} | {} | {} | {anneal} | {random} | {stages} | {peak:.0} | {checks} |",
            opt(triangles),
            opt(a.corners),
            opt(a.classes),
            a.seconds.map_or("—".to_owned(), |s| format!("{s:.2} s")),
        );
        println!("{row}");
        rows.push(row);
        speed.push(format!("| {name} | {old_text} | {anneal} | {speedup} |"));
    }

    println!("\n## Real models (tilekit {commit})\n");
    println!(
        "| model | triangles | slivers removed | corners | rigid tiles / types | connection classes \
         | analysis | simplify anneal (s / evaluations) | simplify random (s / evaluations) \
         | kit stages (load / analysis / simplify / blocks / check / plates, s; rounds) | peak MiB | checks |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!("{r}");
    }
    println!("\n## Search speed-up on real graphs\n");
    println!(
        "| model | old search (19fcc3d), s / evaluations | new search (anneal), s / evaluations \
         | speed-up | time per evaluation, old → new |"
    );
    println!("|---|---|---|---|---|");
    for r in &speed {
        println!("{r}");
    }
    println!(
        "\n‡ the old loader refused the corpus file; it got the mesh as the new loader cleaned it."
    );
    println!("\n## Notes and failures (verbatim)\n");
    for r in &reasons {
        println!("- {r}");
    }
}
