"""The run store: DIR/<experiment>/<run_id>/{config.yaml, timeseries.parquet, summary.json, provenance.json, ...,
manifest.json}.

run_id is a stable hash of the resolved run config and the code version of the simulation
(repro/config/schema.py and repro/{model,control,sim}), so a finished run is found again and reused, and any change to the
physics or control code yields new ids. A run folder is written in a temporary sibling (locked by its
writer, so that only folders whose writer is gone are cleaned up), its manifest.json written last (size
and sha256 of every other file in the folder), and renamed into place. A run is complete only if its
manifest verifies: a damaged run is found (`verify_run`, `repro verify`) and redone, never trusted.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, NamedTuple

import numpy as np
import yaml

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa  # imported where a table is not plain_parquet's: a run never imports it

import repro
from repro.code_version import PACKAGE_DIR, SIM_SOURCES, code_version  # noqa: F401 (re-exported)
from repro.config.schema import RunConfig
from repro.config.ids import config_dict, run_id  # noqa: F401 (re-exported)
from repro.store import plain_parquet

TMP_PREFIX = ".tmp-"
CONFIG_FILE, TIMESERIES_FILE, SUMMARY_FILE, PROVENANCE_FILE = (
    "config.yaml", "timeseries.parquet", "summary.json", "provenance.json",
)  # fmt: skip
RECORDING_FILE, CONTACTS_FILE = "recording.rrd", "contacts.parquet"


# libyaml's emitter where PyYAML has it: the same text as yaml.safe_dump (tests/test_store_integrity.py), 4x faster
_YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def config_yaml(cfg: RunConfig) -> str:
    """config.yaml of a run: its resolved config, yaml.safe_dump's text (sort_keys=False).

    A block mapping's text is its items' texts one after the other, so each top-level section is dumped
    on its own and kept by its value: the runs of a sweep share most sections (the robot, the physics,
    the controller), and YAML's representer was ~3 % of a 5 s run."""
    parts, scalars = [], {}
    for key, value in config_dict(cfg).items():
        if not isinstance(value, (dict, list)) or not value:
            scalars[key] = value  # consecutive scalars: dumped together
            continue
        if scalars:
            parts.append(yaml.dump(scalars, Dumper=_YAML_DUMPER, sort_keys=False))
            scalars = {}
        memo = f"{key}\0{json.dumps(value)}"
        text = _SECTION_TEXT.get(memo)
        if text is None:
            text = _SECTION_TEXT[memo] = yaml.dump({key: value}, Dumper=_YAML_DUMPER, sort_keys=False)
            while len(_SECTION_TEXT) > _SECTION_TEXT_KEEP:
                del _SECTION_TEXT[next(iter(_SECTION_TEXT))]
        parts.append(text)
    if scalars or not parts:
        parts.append(yaml.dump(scalars, Dumper=_YAML_DUMPER, sort_keys=False))
    return "".join(parts)


_SECTION_TEXT: dict[str, str] = {}  # section key and value (JSON) -> its YAML text, oldest first
_SECTION_TEXT_KEEP = 512


@lru_cache(maxsize=1)
def _git_state() -> tuple[str | None, bool | None]:
    root = PACKAGE_DIR.parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = bool(
            subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"],
                cwd=root, capture_output=True, text=True, timeout=5, check=True,
            ).stdout.strip()
        )  # fmt: skip
        return commit, dirty
    except (OSError, subprocess.SubprocessError):
        return None, None


def prepare_provenance() -> None:
    """Start the provenance's code and platform part (_versions: ~10 ms, git and the platform's lookups
    mostly waiting on programs) on a thread, where this process has not got it yet (its first run; a
    sweep's workers have it from the fork server): it overlaps the episode, whose C loop lets other
    threads run. provenance() waits for it. The thread's own Python (~2 ms: the package metadata lookup)
    takes turns with the episode's, so that first run's wall time may count it."""
    global _preparing
    if _preparing is None and not _versions.cache_info().currsize:
        import threading

        _preparing = threading.Thread(target=_versions, name="repro-provenance", daemon=True)
        _preparing.start()


_preparing = None  # the thread of prepare_provenance, once started


def provenance(started: datetime) -> dict[str, Any]:
    """Where and with what a run ran: the same for every run of a process but its start time and worker."""
    if _preparing is not None:
        _preparing.join()  # then _versions() is cached (or, if the thread failed, computed here)
    return _versions() | {
        "worker": f"{platform.node()}:{os.getpid()}",  # which machine and process ran it (Ray: which node)
        "started_utc": started.astimezone(timezone.utc).isoformat(timespec="seconds"),
    }


@lru_cache(maxsize=1)
def _versions() -> dict[str, Any]:
    """The code and platform part of the provenance (once per process: platform.platform() runs programs)."""
    import dm_control
    import mujoco
    import numpy

    commit, dirty = _git_state()
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "code_version": code_version(),
        "repro": repro.__version__,
        "mujoco": mujoco.__version__,
        "dm_control": getattr(dm_control, "__version__", None) or _dist_version("dm-control"),
        "numpy": numpy.__version__,
        "openblas_core": _blas_core(),  # the kernels numpy's BLAS uses (pinned by repro/__init__.py)
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
    }


def _blas_core() -> str | None:
    """The kernels numpy's OpenBLAS runs (its name for them: Haswell, SkylakeX, ...), asked of the library
    numpy loaded (a numpy wheel's scipy-openblas; None for another BLAS). What repro/__init__.py pins
    where it could: a process that imported numpy first runs the kernels OpenBLAS chose."""
    import ctypes
    import glob

    import numpy

    for path in glob.glob(os.path.join(os.path.dirname(numpy.__file__) + ".libs", "libscipy_openblas*.so*")):
        try:
            corename = ctypes.CDLL(path).scipy_openblas_get_corename64_
        except (OSError, AttributeError):
            continue
        corename.restype = ctypes.c_char_p
        return corename().decode()
    return None


def _dist_version(name: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


class StoreError(ValueError):
    """The run store cannot be used (one-line message)."""


# --- the manifest: what makes a run folder complete -------------------------------------------------

MANIFEST_FILE = "manifest.json"
MANIFEST_VERSION = 1
_HASH_CHUNK = 1 << 20


def file_digest(path: Path) -> tuple[int, str]:
    """(size, sha256 hex) of a file, read in chunks."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(_HASH_CHUNK):
            size += len(chunk)
            h.update(chunk)
    return size, h.hexdigest()


class _Written(NamedTuple):
    """A file written from memory: the size and sha256 of the bytes, and the file's stat right after."""

    size: int
    sha256: str
    mtime_ns: int
    ino: int


Written = dict[str, _Written]  # by file name, in one folder

# The staging folders being written by this process, each with what was written into it from memory
# (`_put`): the manifest takes those files' hashes from there instead of reading them back (a 20 s run's
# tables are 3.4 MB). Keyed by folder, so that a writer given only a path (the contacts' write_parquet) is
# remembered too; any other file (a writer function's own, e.g. the recording) is hashed from disk.
_staging: dict[Path, Written] = {}


def _put(path: Path, data: bytes | pa.Buffer | list[Any]) -> None:
    """Write a file from memory (a list: its buffers one after the other, through os.writev: no joined copy);
    in a staging folder, remember its digest (hashed from the buffers: no copy)."""
    parts = data if isinstance(data, list) else [data]
    # O_BINARY: Windows' os.open is in text mode without it (open(path, "wb") sets it); 0o666: open()'s mode
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(path, flags, 0o666)
    try:
        _write_all(fd, parts)
    finally:
        os.close(fd)
    written = _staging.get(path.parent)
    if written is not None:
        st = os.stat(path)
        h = hashlib.sha256()
        for part in parts:
            h.update(part)
        written[path.name] = _Written(st.st_size, h.hexdigest(), st.st_mtime_ns, st.st_ino)  # O_TRUNC: what was written


def _iov_max() -> int:
    """How many buffers one os.writev call takes here: IOV_MAX (at most 1024), 16 where the system does not
    say (POSIX's least IOV_MAX), 1 without writev (os.write of one buffer a call)."""
    if not hasattr(os, "writev"):
        return 1
    try:
        limit = os.sysconf("SC_IOV_MAX")
    except (ValueError, OSError):
        limit = -1
    return min(limit, 1024) if limit > 0 else 16


def _write_all(fd: int, parts: list[Any]) -> None:
    """Every byte of the buffers, in order: os.writev as far as the kernel takes them at a time (at most
    _iov_max() buffers a call, and a call may write less than asked), os.write where there is no writev."""
    views = [memoryview(p).cast("B") for p in parts]
    views = [v for v in views if v.nbytes]
    limit = _iov_max()
    while views:
        batch = views[:limit]
        done = os.writev(fd, batch) if limit > 1 else os.write(fd, batch[0])
        if done <= 0:  # a write that takes nothing would never end
            raise OSError(f"{fd}: the file took no bytes ({sum(v.nbytes for v in views)} left to write)")
        while done and views:  # drop what was written: whole buffers, then the written part of the next
            if done >= views[0].nbytes:
                done -= views.pop(0).nbytes
            else:
                views[0], done = views[0][done:], 0


def _remembered(path: Path, known: _Written | None) -> tuple[int, str] | None:
    """The remembered (size, sha256) of a file if it is still the file written (its size, mtime and inode
    as right after the write), else None: hashed from disk."""
    if known is None:
        return None
    st = path.stat()
    if (st.st_size, st.st_mtime_ns, st.st_ino) != (known.size, known.mtime_ns, known.ino):
        return None
    return known.size, known.sha256


def build_manifest(folder: Path, experiment: str, rid: str, written: Written | None = None) -> dict[str, Any]:
    """Size and hash of every file in the folder (whatever its name), but the manifest itself.

    written: the digests of files written from memory into the folder (`_put`), used for a file whose stat
    is still what it was after its write; every other file is read and hashed."""
    files = {}
    for path in sorted(folder.iterdir()):
        if path.name == MANIFEST_FILE:
            continue
        if not path.is_file() or path.is_symlink():
            raise StoreError(f"{path}: not a regular file (a run folder holds files only)")
        size, digest = _remembered(path, (written or {}).get(path.name)) or file_digest(path)
        files[path.name] = {"size": size, "sha256": digest}
    return {"version": MANIFEST_VERSION, "experiment": experiment, "run_id": rid, "files": files}


def write_manifest(folder: Path, experiment: str, rid: str, written: Written | None = None) -> None:
    """Written last, atomically (a temporary file renamed over it)."""
    manifest = build_manifest(folder, experiment, rid, written)
    try:  # the sweep point, so that `repro verify --repair` can redo a run whose summary.json is damaged
        manifest["axes"] = json.loads((folder / SUMMARY_FILE).read_text()).get("axes")
    except (OSError, ValueError, AttributeError):
        pass
    tmp = folder / f".{MANIFEST_FILE}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
    os.replace(tmp, folder / MANIFEST_FILE)


# Verifications made by this process, by the folder's file stats: a report reads each run several times
# (its summary, timeseries, provenance), and hashing ~6 MB per run each time would cost seconds.
_verified: dict[Path, tuple] = {}


def _stat_key(folder: Path) -> tuple:
    out = []
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        st = entry.stat(follow_symlinks=False)
        out.append((entry.name, st.st_size, st.st_mtime_ns, st.st_ino, st.st_mode))
    return tuple(out)


def verify_folder(folder: Path, experiment: str, rid: str) -> str | None:
    """None if the run folder is complete and intact, else what is wrong (one line, naming the file)."""
    folder = Path(folder)
    if not folder.is_dir():
        return "not a folder" if folder.exists() else "no run folder"
    try:
        key = _stat_key(folder)
    except OSError as exc:
        return f"cannot read the folder ({exc.strerror or exc})"
    if _verified.get(folder) == key:
        return None
    problem = _check(folder, experiment, rid)
    if problem is None:
        _verified[folder] = key
    else:
        _verified.pop(folder, None)
    return problem


def _check(folder: Path, experiment: str, rid: str) -> str | None:
    mpath = folder / MANIFEST_FILE
    if not mpath.is_file():
        return f"{MANIFEST_FILE}: missing (the run never finished, or was written before manifests)"
    try:
        manifest = json.loads(mpath.read_text())
        files = manifest["files"]
        if not isinstance(manifest, dict) or not isinstance(files, dict) or not all(
            isinstance(e, dict) for e in files.values()
        ):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError):
        return f"{MANIFEST_FILE}: cannot be read"
    if manifest.get("run_id") != rid or manifest.get("experiment") != experiment:
        return f"{MANIFEST_FILE}: belongs to {manifest.get('experiment')}/{manifest.get('run_id')}"
    present = {p.name for p in folder.iterdir()} - {MANIFEST_FILE}
    for name in sorted(present - set(files)):
        return f"{name}: not in the manifest"
    for name in sorted(files):
        entry = files[name]
        path = folder / name
        if name not in present:
            return f"{name}: missing"
        try:
            size = path.stat().st_size
            if size != entry.get("size"):
                return f"{name}: {size} bytes, the manifest says {entry.get('size')}"
            if file_digest(path)[1] != entry.get("sha256"):
                return f"{name}: content differs from the manifest (damaged)"
        except OSError as exc:
            return f"{name}: cannot be read ({exc.strerror or exc})"
    if SUMMARY_FILE not in files:
        return f"{SUMMARY_FILE}: missing"
    try:
        summary = json.loads((folder / SUMMARY_FILE).read_text())
    except (OSError, ValueError):
        return f"{SUMMARY_FILE}: not valid JSON"
    if not isinstance(summary, dict) or summary.get("run_id") != rid or summary.get("experiment") != experiment:
        return f"{SUMMARY_FILE}: does not describe {experiment}/{rid}"
    return None


# --- temporary folders and their owners ---------------------------------------------------------------


def _lock_path(tmp: Path) -> Path:
    return tmp.parent / f"{tmp.name}.lock"


@contextmanager
def _owned(tmp: Path) -> Iterator[None]:
    """Hold an exclusive lock beside a temporary folder while it is being written: cleaners skip it."""
    import fcntl

    lock = _lock_path(tmp)
    fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, f"{platform.node()}:{os.getpid()}\n".encode())
        yield
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # a failed write leaves nothing; after success it is gone
        try:
            lock.unlink()
        except FileNotFoundError:
            pass
        os.close(fd)


def _owner_gone(lock: Path) -> bool:
    """True if no live process holds the lock (its owner finished or was killed)."""
    import fcntl

    try:
        fd = os.open(lock, os.O_RDWR)
    except FileNotFoundError:
        return True
    except OSError:  # not ours to judge (another user's lock): keep its folder
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    finally:
        os.close(fd)  # closing releases a lock we took
    return True


def _rename_exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE)
    return rc == 0


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _place(tmp: Path, final: Path) -> None:
    """Move a finished folder into place; an existing one is swapped out atomically, then removed."""
    for _ in range(10):
        if not final.exists():
            try:
                os.rename(tmp, final)
                return
            except OSError:  # another writer placed it first: swap with theirs
                pass
        if _rename_exchange(tmp, final):
            _remove(tmp)  # tmp now holds what was there (a folder, or a stray file)
            return
        if final.exists():  # no renameat2: move the old folder aside (a temporary, cleaned when we are gone)
            old = final.parent / f"{TMP_PREFIX}old-{final.name}-{os.getpid()}-{os.urandom(3).hex()}"
            try:
                os.rename(final, old)
            except FileNotFoundError:
                continue
            shutil.rmtree(old, ignore_errors=True)
    raise StoreError(f"{final}: cannot be placed (other writers keep replacing it)")


class RunStore:
    def __init__(self, root: Path):
        self.root = Path(root)

    def prepare(self) -> None:
        """Create the store folder and prove it is writable, before any run starts."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            probe = self.root / f"{TMP_PREFIX}probe-{os.getpid()}"
            probe.write_text("")
            probe.unlink()
        except OSError as exc:
            raise StoreError(f"--out {self.root}: cannot write the run store ({exc.strerror or exc})") from None

    def run_dir(self, experiment: str, rid: str) -> Path:
        return self.root / experiment / rid

    def prepare_experiment(self, experiment: str) -> None:
        """The experiment's folder is a folder (or absent): refuse, in one line, a store where it is not."""
        folder = self.root / experiment
        if folder.exists() and not folder.is_dir():
            raise StoreError(f"{folder}: not a folder (the run store keeps the runs of {experiment} there)")

    def verify_run(self, experiment: str, rid: str) -> str | None:
        """None if the run is complete (its manifest verifies), else what is wrong with it."""
        return verify_folder(self.run_dir(experiment, rid), experiment, rid)

    def is_complete(self, experiment: str, rid: str) -> bool:
        return self.verify_run(experiment, rid) is None

    def read_summary(self, experiment: str, rid: str) -> dict[str, Any]:
        return json.loads((self.run_dir(experiment, rid) / SUMMARY_FILE).read_text())

    def run_ids(self, experiment: str) -> list[str]:
        """Names of the run folders of an experiment, complete or not (never temporaries)."""
        folder = self.root / experiment
        if not folder.is_dir():
            return []
        return sorted(p.name for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))

    def experiments(self) -> list[str]:
        if not self.root.is_dir():
            return []
        return sorted(p.name for p in self.root.iterdir() if p.is_dir() and not p.name.startswith("."))

    def verified_runs(self, experiment: str) -> tuple[list[str], dict[str, str]]:
        """(run ids that verify, {run id: what is wrong} for the others)."""
        ok, damaged = [], {}
        for rid in self.run_ids(experiment):
            problem = self.verify_run(experiment, rid)
            if problem is None:
                ok.append(rid)
            else:
                damaged[rid] = problem
        return ok, damaged

    @contextmanager
    def _staged(self, experiment: str, rid: str) -> Iterator[Path]:
        """A temporary sibling folder, locked while written, its manifest written last, then moved into place
        (atomically on one filesystem)."""
        final = self.run_dir(experiment, rid)
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.parent / f"{TMP_PREFIX}{rid}-{os.getpid()}-{os.urandom(4).hex()}"
        with _owned(tmp):
            tmp.mkdir()
            written = _staging[tmp] = {}
            try:
                yield tmp
                write_manifest(tmp, experiment, rid, written)
            finally:
                del _staging[tmp]
            _place(tmp, final)

    def write_run(
        self,
        experiment: str,
        cfg: RunConfig,
        timeseries: pd.DataFrame | Columns | None,
        summary: dict[str, Any],
        prov: dict[str, Any],
        writers: dict[str, Callable[[Path], None]] | None = None,
    ) -> Path:
        """Write a run folder atomically. writers: more files, each made by a function of its path.

        The writers (the recording) run on threads of their own while the parquet file is written: its
        encoding releases the GIL, so what holds the GIL (the table's conversion, the YAML) is done
        first. Any error of a writer is raised here, and the run is then not complete."""
        config_text = config_yaml(cfg).encode()  # ASCII (YAML's and JSON's escapes): the bytes write_text wrote
        # the table's file as buffers (`_encoded`: plain_parquet's for a run's tables), before the folder exists
        table = None if timeseries is None else _encoded(timeseries)
        with self._staged(experiment, summary["run_id"]) as tmp:
            if len(writers or {}) <= 1:  # one more file (a run's contacts): no thread to start for it
                _put(tmp / CONFIG_FILE, config_text)
                if table is not None:
                    _put(tmp / TIMESERIES_FILE, table)
                for name, write in (writers or {}).items():
                    write(tmp / name)
            else:
                with ThreadPoolExecutor(max_workers=len(writers)) as pool:
                    pending = [pool.submit(write, tmp / name) for name, write in writers.items()]
                    _put(tmp / CONFIG_FILE, config_text)
                    if table is not None:
                        _put(tmp / TIMESERIES_FILE, table)
                    for done in pending:
                        done.result()
            _put(tmp / PROVENANCE_FILE, json.dumps(prov, indent=2).encode())
            _put(tmp / SUMMARY_FILE, json.dumps(summary, indent=2).encode())
            # then the manifest (in _staged): its hashes are what mark the run complete
        return self.run_dir(experiment, summary["run_id"])

    def write_files(self, experiment: str, rid: str, files: dict[str, bytes]) -> Path:
        """Place a run made elsewhere (a Ray worker), staged like write_run (its manifest made here)."""
        with self._staged(experiment, rid) as tmp:
            for name, data in sorted(files.items()):
                if name != MANIFEST_FILE:
                    _put(tmp / _plain_name(name), data)
        return self.run_dir(experiment, rid)

    def replace_files(self, experiment: str, rid: str, files: dict[str, bytes]) -> None:
        """Replace (or add) files of a complete run, atomically, with a new manifest: readers see the old
        folder or the new one, never a mix. Raises StoreError if the run is not complete and intact."""
        problem = self.verify_run(experiment, rid)
        if problem is not None:
            raise StoreError(f"{experiment}/{rid}: cannot replace files of a damaged or missing run ({problem})")
        final = self.run_dir(experiment, rid)
        names = {_plain_name(n): data for n, data in files.items()}
        if MANIFEST_FILE in names:
            raise StoreError(f"{experiment}/{rid}: {MANIFEST_FILE} is written by the store")
        with self._staged(experiment, rid) as tmp:
            for path in final.iterdir():
                if path.name == MANIFEST_FILE or path.name in names:
                    continue
                try:
                    os.link(path, tmp / path.name)  # files are never changed in place, so sharing is safe
                except OSError:
                    shutil.copy2(path, tmp / path.name)
            for name, data in names.items():
                _put(tmp / name, data)

    def clean_temporaries(self, experiment: str) -> int:
        """Remove folders left by interrupted runs whose writer is gone (never live ones, never complete runs)."""
        folder = self.root / experiment
        n = 0
        if not folder.is_dir():
            return 0
        for tmp in folder.glob(f"{TMP_PREFIX}*"):
            if tmp.name.endswith(".lock"):
                if not tmp.with_name(tmp.name.removesuffix(".lock")).exists() and _owner_gone(tmp):
                    tmp.unlink(missing_ok=True)  # a lock whose folder is gone (killed between the two)
                continue
            if tmp.is_dir() and _owner_gone(_lock_path(tmp)):
                shutil.rmtree(tmp, ignore_errors=True)
                _lock_path(tmp).unlink(missing_ok=True)
                n += 1
        return n

    def experiment_summaries(self, experiment: str, ids: set[str] | None = None) -> list[dict[str, Any]]:
        """Summaries of the experiment's complete runs (those whose manifest verifies), optionally of ids only."""
        out = []
        for rid in self.run_ids(experiment):
            if (ids is None or rid in ids) and self.is_complete(experiment, rid):
                out.append(self.read_summary(experiment, rid))
        return out


def _plain_name(name: str) -> str:
    if not name or "/" in name or "\\" in name or name.startswith(".") or name in (".", ".."):
        raise StoreError(f"{name!r}: a run file is a plain name (no folders, no leading dot)")
    return name


Columns = dict[str, np.ndarray]
# No dictionary pages (nearly every float of a run is distinct); LZ4 rather than the default snappy: the same
# size (2.6 MB for a 20 s timeseries) in 5 ms of CPU instead of 8. pandas.read_parquet reads either. No
# column statistics (min/max per page, which no reader of a run's tables uses): a fifth of the write.
# A column without nulls (every column of a run's tables) is declared not-null, REQUIRED in parquet (`_arrow`):
# no definition levels to encode, 5.75 -> 3.34 ms for a 20 s timeseries, 1.8 -> 1.1 ms for its contacts; read
# back as the same frame (a NaN is a value, not a null). These options are now those of a table that
# repro.store.plain_parquet does not write (a null, a bool, text, an unsigned or a 2-D column, a name that is
# not text, more than 2**28 rows): a run's tables are written there.
PARQUET_OPTIONS: dict[str, Any] = {"use_dictionary": False, "compression": "lz4", "write_statistics": False}

# The layout of a run's tables, in each parquet file's key-value metadata as b"repro_table_format" (the arrow
# schema's metadata). 1, files without the key: every column nullable (what pandas and pa.array write).
# 2: a column without nulls is not-null (REQUIRED), one with a null stays nullable (pyarrow's writer, LZ4).
# 3: a table of numeric columns without nulls (a run's tables) written by repro.store.plain_parquet (PLAIN,
# uncompressed, no arrow schema in the metadata); any other table as format 2. Same values every way.
TABLE_FORMAT = 3
_TABLE_METADATA = {b"repro_table_format": b"2"}  # a table pyarrow's writer writes
_PLAIN_METADATA = {"repro_table_format": str(TABLE_FORMAT)}


def _arrow(columns: Columns) -> pa.Table:
    """A table's columns as arrow columns, named and typed as their frame's (read back by pandas.read_parquet as
    the same frame with a default index), without pandas' conversion layer: a third of its cost for a timeseries."""
    import pyarrow as pa

    arrays = [_column(v) for v in columns.values()]
    layout = (tuple(columns), tuple(a.type for a in arrays), tuple(a.null_count > 0 for a in arrays))
    return pa.Table.from_arrays(arrays, schema=_schema(*layout))


@lru_cache(maxsize=64)
def _schema(names: tuple[str, ...], types: tuple[pa.DataType, ...], nullable: tuple[bool, ...]) -> pa.Schema:
    """The table's schema (TABLE_FORMAT): a field not-null where its array has no null. Kept per layout: a
    sweep writes the same two layouts for every run."""
    import pyarrow as pa

    fields = [pa.field(name, t, nullable=n) for name, t, n in zip(names, types, nullable)]
    return pa.schema(fields, metadata=_TABLE_METADATA)


def _column(v: np.ndarray) -> pa.Array:
    """pa.array(v), for a contiguous numeric column as arrow's buffer of it (what pa.array makes of it: no
    validity bitmap, NaN a value), without pa.array's check of whether v is a pandas object, which imports
    pandas (0.25 s a worker otherwise never spends)."""
    import pyarrow as pa

    if v.ndim == 1 and v.dtype.kind in "fiu" and v.flags.c_contiguous and v.dtype.isnative:
        return pa.Array.from_buffers(_arrow_type(v.dtype), len(v), [None, pa.py_buffer(v)])
    return pa.array(v)


@lru_cache(maxsize=32)
def _arrow_type(dtype: np.dtype) -> pa.DataType:
    import pyarrow as pa

    return pa.from_numpy_dtype(dtype)


def write_parquet(table: pd.DataFrame | Columns, path: Path) -> None:
    """A run's table as parquet (`_encoded`)."""
    _put(path, _encoded(table))


def _encoded(table: pd.DataFrame | Columns) -> list[Any]:
    """The table's parquet file as buffers: repro.store.plain_parquet's for numeric columns without nulls (a
    run's tables), else pyarrow's writer's, without dictionary pages (its floats are nearly all distinct)."""
    columns = table if isinstance(table, dict) else {name: s.to_numpy() for name, s in table.items()}  # a DataFrame
    parts = plain_parquet.encode(columns, _PLAIN_METADATA, plain_parquet.CREATED_BY)
    if parts is not None:
        return parts
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = pa.BufferOutputStream()
    pq.write_table(_arrow(columns), buf, **PARQUET_OPTIONS)
    return [buf.getvalue()]


def now() -> datetime:
    return datetime.now(timezone.utc)
