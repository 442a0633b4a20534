//! The simulated MakerBot firmware: s3g packets framed and CRC-checked, a command
//! buffer of `--buffer` packets (full → "buffer full"), commands executed over
//! simulated time, the axes' positions in steps and the extruder's travel tracked,
//! toolhead and platform heaters that heat over simulated time (their wait commands
//! hold the buffer until they are hot), the build statistics query that counts the
//! commands taken, and the fault classes of [`super::faults`]. A simulated reset of
//! the s3g board is a USB disconnect: the board keeps its state and count, the link
//! goes away.

use std::collections::VecDeque;
use std::time::Duration;

use super::faults::{Fault, Faults};
use super::{AMBIENT, Heater, SimError, Wire};
use crate::printer::s3g::{self, Response, command_len, query};

/// What keeps a buffered command in the buffer.
enum Hold {
    /// Busy for this many simulated seconds (a move, a dwell, homing).
    Seconds(f64),
    /// Until the toolhead (false) or the platform (true) is at its target.
    Heat { platform: bool },
}

pub struct Firmware {
    wire: Wire,
    faults: Faults,
    rx: Vec<u8>,
    queue: VecDeque<Hold>,
    /// When the command at the front of the buffer began.
    front_since: f64,
    last_tick: f64,
    taken: u32,
    busy_left: u32,
    reply_lost: bool,
    /// X, Y, Z, A, B in steps, as the commands taken set them.
    position: [i64; 5],
    /// Filament fed, in A steps (the Replicator's extruder runs backwards: feeding
    /// is negative A).
    extruded_steps: i64,
    nozzle: Heater,
    platform: Heater,
    last_state: String,
    /// Packets taken in all, across a reboot (`--reboot-after`).
    taken_in_all: u64,
}

impl Firmware {
    pub fn new(wire: Wire, faults: Faults) -> Firmware {
        Firmware {
            wire,
            faults,
            rx: Vec::new(),
            queue: VecDeque::new(),
            front_since: 0.0,
            last_tick: 0.0,
            taken: 0,
            busy_left: 0,
            reply_lost: false,
            position: [0; 5],
            extruded_steps: 0,
            nozzle: Heater::cold(),
            platform: Heater::cold(),
            last_state: String::new(),
            taken_in_all: 0,
        }
    }

    fn reply(&mut self, payload: &[u8]) -> Result<(), SimError> {
        self.wire.send_bytes(&s3g::frame(payload))
    }

    pub fn run(mut self) -> Result<(), SimError> {
        loop {
            if self.wire.idle_too_long() {
                self.wire.flush_log();
                return Ok(());
            }
            let now = self.wire.now();
            let dt = now - self.last_tick;
            self.last_tick = now;
            self.nozzle.step(dt);
            self.platform.step(dt);
            // Commands leave the buffer when their (simulated) time is up, waits
            // when their heater is hot.
            while let Some(hold) = self.queue.front() {
                match *hold {
                    Hold::Seconds(s) if self.front_since + s <= now => {
                        self.front_since += s;
                    }
                    Hold::Heat { platform } if self.heater(platform).reached() => {
                        self.front_since = now;
                    }
                    _ => break,
                }
                self.queue.pop_front();
            }
            self.wire.pump()?;
            let input = self.wire.receive(4096)?;
            if self.wire.muted() {
                self.wire.flush_log();
                self.wire.idle_wait(Duration::from_millis(5));
                continue;
            }
            let worked = !input.is_empty();
            self.rx.extend(input);
            while self.packet(now)? {}
            if !worked {
                self.log_state();
                self.wire.idle_log(&self.faults);
                self.wire.idle_wait(Duration::from_millis(2));
            }
        }
    }

    /// Take one complete packet from the receive buffer; false when there is none.
    fn packet(&mut self, now: f64) -> Result<bool, SimError> {
        let Some(start) = self.rx.iter().position(|&b| b == s3g::START) else {
            self.rx.clear();
            return Ok(false);
        };
        self.rx.drain(..start);
        if self.rx.len() < 2 {
            return Ok(false);
        }
        let len = self.rx[1] as usize;
        if self.rx.len() < len + 3 {
            return Ok(false);
        }
        let mut payload = self.rx[2..2 + len].to_vec();
        let crc = self.rx[2 + len];
        self.rx.drain(..len + 3);
        let action = payload.first().is_some_and(|&c| c >= 128);
        if action && !payload.is_empty() && self.faults.roll(Fault::Corrupt) {
            let i = self.faults.below(payload.len());
            payload[i] = self.faults.corrupt_byte(payload[i]);
        }
        if s3g::crc8(&payload) != crc || payload.is_empty() {
            self.reply(&[Response::CrcMismatch.byte()])?;
            return Ok(true);
        }
        if !action {
            return self.query(&payload).map(|()| true);
        }
        if self.busy_left > 0 {
            self.busy_left -= 1;
            self.reply(&[Response::BufferFull.byte()])?;
            return Ok(true);
        }
        if self.faults.roll(Fault::Busy) {
            self.busy_left = 5 + self.faults.below(20) as u32;
            self.reply(&[Response::BufferFull.byte()])?;
            return Ok(true);
        }
        if self.faults.roll(Fault::Resend) {
            self.reply(&[Response::CrcMismatch.byte()])?;
            return Ok(true);
        }
        if command_len(&payload) != Some(payload.len()) {
            self.reply(&[Response::NotSupported.byte()])?;
            return Ok(true);
        }
        if self.queue.len() >= self.wire.opts.buffer {
            self.reply(&[Response::BufferFull.byte()])?;
            return Ok(true);
        }
        if self.wire.opts.time_scale > 0.0 {
            if self.queue.is_empty() {
                self.front_since = now;
            }
            self.queue.push_back(match payload[0] {
                135 => Hold::Heat { platform: false },
                141 => Hold::Heat { platform: true },
                _ => Hold::Seconds(duration(&payload)),
            });
        }
        self.apply(&payload);
        self.taken += 1;
        self.taken_in_all += 1;
        self.wire.log(&format!("P {}", s3g::hex(&payload)));
        self.wire.executed();
        if self.wire.opts.reboot_after == Some(self.taken_in_all) {
            // Answer this packet, then restart: a new board, counting from zero.
            self.reply(&[Response::Success.byte()])?;
            self.taken = 0;
            self.queue.clear();
            self.position = [0; 5];
            self.nozzle = Heater::cold();
            self.platform = Heater::cold();
            self.rx.clear();
            self.wire.log("# reboot");
            self.wire.disconnect()?;
            return Ok(true);
        }
        if self.faults.roll(Fault::DropOk) {
            self.reply_lost = true;
        } else {
            self.reply_lost = false;
            self.reply(&[Response::Success.byte()])?;
        }
        if self.faults.roll(Fault::Disconnect) || self.faults.roll(Fault::Reset) {
            self.rx.clear();
            self.wire.disconnect()?;
        }
        Ok(true)
    }

    fn heater(&self, platform: bool) -> &Heater {
        if platform {
            &self.platform
        } else {
            &self.nozzle
        }
    }

    /// The machine state a taken command changes.
    fn apply(&mut self, payload: &[u8]) {
        let i32_at = |o: usize| {
            payload
                .get(o..o + 4)
                .map_or(0, |b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as i64)
        };
        let a_before = self.position[3];
        match payload[0] {
            // Queue point, new style: relative axes flagged in byte 25.
            155 => {
                let relative = payload.get(25).copied().unwrap_or(0);
                for axis in 0..5 {
                    let v = i32_at(1 + 4 * axis);
                    if relative & (1 << axis) != 0 {
                        self.position[axis] += v;
                    } else {
                        self.position[axis] = v;
                    }
                }
            }
            // Absolute point, and set position (no motion: nothing fed).
            139 | 140 => {
                for axis in 0..5 {
                    self.position[axis] = i32_at(1 + 4 * axis);
                }
                if payload[0] == 140 {
                    return;
                }
            }
            // Tool action: set the toolhead's (3) or the platform's (31) target.
            136 => {
                let target = payload
                    .get(4..6)
                    .map_or(0.0, |b| u16::from_le_bytes([b[0], b[1]]) as f64);
                let instant = self.wire.opts.time_scale <= 0.0;
                let heater = match payload.get(2) {
                    Some(3) => &mut self.nozzle,
                    Some(31) => &mut self.platform,
                    _ => return,
                };
                heater.target = target;
                if instant {
                    heater.current = target.max(AMBIENT);
                }
                return;
            }
            _ => return,
        }
        self.extruded_steps -= self.position[3] - a_before;
    }

    /// At an idle moment: log the machine state when it changed (temperatures in
    /// whole degrees, so that a heat-up logs a line per degree at most).
    fn log_state(&mut self) {
        let p = self.position;
        let state = format!(
            "# state x={} y={} z={} a={} b={} extruded={} nozzle={:.0}/{:.0} platform={:.0}/{:.0}",
            p[0],
            p[1],
            p[2],
            p[3],
            p[4],
            self.extruded_steps,
            self.nozzle.current,
            self.nozzle.target,
            self.platform.current,
            self.platform.target
        );
        if state != self.last_state {
            self.wire.log(&state);
            self.last_state = state;
        }
    }

    fn query(&mut self, payload: &[u8]) -> Result<(), SimError> {
        match payload[0] {
            query::GET_VERSION => self.reply(&[0x81, 0x2c, 0x03]),
            query::ABORT => {
                self.queue.clear();
                self.nozzle.target = 0.0;
                self.platform.target = 0.0;
                self.wire.log("# abort");
                self.reply(&[0x81])
            }
            query::GET_BUFFER_SIZE => {
                let free = ((self.wire.opts.buffer - self.queue.len().min(self.wire.opts.buffer))
                    * 32) as u32;
                let mut r = vec![0x81];
                r.extend_from_slice(&free.to_le_bytes());
                self.reply(&r)
            }
            query::GET_BUILD_STATS => {
                let mut r = vec![0x81, 1, 0, 0];
                r.extend_from_slice(&self.taken.to_le_bytes());
                r.extend_from_slice(&0u32.to_le_bytes());
                self.reply(&r)
            }
            query::TOOL_QUERY => {
                let value = match payload.get(2).copied() {
                    Some(query::TOOLHEAD_TEMPERATURE) => self.nozzle.current,
                    Some(query::TOOLHEAD_TARGET) => self.nozzle.target,
                    Some(query::PLATFORM_TEMPERATURE) => self.platform.current,
                    Some(query::PLATFORM_TARGET) => self.platform.target,
                    _ => return self.reply(&[Response::NotSupported.byte()]),
                };
                let v = (value.round().max(0.0) as u16).to_le_bytes();
                self.reply(&[Response::Success.byte(), v[0], v[1]])
            }
            _ => self.reply(&[Response::NotSupported.byte()]),
        }
    }
}

/// Simulated seconds a command keeps the machine busy.
fn duration(payload: &[u8]) -> f64 {
    let u32_at = |o: usize| {
        payload
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .unwrap_or(0)
    };
    match payload[0] {
        155 => {
            let d = payload
                .get(26..30)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .unwrap_or(0.0) as f64;
            let f = payload
                .get(30..32)
                .map(|b| u16::from_le_bytes([b[0], b[1]]))
                .unwrap_or(64) as f64
                / 64.0;
            if f > 0.0 { d / f } else { 0.0 }
        }
        133 => u32_at(1) as f64 / 1000.0,
        131 | 132 => 3.0,
        _ => 0.0,
    }
}
