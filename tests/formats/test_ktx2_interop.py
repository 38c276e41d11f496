"""Our KTX2 files as an independent implementation reads them: ktx-parse (npm), run with Node.

``.ci/run`` installs it (``npm install --prefix .ci/node ktx-parse@2.0.0``); elsewhere these
tests skip with the reason, except under CI (``CI=true``), where they fail.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import mcdf
from mcdf import layouts, testing

ROOT = Path(__file__).resolve().parents[2]
NODE_MODULES = ROOT / ".ci" / "node" / "node_modules"
SCRIPT = Path(__file__).with_name("ktx2_interop.mjs")


@pytest.fixture(scope="module")
def ktx_parse():
    node = shutil.which("node")
    reason = None
    if node is None:
        reason = "node is not installed"
    elif not (NODE_MODULES / "ktx-parse").is_dir():
        reason = f"ktx-parse is not installed (npm install --prefix {ROOT / '.ci' / 'node'} ktx-parse@2.0.0)"
    if reason:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI must cross-check KTX2 files with ktx-parse: {reason}")
        pytest.skip(reason)

    package = NODE_MODULES / "ktx-parse"
    entry = json.loads((package / "package.json").read_text())["exports"]["."]["default"]
    env = {**os.environ, "KTX_PARSE": str((package / entry).resolve())}

    def run(paths):
        done = subprocess.run([node, str(SCRIPT), *map(str, paths)], capture_output=True, text=True, env=env,
                              timeout=120)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    return run


@pytest.mark.parametrize("layout, bits", [(layout, 8) for layout in layouts.LAYOUTS] + [("separate", 16)])
def test_ktx_parse_reads_every_texture_as_written(ktx_parse, tmp_path, layout, bits):
    image = mcdf.encode(testing.smiley(96), size=40, bits=bits)
    folder = tmp_path / "k"
    mcdf.export_image(image, folder, format="ktx2", layout=layout)
    sidecar = json.loads((folder / "mcdf.json").read_text())
    found = {Path(r["file"]).name: r for r in ktx_parse(sorted(folder.glob("*.ktx2")))}
    textures = layouts.pack(image, layout).textures
    for entry in sidecar["textures"]:
        got = found[entry["file"]]
        texture = textures[entry["sampler"]]
        assert (got["width"], got["height"]) == (texture.shape[1], texture.shape[0])
        assert got["levels"] == 1 and got["levelBytes"] == texture.nbytes
        assert got["typeSize"] == texture.dtype.itemsize
        assert (got["colorModel"], got["colorPrimaries"], got["transferFunction"]) == (1, 1, 1)  # RGBSDA, BT.709, linear
        assert got["sampleUpper"] == [int(np.iinfo(texture.dtype).max)] * texture.shape[2]
        assert {"KTXorientation", "KTXwriter", "mcdf.sampler", "mcdf.sampling", "mcdf.channels"} <= set(got["keys"])
        assert got["rewriteIdentical"], entry["file"]  # its writer makes our bytes from what its reader found
