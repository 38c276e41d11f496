"""Planning a run: which items are up to date (their stamps), and cleaning up after killed runs."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import stat
from dataclasses import dataclass, field
from pathlib import Path

from mcdf import __version__
from mcdf.fileio import open_regular, read_regular
from mcdf.pipeline import parts
from mcdf.pipeline.schema import STAMP_DIR, PipelineConfig
from mcdf.stages import StageRegistry


@dataclass(frozen=True)
class WorkItem:
    """One input to process: small and picklable (a path and names, no pixels)."""

    index: int
    source: str
    name: str
    input_sha256: str  # at plan time; the item hashes the bytes it decodes again (see item.py)
    stamp_key: str
    settings_sha256: str = ""  # what the stamp key is made of besides the input's hash
    # Stamps per output (mcdf.pipeline.parts): each part's settings digest, and from the previous
    # stamp the encoded .mcdf to reuse (relative to the output folder), the parts up to date and
    # that stamp (JSON) for what they recorded.
    part_digests: tuple[tuple[str, str], ...] = ()
    encoded: str = ""
    fresh: tuple[str, ...] = ()
    previous: str = ""
    frame: int | None = None  # of an animated input: which frame this item is


def stamp_key(input_sha256: str, settings_sha256: str) -> str:
    """The key a stamp records: the input's bytes, the settings and the mcdf version, hashed."""
    return _sha256(f"{input_sha256}\n{settings_sha256}\n{__version__}".encode())


def check_stamp_folder(out_dir: Path, source=None) -> Path:
    """The stamps folder ``OUT/.mcdf-stamps``; ConfigError if it is a link or not a folder.

    Stamps are written and deleted there (and a killed run's temporaries removed): through a
    symbolic link that would be anywhere on the machine.
    """
    from mcdf.pipeline.schema import ConfigError

    folder = Path(out_dir) / STAMP_DIR
    try:
        mode = os.lstat(folder).st_mode
    except FileNotFoundError:
        return folder
    except OSError as exc:
        raise ConfigError(f"{folder}: cannot read ({exc.strerror or exc})", key="output.dir", source=source) from None
    if stat.S_ISLNK(mode):
        raise ConfigError(f"{folder} is a symbolic link; stamps are only kept in a real folder inside the output "
                          f"folder (remove the link)", key="output.dir", source=source)
    if not stat.S_ISDIR(mode):
        raise ConfigError(f"{folder} exists and is not a folder (remove it)", key="output.dir", source=source)
    return folder


@dataclass
class Plan:
    """What a run will do: every item, split into those to run and those already up to date."""

    config: PipelineConfig
    items: list[WorkItem]
    todo: list[WorkItem]
    skipped: list[WorkItem]
    settings_digest: str
    stamps: dict[str, dict] = field(default_factory=dict)  # name -> stamp of a skipped item


def plan(config: PipelineConfig, *, force: bool = False, registry: StageRegistry | None = None) -> Plan:
    """Hash every input and compare with its stamp: which items need to run.

    An item is up to date when its stamp records the same input hash, settings and mcdf
    version, and every output it lists exists (a file; an export folder for folder formats,
    which appear only complete). ``force`` runs everything. An item that is not may still
    have parts that are (:mod:`mcdf.pipeline.parts`): its work item says which.
    """
    if registry is None:
        from mcdf.pluginmanager import default_registry

        registry = default_registry()
    settings = config.item_settings(registry)
    digest = _sha256(json.dumps(settings, sort_keys=True).encode())
    digests = parts.part_digests(config, registry)
    check_stamp_folder(config.output.dir, config.source)
    items, todo, skipped, stamps = [], [], [], {}
    for i, (path, frame, name) in enumerate(config.input.items()):
        try:
            input_hash = _sha256_file(path)
        except OSError as exc:
            input_hash = f"unreadable: {exc}"
        key = stamp_key(input_hash, digest)
        item = WorkItem(i, str(path), name, input_hash, key, digest, digests, frame=frame)
        stamp = None if force else _read_stamp(config.output.dir, item.name)
        if stamp is not None and stamp.get("key") == key and _outputs_exist(config, item.name):
            skipped.append(item)
            stamps[item.name] = stamp
        else:
            if stamp is not None:  # some parts may be up to date: reuse the encoded image, keep those outputs
                encoded, fresh = parts.reusable(config, item.name, stamp, parts.part_keys(input_hash, digests))
                if encoded:
                    item = dataclasses.replace(item, encoded=encoded, fresh=fresh, previous=json.dumps(stamp))
            todo.append(item)
        items.append(item)
    return Plan(config, items, todo, skipped, digest, stamps)


def _outputs_exist(config: PipelineConfig, name: str) -> bool:
    folders = config.folder_outputs(name)
    return all((config.output.dir / rel).is_dir() if rel in folders else (config.output.dir / rel).is_file()
               for rel in config.outputs(name))


def stamp_path(out_dir: Path, name: str) -> Path:
    return Path(out_dir) / STAMP_DIR / f"{name}.json"


def remove_stale_temporaries(paths) -> int:
    """Delete the hidden temporaries a killed run left for the targets ``paths``; returns how many.

    :func:`mcdf.atomic.atomic_output` writes ``.NAME.XXXXXXXX.tmp`` (``.NAME.XXXXXXXX.png.tmp``
    for PNGs, ``.NAME.XXXXXXXX.exr.tmp`` for an OpenEXR target ``NAME`` ending ``.exr``: the
    target's own suffix) beside each target, with 8 random characters from
    :func:`tempfile.mkstemp`; a folder export (:func:`mcdf.formats.sidecar.write_folder`) writes
    the folder ``.NAME.XXXXXXXX.tmp`` and, while replacing an export, moves the old one to
    ``.NAME.XXXXXXXX.old``. Only those of exactly these targets are removed, never another
    file; a folder only if it holds nothing but an export's files (``mcdf.json``, ``mcdf_*``),
    and an ``.old`` folder only once its target exists (until then it is the previous export,
    the only one). Each folder is listed once.
    """
    by_folder: dict[Path, set[str]] = {}
    for path in map(Path, paths):
        by_folder.setdefault(path.parent, set()).add(path.name)
    removed = 0
    for folder, names in by_folder.items():
        suffixes = ("", ".png", *sorted({Path(n).suffix for n in names} - {"", ".png"}))
        try:
            entries = [(e.name, e.is_dir(follow_symlinks=False)) for e in os.scandir(folder)
                       if e.name.startswith(".") and e.name.endswith((".tmp", ".old"))]
        except OSError:  # no such folder (yet)
            continue
        for entry, is_dir in entries:
            if entry.endswith(".old") and not is_dir:
                continue
            core = entry[1:-4]
            for suffix in suffixes if not is_dir else ("",):
                stem = core[: len(core) - len(suffix)] if core.endswith(suffix) else ""
                if stem[-9:-8] == "." and _TEMP_RANDOM.fullmatch(stem[-8:]) and stem[:-9] in names:
                    try:
                        if not is_dir:
                            (folder / entry).unlink()
                        elif _export_leftover(folder / entry) and (
                                entry.endswith(".tmp") or (folder / stem[:-9]).is_dir()):
                            shutil.rmtree(folder / entry)
                        else:
                            break
                        removed += 1
                    except OSError:
                        pass
                    break
    return removed


def _export_leftover(folder: Path) -> bool:
    """Does ``folder`` hold only files an export folder holds (``mcdf.json``, ``mcdf_*``), or nothing?"""
    from mcdf.formats.sidecar import SIDECAR_NAME

    try:
        return all(e.is_file(follow_symlinks=False) and (e.name == SIDECAR_NAME or e.name.startswith("mcdf_"))
                   for e in os.scandir(folder))
    except OSError:
        return False


_TEMP_RANDOM = re.compile(r"[a-z0-9_]{8}")


def _read_stamp(out_dir: Path, name: str) -> dict | None:
    try:  # a regular file only (a FIFO would block the plan), never through a link
        stamp = json.loads(read_regular(stamp_path(out_dir, name), 1 << 24, follow_links=False).decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return stamp if isinstance(stamp, dict) else None


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open_regular(path) as f:  # a FIFO named sprite.png would block the plan for ever
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
