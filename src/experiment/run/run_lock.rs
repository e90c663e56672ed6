//! One trainer per run directory: `<run>/lock` names the process training it (`pid`, `host`),
//! is created atomically when a run starts or resumes and removed when it ends. A second trainer
//! of the same run (a second `mmrl run` of the same study, say) is refused with the holder's name
//! instead of writing the same files. A lock left behind by a killed process is taken over:
//! on the same host when no process with its pid exists, from another host (a shared file system
//! under Slurm) when its holder has not refreshed it for [`STALE_AFTER`].

use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime};

/// A lock from another host that has not been refreshed for this long is stale.
pub const STALE_AFTER: Duration = Duration::from_secs(15 * 60);
/// How often a holder refreshes its lock's modification time.
pub const REFRESH_EVERY: Duration = Duration::from_secs(60);
/// The lock file's name inside a run directory.
pub const LOCK_FILE: &str = "lock";

/// Who holds a run directory's lock.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Holder {
    /// The holder's process id.
    pub pid: u32,
    /// The holder's host name.
    pub host: String,
    /// Seconds since the holder last refreshed the lock.
    pub age_s: u64,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "process {} on {} (lock refreshed {} s ago)", self.pid, self.host, self.age_s)
    }
}

/// Why a lock could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process trains this run.
    #[error(
        "{dir} is being trained by {holder}; two trainers would write the same files. Wait for it \
         to finish or stop it; if no such process runs, delete {lock}"
    )]
    Busy {
        /// The run directory.
        dir: String,
        /// The lock file.
        lock: String,
        /// Who holds it.
        holder: Holder,
    },
    /// The lock file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

/// This machine's host name (`unknown` where the system does not say).
pub fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for `buf.len()` bytes; gethostname writes at most that many.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return "unknown".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let name = String::from_utf8_lossy(&buf[..end]).trim().to_string();
    if name.is_empty() { "unknown".into() } else { name }
}

/// Whether a process with `pid` runs on this host: `kill(pid, 0)` finds it (it exists unless
/// the answer is "no such process") and, where `/proc` says, it is not a zombie (a killed
/// trainer whose parent died first stays one until something reaps it).
pub fn process_alive(pid: u32) -> bool {
    let Ok(raw) = libc::pid_t::try_from(pid) else { return false };
    if raw <= 0 {
        return false;
    }
    // SAFETY: signal 0 delivers nothing; it only checks that the process exists.
    let rc = unsafe { libc::kill(raw, 0) };
    let exists = rc == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH);
    exists && !is_zombie(pid)
}

/// Whether `/proc/<pid>/stat` gives the process's state as zombie (`Z`) or dead (`X`); false
/// where there is no `/proc`.
fn is_zombie(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { return false };
    // `pid (comm) state ...`; comm may hold spaces and parentheses, so split at the last `)`.
    let state = stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().next());
    matches!(state, Some("Z" | "X"))
}

/// The live holder of `dir`'s lock, if any: `None` when there is no lock file, or it is stale
/// (its process is gone, or from another host it was not refreshed for [`STALE_AFTER`]), or
/// it cannot be parsed (a half-written lock is never left: it is written before it is linked).
pub fn live_holder(dir: &Path) -> Option<Holder> {
    let path = dir.join(LOCK_FILE);
    let text = std::fs::read_to_string(&path).ok()?;
    let modified = std::fs::metadata(&path).and_then(|m| m.modified()).ok()?;
    let age = SystemTime::now().duration_since(modified).unwrap_or_default();
    let holder = parse(&text, age)?;
    let alive = if holder.host == host_name() { process_alive(holder.pid) } else { age < STALE_AFTER };
    alive.then_some(holder)
}

fn parse(text: &str, age: Duration) -> Option<Holder> {
    let (pid, host) = parse_owner(text)?;
    Some(Holder { pid, host, age_s: age.as_secs() })
}

/// The `pid N` and `host H` of an owner record (a lock file's lines, or one line holding both,
/// as a study snapshot's header does); `None` unless both are there.
pub fn parse_owner(text: &str) -> Option<(u32, String)> {
    let words: Vec<&str> = text.split_whitespace().collect();
    let after = |key: &str| words.windows(2).find(|w| w[0] == key).map(|w| w[1]);
    Some((after("pid")?.parse().ok()?, after("host")?.to_string()))
}

/// The file whose exclusive creation entitles one trainer at a time to remove a stale lock.
pub const TAKEOVER_FILE: &str = "lock.takeover";
/// A takeover file older than this was left by a process that died while taking over (taking
/// over takes microseconds).
const TAKEOVER_STALE_AFTER: Duration = Duration::from_secs(10);
/// Link attempts of one acquire (each after removing a stale lock or waiting 20 ms for another
/// trainer's takeover).
const TAKEOVER_TRIES: usize = 100;
/// Makes every acquire's temporary file name unique, threads of one process included.
static NEXT_TEMP: AtomicU64 = AtomicU64::new(0);

/// What [`remove_stale`] did.
enum Takeover {
    /// It removed the stale lock: link again.
    Removed,
    /// There was no lock any more: link again.
    Gone,
    /// Another trainer is removing it: wait, then link again.
    Wait,
    /// The lock there now is live.
    Busy(Holder),
}

/// Remove `dir`'s stale lock, as the only trainer doing so: the lock is removed only by whoever
/// creates [`TAKEOVER_FILE`], and only after reading it again under it. Without that, of two
/// trainers that both judged the same lock stale, the second could remove the lock the first
/// had just linked, and both would train. (A lock file at the path changes only by its removal,
/// which is serialised here or done by its live holder, or by linking, which needs the path
/// free; so the file read under the takeover file is the one removed.)
fn remove_stale(dir: &Path) -> std::io::Result<Takeover> {
    let path = dir.join(LOCK_FILE);
    let marker = dir.join(TAKEOVER_FILE);
    match OpenOptions::new().write(true).create_new(true).open(&marker) {
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            let age = std::fs::metadata(&marker).and_then(|m| m.modified()).ok().and_then(|t| t.elapsed().ok());
            if age.is_some_and(|a| a > TAKEOVER_STALE_AFTER) {
                let _ = std::fs::remove_file(&marker);
            }
            return Ok(Takeover::Wait);
        }
        Err(e) => return Err(e),
    }
    let outcome = (|| {
        if std::fs::symlink_metadata(&path).is_err_and(|e| e.kind() == std::io::ErrorKind::NotFound) {
            return Ok(Takeover::Gone);
        }
        if let Some(holder) = live_holder(dir) {
            return Ok(Takeover::Busy(holder));
        }
        match std::fs::remove_file(&path) {
            Ok(()) => Ok(Takeover::Removed),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Takeover::Gone),
            Err(e) => Err(e),
        }
    })();
    let _ = std::fs::remove_file(&marker);
    outcome
}

/// A held lock on a run directory; removed when dropped (a process killed by a signal leaves it,
/// and the next trainer takes it over as stale).
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
    last_refresh: Instant,
}

impl RunLock {
    /// Take `dir`'s lock (the directory must exist), taking over a stale one; refuses with
    /// [`LockError::Busy`] while a live process holds it.
    pub fn acquire(dir: &Path) -> Result<Self, LockError> {
        let path = dir.join(LOCK_FILE);
        let io = |error| LockError::Io { path: path.clone(), error };
        let busy =
            |holder| LockError::Busy { dir: dir.display().to_string(), lock: path.display().to_string(), holder };
        // Written in full to a temporary file, then linked into place: `hard_link` fails if
        // the lock exists, so of two trainers starting at once exactly one gets it.
        let tmp = dir.join(format!(".lock-{}-{}", std::process::id(), NEXT_TEMP.fetch_add(1, Ordering::Relaxed)));
        let body = format!("pid {}\nhost {}\n", std::process::id(), host_name());
        {
            let mut f = OpenOptions::new().write(true).create(true).truncate(true).open(&tmp).map_err(io)?;
            f.write_all(body.as_bytes()).map_err(io)?;
        }
        let result = (|| {
            for _ in 0..TAKEOVER_TRIES {
                match std::fs::hard_link(&tmp, &path) {
                    Ok(()) => return Ok(Self { path: path.clone(), last_refresh: Instant::now() }),
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                        if let Some(holder) = live_holder(dir) {
                            return Err(busy(holder));
                        }
                        match remove_stale(dir).map_err(io)? {
                            Takeover::Busy(holder) => return Err(busy(holder)),
                            Takeover::Removed | Takeover::Gone => {}
                            Takeover::Wait => std::thread::sleep(Duration::from_millis(20)),
                        }
                    }
                    Err(e) => return Err(io(e)),
                }
            }
            match live_holder(dir) {
                Some(holder) => Err(busy(holder)),
                None => Err(io(std::io::Error::other("the lock changed hands while it was being taken; try again"))),
            }
        })();
        let _ = std::fs::remove_file(&tmp);
        result
    }

    /// Refresh the lock's modification time if [`REFRESH_EVERY`] has passed since the last
    /// refresh (so that a trainer on another host can tell a live holder from a dead one).
    pub fn refresh(&mut self) {
        if self.last_refresh.elapsed() < REFRESH_EVERY {
            return;
        }
        self.last_refresh = Instant::now();
        if let Ok(f) = OpenOptions::new().append(true).open(&self.path) {
            let _ = f.set_modified(SystemTime::now());
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_lock(dir: &Path, pid: u32, host: &str) {
        std::fs::write(dir.join(LOCK_FILE), format!("pid {pid}\nhost {host}\n")).unwrap();
    }

    /// The pid of a process that has exited (and been reaped).
    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    #[test]
    fn a_second_acquire_is_refused_until_the_first_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let lock = RunLock::acquire(dir.path()).unwrap();
        let text = std::fs::read_to_string(lock.path()).unwrap();
        assert_eq!(text, format!("pid {}\nhost {}\n", std::process::id(), host_name()));
        let err = RunLock::acquire(dir.path()).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, LockError::Busy { ref holder, .. } if holder.pid == std::process::id()), "{msg}");
        assert!(msg.contains(&format!("process {}", std::process::id())) && msg.contains("delete"), "{msg}");
        drop(lock);
        assert!(!dir.path().join(LOCK_FILE).exists());
        assert!(live_holder(dir.path()).is_none());
        let again = RunLock::acquire(dir.path()).unwrap();
        // No temporary file is left beside the lock.
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![std::ffi::OsString::from(LOCK_FILE)]);
        drop(again);
    }

    #[test]
    fn a_lock_of_a_dead_process_on_this_host_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let pid = dead_pid();
        assert!(!process_alive(pid));
        write_lock(dir.path(), pid, &host_name());
        assert!(live_holder(dir.path()).is_none());
        let lock = RunLock::acquire(dir.path()).unwrap();
        assert!(std::fs::read_to_string(lock.path()).unwrap().starts_with(&format!("pid {}\n", std::process::id())));
    }

    #[test]
    fn a_zombie_is_not_alive() {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        // Exited but not yet reaped: a zombie until `wait`.
        let start = Instant::now();
        while !is_zombie(pid) {
            assert!(start.elapsed() < Duration::from_secs(10), "the child never exited");
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(!process_alive(pid));
        child.wait().unwrap();
        assert!(process_alive(std::process::id()) && !is_zombie(std::process::id()));
    }

    #[test]
    fn a_lock_of_a_live_process_on_this_host_is_respected() {
        let dir = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        write_lock(dir.path(), child.id(), &host_name());
        let held = RunLock::acquire(dir.path());
        child.kill().unwrap();
        child.wait().unwrap();
        let err = held.unwrap_err();
        assert!(matches!(err, LockError::Busy { ref holder, .. } if holder.pid == child.id()), "{err}");
        // Once it is gone, the same lock is stale.
        assert!(RunLock::acquire(dir.path()).is_ok());
    }

    #[test]
    fn a_lock_from_another_host_is_live_until_it_goes_unrefreshed() {
        let dir = tempfile::tempdir().unwrap();
        write_lock(dir.path(), 4242, "some-other-node");
        let holder = live_holder(dir.path()).expect("a fresh lock from another host is live");
        assert_eq!((holder.pid, holder.host.as_str()), (4242, "some-other-node"));
        assert!(matches!(RunLock::acquire(dir.path()), Err(LockError::Busy { .. })));
        let f = OpenOptions::new().append(true).open(dir.path().join(LOCK_FILE)).unwrap();
        f.set_modified(SystemTime::now() - STALE_AFTER - Duration::from_secs(1)).unwrap();
        assert!(live_holder(dir.path()).is_none());
        assert!(RunLock::acquire(dir.path()).is_ok());
    }

    #[test]
    fn of_trainers_taking_over_one_stale_lock_at_once_exactly_one_gets_it() {
        let pid = dead_pid();
        for round in 0..40 {
            let dir = tempfile::tempdir().unwrap();
            write_lock(dir.path(), pid, &host_name());
            let start = std::sync::Barrier::new(6);
            let outcomes: Vec<Result<RunLock, LockError>> = std::thread::scope(|scope| {
                let handles: Vec<_> = (0..6)
                    .map(|_| {
                        scope.spawn(|| {
                            start.wait();
                            RunLock::acquire(dir.path())
                        })
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).collect()
            });
            let held = outcomes.iter().filter(|o| o.is_ok()).count();
            assert_eq!(held, 1, "round {round}: {outcomes:?}");
            assert!(outcomes.iter().all(|o| o.is_ok() || matches!(o, Err(LockError::Busy { .. }))), "{outcomes:?}");
            assert!(!dir.path().join(TAKEOVER_FILE).exists());
        }
    }

    #[test]
    fn a_takeover_in_progress_is_waited_for_and_one_left_by_a_dead_process_is_cleared() {
        let dir = tempfile::tempdir().unwrap();
        write_lock(dir.path(), dead_pid(), &host_name());
        let marker = dir.path().join(TAKEOVER_FILE);
        std::fs::write(&marker, "").unwrap();
        // Another trainer is removing the stale lock (its marker is fresh): this one neither
        // removes the lock nor takes it.
        let err = RunLock::acquire(dir.path()).unwrap_err();
        assert!(matches!(err, LockError::Io { .. }) && err.to_string().contains("try again"), "{err}");
        assert!(dir.path().join(LOCK_FILE).exists() && marker.exists());
        // A marker older than a takeover can take is litter: cleared, and the lock taken over.
        let f = OpenOptions::new().append(true).open(&marker).unwrap();
        f.set_modified(SystemTime::now() - TAKEOVER_STALE_AFTER - Duration::from_secs(1)).unwrap();
        let lock = RunLock::acquire(dir.path()).unwrap();
        assert!(std::fs::read_to_string(lock.path()).unwrap().starts_with(&format!("pid {}\n", std::process::id())));
        assert!(!marker.exists());
    }

    #[test]
    fn an_unreadable_lock_is_replaced() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(LOCK_FILE), "garbage").unwrap();
        assert!(live_holder(dir.path()).is_none());
        assert!(RunLock::acquire(dir.path()).is_ok());
    }

    #[test]
    fn refresh_touches_the_lock_only_after_its_interval() {
        let dir = tempfile::tempdir().unwrap();
        let mut lock = RunLock::acquire(dir.path()).unwrap();
        let old = SystemTime::now() - Duration::from_secs(3600);
        OpenOptions::new().append(true).open(lock.path()).unwrap().set_modified(old).unwrap();
        lock.refresh();
        assert_eq!(std::fs::metadata(lock.path()).unwrap().modified().unwrap(), old, "refreshed too early");
        lock.last_refresh = Instant::now() - REFRESH_EVERY - Duration::from_secs(1);
        lock.refresh();
        assert!(std::fs::metadata(lock.path()).unwrap().modified().unwrap() > old);
    }
}
