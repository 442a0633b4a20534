//! The search's live progress line on standard error, and its `--time-limit`
//! argument, shared by `tilekit simplify` and `tilekit kit`.

use std::io::IsTerminal;
use std::io::Write;

use crate::grammar::SearchProgress;

/// `--time-limit SECONDS`: a finite number ≥ 0; 0 means no limit.
pub fn parse_time_limit(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    if !value.is_finite() || value < 0.0 {
        return Err(format!(
            "`{text}`: the time limit must be a finite number of seconds ≥ 0 (0: no limit)"
        ));
    }
    Ok(value)
}

/// The config's limit from the argument (0: none).
pub fn time_limit(seconds: f64) -> Option<f64> {
    (seconds > 0.0).then_some(seconds)
}

/// One progress line: phase, evaluations, best cost, time, and an ETA where the
/// phase's share done is known.
pub fn line(p: &SearchProgress) -> String {
    let mut out = format!(
        "search ({}): {}, {} evaluations, best cost {:.4}, {:.1} s",
        p.kind.name(),
        p.phase,
        p.evaluations,
        p.best_cost,
        p.seconds
    );
    if let Some(f) = p.fraction.filter(|&f| f > 0.02 && f < 1.0) {
        let eta = p.phase_seconds * (1.0 - f) / f;
        out.push_str(&format!(", {:.0} % of this phase", 100.0 * f));
        // The phase's ETA is from its own share done; the limit caps it.
        let eta = match p.time_limit {
            Some(limit) => eta.min((limit - p.seconds).max(0.0)),
            None => eta,
        };
        out.push_str(&format!(", ETA {eta:.0} s"));
    }
    if let Some(limit) = p.time_limit {
        out.push_str(&format!(" (limit {limit:.0} s)"));
    }
    out
}

/// Redraw the line in place on a terminal; nothing when standard error is not one.
pub fn draw(p: &SearchProgress, prefix: &str) {
    if !std::io::stderr().is_terminal() {
        return;
    }
    eprint!("\r{prefix}{}\x1b[K", line(p));
    let _ = std::io::stderr().flush();
}

/// Clear the line (on a terminal) once the search ends.
pub fn clear() {
    if std::io::stderr().is_terminal() {
        eprint!("\r\x1b[K");
        let _ = std::io::stderr().flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grammar::SearchKind;

    fn progress(seconds: f64, phase_seconds: f64, fraction: f64) -> SearchProgress {
        SearchProgress {
            kind: SearchKind::Anneal,
            phase: "annealing",
            evaluations: 1000,
            best_cost: 1.5,
            seconds,
            phase_seconds,
            fraction: Some(fraction),
            time_limit: None,
        }
    }

    #[test]
    fn the_eta_is_from_the_phases_own_pace() {
        // 4 s into a phase that began 20 s into the search, a quarter done: 12 s
        // more (from the whole search's 24 s it would say 72 s).
        let line = line(&progress(24.0, 4.0, 0.25));
        assert!(line.contains("25 % of this phase, ETA 12 s"), "{line}");
        // A time limit caps it.
        let mut limited = progress(24.0, 4.0, 0.25);
        limited.time_limit = Some(30.0);
        let line = super::line(&limited);
        assert!(line.contains("ETA 6 s (limit 30 s)"), "{line}");
    }
}
