//! The simulated MakerBot firmware: s3g packets framed and CRC-checked, a command
//! buffer of `--buffer` packets (full → "buffer full"), commands executed over
//! simulated time, the build statistics query that counts the commands taken, and
//! the fault classes of [`super::faults`]. A simulated reset of the s3g board is a
//! USB disconnect: the board keeps its state and count, the link goes away.

use std::collections::VecDeque;
use std::time::Duration;

use super::faults::{Fault, Faults};
use super::{SimError, Wire};
use crate::printer::s3g::{self, Response, command_len, query};

pub struct Firmware {
    wire: Wire,
    faults: Faults,
    rx: Vec<u8>,
    queue: VecDeque<(f64, Vec<u8>)>,
    taken: u32,
    busy_left: u32,
    reply_lost: bool,
}

impl Firmware {
    pub fn new(wire: Wire, faults: Faults) -> Firmware {
        Firmware {
            wire,
            faults,
            rx: Vec::new(),
            queue: VecDeque::new(),
            taken: 0,
            busy_left: 0,
            reply_lost: false,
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
            // Commands leave the buffer when their (simulated) time is up.
            while self.queue.front().is_some_and(|(t, _)| *t <= now) {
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
        let seconds = duration(&payload);
        let start = self.queue.back().map(|(t, _)| *t).unwrap_or(now).max(now);
        if self.wire.opts.time_scale > 0.0 {
            self.queue.push_back((start + seconds, payload.clone()));
        }
        self.taken += 1;
        self.wire.log(&format!("P {}", s3g::hex(&payload)));
        self.wire.executed();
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

    fn query(&mut self, payload: &[u8]) -> Result<(), SimError> {
        match payload[0] {
            query::GET_VERSION => self.reply(&[0x81, 0x2c, 0x03]),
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
