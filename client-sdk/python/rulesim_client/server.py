"""Starting and stopping a `rulesim serve` process of one's own (what `RulesimEnv` does when
no `instance=` is given)."""

import glob
import itertools
import os
import shutil
import subprocess
import tempfile
from typing import List, Optional, Sequence

from .client import PREFIX_ENV

BIN_ENV = "RULESIM_BIN"

_count = itertools.count()


def find_binary(binary: Optional[str] = None) -> str:
    """The `rulesim` executable: `binary`, else $RULESIM_BIN, else `rulesim` on the PATH."""
    for cand in (binary, os.environ.get(BIN_ENV), shutil.which("rulesim")):
        if cand:
            if not (os.path.isfile(cand) and os.access(cand, os.X_OK)):
                raise FileNotFoundError(f"rulesim binary {cand!r} is not an executable file")
            return cand
    raise FileNotFoundError(
        "no rulesim binary: build it (cargo build --release -p rulesim) and put "
        f"target/release on the PATH, set ${BIN_ENV}, or pass server_binary="
    )


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the process that started it dies (Linux
    `PR_SET_PDEATHSIG`), so a crashed environment leaves no server behind."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the server outlives a crash
        pass


class ServerProcess:
    """A `rulesim serve` child with a unique instance name and iceoryx2 prefix of its own;
    `stop()` shuts it down and removes the shared-memory files of that prefix."""

    def __init__(
        self,
        binary: Optional[str] = None,
        wait: str = "event",
        data_dir: Optional[str] = None,
        extra_args: Sequence[str] = (),
        instance: Optional[str] = None,
    ) -> None:
        self.binary = find_binary(binary)
        n = next(_count)
        self.instance = instance or f"gym{os.getpid()}x{n}"
        # short: iceoryx2 file names are limited; unique per process and server
        self.prefix = f"rsg{os.getpid()}x{n}_"
        self._tmp = None
        if data_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="rulesim-env-")
            data_dir = self._tmp.name
        self.data_dir = data_dir
        self.log = tempfile.TemporaryFile()
        args: List[str] = [
            self.binary,
            "serve",
            "--instance",
            self.instance,
            "--wait",
            wait,
            "--data-dir",
            data_dir,
            *extra_args,
        ]
        env = dict(os.environ)
        env[PREFIX_ENV] = self.prefix
        env.setdefault("RUST_LOG", "warn")
        self.proc = subprocess.Popen(
            args,
            stdin=subprocess.DEVNULL,
            stdout=self.log,
            stderr=self.log,
            env=env,
            preexec_fn=_die_with_parent,
        )

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        """What the server printed so far (for error messages)."""
        self.log.seek(0)
        return self.log.read().decode("utf-8", "replace")[-4000:]

    def stop(self, timeout: float = 5.0, shutdown_sent: bool = False) -> None:
        """Stops it with SIGTERM (after `timeout` more with SIGKILL), or first waits
        `timeout` for it to exit when a shutdown request was sent, and removes its
        shared-memory files."""
        first = [None] if shutdown_sent else []
        for signal in first + [self.proc.terminate, self.proc.kill]:
            if signal is not None:
                signal()
            try:
                self.proc.wait(timeout)
                break
            except subprocess.TimeoutExpired:
                continue
        self.remove_files()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
        self.log.close()

    def remove_files(self) -> None:
        """Removes the files of this server's prefix in /dev/shm and /tmp/iceoryx2 (iceoryx2
        keeps one management file per prefix after a clean shutdown)."""
        for pattern in (f"/dev/shm/{self.prefix}*", f"/tmp/iceoryx2/**/{self.prefix}*"):
            for path in glob.glob(pattern, recursive=True):
                try:
                    if os.path.isdir(path):
                        shutil.rmtree(path, ignore_errors=True)
                    else:
                        os.remove(path)
                except OSError:
                    pass
