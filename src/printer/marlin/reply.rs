//! Lines a Marlin-family firmware sends, classified. Accepts the variants seen in
//! the wild: `Resend: N`, `Resend:N`, `rs N`, `ok`, `ok N.. P.. B..` (ADVANCED_OK),
//! `ok T:…` (M105), `echo:busy: processing`, `busy:`, `wait`, and `Error:` lines in
//! several wordings.

/// Current and target temperatures, °C.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Temperatures {
    pub nozzle: Option<(f64, f64)>,
    pub bed: Option<(f64, f64)>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// A go-ahead. `line`, `planner` and `buffer` come from ADVANCED_OK; `temps`
    /// from an M105 answer.
    Ok {
        line: Option<u64>,
        planner: Option<u32>,
        buffer: Option<u32>,
        temps: Option<Temperatures>,
    },
    /// The firmware wants this line again (and everything after it).
    Resend(u64),
    /// Still working on a long command (homing, heating).
    Busy,
    /// Idle, waiting for commands.
    Wait,
    /// The firmware (re)started.
    Start,
    /// An error; `recoverable` when a resend follows (checksum, line number).
    Error { message: String, recoverable: bool },
    /// An unsolicited temperature report (M155 auto-report, M109 progress).
    Temperature(Temperatures),
    /// Anything else (`echo:` chatter, firmware banners).
    Other(String),
}

/// `s` without an ASCII `prefix`, matched case-insensitively. A line can hold any
/// character (a byte that is not UTF-8 arrives as U+FFFD, three bytes), so the
/// prefix's length may fall inside one: then it does not match.
fn strip_prefix_ci<'a>(s: &'a str, prefix: &str) -> Option<&'a str> {
    match (s.get(..prefix.len()), s.get(prefix.len()..)) {
        (Some(head), Some(rest)) if head.eq_ignore_ascii_case(prefix) => Some(rest),
        _ => None,
    }
}

/// The first unsigned number in `s`, skipping spaces, `:` and an `N`.
fn leading_number(s: &str) -> Option<u64> {
    let t = s.trim_start_matches([' ', ':', '\t']);
    let t = t.strip_prefix(['N', 'n']).unwrap_or(t);
    let digits: String = t.chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().ok()
}

/// Parse `T:210.0 /210.0 B:60.0 /60.0 @:0` and its variants (`T0:`, no targets).
pub fn parse_temperatures(s: &str) -> Option<Temperatures> {
    let mut t = Temperatures::default();
    let tokens: Vec<&str> = s.split_whitespace().collect();
    for (i, tok) in tokens.iter().enumerate() {
        let (key, value) = match tok.split_once(':') {
            Some(kv) => kv,
            None => continue,
        };
        // `T:210.0 /210.0`, `T:21.3/0.0` and `T:21.30/ 0.00` (OctoPrint's virtual
        // printer) all occur.
        let (current, inline_target) = match value.split_once('/') {
            Some((c, t)) => (c, Some(t)),
            None => (value, None),
        };
        let current: f64 = match current.parse() {
            Ok(v) => v,
            Err(_) => continue,
        };
        let next = tokens.get(i + 1);
        let target = match inline_target {
            Some(t) if !t.is_empty() => t.parse().ok(),
            Some(_) => next.and_then(|n| n.parse().ok()),
            None => next
                .and_then(|n| n.strip_prefix('/'))
                .and_then(|n| n.parse().ok()),
        }
        .unwrap_or(f64::NAN);
        match key {
            "T" | "T0" if t.nozzle.is_none() => t.nozzle = Some((current, target)),
            "B" => t.bed = Some((current, target)),
            _ => {}
        }
    }
    (t.nozzle.is_some() || t.bed.is_some()).then_some(t)
}

/// Whether an error text describes a transmission problem that a resend fixes.
fn transmission_error(message: &str) -> bool {
    let m = message.to_ascii_lowercase();
    [
        "checksum",
        "line number",
        "last line",
        "expected line",
        "line no",
        "format error",
    ]
    .iter()
    .any(|k| m.contains(k))
}

pub fn parse(line: &str) -> Reply {
    let s = line.trim();
    if let Some(rest) = strip_prefix_ci(s, "ok")
        && (rest.is_empty() || rest.starts_with([' ', ':']))
    {
        let mut line = None;
        let mut planner = None;
        let mut buffer = None;
        for tok in rest.split_whitespace() {
            let mut chars = tok.chars();
            let Some(k) = chars.next() else { continue };
            let v = chars.as_str();
            match k {
                'N' => line = v.parse().ok().or(line),
                'P' => planner = v.parse().ok().or(planner),
                'B' if !v.starts_with(':') => buffer = v.parse().ok().or(buffer),
                _ => {}
            }
        }
        return Reply::Ok {
            line,
            planner,
            buffer,
            temps: parse_temperatures(rest),
        };
    }
    if let Some(rest) = strip_prefix_ci(s, "resend")
        && let Some(n) = leading_number(rest)
    {
        return Reply::Resend(n);
    }
    if let Some(rest) = strip_prefix_ci(s, "rs")
        && rest.starts_with([' ', ':'])
        && let Some(n) = leading_number(rest)
    {
        return Reply::Resend(n);
    }
    if strip_prefix_ci(s, "echo:busy").is_some() || strip_prefix_ci(s, "busy:").is_some() {
        return Reply::Busy;
    }
    if s.eq_ignore_ascii_case("wait") {
        return Reply::Wait;
    }
    if s.eq_ignore_ascii_case("start") {
        return Reply::Start;
    }
    if let Some(rest) = strip_prefix_ci(s, "error").or_else(|| s.strip_prefix("!!")) {
        let message = rest.trim_start_matches([':', ' ']).to_owned();
        let recoverable = transmission_error(&message);
        return Reply::Error {
            message,
            recoverable,
        };
    }
    if let Some(t) = parse_temperatures(s)
        && (s.starts_with("T:")
            || s.starts_with("T0:")
            || s.starts_with(" T:")
            || s.contains(" B:"))
    {
        return Reply::Temperature(t);
    }
    Reply::Other(s.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_seen_in_the_wild() {
        for (text, n) in [
            ("Resend: 42", 42),
            ("Resend:42", 42),
            ("resend: N42", 42),
            ("rs 42", 42),
            ("rs N42", 42),
        ] {
            assert_eq!(parse(text), Reply::Resend(n), "{text}");
        }
        assert_eq!(
            parse("ok N17 P15 B3"),
            Reply::Ok {
                line: Some(17),
                planner: Some(15),
                buffer: Some(3),
                temps: None
            }
        );
        assert!(matches!(parse("ok"), Reply::Ok { line: None, .. }));
        match parse("ok T:210.3 /210.0 B:59.8 /60.0 @:64 B@:0") {
            Reply::Ok { temps: Some(t), .. } => {
                assert_eq!(t.nozzle, Some((210.3, 210.0)));
                assert_eq!(t.bed, Some((59.8, 60.0)));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(parse("echo:busy: processing"), Reply::Busy);
        assert_eq!(parse("busy: paused for user"), Reply::Busy);
        assert_eq!(parse("wait"), Reply::Wait);
        for e in [
            "Error:checksum mismatch, Last Line: 41",
            "Error:Line Number is not Last Line Number+1, Last Line: 41",
            "Error: No Checksum with line number, Last Line: 41",
            "Error:No Line Number with checksum, Last Line: 41",
        ] {
            assert!(
                matches!(
                    parse(e),
                    Reply::Error {
                        recoverable: true,
                        ..
                    }
                ),
                "{e}"
            );
        }
        for e in [
            "Error:Printer halted. kill() called!",
            "Error:MINTEMP triggered, system stopped! Heater_ID: 0",
            "!! Thermal runaway",
        ] {
            assert!(
                matches!(
                    parse(e),
                    Reply::Error {
                        recoverable: false,
                        ..
                    }
                ),
                "{e}"
            );
        }
        assert!(matches!(
            parse(" T:25.0 /210.0 B:24.0 /0.0 W:?"),
            Reply::Temperature(_)
        ));
        assert!(matches!(parse("okay then"), Reply::Other(_)));
    }

    /// OctoPrint's virtual printer at its defaults, and a compact variant.
    #[test]
    fn temperatures_with_the_target_after_the_slash() {
        for (text, nozzle, bed) in [
            (
                "ok T:21.30/ 0.00 B:21.30/ 0.00 @:64",
                (21.3, 0.0),
                (21.3, 0.0),
            ),
            ("ok T:21.3/0.0 B:20.5/60.0", (21.3, 0.0), (20.5, 60.0)),
            (
                "T:210.0 /215.0 B:60.0 /60.0 @:0",
                (210.0, 215.0),
                (60.0, 60.0),
            ),
        ] {
            let t = match parse(text) {
                Reply::Ok { temps: Some(t), .. } | Reply::Temperature(t) => t,
                other => panic!("{text}: {other:?}"),
            };
            assert_eq!(t.nozzle, Some(nozzle), "{text}");
            assert_eq!(t.bed, Some(bed), "{text}");
        }
    }

    /// Line noise: a byte that is not UTF-8 arrives as U+FFFD (three bytes), and
    /// any line, cut anywhere, is classified without a panic.
    #[test]
    fn noise_is_classified_not_a_panic() {
        use rand::{RngExt, SeedableRng};
        let pieces = [
            "\u{FFFD}",
            "ok",
            "o",
            "k",
            "T:",
            "/",
            " ",
            "B",
            "N",
            "Resend",
            "rs",
            ":",
            "1",
            "2.5",
            "é",
            "Error",
            "echo:busy",
            "wait",
            "\u{0}",
            "\u{7f}",
        ];
        let mut rng = rand::rngs::StdRng::seed_from_u64(16);
        for _ in 0..20_000 {
            let n = rng.random_range(0..8);
            let line: String = (0..n)
                .map(|_| pieces[rng.random_range(0..pieces.len())])
                .collect();
            let _ = parse(&line);
        }
        // The bytes of the report: a reset's noise before the `ok`.
        let noisy = String::from_utf8_lossy(b"o\xffk T:20.0 /0.0");
        assert!(matches!(parse(&noisy), Reply::Other(_)));
        assert!(matches!(parse("\u{FFFD}\u{FFFD}"), Reply::Other(_)));
        assert!(matches!(parse("ok \u{FFFD}"), Reply::Ok { .. }));
    }
}
