"""Stamps per output: which parts of an item are up to date, so a render change re-renders only.

An item's stamp (``OUT/.mcdf-stamps/NAME.json``) records, besides the key of the whole item,
a key per part (:meth:`~mcdf.pipeline.schema.PipelineConfig.part_settings`): ``encode``, the
encoded image (the input's bytes, the encode settings and stages, the mcdf version), and one
per output, made of the encode key and the settings that shape that output alone (a render's
size, cutoff and background and the renderer; an export's format and layout and the
exporter; the metrics' names and background). It also names the encoded ``.mcdf`` it keeps:
``NAME.mcdf`` when ``output.mcdf`` is on, else a copy in the stamps folder, with the SHA-256
of its bytes.

When only some parts changed, the plan hands the item the encoded file to reuse and the
outputs that are up to date: the item reads the image back instead of encoding (after
checking the input it reads is the one stamped and the file's bytes are the ones recorded),
and writes only the outputs whose key changed.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from mcdf.pipeline.schema import STAMP_DIR, PipelineConfig

ENCODE = "encode"
METRICS = "metrics"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def part_digests(config: PipelineConfig, registry=None) -> tuple[tuple[str, str], ...]:
    """``(label, digest)`` of each part's settings; an output's digest includes the encode digest."""
    parts = config.part_settings(registry)
    encode = _sha256(json.dumps(parts.pop(ENCODE), sort_keys=True).encode())
    return ((ENCODE, encode), *((label, _sha256(f"{encode}\n".encode() + json.dumps(value, sort_keys=True).encode()))
                                for label, value in parts.items()))


def part_keys(input_sha256: str, digests) -> dict[str, str]:
    """The stamp key of each part for an input of hash ``input_sha256`` (see :func:`~mcdf.pipeline.planning.stamp_key`)."""
    from mcdf.pipeline.planning import stamp_key

    return {label: stamp_key(input_sha256, digest) for label, digest in digests}


def cache_path(name: str) -> str:
    """Where the encoded image is kept when ``output.mcdf`` is off, relative to the output folder."""
    return f"{STAMP_DIR}/{name}.mcdf"


def reusable(config: PipelineConfig, name: str, stamp: dict, keys: dict[str, str]) -> tuple[str, tuple[str, ...]]:
    """From an item's previous ``stamp``: the encoded file to reuse ("" for none) and the parts up to date.

    The encoded file is reusable when the stamp's encode key is ``keys['encode']`` and the
    file exists; an output is up to date when its stamped key is its key and it exists.
    """
    stamped = stamp.get("parts")
    encoded = stamp.get("encoded")
    if not isinstance(stamped, dict) or not isinstance(encoded, str) or stamped.get(ENCODE) != keys[ENCODE]:
        return "", ()
    if encoded not in (f"{name}.mcdf", cache_path(name)) or not _is_file(config.output.dir / encoded):
        return "", ()
    folders = config.folder_outputs(name)
    fresh = []
    for label, rel in config.output_parts(name):
        target = config.output.dir / rel
        if stamped.get(label) == keys[label] and (target.is_dir() if rel in folders else _is_file(target)):
            fresh.append(label)
    if METRICS in keys and stamped.get(METRICS) == keys[METRICS] and isinstance(stamp.get("metrics"), dict):
        fresh.append(METRICS)
    return encoded, tuple(fresh)


def _is_file(path: Path) -> bool:
    try:
        return path.is_file() and not path.is_symlink()
    except OSError:
        return False


def previous_stamp(item) -> dict:
    """The stamp the plan found for ``item`` (a work item), or {}."""
    try:
        stamp = json.loads(item.previous) if item.previous else {}
    except ValueError:
        return {}
    return stamp if isinstance(stamp, dict) else {}


def reuse_encoded(item, out_dir: Path, input_sha256: str):
    """The encoded image the plan said to reuse, as ``(image, sha256)``; None to encode afresh.

    Only when the input just read is the one the plan hashed (its bytes, not its time) and
    the file holds exactly the bytes the stamp recorded.
    """
    from mcdf.fileio import read_regular
    from mcdf.formats.mcdf_container import decode_bytes

    recorded = previous_stamp(item).get("encoded_sha256")
    if not item.encoded or input_sha256 != item.input_sha256 or not isinstance(recorded, str):
        return None
    try:
        data = read_regular(Path(out_dir) / item.encoded, 1 << 30, follow_links=False)
    except OSError:
        return None
    if _sha256(data) != recorded:
        return None
    try:
        return decode_bytes(data, name=item.encoded), recorded
    except Exception:  # damaged since: encode again
        return None


def write_encoded(image, path: Path) -> str:
    """Write ``image`` as ``.mcdf`` to ``path`` atomically; the SHA-256 of the bytes written."""
    from mcdf.formats import mcdf_container

    data = mcdf_container.encode_bytes(image)
    mcdf_container.atomic_write_bytes(path, data)  # the way write_mcdf writes (tests intercept it there)
    return _sha256(data)
