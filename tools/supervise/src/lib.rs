//! One supervisor for the child processes of `wbc` and the end-to-end tests: a named child
//! started from a prepared command (or with its output into a log file), asked to stop with
//! a signal and killed after a grace, and stopped with SIGTERM (then SIGKILL) when dropped.

use std::io;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// What can go wrong with a child: the OS refused (starting, signalling, reaping), its log
/// could not be created, or it did not exit in time.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Io(#[from] io::Error),
    #[error("cannot write {}", path.display())]
    Log { path: PathBuf, source: io::Error },
    #[error("{name} did not exit within {timeout:?}")]
    Timeout { name: String, timeout: Duration },
}

/// How often a wait looks at the child.
const POLL: Duration = Duration::from_millis(5);

/// A running child; on drop it gets SIGTERM, then SIGKILL after its grace, and is reaped.
pub struct Child {
    name: String,
    child: std::process::Child,
    grace: Duration,
}

impl Child {
    /// Starts `cmd` as it is prepared (arguments, environment, stdio); stdin is closed.
    pub fn spawn(name: &str, cmd: &mut Command) -> Result<Child, Error> {
        let child = cmd.stdin(Stdio::null()).spawn()?;
        Ok(Child {
            name: name.to_string(),
            child,
            grace: Duration::from_secs(3),
        })
    }

    /// Starts `cmd` with its stdout and stderr into the file `log` (created anew).
    pub fn spawn_logged(name: &str, cmd: &mut Command, log: &Path) -> Result<Child, Error> {
        let log_err = |source| Error::Log {
            path: log.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(log).map_err(log_err)?;
        cmd.stdout(file.try_clone().map_err(log_err)?).stderr(file);
        Child::spawn(name, cmd)
    }

    /// The grace a dropped child gets between SIGTERM and SIGKILL (zero: SIGKILL at once).
    pub fn with_drop_grace(mut self, grace: Duration) -> Child {
        self.grace = grace;
        self
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The child's stdout and stderr pipes, when the command asked for them.
    pub fn take_pipes(
        &mut self,
    ) -> (
        Option<std::process::ChildStdout>,
        Option<std::process::ChildStderr>,
    ) {
        (self.child.stdout.take(), self.child.stderr.take())
    }

    /// The exit status when the child has exited.
    pub fn try_wait(&mut self) -> Result<Option<ExitStatus>, Error> {
        Ok(self.child.try_wait()?)
    }

    /// Whether the child has not exited yet.
    pub fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// Sends signal `sig` (a libc number).
    pub fn signal(&self, sig: i32) -> Result<(), Error> {
        // SAFETY: kill(2) on our own child's pid; no memory is touched.
        if unsafe { libc::kill(self.child.id() as libc::pid_t, sig) } != 0 {
            return Err(io::Error::last_os_error().into());
        }
        Ok(())
    }

    /// Waits up to `timeout` for the child to exit.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Result<ExitStatus, Error> {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait()? {
                return Ok(status);
            }
            if start.elapsed() > timeout {
                return Err(Error::Timeout {
                    name: self.name.clone(),
                    timeout,
                });
            }
            std::thread::sleep(POLL);
        }
    }

    /// Sends `sig` and waits up to `grace`, then SIGKILL. The status, and whether the child
    /// exited by itself (also when it had before the call).
    pub fn stop(&mut self, sig: i32, grace: Duration) -> Result<(ExitStatus, bool), Error> {
        if let Some(status) = self.child.try_wait()? {
            return Ok((status, true));
        }
        if !grace.is_zero() {
            self.signal(sig)?;
            match self.wait_timeout(grace) {
                Err(Error::Timeout { .. }) => {}
                other => return other.map(|s| (s, true)),
            }
        }
        Ok((self.kill9()?, false))
    }

    /// SIGKILL and reap.
    pub fn kill9(&mut self) -> Result<ExitStatus, Error> {
        self.child.kill()?;
        Ok(self.child.wait()?)
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.stop(libc::SIGTERM, self.grace);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stops_by_signal_and_by_kill() {
        let mut c = Child::spawn("sleep", Command::new("sleep").arg("30")).unwrap();
        assert!(c.running());
        let (status, by_itself) = c.stop(libc::SIGTERM, Duration::from_secs(5)).unwrap();
        assert!(by_itself && !status.success());
        let mut trap = Command::new("sh");
        trap.args(["-c", "trap '' TERM; while :; do sleep 0.05; done"]);
        let mut c = Child::spawn("sh", &mut trap).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        let (_, by_itself) = c.stop(libc::SIGTERM, Duration::from_millis(200)).unwrap();
        assert!(!by_itself && !c.running());
    }

    #[test]
    fn wait_times_out_and_drop_reaps() {
        let mut c = Child::spawn("sleep", Command::new("sleep").arg("30"))
            .unwrap()
            .with_drop_grace(Duration::ZERO);
        let pid = c.pid();
        assert!(matches!(
            c.wait_timeout(Duration::from_millis(50)),
            Err(Error::Timeout { .. })
        ));
        drop(c);
        assert!(!Path::new(&format!("/proc/{pid}")).exists());
    }
}
