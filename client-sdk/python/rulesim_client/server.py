"""Starting and stopping a `rulesim serve` process of one's own (what `RulesimEnv` does when
no `instance=` is given)."""

import glob
import importlib.metadata
import itertools
import os
import shutil
import subprocess
import sys
import tempfile
from typing import List, Optional, Sequence, Tuple

from .client import PREFIX_ENV

BIN_ENV = "RULESIM_BIN"
#: the distribution whose wheel carries the binary
DIST_NAME = "rulesim-client"
_EXE = "rulesim.exe" if os.name == "nt" else "rulesim"

_count = itertools.count()


def bundled_binary() -> Optional[str]:
    """The `rulesim` binary installed with this package, or None.

    `pip install "./client-sdk/python[gym]"` builds it (cargo, release profile) into the wheel
    (`rulesim_client-VERSION.data/scripts/rulesim`), and pip puts it into the scripts folder of
    the environment it installs into (`bin/` of a venv, `~/.local/bin` with `--user`). The
    package's list of installed files (its RECORD) names that file, so it is found whether or
    not the venv is activated and whatever the PATH holds. None when the package is not
    installed (a source checkout on `sys.path`), its list names no `rulesim`, or the file is
    gone."""
    return _bundled()[0]


def _bundled() -> Tuple[Optional[str], str]:
    """`bundled_binary()` and, for the error message, where it looked."""
    try:
        dist = importlib.metadata.distribution(DIST_NAME)
    except importlib.metadata.PackageNotFoundError:
        return None, f"the {DIST_NAME} package is not installed for {sys.executable}"
    listed = [
        os.path.abspath(str(f.locate()))
        for f in dist.files or []
        if f.name == _EXE and f.parent.name in ("bin", "Scripts")
    ]
    for path in listed:
        if _executable(path):
            return path, path
    if listed:
        return None, f"{listed[0]} (installed with {DIST_NAME}) is missing or not executable"
    return None, f"the {DIST_NAME} package installed for {sys.executable} has no rulesim binary"


def find_binary(binary: Optional[str] = None) -> str:
    """The `rulesim` executable: `binary`, else $RULESIM_BIN, else the one installed with this
    package (`bundled_binary()`), else `rulesim` on the PATH. The package's one lookup: the
    environment, its server process and `variants` all use it."""
    for what, cand in (("server_binary=", binary), (f"${BIN_ENV}", os.environ.get(BIN_ENV))):
        if cand:
            if not _executable(cand):
                raise FileNotFoundError(
                    f"rulesim binary {cand!r} (from {what}) is not an executable file"
                )
            return cand
    bundled, looked = _bundled()
    found = bundled or shutil.which(_EXE)
    if found:
        return found
    raise FileNotFoundError(
        f"no rulesim binary: ${BIN_ENV} is not set; {looked}; no {_EXE!r} on the PATH. "
        f'Install the package with its binary ({sys.executable} -m pip install '
        '"./client-sdk/python[gym]" from a rulesim checkout; builds it, needs cargo), '
        f"or set ${BIN_ENV}, or pass server_binary="
    )


def _executable(path: str) -> bool:
    return os.path.isfile(path) and os.access(path, os.X_OK)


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
