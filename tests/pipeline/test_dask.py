"""The Dask executor, for real, on a one-worker LocalCluster."""

import json
import os

import pytest

import mcdf
from mcdf import pipeline

# In the 'test' extra (the 'dask' extra for users): CI must have it, so only skip elsewhere.
if os.environ.get("CI"):
    import distributed  # noqa: F401
else:
    distributed = pytest.importorskip("distributed")


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
def test_dask_executor_runs_every_item_on_the_cluster(processes, sprites, write_config, tmp_path, mcdf_cli):
    (sprites / "bad.png").write_bytes(b"garbage")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=processes,
                                  dashboard_address=None) as cluster:
        path = write_config(f"""
            [input]
            paths = ["sprites/*.png"]
            [encode]
            size = 32
            [output]
            dir = "out"
            [[output.render]]
            scale = 1
            [run]
            executor = "dask"
            address = "{cluster.scheduler_address}"
        """)
        result = mcdf_cli("pipeline", "run", path)
        assert result.exit_code == 1, result.output  # bad.png
        assert "3 done, 0 up to date, 1 failed" in result.output
        summary = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert summary["executor"] == {"kind": "dask", "address": cluster.scheduler_address, "workers": 1}
        assert [f["name"] for f in summary["failed"]] == ["bad"]
        for name in "abc":
            assert mcdf.read_mcdf(tmp_path / "out" / f"{name}.mcdf").width == 32
            assert (tmp_path / "out" / f"{name}@1x.png").is_file()
        again = pipeline.run(path)
        assert again["skipped"] == ["a", "b", "c"] and again["counts"]["failed"] == 1
