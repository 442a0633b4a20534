//! The live counter of a long stage on standard error, shared by `analyze`,
//! `simplify` and `kit`: the stage's label, a bar, done/of, the time the step has
//! taken and an ETA from its rate so far, redrawn in place a few times a second on a
//! terminal and cleared when the work ends. Nothing is drawn with `--quiet` or when
//! standard error is not a terminal (a log gets the stage lines only).

use std::io::IsTerminal;
use std::io::Write;
use std::time::{Duration, Instant};

/// How often the line is redrawn at most.
const REDRAW: Duration = Duration::from_millis(100);

/// One counter line, fed by a stage's `progress(what, done, of)` calls.
pub struct Counter {
    show: bool,
    /// Written before the label, e.g. `[2/7] ` or an indent.
    prefix: String,
    /// The label of the step being counted, and when it first appeared: the time and
    /// the ETA are the step's own.
    what: String,
    since: Instant,
    last_draw: Instant,
    drawn: bool,
}

impl Counter {
    pub fn new(quiet: bool, prefix: &str) -> Counter {
        let tty = std::io::stderr().is_terminal();
        let now = Instant::now();
        Counter {
            show: !quiet && tty,
            prefix: prefix.to_owned(),
            what: String::new(),
            since: now,
            last_draw: now,
            drawn: false,
        }
    }

    /// A new stage: its prefix, and every step counted afresh.
    pub fn start(&mut self, prefix: &str) {
        prefix.clone_into(&mut self.prefix);
        self.what.clear();
    }

    /// A stage's report: draw it if the last drawing is old enough.
    pub fn step(&mut self, what: &str, done: usize, of: usize) {
        if !self.show {
            return;
        }
        if what != self.what {
            what.clone_into(&mut self.what);
            self.since = Instant::now();
        }
        if self.last_draw.elapsed() < REDRAW {
            return;
        }
        self.last_draw = Instant::now();
        self.drawn = true;
        eprint!(
            "\r{}{}\x1b[K",
            self.prefix,
            line(what, done, of, self.since.elapsed().as_secs_f64())
        );
        let _ = std::io::stderr().flush();
    }

    /// A step without a count (writing a file, drawing a picture): its label alone,
    /// at once, until the next step or [`Counter::clear`].
    pub fn label(&mut self, what: &str) {
        if !self.show {
            return;
        }
        self.what.clear();
        self.drawn = true;
        eprint!("\r{}{what} …\x1b[K", self.prefix);
        let _ = std::io::stderr().flush();
    }

    /// Remove the line (when one was drawn), so what follows starts on a clean line.
    pub fn clear(&mut self) {
        if self.drawn {
            eprint!("\r\x1b[K");
            let _ = std::io::stderr().flush();
            self.drawn = false;
        }
    }
}

/// `what [#####---] done/of, 4.1 s, ETA 12 s`: the ETA once more than 2 % is done
/// (as the search's line), from the step's own rate.
pub fn line(what: &str, done: usize, of: usize, seconds: f64) -> String {
    let width = 24;
    let filled = (done * width).checked_div(of).unwrap_or(width).min(width);
    let mut out = format!(
        "{what} [{}{}] {done}/{of}, {seconds:.1} s",
        "#".repeat(filled),
        "-".repeat(width - filled)
    );
    if of > 0 && done < of && done * 50 > of {
        let eta = seconds * (of - done) as f64 / done as f64;
        out.push_str(&format!(", ETA {eta:.0} s"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::line;

    #[test]
    fn the_line_names_the_step_and_estimates_the_rest_from_its_rate() {
        assert_eq!(
            line("symmetry: corners", 250, 1000, 2.0),
            "symmetry: corners [######------------------] 250/1000, 2.0 s, ETA 6 s"
        );
        // Too little done for an estimate, and nothing left to estimate.
        assert_eq!(
            line("tiles: corner areas", 10, 1000, 0.3),
            "tiles: corner areas [------------------------] 10/1000, 0.3 s"
        );
        assert_eq!(
            line("cuts: directions", 38, 38, 0.4),
            "cuts: directions [########################] 38/38, 0.4 s"
        );
        // An empty step is complete.
        assert_eq!(
            line("tiles: tile pairs", 0, 0, 0.0),
            "tiles: tile pairs [########################] 0/0, 0.0 s"
        );
    }
}
