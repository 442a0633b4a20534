//! MakerBot s3g: the binary protocol of Replicator-class printers. An x3g file is a
//! bare sequence of s3g command payloads; on the wire each payload travels in a
//! packet `0xD5, length, payload, CRC-8` (the iButton/Maxim CRC over the payload)
//! and the printer answers each packet with a packet whose first payload byte is a
//! response code.
//!
//! [`x3g`] encodes G-code the way GPX does (`gpx -m r2`), [`host`] streams packets
//! with the printer's replies handled.

pub mod host;
pub mod x3g;

use thiserror::Error;

/// Start of every packet.
pub const START: u8 = 0xD5;
/// Longest payload a packet carries.
pub const MAX_PAYLOAD: usize = 32;

/// The 8-bit CRC of the protocol (Maxim/Dallas 1-Wire, reflected polynomial 0x8C).
pub fn crc8(bytes: &[u8]) -> u8 {
    let mut crc = 0u8;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x8C
            } else {
                crc >> 1
            };
        }
    }
    crc
}

/// `payload` framed as a packet.
pub fn frame(payload: &[u8]) -> Vec<u8> {
    let mut p = Vec::with_capacity(payload.len() + 3);
    p.push(START);
    p.push(payload.len() as u8);
    p.extend_from_slice(payload);
    p.push(crc8(payload));
    p
}

/// First payload byte of a reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Response {
    GenericError,
    Success,
    BufferFull,
    CrcMismatch,
    QueryTooBig,
    NotSupported,
    DownstreamTimeout,
    ToolLockTimeout,
    CancelBuild,
    ActiveLocalBuild,
    Overheat,
    PacketTimeout,
    Unknown(u8),
}

impl Response {
    pub fn from_byte(b: u8) -> Response {
        match b {
            0x80 => Response::GenericError,
            0x81 => Response::Success,
            0x82 => Response::BufferFull,
            0x83 => Response::CrcMismatch,
            0x84 => Response::QueryTooBig,
            0x85 => Response::NotSupported,
            0x87 => Response::DownstreamTimeout,
            0x88 => Response::ToolLockTimeout,
            0x89 => Response::CancelBuild,
            0x8A => Response::ActiveLocalBuild,
            0x8B => Response::Overheat,
            0x8C => Response::PacketTimeout,
            other => Response::Unknown(other),
        }
    }

    pub fn byte(self) -> u8 {
        match self {
            Response::GenericError => 0x80,
            Response::Success => 0x81,
            Response::BufferFull => 0x82,
            Response::CrcMismatch => 0x83,
            Response::QueryTooBig => 0x84,
            Response::NotSupported => 0x85,
            Response::DownstreamTimeout => 0x87,
            Response::ToolLockTimeout => 0x88,
            Response::CancelBuild => 0x89,
            Response::ActiveLocalBuild => 0x8A,
            Response::Overheat => 0x8B,
            Response::PacketTimeout => 0x8C,
            Response::Unknown(b) => b,
        }
    }
}

/// Host queries the streaming code uses.
pub mod query {
    /// Version: host version u16 → firmware version u16.
    pub const GET_VERSION: u8 = 0;
    /// Free bytes in the command buffer → u32.
    pub const GET_BUFFER_SIZE: u8 = 2;
    /// Abort immediately: the machine stops, its buffer is emptied and its heaters
    /// go off; the job is over (a second Ctrl-C).
    pub const ABORT: u8 = 7;
    /// Build statistics → state u8, hours u8, minutes u8, commands run u32, u32.
    pub const GET_BUILD_STATS: u8 = 24;
    /// Tool query: tool index u8, sub-query u8 → the sub-query's answer.
    pub const TOOL_QUERY: u8 = 10;
    /// Tool sub-queries answered with a temperature u16 (°C).
    pub const TOOLHEAD_TEMPERATURE: u8 = 2;
    pub const PLATFORM_TEMPERATURE: u8 = 30;
    pub const TOOLHEAD_TARGET: u8 = 32;
    pub const PLATFORM_TARGET: u8 = 33;
}

/// The payload length of the action command starting `bytes` (its code included),
/// or None when the code is unknown or the bytes are cut short.
pub fn command_len(bytes: &[u8]) -> Option<usize> {
    let code = *bytes.first()?;
    let fixed = match code {
        131 | 132 => 7,
        133 => 4,
        134 => 1,
        135 => 5,
        137 => 1,
        139 => 24,
        140 => 20,
        141 => 5,
        142 => 25,
        143 | 144 => 1,
        145 => 2,
        146 => 5,
        147 => 5,
        148 => 4,
        150 => 2,
        151 => 1,
        152 => 1,
        154 => 1,
        155 => 31,
        156 => 1,
        136 => {
            // tool, action, length, payload
            let n = *bytes.get(3)? as usize;
            return (bytes.len() > 3 + n).then_some(4 + n);
        }
        149 | 153 => {
            // A 5-byte header (code and four fields), then a NUL-terminated string.
            let header = 5;
            let end = bytes.get(header..)?.iter().position(|&b| b == 0)?;
            return Some(header + end + 1);
        }
        _ => return None,
    };
    (bytes.len() > fixed).then_some(fixed + 1)
}

/// Split an x3g file into its command payloads.
pub fn split_commands(bytes: &[u8]) -> Result<Vec<Vec<u8>>, S3gError> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let len = command_len(&bytes[i..]).ok_or(S3gError::BadX3g {
            offset: i,
            code: bytes[i],
        })?;
        out.push(bytes[i..i + len].to_vec());
        i += len;
    }
    Ok(out)
}

/// A command as text, for logs and test failures: `155 x=444 y=0 … ` etc.
pub fn describe(payload: &[u8]) -> String {
    let i32_at = |o: usize| {
        payload
            .get(o..o + 4)
            .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .unwrap_or(0)
    };
    match payload.first() {
        Some(139) | Some(155) => format!(
            "{} x={} y={} z={} a={} b={} rest={}",
            payload[0],
            i32_at(1),
            i32_at(5),
            i32_at(9),
            i32_at(13),
            i32_at(17),
            hex(&payload[21..])
        ),
        _ => hex(payload),
    }
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[derive(Debug, Error)]
pub enum S3gError {
    #[error("x3g data at byte {offset}: unknown command code {code}")]
    BadX3g { offset: usize, code: u8 },
    #[error("the printer never answered packet {index} (command {code}) after {tries} tries")]
    NoReply { index: usize, code: u8, tries: u32 },
    #[error("the printer refused packet {index} (command {code}): {response:?}")]
    Refused {
        index: usize,
        code: u8,
        response: Response,
    },
    #[error(
        "the port went away ({reason}) at packet {index} and did not come back within {grace_s:.0} s"
    )]
    Disconnected {
        reason: String,
        index: usize,
        grace_s: f64,
    },
    /// The board's command count went back: it restarted and lost the commands it
    /// had buffered, and nothing tells which of the acknowledged ones ran. Sending on
    /// would print over the part from a wrong place, and starting over would print a
    /// second part on the first.
    #[error(
        "the printer restarted during the job: it has taken {count} commands since, after {acknowledged} of the job's packets were acknowledged, and which of those ran before the restart is unknown; tilekit stopped rather than print over the part (clear the bed and start the job again)"
    )]
    Restarted { acknowledged: usize, count: u64 },
    #[error("serial write failed at packet {index}")]
    Write {
        index: usize,
        #[source]
        source: std::io::Error,
    },
}

#[derive(Debug, Error)]
pub enum EncodeError {
    #[error("line {line}: {command} is not supported for the Replicator 2 ({why})")]
    Unsupported {
        line: usize,
        command: String,
        why: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_matches_the_protocol_check_value() {
        // Maxim CRC-8 check value for "123456789".
        assert_eq!(crc8(b"123456789"), 0xA1);
        let p = frame(&[0x85, 0xf4, 0x01, 0, 0]);
        assert_eq!(p[0], START);
        assert_eq!(p[1], 5);
        assert_eq!(*p.last().unwrap(), crc8(&[0x85, 0xf4, 0x01, 0, 0]));
    }

    #[test]
    fn commands_split_by_their_lengths() {
        let bytes = [
            vec![133, 1, 0, 0, 0],
            vec![136, 0, 3, 2, 220, 0],
            vec![153, 0, 0, 0, 0, b'a', 0],
            vec![154, 0],
        ]
        .concat();
        let parts = split_commands(&bytes).unwrap();
        assert_eq!(parts.len(), 4);
        assert!(split_commands(&[200]).is_err());
    }
}
