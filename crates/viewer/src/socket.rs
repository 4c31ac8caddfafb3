//! `view --stats-socket PATH`: the attach point of the terminal profiler. A Unix socket that
//! streams every displayed frame's statistics in the `--stats-jsonl` schema (one JSON object a
//! line) to every connected client, and takes one-line commands from each:
//!
//! the lines of `hc_session::LiveCommand` (`method raster`, `level 3|auto|finer|coarser`,
//! `profile balanced`, `effect fog on|off|toggle`, `pause`, `resume`, `screenshot [PATH]`).
//!
//! Each command gets one line back, `ok: ...` or `error: ...`. Clients may come and go at any
//! time; a slow client misses lines rather than slowing the viewer, a vanished one is dropped,
//! and garbage gets an error line: none of it disturbs the frames.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use hc_session::{LiveCommand, LiveCommandError};

use crate::live::Shared;

/// Why the socket cannot be opened.
#[derive(Debug, thiserror::Error)]
pub enum SocketError {
    /// Something is already at the path.
    #[error("{}: exists (another viewer's socket, or a file): choose another --stats-socket path or remove it", .0.display())]
    Exists(PathBuf),
    /// Binding failed.
    #[error("{}: cannot listen: {cause}", path.display())]
    Bind {
        /// The path.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
}

type Clients = Arc<Mutex<Vec<UnixStream>>>;

/// The listening socket; removed (and its threads told to stop) on drop.
pub struct StatsSocket {
    path: PathBuf,
    clients: Clients,
    stop: Arc<AtomicBool>,
}

impl StatsSocket {
    /// Listens at `path`; commands change `shared`.
    pub fn bind(path: &Path, shared: Arc<Shared>) -> Result<StatsSocket, SocketError> {
        if path.exists() || path.symlink_metadata().is_ok() {
            return Err(SocketError::Exists(path.to_path_buf()));
        }
        let listener = UnixListener::bind(path).map_err(|cause| SocketError::Bind {
            path: path.to_path_buf(),
            cause,
        })?;
        listener
            .set_nonblocking(true)
            .map_err(|cause| SocketError::Bind {
                path: path.to_path_buf(),
                cause,
            })?;
        let clients: Clients = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (clients.clone(), stop.clone());
        std::thread::Builder::new()
            .name("stats-socket".into())
            .spawn(move || accept_loop(&listener, &c, &s, &shared))
            .map_err(|cause| SocketError::Bind {
                path: path.to_path_buf(),
                cause,
            })?;
        Ok(StatsSocket {
            path: path.to_path_buf(),
            clients,
            stop,
        })
    }

    /// A writer that sends each complete line written to it to every client.
    pub fn writer(&self) -> LineCast {
        LineCast {
            buf: Vec::new(),
            clients: self.clients.clone(),
        }
    }
}

impl Drop for StatsSocket {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = std::fs::remove_file(&self.path);
    }
}

fn accept_loop(
    listener: &UnixListener,
    clients: &Clients,
    stop: &AtomicBool,
    shared: &Arc<Shared>,
) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let _ = stream.set_nonblocking(false);
                let (Ok(reader), Ok(writer)) = (stream.try_clone(), stream.try_clone()) else {
                    continue;
                };
                // Frames are sent without blocking (MSG_DONTWAIT on each send: the descriptors
                // share one file description, whose O_NONBLOCK would also stop the reader).
                clients
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .push(writer);
                let shared = shared.clone();
                let _ = std::thread::Builder::new()
                    .name("stats-client".into())
                    .spawn(move || serve(reader, stream, &shared));
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

/// Reads a client's commands, one a line (at most 4 KiB each), and answers each.
fn serve(reader: UnixStream, mut reply: UnixStream, shared: &Shared) {
    let mut lines = BufReader::new(reader);
    loop {
        let mut line = String::new();
        match (&mut lines).take(4096).read_line(&mut line) {
            Ok(0) | Err(_) => return, // gone (or not text): nothing to answer
            Ok(_) => {}
        }
        let answer = match command(line.trim(), shared) {
            Ok(s) => format!("ok: {s}\n"),
            Err(s) => format!("error: {s}\n"),
        };
        if send_all(&mut reply, answer.as_bytes(), 0).is_err() {
            return;
        }
    }
}

/// Applies one command line ([`LiveCommand`]'s protocol) to the live state: the whole line
/// is read before anything changes, so a bad one changes nothing.
pub fn command(line: &str, shared: &Shared) -> Result<String, LiveCommandError> {
    let cmd: LiveCommand = line.parse()?;
    let said = cmd.apply(&mut *shared.lock())?;
    shared.notify();
    Ok(said)
}

/// Writes all of `bytes` without raising SIGPIPE on a client that went away (the program
/// restores SIGPIPE's default so that `info | head` ends quietly).
/// `flags` adds to MSG_NOSIGNAL (MSG_DONTWAIT for frames).
fn send_all(s: &mut UnixStream, mut bytes: &[u8], flags: libc::c_int) -> std::io::Result<()> {
    let whole = bytes.len();
    while !bytes.is_empty() {
        // SAFETY: a valid socket and buffer; MSG_NOSIGNAL turns EPIPE into an error return.
        let n = unsafe {
            libc::send(
                s.as_raw_fd(),
                bytes.as_ptr().cast(),
                bytes.len(),
                libc::MSG_NOSIGNAL | flags,
            )
        };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::WouldBlock && bytes.len() < whole {
                // Half a line out: the client's stream cannot be mended.
                return Err(std::io::Error::from(std::io::ErrorKind::BrokenPipe));
            }
            return Err(e);
        }
        bytes = &bytes[n as usize..];
    }
    s.flush()
}

/// Sends each complete line written to it to every connected client; a client whose socket
/// is full misses the line, one that has gone is dropped.
pub struct LineCast {
    buf: Vec<u8>,
    clients: Clients,
}

impl Write for LineCast {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(data);
        if self.buf.last() == Some(&b'\n') {
            let mut clients = self.clients.lock().unwrap_or_else(PoisonError::into_inner);
            let line = &self.buf;
            clients.retain_mut(|c| match send_all(c, line, libc::MSG_DONTWAIT) {
                Ok(()) => true,
                Err(e) => e.kind() == std::io::ErrorKind::WouldBlock,
            });
            self.buf.clear();
        }
        Ok(data.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::live::{LevelChoice, test_state};
    use hc_cast::Method;

    #[test]
    fn commands_change_the_state_and_garbage_gets_an_error() {
        let shared = Shared::new(test_state());
        assert_eq!(
            command("method quadtree", &shared).unwrap(),
            "method quadtree"
        );
        assert_eq!(shared.lock().method, Method::Quadtree);
        assert!(
            command("method fastest", &shared)
                .unwrap_err()
                .to_string()
                .contains("unknown method")
        );
        command("level 2", &shared).unwrap();
        assert_eq!(shared.lock().level, LevelChoice::Fixed(2));
        command("level auto", &shared).unwrap();
        assert_eq!(shared.lock().level, LevelChoice::Auto);
        assert!(command("level 99", &shared).is_err());
        command("effect fog on", &shared).unwrap();
        assert!(shared.lock().effects.fog.is_some());
        assert!(
            command("effect fog on", &shared)
                .unwrap()
                .contains("already on")
        );
        command("effect fog toggle", &shared).unwrap();
        assert!(shared.lock().effects.fog.is_none());
        command("profile fast", &shared).unwrap();
        assert_eq!(shared.lock().profile, 2);
        assert!(command("profile turbo", &shared).is_err());
        command("pause", &shared).unwrap();
        assert!(shared.lock().paused);
        command("resume", &shared).unwrap();
        assert!(!shared.lock().paused);
        for bad in [
            "",
            "banana",
            "pause now",
            "\u{0}\u{1}",
            "effect fog sideways",
        ] {
            assert!(command(bad, &shared).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn clients_come_and_go_and_each_gets_every_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sock");
        let shared = Shared::new(test_state());
        let sock = StatsSocket::bind(&path, shared.clone()).unwrap();
        assert!(matches!(
            StatsSocket::bind(&path, shared.clone()),
            Err(SocketError::Exists(_))
        ));
        let mut a = UnixStream::connect(&path).unwrap();
        let gone = UnixStream::connect(&path).unwrap();
        let b = UnixStream::connect(&path).unwrap();
        // Wait until the three are accepted.
        let t0 = std::time::Instant::now();
        while sock.clients.lock().unwrap().len() < 3 {
            assert!(t0.elapsed() < Duration::from_secs(5), "not accepted");
            std::thread::sleep(Duration::from_millis(10));
        }
        drop(gone);
        let mut w = sock.writer();
        for k in 0..3 {
            write!(w, "{{\"frame\": {k}}}").unwrap();
            w.write_all(b"\n").unwrap();
        }
        let mut rb = BufReader::new(b);
        for k in 0..3 {
            let mut line = String::new();
            rb.read_line(&mut line).unwrap();
            assert_eq!(line, format!("{{\"frame\": {k}}}\n"));
        }
        assert_eq!(
            sock.clients.lock().unwrap().len(),
            2,
            "the vanished client is dropped"
        );
        a.write_all(b"banana\nmethod naive\n").unwrap();
        let mut ra = BufReader::new(a.try_clone().unwrap());
        let mut skip = String::new();
        for _ in 0..3 {
            skip.clear();
            ra.read_line(&mut skip).unwrap(); // the three frames
        }
        let mut answer = String::new();
        ra.read_line(&mut answer).unwrap();
        assert!(
            answer.starts_with("error: unknown command 'banana'"),
            "{answer}"
        );
        answer.clear();
        ra.read_line(&mut answer).unwrap();
        assert_eq!(answer, "ok: method naive\n");
        assert_eq!(shared.lock().method, Method::Naive);
        drop(sock);
        assert!(!path.exists(), "the socket file is removed");
    }
}
