"""The run directory: one run at a time, and nothing deleted that a run did not write.

A run directory holds the outputs of one run (case.toml, probes.csv, snapshots, summary.json,
checkpoint.npz, ...) and two files of its own:

* ``.isph.lock`` - held with an exclusive ``flock`` by the process running in the directory. A
  second run (or resume) into it is refused while the first is alive; the kernel drops the lock
  when the process ends, however it ends (SIGKILL included), so a lock never goes stale.
* ``isph-run.json`` - the manifest: which case ran, when, the SHA-256 of the data files the case
  reads (a ``time_series`` motion CSV), and every file the run wrote (the run's status is read
  from its files: a checkpoint, summary.json). Starting
  again over a finished or interrupted run (``--overwrite``) deletes exactly the files listed
  there; a directory whose outputs carry no manifest (a user's own ``case.toml``, an older run) is
  never overwritten.
"""

from __future__ import annotations

import datetime as _dt
import errno
import fcntl
import hashlib
import json
import os
from pathlib import Path

from .._version import __version__

LOCK_NAME = ".isph.lock"
MANIFEST_NAME = "isph-run.json"
#: the list of figures `isph plot` wrote into DIR/plots (it may plot a run while it runs)
PLOTS_MANIFEST = "plots/isph-plots.json"
#: names a run writes at the top of its directory: their presence means the directory holds a run
OUTPUT_NAMES = ("case.toml", "probes.csv", "probes.json", "summary.json", "snapshots.pvd", "snapshots",
                "checkpoint.npz", "failed_state.vtu", "plots", "validation.json")


class RunDirectoryError(RuntimeError):
    """The run directory cannot be used as asked (in use, holds another run, unwritable)."""


def data_files(case) -> dict[str, str]:
    """{path: SHA-256} of the data files ``case`` reads (``time_series`` motion CSVs)."""
    out = {}
    for wall in case.walls:
        f = getattr(wall.motion, "file", None) if wall.motion is not None else None
        if f:
            try:
                out[str(f)] = hashlib.sha256(Path(f).read_bytes()).hexdigest()
            except OSError:
                out[str(f)] = "unreadable"
    return out


def describe_os_error(exc: OSError) -> str:
    """One line for a failed file operation, naming the file ("Permission denied: DIR/probes.csv")."""
    what = exc.strerror or str(exc)
    where = f" {exc.filename}" if exc.filename else ""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left on the device writing{where}"
    return f"{what}:{where}" if where else what


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


class DirectoryLock:
    """An exclusive ``flock`` on ``DIR/.isph.lock``, held until :meth:`close` (or the process ends).
    Creates DIR if needed; raises :class:`RunDirectoryError` naming the holder when it is taken."""

    def __init__(self, path: Path, what: str = "run"):
        self.path = Path(path)
        self._fd = None
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise RunDirectoryError(f"{self.path} exists and is not a directory") from None
        except OSError as exc:
            raise RunDirectoryError(f"cannot create the {what} directory {self.path}: {exc.strerror or exc}") from None
        if not self.path.is_dir():
            raise RunDirectoryError(f"{self.path} is not a directory")
        try:
            fd = os.open(self.path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RunDirectoryError(f"cannot write in the {what} directory {self.path}: {exc.strerror or exc}") \
                from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip()
            os.close(fd)
            raise RunDirectoryError(f"{self.path} is in use by another isph {holder or 'process'}; wait for it to "
                                    "end or choose another directory") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{what} (pid {os.getpid()}, since {_now()})\n".encode(), 0)
        self._fd = fd

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # releases the flock
            self._fd = None

    def __enter__(self) -> "DirectoryLock":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RunDirectory:
    """An open run directory, locked for this process until :meth:`close`.

    ``RunDirectory(path)`` creates the directory if needed and takes its lock; it raises
    :class:`RunDirectoryError` with a one-line message when the path cannot be a run directory
    or another run holds it.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self._lock = DirectoryLock(self.path, "run")
        try:
            self.manifest = self._read_manifest()
        except BaseException:
            self._lock.close()
            raise

    # -- life cycle

    def close(self) -> None:
        self._lock.close()

    def __enter__(self) -> "RunDirectory":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the manifest

    @property
    def manifest_path(self) -> Path:
        return self.path / MANIFEST_NAME

    def _read_manifest(self) -> dict | None:
        try:
            data = json.loads(self.manifest_path.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            raise RunDirectoryError(f"{self.manifest_path} is damaged: this directory's files cannot be told apart "
                                    "from files isph did not write; choose another directory") from None
        if not isinstance(data, dict) or not isinstance(data.get("files"), list):
            raise RunDirectoryError(f"{self.manifest_path} is not an isph run manifest; choose another directory")
        return data

    def _write_manifest(self) -> None:
        tmp = self.path / (MANIFEST_NAME + ".tmp")
        tmp.write_text(json.dumps(self.manifest, indent=1) + "\n")
        os.replace(tmp, self.manifest_path)

    def existing_outputs(self) -> list[str]:
        """Files in the directory a run writes and could overwrite: the top-level outputs and the
        snapshot frames (relative names)."""
        found = [n for n in OUTPUT_NAMES if (self.path / n).is_file() or (self.path / n).is_symlink()]
        found += sorted(str(p.relative_to(self.path)) for p in (self.path / "snapshots").glob("frame_*.vtu"))
        return found

    @staticmethod
    def _listing(names: list[str]) -> str:
        return ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")

    def status(self) -> str | None:
        """What the directory holds: None (no run), 'interrupted' (a checkpoint), 'completed', 'failed',
        or 'unfinished' (a run killed before its first checkpoint)."""
        if self.manifest is None:
            return None
        if (self.path / "checkpoint.npz").exists():
            return "interrupted"
        try:
            status = json.loads((self.path / "summary.json").read_text()).get("status")
        except (OSError, ValueError, AttributeError):
            return "unfinished"
        return status if status in ("completed", "failed") else "unfinished"

    def start(self, case_name: str, data: dict[str, str], overwrite: bool = False,
              keep: tuple[str, ...] = ()) -> None:
        """Prepare the directory for a new run of ``case_name``: refuse (RunDirectoryError) if it holds
        a run and ``overwrite`` is not set, or holds outputs that no isph run recorded; with
        ``overwrite``, delete the files the previous run recorded (but ``keep``), and only those.

        The new manifest lists the old run's files until they are gone, so a kill in the middle of
        the deletion leaves a directory whose every output is still on record."""
        present = self.existing_outputs()
        old: list[str] = []
        if self.manifest is None:
            if present:
                raise RunDirectoryError(
                    f"{self.path} already holds {self._listing(present)}, which no isph run recorded (no "
                    f"{MANIFEST_NAME}); isph will not overwrite them: choose an empty or new directory for --out")
        elif not any((self.path / f).exists() for f in self.manifest.get("files", [])):
            old = []  # a run killed before it wrote anything: nothing to replace
        else:
            status = self.status()
            if not overwrite:
                held = f"a{'n' if status in ('interrupted', 'unfinished') else ''} {status} run of " \
                       f"{self.manifest.get('case', '?')!r}"
                hint = f"continue it with `isph run --resume {self.path}`, or " if status == "interrupted" else ""
                raise RunDirectoryError(f"{self.path} holds {held}: {hint}pass --overwrite to replace it, or choose "
                                        "another --out")
            foreign = [n for n in present if n not in self.recorded()]
            if foreign:  # checked before anything is deleted
                raise RunDirectoryError(f"{self.path} holds {self._listing(foreign)}, which the previous run did not "
                                        "record; isph will not delete them: move them or choose another --out")
            old = list(self.manifest.get("files", []))
        self.manifest = {"writer": f"isph {__version__}", "case": case_name, "started": _now(),
                         "data_files": data, "files": old}
        self._write_manifest()
        if old:
            self._delete_files([f for f in old if f not in keep])
            self.manifest["files"] = [f for f in old if (self.path / f).exists()]
            self._write_manifest()

    def adopt(self, case_name: str, data: dict[str, str]) -> None:
        """A resumed run's manifest: kept as it is, or - for a directory written before manifests
        existed - made from the outputs present (a readable checkpoint of this case vouches for them)."""
        if self.manifest is not None:
            return
        files = [n for n in OUTPUT_NAMES if (self.path / n).is_file()]
        files += sorted(str(p.relative_to(self.path)) for p in (self.path / "snapshots").glob("frame_*.vtu"))
        self.manifest = {"writer": f"isph {__version__}", "case": case_name, "started": _now(),
                         "data_files": data, "files": files}
        self._write_manifest()

    def _delete_files(self, names: list[str]) -> None:
        """Delete the listed files (relative names inside the directory) and the figures `isph plot`
        listed; remove the snapshots/ and plots/ folders if nothing else is left in them."""
        root = self.path.resolve()
        for rel in names:
            target = self.path / rel
            try:
                if root not in target.resolve().parents:
                    continue  # never outside the directory
                if target.is_file() or target.is_symlink():
                    target.unlink()
            except OSError:
                pass
        plots = self.path / PLOTS_MANIFEST
        try:
            figures = json.loads(plots.read_text())
        except (OSError, ValueError):
            figures = []
        for name in figures if isinstance(figures, list) else []:
            if isinstance(name, str) and "/" not in name and name not in ("", ".", ".."):
                (self.path / "plots" / name).unlink(missing_ok=True)
        plots.unlink(missing_ok=True)
        for folder in ("snapshots", "plots"):
            try:
                (self.path / folder).rmdir()  # only if the run's files were all it held
            except OSError:
                pass

    def recorded(self) -> set[str]:
        return set(self.manifest.get("files", [])) if self.manifest else set()

    def record(self, *paths: Path | str) -> None:
        """Add files (absolute, or relative to the directory) to the manifest's list of outputs."""
        if self.manifest is None:
            return
        files = self.manifest.setdefault("files", [])
        changed = False
        for p in paths:
            rel = os.path.relpath(Path(p), self.path) if Path(p).is_absolute() else str(p)
            if rel not in files:
                files.append(rel)
                changed = True
        if changed:
            self._write_manifest()

    def forget(self, *paths: Path | str) -> None:
        if self.manifest is None:
            return
        names = {os.path.relpath(Path(p), self.path) if Path(p).is_absolute() else str(p) for p in paths}
        self.manifest["files"] = [f for f in self.manifest.get("files", []) if f not in names]
        self._write_manifest()



def record_plots(run_dir: Path, paths) -> None:
    """Add figures written into ``run_dir/plots`` to its list (so that ``--overwrite`` may delete them)."""
    listing = Path(run_dir) / PLOTS_MANIFEST
    try:
        names = json.loads(listing.read_text())
    except (OSError, ValueError):
        names = []
    names = [n for n in names if isinstance(n, str)] if isinstance(names, list) else []
    for p in paths:
        p = Path(p)
        if p.parent.resolve() == listing.parent.resolve() and p.name not in names:
            names.append(p.name)
    listing.parent.mkdir(parents=True, exist_ok=True)
    tmp = listing.with_name(listing.name + ".tmp")
    tmp.write_text(json.dumps(names, indent=1) + "\n")
    os.replace(tmp, listing)


def record_output(run_dir: Path, name: str) -> bool:
    """Add ``name`` (e.g. validation.json) to the manifest of the run in ``run_dir``, if no run holds
    the directory now. Returns whether it was recorded."""
    try:
        with RunDirectory(run_dir) as rd:
            rd.record(name)
            return rd.manifest is not None
    except RunDirectoryError:
        return False
