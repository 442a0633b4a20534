//! Pseudo-terminals for the simulated printer: the simulator holds the master side,
//! the host opens the slave device like any serial port.

use std::ffi::CStr;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::path::PathBuf;
use std::time::Duration;

/// A pseudo-terminal pair. The simulator keeps a slave descriptor of its own open:
/// without it the master reports a hang-up whenever no host is connected.
pub struct Pty {
    master: OwnedFd,
    _slave: OwnedFd,
    path: PathBuf,
}

fn check(ret: libc::c_int) -> io::Result<libc::c_int> {
    if ret < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(ret)
    }
}

impl Pty {
    /// A new pair in raw mode (no echo, no line editing, 8-bit clean).
    pub fn open() -> io::Result<Pty> {
        // SAFETY: plain libc calls on descriptors this function owns; every return
        // value is checked, and the descriptors are wrapped in OwnedFd at once.
        unsafe {
            let m = check(libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY))?;
            let master = OwnedFd::from_raw_fd(m);
            check(libc::grantpt(m))?;
            check(libc::unlockpt(m))?;
            let mut name = [0 as libc::c_char; 128];
            check(libc::ptsname_r(m, name.as_mut_ptr(), name.len()))?;
            let path = PathBuf::from(CStr::from_ptr(name.as_ptr()).to_string_lossy().into_owned());
            let s = check(libc::open(
                name.as_ptr(),
                libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC,
            ))?;
            let slave = OwnedFd::from_raw_fd(s);
            let mut t: libc::termios = std::mem::zeroed();
            check(libc::tcgetattr(s, &mut t))?;
            libc::cfmakeraw(&mut t);
            check(libc::tcsetattr(s, libc::TCSANOW, &t))?;
            let flags = check(libc::fcntl(m, libc::F_GETFL))?;
            check(libc::fcntl(m, libc::F_SETFL, flags | libc::O_NONBLOCK))?;
            Ok(Pty {
                master,
                _slave: slave,
                path,
            })
        }
    }

    /// The slave device a host opens, e.g. `/dev/pts/7`.
    pub fn path(&self) -> &PathBuf {
        &self.path
    }

    pub fn fd(&self) -> RawFd {
        self.master.as_raw_fd()
    }

    /// Wait up to `timeout` for input; true when some is ready.
    pub fn wait_readable(&self, timeout: Duration) -> bool {
        let mut p = libc::pollfd {
            fd: self.fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().min(i32::MAX as u128) as libc::c_int;
        // SAFETY: one valid pollfd on the stack.
        let r = unsafe { libc::poll(&mut p, 1, ms) };
        r > 0 && (p.revents & libc::POLLIN) != 0
    }

    /// Non-blocking read of at most `buf.len()` bytes; 0 when nothing is there.
    pub fn read(&self, buf: &mut [u8]) -> io::Result<usize> {
        // SAFETY: buf is valid for buf.len() bytes.
        let r = unsafe { libc::read(self.fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if r < 0 {
            let e = io::Error::last_os_error();
            if e.kind() == io::ErrorKind::WouldBlock || e.kind() == io::ErrorKind::Interrupted {
                return Ok(0);
            }
            return Err(e);
        }
        Ok(r as usize)
    }

    /// Write all of `bytes`, waiting while the terminal's buffer is full.
    pub fn write_all(&self, mut bytes: &[u8]) -> io::Result<()> {
        while !bytes.is_empty() {
            // SAFETY: bytes is valid for bytes.len() bytes.
            let r = unsafe { libc::write(self.fd(), bytes.as_ptr().cast(), bytes.len()) };
            if r < 0 {
                let e = io::Error::last_os_error();
                if e.kind() == io::ErrorKind::WouldBlock || e.kind() == io::ErrorKind::Interrupted {
                    std::thread::sleep(Duration::from_millis(1));
                    continue;
                }
                return Err(e);
            }
            bytes = &bytes[r as usize..];
        }
        Ok(())
    }

    /// Bytes written to the host that it has not read yet.
    pub fn unread_by_host(&self) -> usize {
        let mut n: libc::c_int = 0;
        // SAFETY: FIONREAD on our own slave descriptor writes one int.
        let r = unsafe { libc::ioctl(self._slave.as_raw_fd(), libc::FIONREAD, &mut n) };
        if r < 0 { 0 } else { n as usize }
    }

    /// Throw away everything the host wrote that was not read yet (what a reset
    /// board's UART loses).
    pub fn discard_input(&self) {
        let mut buf = [0u8; 4096];
        while matches!(self.read(&mut buf), Ok(n) if n > 0) {}
    }
}
