//! Serving an emulated chain on a pseudo-terminal: the client opens the slave path like any
//! serial port (`/dev/pts/N`) and talks Protocol 2.0 to it.

use std::ffi::CStr;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Instant;

use crate::dynamixel::protocol::Framer;

use super::chain::{Chain, ChainOptions, TimeMode};

/// Errors creating the pseudo-terminal.
#[derive(Debug, thiserror::Error)]
pub enum PtyError {
    /// openpty(3) or termios failed.
    #[error("cannot create a pseudo-terminal: {0}")]
    Open(std::io::Error),
}

/// A running emulator: a thread serving the chain on a pty.
#[derive(Debug)]
pub struct Emulator {
    path: PathBuf,
    chain: Arc<Mutex<Chain>>,
    stop: Arc<AtomicBool>,
    busy: Arc<AtomicBool>,
    master_fd: i32,
    thread: Option<JoinHandle<()>>,
}

fn set_raw(fd: i32) -> std::io::Result<()> {
    // SAFETY: termios is plain data; fd is a valid open terminal descriptor owned by the caller.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(fd, &mut t) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        libc::cfmakeraw(&mut t);
        if libc::tcsetattr(fd, libc::TCSANOW, &t) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

fn open_pty() -> std::io::Result<(OwnedFd, OwnedFd, PathBuf)> {
    let mut master = -1;
    let mut slave = -1;
    let mut name = [0 as libc::c_char; 128];
    // SAFETY: all pointers are valid for the call; name has room for a pts path.
    let r = unsafe { libc::openpty(&mut master, &mut slave, name.as_mut_ptr(), std::ptr::null(), std::ptr::null()) };
    if r != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: openpty returned two fresh descriptors that we now own.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    // SAFETY: openpty wrote a NUL-terminated path into name.
    let path = unsafe { CStr::from_ptr(name.as_ptr()) }.to_string_lossy().into_owned();
    set_raw(slave.as_raw_fd())?;
    set_raw(master.as_raw_fd())?;
    // SAFETY: setting FD_CLOEXEC on descriptors we own.
    unsafe {
        libc::fcntl(master.as_raw_fd(), libc::F_SETFD, libc::FD_CLOEXEC);
        libc::fcntl(slave.as_raw_fd(), libc::F_SETFD, libc::FD_CLOEXEC);
    }
    Ok((master, slave, PathBuf::from(path)))
}

/// A new pseudo-terminal pair in raw mode (bytes pass unchanged, no echo): its master side, its
/// slave side and the slave's path (`/dev/pts/N`). Both close on exec; pass the slave as a child
/// process's stdin (`Stdio::from`) to give it a terminal, and write to the master what a person
/// would type (e.g. `b"\n"` for Enter).
pub fn terminal_pair() -> Result<(OwnedFd, OwnedFd, PathBuf), PtyError> {
    open_pty().map_err(PtyError::Open)
}

impl Emulator {
    /// Create the pty and start serving `opts` on it.
    pub fn spawn(opts: ChainOptions) -> Result<Self, PtyError> {
        let (master, slave, path) = open_pty().map_err(PtyError::Open)?;
        let chain = Arc::new(Mutex::new(Chain::new(opts)));
        let stop = Arc::new(AtomicBool::new(false));
        let busy = Arc::new(AtomicBool::new(false));
        let master_fd = master.as_raw_fd();
        let (c, s, b) = (chain.clone(), stop.clone(), busy.clone());
        let thread = std::thread::Builder::new()
            .name("dxl-emulator".into())
            .spawn(move || serve(master, slave, c, s, b))
            .map_err(PtyError::Open)?;
        Ok(Self { path, chain, stop, busy, master_fd, thread: Some(thread) })
    }

    /// The slave side to open as a serial port, e.g. `/dev/pts/3`.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// Lock the chain (inspect servos, inject faults). Keep the lock short.
    pub fn chain(&self) -> MutexGuard<'_, Chain> {
        self.chain.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Wait (up to 2 s) until every byte the client has written was read and answered (delayed
    /// replies included), so a test can inspect the chain right after an instruction that has no
    /// reply (sync write, broadcast).
    pub fn settle(&self) {
        let deadline = Instant::now() + std::time::Duration::from_secs(2);
        let mut quiet = 0;
        while quiet < 2 && Instant::now() < deadline && self.is_running() {
            let mut pending: libc::c_int = 0;
            // SAFETY: FIONREAD writes one int; master_fd stays open while the thread runs.
            let r = unsafe { libc::ioctl(self.master_fd, libc::FIONREAD, &mut pending) };
            if r == 0 && pending == 0 && !self.busy.load(Ordering::SeqCst) {
                quiet += 1;
            } else {
                quiet = 0;
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
    }

    /// True while the serving thread runs (it ends on stop or disconnect).
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stop serving and wait for the thread.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.stop();
    }
}

fn write_all(fd: i32, bytes: &[u8]) {
    let mut off = 0;
    while off < bytes.len() {
        // SAFETY: writing from a valid buffer slice.
        let w = unsafe { libc::write(fd, bytes[off..].as_ptr().cast(), bytes.len() - off) };
        if w <= 0 {
            break;
        }
        off += w as usize;
    }
}

/// Replies waiting for their time (reply delay, the board's late broadcast-ping answer), in due
/// order.
#[derive(Default)]
struct Outbox {
    queue: std::collections::VecDeque<(Instant, Vec<u8>)>,
}

impl Outbox {
    fn push(&mut self, due: Instant, bytes: Vec<u8>) {
        let at = self.queue.iter().position(|(d, _)| *d > due).unwrap_or(self.queue.len());
        self.queue.insert(at, (due, bytes));
    }

    /// Write everything due at `now`.
    fn flush(&mut self, fd: i32, now: Instant) {
        while self.queue.front().is_some_and(|(d, _)| *d <= now) {
            if let Some((_, b)) = self.queue.pop_front() {
                write_all(fd, &b);
            }
        }
    }

    /// How long to wait for input before the next reply is due (at most 20 ms).
    fn wait(&self, now: Instant) -> std::time::Duration {
        let max = std::time::Duration::from_millis(20);
        self.queue.front().map_or(max, |(d, _)| d.saturating_duration_since(now).min(max))
    }
}

fn serve(master: OwnedFd, slave: OwnedFd, chain: Arc<Mutex<Chain>>, stop: Arc<AtomicBool>, busy: Arc<AtomicBool>) {
    let fd = master.as_raw_fd();
    let mut framer = Framer::new(4096);
    let mut out = Vec::with_capacity(4096);
    let mut outbox = Outbox::default();
    let mut last = Instant::now();
    let delay = std::time::Duration::from_secs_f64(chain.lock().map(|c| c.reply_delay_s()).unwrap_or(0.0));
    loop {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        let wait = outbox.wait(Instant::now());
        let ts = libc::timespec { tv_sec: 0, tv_nsec: wait.subsec_nanos() as libc::c_long };
        let mut pfd = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
        // SAFETY: pfd and ts are valid for the duration of the call; no signal mask change.
        let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        let wall = matches!(chain.lock().map(|c| c.time_mode()).unwrap_or(TimeMode::Wall), TimeMode::Wall);
        if wall {
            let now = Instant::now();
            let dt = now.duration_since(last).as_secs_f64();
            last = now;
            if let Ok(mut c) = chain.lock() {
                c.advance(dt);
            }
        }
        if chain.lock().map(|c| c.is_disconnected()).unwrap_or(true) {
            break;
        }
        outbox.flush(fd, Instant::now());
        if r > 0 && pfd.revents & libc::POLLIN != 0 {
            busy.store(true, Ordering::SeqCst);
        }
        if r <= 0 || pfd.revents & libc::POLLIN == 0 {
            if r > 0 && pfd.revents & (libc::POLLERR | libc::POLLNVAL) != 0 {
                break;
            }
            busy.store(!outbox.queue.is_empty(), Ordering::SeqCst);
            continue;
        }
        let arrived = Instant::now();
        let spare = framer.spare();
        // SAFETY: spare is a valid writable buffer of spare.len() bytes.
        let n = unsafe { libc::read(fd, spare.as_mut_ptr().cast(), spare.len()) };
        if n <= 0 {
            busy.store(!outbox.queue.is_empty(), Ordering::SeqCst);
            continue;
        }
        framer.commit(n as usize);
        out.clear();
        let late = {
            let Ok(mut c) = chain.lock() else { break };
            while let Some(frame) = framer.next_frame() {
                c.handle_frame(frame, &mut out);
            }
            if c.is_disconnected() {
                break;
            }
            c.take_deferred()
        };
        for d in late {
            outbox.push(arrived + delay + std::time::Duration::from_secs_f64(d.after_s.max(0.0)), d.bytes);
        }
        if !out.is_empty() {
            if delay.is_zero() && outbox.queue.is_empty() {
                write_all(fd, &out);
            } else {
                outbox.push(arrived + delay, out.clone());
            }
        }
        outbox.flush(fd, Instant::now());
        busy.store(!outbox.queue.is_empty(), Ordering::SeqCst);
    }
    // Dropping both ends makes the client's port fail (EIO), like a cable pulled.
    drop(slave);
    drop(master);
}
