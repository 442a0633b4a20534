//! G-code → x3g for the Replicator 2, byte for byte as GPX 2.6.8 (`gpx -m r2`)
//! writes it, so a file from tilekit and one from GPX print the same way. The
//! arithmetic (order of operations, rounding, truncation) follows GPX's so the
//! integers agree; docs/printer.md lists the choices and where they come from.
//!
//! - Moves (G0/G1) become command 155 (queue point, new style): X, Y, Z in steps,
//!   the extruder as the A axis in steps (negated: the Replicator's extruder runs
//!   backwards), a DDA rate in steps per second, the axes given as relative, the
//!   move's length as a float and its feedrate in mm/s × 64. An axis whose
//!   position is not known (never set by G92 or a move, or homed since) and not
//!   named in the move is sent as a relative zero. When a named axis is unknown and
//!   all others are known, the move is sent as command 139 (absolute point, no
//!   acceleration) with a fixed DDA, as GPX does.
//! - G92 → 140, G28/G161/G162 → 131/132, G4 → 133 (P ms, or S s without P), M104/M109 → 136 action 3
//!   (+ 135 wait), M140/M190 → 136 action 31 (+ 141) when the machine has a heated
//!   platform (otherwise nothing, as GPX), M106/M107 → 136 action 13, M17/M18/M84 →
//!   137, M132 → 144, M73 → 150 (the first one also sends 153 build start and 134
//!   tool 0; P100 ends the build with 154). The end of the file sends 150 100 and
//!   154 unless the build already ended.

use super::EncodeError;
use crate::printer::gcode::{Command, Job};
use crate::printer::profile::{S3gAxis, S3gMachine};

const X: u8 = 1;
const Y: u8 = 2;
const Z: u8 = 4;
const A: u8 = 8;
const B: u8 = 16;
const XYZ: u8 = X | Y | Z;
/// The single-extruder machine's axes (B does not exist).
const MACHINE_AXES: u8 = XYZ | A;

#[derive(Clone, Copy, Default)]
struct P5 {
    x: f64,
    y: f64,
    z: f64,
    a: f64,
}

struct Encoder<'m> {
    m: &'m S3gMachine,
    out: Vec<Vec<u8>>,
    current: P5,
    feedrate: f64,
    known: u8,
    excess_a: f64,
    relative: bool,
    relative_e: bool,
    started: bool,
    ended: bool,
    /// The last progress sent (M73 P).
    percent: u8,
    name: String,
    /// The nozzle's target temperature; M133 waits only when one is set.
    nozzle: u16,
}

fn push_i32(p: &mut Vec<u8>, v: i32) {
    p.extend_from_slice(&v.to_le_bytes());
}
fn push_u32(p: &mut Vec<u8>, v: u32) {
    p.extend_from_slice(&v.to_le_bytes());
}
fn push_u16(p: &mut Vec<u8>, v: u16) {
    p.extend_from_slice(&v.to_le_bytes());
}

/// C's `round`: halves away from zero (Rust's `round` agrees).
fn round(v: f64) -> f64 {
    v.round()
}

/// Encode a job as x3g command payloads. `name` is the build name shown on the
/// printer (GPX uses the output file's stem), cut to 24 bytes.
pub fn encode(job: &Job, machine: &S3gMachine, name: &str) -> Result<Vec<Vec<u8>>, EncodeError> {
    let mut e = Encoder {
        m: machine,
        out: Vec::new(),
        current: P5::default(),
        feedrate: home_feedrate(machine, XYZ),
        known: A,
        excess_a: 0.0,
        relative: false,
        relative_e: false,
        started: false,
        percent: 0,
        ended: false,
        name: name.chars().filter(|c| c.is_ascii()).take(24).collect(),
        nozzle: 0,
    };
    for c in &job.commands {
        e.command(c)?;
    }
    if !e.ended {
        e.progress(100);
        e.out.push(vec![154, 0]);
    }
    Ok(e.out)
}

/// The x3g file: the payloads back to back.
pub fn to_bytes(commands: &[Vec<u8>]) -> Vec<u8> {
    commands.concat()
}

fn home_feedrate(m: &S3gMachine, axes: u8) -> f64 {
    let mut f = 0.0;
    for (bit, axis) in [(X, &m.x), (Y, &m.y), (Z, &m.z)] {
        if axes & bit != 0 && f < axis.home_feedrate {
            f = axis.home_feedrate;
        }
    }
    f
}

impl Encoder<'_> {
    fn unsupported(c: &Command, why: &str) -> EncodeError {
        EncodeError::Unsupported {
            line: c.line,
            command: c.name(),
            why: why.to_owned(),
        }
    }

    fn command(&mut self, c: &Command) -> Result<(), EncodeError> {
        let (letter, code) = c.code();
        if letter == 'T' {
            if code != 0.0 {
                return Err(Self::unsupported(c, "it has one extruder, T0"));
            }
            return Ok(());
        }
        match (letter, code as i64, code.fract() == 0.0) {
            ('G', 0 | 1, true) => self.mov(c),
            ('G', 4, true) => {
                // P milliseconds, as GPX reads it; S seconds where there is no P
                // (Marlin's other form: GPX drops such a dwell without a word).
                let Some(ms) = c.get('P').or(c.get('S').map(|s| s * 1000.0)) else {
                    return Err(Self::unsupported(c, "G4 needs P milliseconds or S seconds"));
                };
                let mut p = vec![133u8];
                push_u32(&mut p, p_to_ms(ms));
                self.out.push(p);
                Ok(())
            }
            ('G', 10 | 11 | 20 | 21 | 29 | 80, true) => Ok(()),
            ('G', 28, true) => {
                if let Some(f) = c.get('F') {
                    self.feedrate = f;
                }
                let named = axes_named(c) & XYZ;
                let axes = if named == 0 { XYZ } else { named };
                let max: u8 = [(X, &self.m.x), (Y, &self.m.y), (Z, &self.m.z)]
                    .iter()
                    .filter(|(b, a)| axes & b != 0 && a.endstop_max)
                    .fold(0, |s, (b, _)| s | b);
                let min = axes & !max;
                if max != 0 {
                    self.home(c, max, true, axes);
                }
                if min != 0 {
                    self.home(c, min, false, axes);
                }
                Ok(())
            }
            ('G', 161 | 162, true) => {
                if let Some(f) = c.get('F') {
                    self.feedrate = f;
                }
                let axes = axes_named(c) & XYZ;
                if axes != 0 {
                    self.home(c, axes, code as i64 == 162, axes);
                }
                Ok(())
            }
            ('G', 90, true) => {
                self.relative = false;
                self.relative_e = false;
                Ok(())
            }
            ('G', 91, true) => {
                self.relative = true;
                self.relative_e = true;
                Ok(())
            }
            ('G', 92, true) => {
                for (bit, letter) in [(X, 'X'), (Y, 'Y'), (Z, 'Z'), (A, 'E'), (A, 'A')] {
                    if let Some(v) = c.get(letter) {
                        match bit {
                            X => self.current.x = v,
                            Y => self.current.y = v,
                            Z => self.current.z = v,
                            _ => self.current.a = v,
                        }
                        self.known |= bit;
                    }
                }
                let mut p = vec![140u8];
                push_i32(&mut p, round(self.current.x * self.m.x.steps_per_mm) as i32);
                push_i32(&mut p, round(self.current.y * self.m.y.steps_per_mm) as i32);
                push_i32(&mut p, round(self.current.z * self.m.z.steps_per_mm) as i32);
                push_i32(&mut p, round(self.current.a * self.m.a.steps_per_mm) as i32);
                push_i32(&mut p, 0);
                self.out.push(p);
                Ok(())
            }
            ('M', 17 | 18 | 84, true) => {
                let named = axes_named(c) & (MACHINE_AXES | B);
                let axes = if named == 0 { MACHINE_AXES } else { named };
                let on = code as i64 == 17;
                self.out.push(vec![137, axes | if on { 0x80 } else { 0 }]);
                Ok(())
            }
            ('M', 73, true) => {
                let p = c.get('P').unwrap_or(0.0).clamp(0.0, 100.0) as u8;
                if p >= 100 {
                    if !self.ended {
                        self.progress(100);
                        self.out.push(vec![154, 0]);
                        self.ended = true;
                    }
                    return Ok(());
                }
                if !self.started {
                    self.started = true;
                    let mut s = vec![153u8, 0, 0, 0, 0];
                    s.extend_from_slice(self.name.as_bytes());
                    s.push(0);
                    self.out.push(s);
                    self.progress(p);
                    self.out.push(vec![134, 0]);
                } else if p > self.percent {
                    // GPX reports progress only when it rises.
                    self.progress(p);
                }
                Ok(())
            }
            ('M', 82, true) => {
                self.relative_e = false;
                Ok(())
            }
            ('M', 83, true) => {
                self.relative_e = true;
                Ok(())
            }
            ('M', 104 | 109, true) => {
                let t = tool(c)?;
                let s = c.get('S').unwrap_or(0.0).max(0.0) as u16;
                self.nozzle = s;
                self.out.push(vec![136, t, 3, 2, s as u8, (s >> 8) as u8]);
                // Waiting for a heater turned off: GPX sends no wait.
                if code as i64 == 109 && s > 0 {
                    let mut w = vec![135u8, t];
                    push_u16(&mut w, 100);
                    push_u16(&mut w, 0xFFFF);
                    self.out.push(w);
                }
                Ok(())
            }
            ('M', 140 | 190, true) => {
                if !self.m.heated_platform {
                    // GPX warns and sends nothing: the machine has no heated bed.
                    return Ok(());
                }
                let t = tool(c)?;
                let s = c.get('S').unwrap_or(0.0).max(0.0) as u16;
                self.out.push(vec![136, t, 31, 2, s as u8, (s >> 8) as u8]);
                if code as i64 == 190 && s > 0 {
                    let mut w = vec![141u8, t];
                    push_u16(&mut w, 100);
                    push_u16(&mut w, 0xFFFF);
                    self.out.push(w);
                }
                Ok(())
            }
            ('M', 106, true) => {
                let on = c.get('S').is_none_or(|s| s > 0.0);
                self.out.push(vec![136, 0, 13, 1, on as u8]);
                Ok(())
            }
            ('M', 107, true) => {
                self.out.push(vec![136, 0, 13, 1, 0]);
                Ok(())
            }
            ('M', 132, true) => {
                let named = axes_named(c) & (MACHINE_AXES | B);
                self.out.push(vec![144, named]);
                Ok(())
            }
            ('M', 133, true) => {
                let t = tool(c)?;
                if self.nozzle > 0 {
                    let mut w = vec![135u8, t];
                    push_u16(&mut w, 100);
                    push_u16(&mut w, 0xFFFF);
                    self.out.push(w);
                }
                Ok(())
            }
            // Host-side or display commands that GPX ignores in an x3g file.
            (
                'M',
                110 | 117 | 118 | 201 | 202 | 203 | 204 | 205 | 220 | 221 | 486 | 900 | 907,
                _,
            )
            | ('M', 862, _)
            | ('M', 115, _) => Ok(()),
            _ => Err(Self::unsupported(
                c,
                "an x3g file has no equivalent; remove it from the job",
            )),
        }
    }

    fn progress(&mut self, p: u8) {
        self.percent = p.min(100);
        self.out.push(vec![150, p.min(100), 0]);
    }

    fn home(&mut self, _c: &Command, axes: u8, to_max: bool, command_axes: u8) {
        let mut feedrate = if _c.has('F') {
            self.feedrate
        } else {
            home_feedrate(self.m, command_axes)
        };
        let mut longest = 0.0f64;
        let mut unit = P5::default();
        for (bit, axis, slot) in [
            (X, &self.m.x, &mut unit.x),
            (Y, &self.m.y, &mut unit.y),
            (Z, &self.m.z, &mut unit.z),
        ] {
            if axes & bit != 0 {
                if axis.home_feedrate < feedrate {
                    feedrate = axis.home_feedrate;
                }
                *slot = 1.0;
                if longest < axis.steps_per_mm {
                    longest = axis.steps_per_mm;
                }
            }
        }
        let distance = magnitude(axes, &unit);
        let microseconds = distance / feedrate * 60000000.0;
        let step_delay = round(microseconds / longest) as u32;
        let mut p = vec![if to_max { 132u8 } else { 131u8 }, axes];
        push_u32(&mut p, step_delay);
        push_u16(&mut p, self.m.home_timeout_s);
        self.out.push(p);
        self.known &= !axes;
    }

    fn mov(&mut self, c: &Command) -> Result<(), EncodeError> {
        if let Some(f) = c.get('F')
            && f > 0.0
        {
            self.feedrate = f;
        }
        let e_word = c.get('E').or(c.get('A'));
        let mut flag = 0u8;
        let mut target = self.current;
        for (bit, letter) in [(X, 'X'), (Y, 'Y'), (Z, 'Z')] {
            if let Some(v) = c.get(letter) {
                flag |= bit;
                let cur = match bit {
                    X => self.current.x,
                    Y => self.current.y,
                    _ => self.current.z,
                };
                let t = if self.relative { cur + v } else { v };
                match bit {
                    X => target.x = t,
                    Y => target.y = t,
                    _ => target.z = t,
                }
            }
        }
        if let Some(v) = e_word {
            flag |= A;
            target.a = if self.relative || self.relative_e {
                self.current.a + v
            } else {
                v
            };
        }
        if flag == 0 {
            return Ok(());
        }
        let mask = flag & MACHINE_AXES;
        let still_unknown = !(self.known | mask) & MACHINE_AXES;
        if (self.known & mask) != mask && !self.relative && still_unknown == 0 {
            self.absolute_point(&target);
        } else {
            self.ext_point(flag, &target, still_unknown);
        }
        self.current = target;
        self.known |= mask;
        Ok(())
    }

    /// Command 139: an absolute point without acceleration.
    fn absolute_point(&mut self, target: &P5) {
        let m = self.m;
        let mut longest = longest_dda(m);
        let x = round(target.x * m.x.steps_per_mm);
        let y = round(target.y * m.y.steps_per_mm);
        let z = round(target.z * m.z.steps_per_mm);
        let value = target.a * m.a.steps_per_mm + self.excess_a;
        let a = round(value);
        self.excess_a = value - a;
        // GPX scales by its speed factor, 100 %: a multiplication by 1.0, exact.
        let feedrate = self.feedrate;
        if feedrate > 0.0 {
            for (steps, axis) in [(x, &m.x), (y, &m.y), (z, &m.z), (a, &m.a)] {
                if steps != 0.0 {
                    let dda = (60.0 * 1000000.0 / (axis.steps_per_mm * feedrate)) as i64;
                    if dda > longest {
                        longest = dda;
                    }
                }
            }
        }
        if longest <= 0 {
            longest = 200;
        }
        let mut p = vec![139u8];
        push_i32(&mut p, x as i32);
        push_i32(&mut p, y as i32);
        push_i32(&mut p, z as i32);
        push_i32(&mut p, -(a as i32));
        push_i32(&mut p, 0);
        push_i32(&mut p, longest as i32);
        self.out.push(p);
    }

    /// Command 155: a point with acceleration, relative where positions are unknown.
    fn ext_point(&mut self, flag: u8, target: &P5, still_unknown: u8) {
        let m = self.m;
        let relative = self.relative;
        let delta = P5 {
            x: if flag & X != 0 {
                target.x - self.current.x
            } else {
                0.0
            },
            y: if flag & Y != 0 {
                target.y - self.current.y
            } else {
                0.0
            },
            z: if flag & Z != 0 {
                target.z - self.current.z
            } else {
                0.0
            },
            a: if flag & A != 0 {
                (target.a - self.current.a) * 100.0 / 100.0
            } else {
                0.0
            },
        };
        let steps_of = |v: f64, axis: &S3gAxis| round(v.abs() * axis.steps_per_mm);
        let dsteps = P5 {
            x: if flag & X != 0 {
                steps_of(delta.x, &m.x)
            } else {
                0.0
            },
            y: if flag & Y != 0 {
                steps_of(delta.y, &m.y)
            } else {
                0.0
            },
            z: if flag & Z != 0 {
                steps_of(delta.z, &m.z)
            } else {
                0.0
            },
            a: if flag & A != 0 {
                steps_of(delta.a, &m.a)
            } else {
                0.0
            },
        };
        if magnitude(flag, &dsteps) <= 0.0 {
            return;
        }
        let mut distance = magnitude(flag & XYZ, &delta);
        let mut tgt = if relative { delta } else { *target };
        if still_unknown & X != 0 {
            tgt.x = 0.0;
        }
        if still_unknown & Y != 0 {
            tgt.y = 0.0;
        }
        if still_unknown & Z != 0 {
            tgt.z = 0.0;
        }
        tgt.a = -delta.a;
        let abs = P5 {
            x: delta.x.abs(),
            y: delta.y.abs(),
            z: delta.z.abs(),
            a: delta.a.abs(),
        };
        let mut feedrate = self.safe_feedrate(flag, &abs);
        let mut minutes = distance / feedrate;
        if minutes == 0.0 {
            distance = 0.0;
            if flag & A != 0 {
                distance = abs.a;
            }
            minutes = distance / feedrate;
        }
        feedrate /= 60.0;
        let x = round(tgt.x * m.x.steps_per_mm);
        let y = round(tgt.y * m.y.steps_per_mm);
        let z = round(tgt.z * m.z.steps_per_mm);
        let value = tgt.a * m.a.steps_per_mm + self.excess_a;
        let a = round(value);
        self.excess_a = value - a;
        let usec = 60000000.0 * minutes;
        let dda_interval = usec / largest(flag, &dsteps);
        let dda_rate = 1000000.0 / dda_interval;
        let mut p = vec![155u8];
        push_i32(&mut p, x as i32);
        push_i32(&mut p, y as i32);
        push_i32(&mut p, z as i32);
        push_i32(&mut p, a as i32);
        push_i32(&mut p, 0);
        push_u32(&mut p, dda_rate as u32);
        p.push(if relative {
            MACHINE_AXES | B
        } else {
            still_unknown | A | B
        });
        p.extend_from_slice(&(distance as f32).to_le_bytes());
        push_u16(&mut p, (feedrate * 64.0) as u32 as u16);
        self.out.push(p);
    }

    fn safe_feedrate(&self, flag: u8, d: &P5) -> f64 {
        let m = self.m;
        let mut feedrate = self.feedrate;
        if feedrate == 0.0 {
            feedrate = [
                m.x.max_feedrate,
                m.y.max_feedrate,
                m.z.max_feedrate,
                m.a.max_feedrate,
            ]
            .into_iter()
            .fold(0.0, f64::max);
        }
        let distance = magnitude(flag & XYZ, d);
        for (bit, v, axis) in [(X, d.x, &m.x), (Y, d.y, &m.y), (Z, d.z, &m.z)] {
            if flag & bit != 0 && (feedrate * v / distance) > axis.max_feedrate {
                feedrate = axis.max_feedrate * distance / v;
            }
        }
        if distance == 0.0 {
            if flag & A != 0 && feedrate > m.a.max_feedrate {
                feedrate = m.a.max_feedrate;
            }
        } else if flag & A != 0 && (feedrate * d.a / distance) > m.a.max_feedrate {
            feedrate = m.a.max_feedrate * distance / d.a;
        }
        feedrate
    }
}

fn p_to_ms(p: f64) -> u32 {
    p.max(0.0) as u32
}

fn tool(c: &Command) -> Result<u8, EncodeError> {
    match c.get('T') {
        None => Ok(0),
        Some(0.0) => Ok(0),
        Some(_) => Err(Encoder::unsupported(c, "it has one extruder, T0")),
    }
}

fn axes_named(c: &Command) -> u8 {
    [(X, 'X'), (Y, 'Y'), (Z, 'Z'), (A, 'A'), (B, 'B'), (A, 'E')]
        .iter()
        .filter(|(_, l)| c.has(*l))
        .fold(0, |s, (b, _)| s | b)
}

fn magnitude(flag: u8, v: &P5) -> f64 {
    let mut acc = 0.0;
    if flag & X != 0 {
        acc = v.x * v.x;
    }
    if flag & Y != 0 {
        acc += v.y * v.y;
    }
    if flag & Z != 0 {
        acc += v.z * v.z;
    }
    if flag & A != 0 {
        acc += v.a * v.a;
    }
    acc.sqrt()
}

fn largest(flag: u8, v: &P5) -> f64 {
    let mut r = 0.0f64;
    for (bit, x) in [(X, v.x), (Y, v.y), (Z, v.z), (A, v.a)] {
        if flag & bit != 0 && r < x.abs() {
            r = x.abs();
        }
    }
    r
}

/// The fastest step interval any linear axis allows, in µs (GPX's "longest DDA").
fn longest_dda(m: &S3gMachine) -> i64 {
    let d = |a: &S3gAxis| (60.0 * 1000000.0 / (a.max_feedrate * a.steps_per_mm)) as i64;
    d(&m.x).min(d(&m.y)).min(d(&m.z))
}
