//! The serial link behind a trait, so the protocol code runs against anything that
//! reads and writes with a timeout: a real port (the `serialport` crate), or a
//! pseudo-terminal in tests.

use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use thiserror::Error;

/// A byte link to a printer. `read` returns `ErrorKind::TimedOut` when nothing
/// arrived within the timeout, and an error or `Ok(0)` when the link is gone.
pub trait Port: Read + Write + Send {
    fn set_timeout(&mut self, timeout: Duration) -> io::Result<()>;
    /// Pulse DTR, which resets most printer boards (an Arduino's auto-reset). Links
    /// without modem lines (pseudo-terminals) ignore it.
    fn pulse_reset(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[derive(Debug, Error)]
pub enum PortError {
    #[error("serial port {path} does not exist")]
    NotFound { path: PathBuf },
    #[error("serial port {path} is busy (another program has it open)")]
    Busy { path: PathBuf },
    #[error("cannot open serial port {path}: {message}")]
    Open { path: PathBuf, message: String },
}

impl PortError {
    pub fn hint(&self) -> Option<&'static str> {
        match self {
            PortError::NotFound { .. } => {
                Some("check the cable and the device name (ls /dev/ttyUSB* /dev/ttyACM*)")
            }
            PortError::Busy { .. } => {
                Some("close the other program (a terminal, OctoPrint, another tilekit)")
            }
            PortError::Open { .. } => None,
        }
    }
}

/// A real serial port.
pub struct SerialPort {
    inner: serialport::TTYPort,
}

impl SerialPort {
    /// Open `path` at `baud`, 8N1, exclusive (a second opener gets "busy").
    pub fn open(path: &Path, baud: u32) -> Result<SerialPort, PortError> {
        let name = path.to_string_lossy().into_owned();
        if !path.exists() {
            return Err(PortError::NotFound {
                path: path.to_path_buf(),
            });
        }
        let inner = serialport::new(name, baud)
            .timeout(Duration::from_millis(100))
            .open_native()
            .map_err(|e| classify(path, e))?;
        Ok(SerialPort { inner })
    }
}

fn classify(path: &Path, e: serialport::Error) -> PortError {
    let message = e.to_string();
    let lower = message.to_lowercase();
    if matches!(e.kind, serialport::ErrorKind::NoDevice) && !path.exists() {
        PortError::NotFound {
            path: path.to_path_buf(),
        }
    } else if lower.contains("busy")
        || lower.contains("lock")
        || lower.contains("would block")
        || lower.contains("resource temporarily unavailable")
    {
        PortError::Busy {
            path: path.to_path_buf(),
        }
    } else {
        PortError::Open {
            path: path.to_path_buf(),
            message,
        }
    }
}

impl Read for SerialPort {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.inner.read(buf)
    }
}

impl Write for SerialPort {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.inner.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl Port for SerialPort {
    fn set_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        use serialport::SerialPort as _;
        self.inner
            .set_timeout(timeout)
            .map_err(|e| io::Error::other(e.to_string()))
    }

    fn pulse_reset(&mut self) -> io::Result<()> {
        use serialport::SerialPort as _;
        // Pseudo-terminals have no modem lines: the ioctl fails and there is nothing
        // to reset, so a failure here is not an error.
        if self.inner.write_data_terminal_ready(false).is_ok() {
            std::thread::sleep(Duration::from_millis(100));
            let _ = self.inner.write_data_terminal_ready(true);
        }
        Ok(())
    }
}

/// Whether an I/O error means the link itself is gone (cable pulled, device
/// removed), as opposed to a timeout or an interrupted call.
pub fn is_disconnect(e: &io::Error) -> bool {
    !matches!(
        e.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::Interrupted | io::ErrorKind::WouldBlock
    )
}

/// Reads whole lines from a port, keeping partial input between calls.
pub struct LineReader {
    pending: Vec<u8>,
}

impl Default for LineReader {
    fn default() -> Self {
        Self::new()
    }
}

pub enum ReadLine {
    Line(String),
    TimedOut,
    Disconnected(String),
}

impl LineReader {
    pub fn new() -> LineReader {
        LineReader {
            pending: Vec::new(),
        }
    }

    pub fn clear(&mut self) {
        self.pending.clear();
    }

    /// A complete line already received, without reading more.
    pub fn buffered_line(&mut self) -> Option<String> {
        while let Some(pos) = self.pending.iter().position(|&b| b == b'\n' || b == b'\r') {
            let line: Vec<u8> = self.pending.drain(..=pos).collect();
            let text = String::from_utf8_lossy(&line[..line.len() - 1])
                .trim()
                .to_owned();
            if !text.is_empty() {
                return Some(text);
            }
        }
        None
    }

    /// The next line (without its line ending), or a timeout after one read.
    pub fn read_line(&mut self, port: &mut dyn Port) -> ReadLine {
        loop {
            if let Some(pos) = self.pending.iter().position(|&b| b == b'\n' || b == b'\r') {
                let line: Vec<u8> = self.pending.drain(..=pos).collect();
                let text = String::from_utf8_lossy(&line[..line.len() - 1])
                    .trim()
                    .to_owned();
                if text.is_empty() {
                    continue;
                }
                return ReadLine::Line(text);
            }
            let mut buf = [0u8; 512];
            match port.read(&mut buf) {
                Ok(0) => return ReadLine::Disconnected("end of file".to_owned()),
                Ok(n) => self.pending.extend_from_slice(&buf[..n]),
                Err(e) if !is_disconnect(&e) => return ReadLine::TimedOut,
                Err(e) => return ReadLine::Disconnected(e.to_string()),
            }
        }
    }
}
