"""Compiled subproblems kept on disk, so a photographer's warm-up loads them instead of compiling.

    store = CompiledStore.default(cfg)                 # ~/.cache/flocksight/scp, or $FLOCKSIGHT_CACHE_DIR/scp
    sub, how = store.load_or_build(dims, lambda: ScpSubproblem(dims, cfg))   # how: "loaded" | "built"

cvxpy's canonicalisation of one subproblem shape costs up to a few CPU seconds and depends on
nothing but the shape, the configuration and the code: every photographer of every run compiled
the same ten shapes (about 10 CPU s each, three at once on two cores, the longest part of a
mission's set-up). The compiled problem pickles (its parameter program with it) in milliseconds.

An entry's name is a hash of everything the compiled problem is a function of: the dims, the
ScpConfig, the source of this package and the versions of Python, numpy, scipy, cvxpy and PIQP; a
change to any of them is another name, never a stale problem. Processes that start together build a
shape once: the first takes the entry's lock and builds, the others wait for it and load. An entry
that does not load (truncated, from another build) is rebuilt and replaced, with one log line.

Only the warm-up, before the mission clock starts, reads the store: a shape first met in a mission
is compiled there and charged as compute, cached or not, so a mission's result does not depend on
what an earlier run left on disk. Pickle runs code when it loads, so the store only loads files it
wrote itself, in a directory of its own user's (mode 0700).
"""

from __future__ import annotations

import fcntl
import hashlib
import logging
import os
import pickle
import sys
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

from agents.planners.scp.config import ScpConfig
from agents.planners.scp.subproblem import Dims, ScpSubproblem

log = logging.getLogger(__name__)

CACHE_ENV = "FLOCKSIGHT_CACHE_DIR"  # where FlockSight keeps caches (default ~/.cache/flocksight)
_PACKAGE_DIR = Path(__file__).resolve().parent
_LIBRARIES = ("numpy", "scipy", "cvxpy", "piqp")


def default_cache_dir() -> Path:
    base = os.environ.get(CACHE_ENV) or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "flocksight"
    return Path(base)


def _code_fingerprint() -> str:
    """What the compiled problem depends on besides dims and config: this package's source and
    the libraries' versions."""
    h = hashlib.sha256(sys.version.encode())
    for name in _LIBRARIES:
        h.update(f"{name}={metadata.version(name)}".encode())
    for path in sorted(_PACKAGE_DIR.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


class CompiledStore:
    """A directory of pickled `ScpSubproblem`s, one per (dims, config, code)."""

    def __init__(self, directory: Path, cfg: ScpConfig) -> None:
        self.directory = Path(directory)
        self._prefix = hashlib.sha256(f"{_code_fingerprint()}|{cfg!r}".encode()).hexdigest()
        self.loaded = 0  # [-] entries read this process
        self.built = 0  # [-] entries compiled (and written) this process

    @classmethod
    def default(cls, cfg: ScpConfig) -> CompiledStore:
        return cls(default_cache_dir() / "scp", cfg)

    def path_of(self, dims: Dims) -> Path:
        name = hashlib.sha256(f"{self._prefix}|{dims!r}".encode()).hexdigest()[:32]
        return self.directory / f"{name}.pkl"

    def load_or_build(self, dims: Dims, build: Callable[[], ScpSubproblem]) -> tuple[ScpSubproblem, str]:
        """The compiled subproblem of `dims`: read, or built with `build` and written. A store
        that cannot be written (read-only home, full disk) only costs the compile."""
        path = self.path_of(dims)
        try:
            self.directory.mkdir(mode=0o700, parents=True, exist_ok=True)
            lock = open(path.with_suffix(".lock"), "a")  # noqa: SIM115 (held across the build)
        except OSError as exc:
            log.warning("compiled-subproblem store %s not usable (%s): compiling", self.directory, exc)
            self.built += 1
            return build(), "built"
        with lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # a process building this entry finishes first
            sub = self._read(path, dims)
            if sub is not None:
                self.loaded += 1
                return sub, "loaded"
            sub = build()
            self.built += 1
            self._write(path, sub)
            return sub, "built"

    def _read(self, path: Path, dims: Dims) -> ScpSubproblem | None:
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as exc:
            log.warning("%s: cannot read (%s): compiling again", path, exc)
            return None
        try:
            sub = pickle.loads(data)  # noqa: S301 (our own file, in our own 0700 directory)
        except Exception as exc:  # truncated or from another build: any unpickling error
            log.warning("%s: does not load (%s): compiling again", path, exc)
            return None
        if not isinstance(sub, ScpSubproblem) or sub.dims != dims:
            log.warning("%s: holds something else than the subproblem of %s: compiling again", path, dims)
            return None
        return sub

    def _write(self, path: Path, sub: ScpSubproblem) -> None:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        try:
            with open(tmp, "wb") as fh:
                pickle.dump(sub, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)  # readers see the whole file or none
        except (OSError, pickle.PicklingError) as exc:
            log.warning("%s: cannot write (%s): the next run compiles again", path, exc)
            tmp.unlink(missing_ok=True)
