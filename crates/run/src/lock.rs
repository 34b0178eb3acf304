//! One writer per run directory: an advisory lock on `RUN_DIR/magevo.lock`.
//!
//! `optimize` (fresh or `--resume`) and `verify` take the lock before they read or write anything
//! else in the directory; a second job on the same directory is refused at once with the holder's
//! host, PID, job and start time, which the holder writes into the lock file. The lock is a
//! `flock(2)` on the open file, so the kernel releases it whenever its holder exits, however it
//! exits. A holder that exits cleanly also empties the file; a file that still names a holder while
//! nobody holds the lock was left by a job that was killed (`kill -9`, a crash, a lost machine).
//! That *stale* lock is reported and taken over only when the caller asks for it
//! (`--take-over-lock`), since only the operator knows that the other job is really gone.
//!
//! On NFS, Linux emulates `flock` with byte-range locks the server coordinates, so two machines
//! exclude each other as long as the mount has locking (not `nolock` or `local_lock=flock`/`all`).
//! Where the lock is local to each machine, the holder written in the file still refuses the
//! second machine: it names another host, whose processes this machine cannot see. Where the
//! filesystem has no locks at all, the file's contents are the only guard (a race between two jobs
//! started in the same instant is then possible); the documentation says so (docs/run-directory.md).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};

/// The lock file's name inside a run directory.
pub const LOCK_FILE: &str = "magevo.lock";

/// Who holds (or held) a run directory's lock: what the holder writes into the lock file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// The holder's host name.
    pub host: String,
    /// Its process id on that host.
    pub pid: u32,
    /// The job: `optimize`, `resume`, `verify`.
    pub job: String,
    /// When it took the lock, s since the Unix epoch.
    pub since_unix_s: u64,
}

impl Holder {
    /// This process, doing `job`.
    pub fn this_process(job: &str) -> Self {
        Self {
            host: host_name(),
            pid: std::process::id(),
            job: job.into(),
            since_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        }
    }

    /// The lock file's text: one `key=value` per line.
    pub fn to_text(&self) -> String {
        format!(
            "host={}\npid={}\njob={}\nsince_unix_s={}\n",
            self.host, self.pid, self.job, self.since_unix_s
        )
    }

    /// Reads a lock file's text; None when it names no holder (empty: released cleanly) or is not
    /// a holder record at all. Never fails: a damaged lock file is treated as naming nobody known.
    pub fn parse(text: &str) -> Option<Self> {
        let mut host = None;
        let mut pid = None;
        let mut job = String::new();
        let mut since = 0;
        for line in text.lines() {
            let Some((k, v)) = line.split_once('=') else {
                continue;
            };
            match k.trim() {
                "host" => host = Some(v.trim().to_string()),
                "pid" => pid = v.trim().parse().ok(),
                "job" => job = v.trim().to_string(),
                "since_unix_s" => since = v.trim().parse().unwrap_or(0),
                _ => {}
            }
        }
        Some(Self {
            host: host.filter(|h| !h.is_empty())?,
            pid: pid?,
            job,
            since_unix_s: since,
        })
    }

    /// "`job` (pid P on host H, since T)".
    pub fn describe(&self) -> String {
        let job = if self.job.is_empty() {
            "a magevo job"
        } else {
            &self.job
        };
        format!(
            "{job} (pid {} on host {}, since {})",
            self.pid,
            self.host,
            utc_time(self.since_unix_s)
        )
    }

    /// Whether this holder is a process on this host that is still running.
    fn alive_here(&self) -> Option<bool> {
        (self.host == host_name()).then(|| pid_alive(self.pid))
    }
}

/// `t` s after the Unix epoch as "YYYY-MM-DD hh:mm:ss UTC" (the proleptic Gregorian calendar,
/// days to a civil date as in Howard Hinnant's `civil_from_days`).
fn utc_time(t: u64) -> String {
    let (days, secs) = ((t / 86_400) as i64, t % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC",
        secs / 3_600,
        secs / 60 % 60,
        secs % 60
    )
}

/// Why a run directory's lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another job holds the lock now.
    #[error(
        "{dir} is in use by {holder}; wait for it to finish or stop it (a second writer would \
         interleave the run's files)",
        dir = dir.display(),
        holder = holder.as_ref().map(Holder::describe).unwrap_or_else(|| "another magevo job".into())
    )]
    Held {
        /// The run directory.
        dir: PathBuf,
        /// The holder, if its lock file names it.
        holder: Option<Holder>,
    },
    /// Nobody holds the lock, but the file names a holder that did not release it.
    #[error(
        "{dir}: stale lock ({path}) left by {holder}: {why}; if no job uses this directory any \
         more, rerun with --take-over-lock",
        dir = dir.display(),
        path = LOCK_FILE,
        holder = holder.describe()
    )]
    Stale {
        /// The run directory.
        dir: PathBuf,
        /// The holder it names.
        holder: Holder,
        /// Why it is taken for stale, in words.
        why: String,
    },
    /// The lock file is a symbolic link, or cannot be opened, read or written.
    #[error("{}: {reason}", path.display())]
    File {
        /// The lock file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}

/// A held run-directory lock; released (and the file emptied) when dropped.
#[derive(Debug)]
pub struct RunLock {
    file: File,
    path: PathBuf,
    /// The stale holder this lock was taken over from, if it was.
    pub taken_over: Option<Holder>,
    /// False where the filesystem has no advisory locks: only the file's contents guard it.
    pub kernel_lock: bool,
}

impl RunLock {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        unregister(&self.file);
        // A clean release names nobody, so the next job does not mistake it for a stale lock.
        // The file itself stays: removing it would let two jobs lock two different files.
        let _ = self.file.set_len(0);
        let _ = self.file.sync_all();
        // Closing the file releases the kernel lock.
    }
}

/// Takes the lock of run directory `dir` (created if missing) for `job`. Refused at once (no
/// waiting) when another job holds it; a stale lock is taken over only when `take_over` is set.
pub fn acquire(dir: &Path, job: &str, take_over: bool) -> Result<RunLock, LockError> {
    std::fs::create_dir_all(dir).map_err(|e| LockError::File {
        path: dir.to_path_buf(),
        reason: format!("cannot create the run directory: {e}"),
    })?;
    acquire_file(dir, dir.join(LOCK_FILE), job, take_over)
}

/// The lock of a thing that is not (yet) a run directory, by the same rules as [`acquire`]: the
/// file `<target>.lock` beside `target` (its parent created if missing). `magevo study` takes a
/// run's `<run>.lock` before it looks inside the run, and a check's lock before it starts it.
pub fn acquire_beside(target: &Path, job: &str, take_over: bool) -> Result<RunLock, LockError> {
    let path = beside(target);
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| LockError::File {
            path: parent.to_path_buf(),
            reason: format!("cannot create the folder: {e}"),
        })?;
    }
    acquire_file(target, path, job, take_over)
}

/// The lock file [`acquire_beside`] takes for `target`.
pub fn beside(target: &Path) -> PathBuf {
    let mut name = target.as_os_str().to_os_string();
    name.push(".lock");
    PathBuf::from(name)
}

/// Who holds the lock file `path` now, if anyone: the holder its file names, when the kernel lock
/// is taken (or, where the filesystem has none, when that holder runs here or on another host).
/// A file that names nobody is not probed, so that a look does not make a job that tries the lock
/// at the same instant think it busy.
pub fn holder_now(path: &Path) -> Option<Holder> {
    let mut file = crate::nofollow::open_no_follow(path, crate::nofollow::Access::Read).ok()?;
    let holder = read_holder(&mut file)?;
    match try_flock(&file) {
        FlockResult::Busy => Some(holder),
        FlockResult::Locked | FlockResult::Error(_) => None,
        FlockResult::Unsupported => holder.alive_here().unwrap_or(true).then_some(holder),
    }
}

fn acquire_file(
    dir: &Path,
    path: PathBuf,
    job: &str,
    take_over: bool,
) -> Result<RunLock, LockError> {
    let file_err = |reason: String| LockError::File {
        path: path.clone(),
        reason,
    };
    let mut file = crate::nofollow::open_no_follow(&path, crate::nofollow::Access::ReadWriteCreate)
        .map_err(|e| file_err(e.to_string()))?;
    let kernel_lock = match try_flock(&file) {
        FlockResult::Locked => true,
        FlockResult::Unsupported => false,
        FlockResult::Busy => {
            return Err(LockError::Held {
                dir: dir.to_path_buf(),
                holder: read_holder(&mut file),
            })
        }
        FlockResult::Error(e) => return Err(file_err(format!("cannot lock: {e}"))),
    };
    let mut taken_over = None;
    if let Some(previous) = read_holder(&mut file) {
        let why = match (previous.alive_here(), kernel_lock) {
            (Some(true), false) => {
                // Without kernel locks a live holder on this host is a real holder.
                return Err(LockError::Held {
                    dir: dir.to_path_buf(),
                    holder: Some(previous),
                });
            }
            (Some(true), true) => {
                "that process is running but does not hold the lock (its PID may \
                                   have been reused, or the lock file was replaced)"
                    .to_string()
            }
            (Some(false), _) => {
                "that process is no longer running (killed, or crashed)".to_string()
            }
            (None, _) => format!(
                "host {} is not this host ({}), so whether its job still runs cannot be checked \
                 here (on NFS without lock support each machine only sees its own locks)",
                previous.host,
                host_name()
            ),
        };
        if !take_over {
            return Err(LockError::Stale {
                dir: dir.to_path_buf(),
                holder: previous,
                why,
            });
        }
        taken_over = Some(previous);
    }
    let me = Holder::this_process(job);
    (|| -> std::io::Result<()> {
        file.set_len(0)?;
        file.seek(SeekFrom::Start(0))?;
        file.write_all(me.to_text().as_bytes())?;
        file.sync_all()
    })()
    .map_err(|e| file_err(format!("cannot write the holder: {e}")))?;
    register(&file);
    Ok(RunLock {
        file,
        path,
        taken_over,
        kernel_lock,
    })
}

/// The descriptors of the locks this process holds, so that a signal handler that aborts the
/// process can release them cleanly (empty the file) without taking any lock of its own.
static HELD: [AtomicI32; 16] = [const { AtomicI32::new(-1) }; 16];

#[cfg(unix)]
fn register(file: &File) {
    use std::os::unix::io::AsRawFd;
    let fd = file.as_raw_fd();
    for slot in &HELD {
        if slot
            .compare_exchange(-1, fd, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
        {
            return;
        }
    }
}

#[cfg(unix)]
fn unregister(file: &File) {
    use std::os::unix::io::AsRawFd;
    let fd = file.as_raw_fd();
    for slot in &HELD {
        let _ = slot.compare_exchange(fd, -1, Ordering::SeqCst, Ordering::SeqCst);
    }
}

#[cfg(not(unix))]
fn register(_file: &File) {}
#[cfg(not(unix))]
fn unregister(_file: &File) {}

/// Empties every lock file this process holds; only for a signal handler about to `_exit`
/// (ftruncate is async-signal-safe, and the kernel releases the locks at exit).
pub(crate) fn release_all_for_abort() {
    #[cfg(unix)]
    for slot in &HELD {
        let fd = slot.load(Ordering::SeqCst);
        if fd >= 0 {
            // SAFETY: ftruncate on a descriptor a live RunLock owns.
            unsafe {
                libc::ftruncate(fd, 0);
            }
        }
    }
}

/// Reads the holder recorded in an open lock file (at most 4 KiB: a lock file is a few lines).
fn read_holder(file: &mut File) -> Option<Holder> {
    let mut buf = Vec::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.take(4096).read_to_end(&mut buf).ok()?;
    Holder::parse(&String::from_utf8_lossy(&buf))
}

/// Reads who holds the lock of `dir` now, if anyone is recorded (for messages and tests).
pub fn recorded_holder(dir: &Path) -> Option<Holder> {
    let mut f =
        crate::nofollow::open_no_follow(&dir.join(LOCK_FILE), crate::nofollow::Access::Read)
            .ok()?;
    read_holder(&mut f)
}

enum FlockResult {
    Locked,
    Busy,
    Unsupported,
    Error(std::io::Error),
}

#[cfg(unix)]
fn try_flock(file: &File) -> FlockResult {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a file descriptor this function borrows; no memory is passed.
    let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if r == 0 {
        return FlockResult::Locked;
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EWOULDBLOCK) => FlockResult::Busy,
        Some(libc::ENOLCK) | Some(libc::EOPNOTSUPP) | Some(libc::ENOSYS) => {
            FlockResult::Unsupported
        }
        _ => FlockResult::Error(e),
    }
}

#[cfg(not(unix))]
fn try_flock(_file: &File) -> FlockResult {
    FlockResult::Unsupported
}

/// This machine's host name ("unknown" if it cannot be read).
pub fn host_name() -> String {
    #[cfg(unix)]
    {
        let mut buf = [0u8; 256];
        // SAFETY: the buffer is valid for its length; gethostname writes at most that many bytes.
        let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
        if r == 0 {
            let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
            let name = String::from_utf8_lossy(&buf[..end]).trim().to_string();
            if !name.is_empty() {
                return name;
            }
        }
    }
    std::env::var("HOSTNAME").unwrap_or_else(|_| "unknown".into())
}

/// Whether process `pid` exists on this host (a process of another user counts as alive).
pub fn pid_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        if pid <= 0 {
            return false;
        }
        // SAFETY: signal 0 only checks that the process exists and may be signalled.
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lock_times_read_as_utc_dates() {
        assert_eq!(utc_time(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc_time(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc_time(1_797_569_808), "2026-12-18 04:56:48 UTC");
    }

    #[test]
    fn a_holder_round_trips_through_its_text() {
        let h = Holder::this_process("optimize");
        assert_eq!(Holder::parse(&h.to_text()), Some(h));
        assert_eq!(Holder::parse(""), None);
        assert_eq!(Holder::parse("garbage\n\u{0}\n"), None);
    }

    #[test]
    fn a_second_lock_in_the_same_process_is_refused_and_released_on_drop() {
        let d = tempfile::tempdir().unwrap();
        let first = acquire(d.path(), "optimize", false).unwrap();
        let err = acquire(d.path(), "verify", false).unwrap_err();
        assert!(matches!(err, LockError::Held { .. }), "{err}");
        assert!(err.to_string().contains("optimize"), "{err}");
        drop(first);
        assert_eq!(recorded_holder(d.path()), None);
        acquire(d.path(), "verify", false).unwrap();
    }

    #[test]
    fn a_lock_left_by_a_dead_process_is_stale_and_taken_over_only_when_asked() {
        let d = tempfile::tempdir().unwrap();
        // PIDs are below 2^22 on Linux, so this one is not running.
        let dead = Holder {
            pid: 4_000_000_000,
            ..Holder::this_process("optimize")
        };
        std::fs::write(d.path().join(LOCK_FILE), dead.to_text()).unwrap();
        let err = acquire(d.path(), "resume", false).unwrap_err();
        assert!(matches!(err, LockError::Stale { .. }), "{err}");
        assert!(err.to_string().contains("--take-over-lock"), "{err}");
        let lock = acquire(d.path(), "resume", true).unwrap();
        assert_eq!(lock.taken_over, Some(dead));
    }

    #[test]
    fn a_lock_naming_another_host_is_not_taken_silently() {
        let d = tempfile::tempdir().unwrap();
        let other = Holder {
            host: format!("{}-elsewhere", host_name()),
            ..Holder::this_process("optimize")
        };
        std::fs::write(d.path().join(LOCK_FILE), other.to_text()).unwrap();
        let err = acquire(d.path(), "resume", false).unwrap_err();
        assert!(err.to_string().contains("is not this host"), "{err}");
    }

    #[cfg(unix)]
    #[test]
    fn a_symlinked_lock_file_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let target = d.path().join("elsewhere");
        std::fs::write(&target, "x").unwrap();
        let run = d.path().join("run");
        std::fs::create_dir(&run).unwrap();
        std::os::unix::fs::symlink(&target, run.join(LOCK_FILE)).unwrap();
        let err = acquire(&run, "optimize", true).unwrap_err();
        assert!(matches!(err, LockError::File { .. }), "{err}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "x");
    }
}
