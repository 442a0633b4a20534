//! Printer-link benchmark: lines per second streamed into the simulated printer
//! with a 115200-baud line-rate limit and a 4-line buffer, as a fraction of the
//! line-rate bound of that file, beside Printrun's `printcore` streaming the same
//! job into the same simulator in the same run.
//!
//! Run: `cargo bench --bench printer_stream` (needs `pip install --no-deps printrun
//! pyserial` for the printcore column; without it that column says so).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use tilekit::printer::gcode;

/// Printrun's printcore streaming a file: the time from start of print to its end.
const PRINTCORE: &str = r#"
import sys, time
from printrun.printcore import printcore
from printrun import gcoder
port, path = sys.argv[1], sys.argv[2]
lines = [l for l in open(path)]
p = printcore(port, 115200)
t0 = time.time()
while not p.online:
    if time.time() - t0 > 20: sys.exit("printcore never got online")
    time.sleep(0.01)
gc = gcoder.LightGCode(lines)
t = time.time()
p.startprint(gc)
while p.printing:
    time.sleep(0.005)
print(time.time() - t)
p.disconnect()
"#;

const BAUD: u32 = 115_200;
const LINES: usize = 4_000;

fn sim(dir: &Path, name: &str, latency_ms: &str) -> (Child, PathBuf) {
    let link = dir.join(format!("{name}.dev"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args(["printer-sim", "--time-scale", "0", "--buffer", "4"])
        .args(["--baud", &BAUD.to_string()])
        .arg("--link")
        .arg(&link)
        .args(["--idle-exit", "60", "--reply-latency-ms", latency_ms])
        .stdout(Stdio::piped())
        .spawn()
        .expect("printer-sim");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    (child, link)
}

/// A sliced-looking job with a fixed seed.
fn job() -> String {
    let mut s = String::from("G90\nM83\nG28\nG92 E0\n");
    let mut state = 12345u64;
    for i in 0..LINES {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let r = (state >> 33) as f64 / (1u64 << 31) as f64;
        s += &format!(
            "G1 X{:.3} Y{:.3} E{:.5} F1800\n",
            20.0 + 180.0 * r,
            20.0 + 160.0 * (1.0 - r),
            0.02 + 0.3 * r
        );
        if i % 500 == 0 {
            s += &format!("G1 Z{:.2} F720\n", 0.2 + i as f64 / 2500.0);
        }
    }
    s
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bench.gcode");
    std::fs::write(&file, job()).unwrap();
    let parsed = gcode::read_job(&file).unwrap();
    // The physical bound: every numbered line's bytes at 10 bits a byte.
    let bytes: usize = parsed
        .commands
        .iter()
        .enumerate()
        .map(|(i, c)| gcode::numbered(i as u64 + 1, &c.text).len() + 1)
        .sum();
    let bound = bytes as f64 / (BAUD as f64 / 10.0);
    let n = parsed.commands.len();
    println!(
        "job: {n} lines, {bytes} bytes numbered; line-rate bound at {BAUD} baud: {bound:.2} s ({:.0} lines/s)",
        n as f64 / bound
    );

    // Reply latency of the simulated link: none (a pseudo-terminal), 1 ms (a
    // CDC-ACM board or a tuned FTDI), 16 ms (an FTDI adapter's default timer).
    for latency in ["0", "1", "16"] {
        println!("reply latency {latency} ms:");
        let (mut child, link) = sim(dir.path(), "tilekit", latency);
        let t = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_tilekit"))
            .arg("print")
            .arg(&file)
            .arg("--port")
            .arg(&link)
            .args(["--no-reset", "--quiet", "--window", "4"])
            .output()
            .unwrap();
        let ours = t.elapsed().as_secs_f64();
        let _ = child.kill();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        println!(
            "  tilekit print:        {ours:6.2} s  {:7.0} lines/s  {:5.1} % of the bound",
            n as f64 / ours,
            100.0 * bound / ours
        );

        let (mut child, link) = sim(dir.path(), "printcore", latency);
        let script = PRINTCORE;
        let out = Command::new("python3")
            .args(["-c", script])
            .arg(&link)
            .arg(&file)
            .output();
        let _ = child.kill();
        match out {
            Ok(o) if o.status.success() => {
                let theirs: f64 = String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .last()
                    .and_then(|l| l.trim().parse().ok())
                    .unwrap_or(f64::NAN);
                println!(
                    "  printcore (Printrun): {theirs:6.2} s  {:7.0} lines/s  {:5.1} % of the bound",
                    n as f64 / theirs,
                    100.0 * bound / theirs
                );
            }
            Ok(o) => println!(
                "  printcore (Printrun): not measured: {}",
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            ),
            Err(e) => println!("  printcore (Printrun): not measured: {e}"),
        }
    }
}
