"""Batch pipelines from a TOML config: validate, plan, run.

A config names the inputs, the stages with their parameters and the outputs::

    [input]
    paths = ["sprites/*.png"]        # files, globs and folders, relative to the config's folder

    [output]
    dir = "out"                      # NAME.mcdf for every input

Everything else has a default (every key is listed, with its default, in ``examples/pipeline.toml``
and in :func:`parse_config`). From Python::

    from mcdf import pipeline

    config = pipeline.load_config("pipeline.toml")   # ConfigError on any problem, before any work
    summary = pipeline.run(config)                   # also written to OUT/summary.json
    summary["counts"]                                # {'inputs': 6, 'done': 6, 'skipped': 0, 'failed': 0}

Each item is independent: one that fails is reported (with the stage and plugin at
fault) and the others go on. Every output is written atomically, and a stamp per item
(``OUT/.mcdf-stamps/NAME.json``: a hash of the input's bytes, of the settings that shape
its outputs and of the mcdf version) lets a re-run skip what is up to date, so an
interrupted batch resumes where it stopped. The stamp also keys each output on its own
(:mod:`mcdf.pipeline.parts`): the encode settings, plus that output's (a render's size,
cutoff and background and the renderer; an export's format and layout). It keeps the
encoded image (``NAME.mcdf``, or with ``output.mcdf = false`` a copy in the stamps folder),
so changing only a render's width, or adding an export, re-renders or re-exports only.

Executors: ``inprocess``; ``process`` (the default), a local pool of processes, one per core,
forked from the ``mcdf`` command itself on Linux (which has loaded the stages and the config
by then: :func:`mcdf.pipeline.executors.prepare_pool`), else from a clean fork server that
imports the encoder once (spawned where the OS has no fork server); ``dask``, a Dask
distributed cluster (``pip install 'mcdf[dask]'``). Work items are a path and the config, so
nothing big is pickled; workers from a fork server or a cluster load the installed plugins
themselves (a custom ``registry`` needs ``inprocess``).
"""

import importlib

#: Where each public name lives (imported on first use: ``mcdf pipeline --help`` loads no numpy).
_EXPORTS = {
    **dict.fromkeys(("load_config", "parse_config"), "mcdf.pipeline.config"),
    "cpu_count": "mcdf.pipeline.executors",
    "process_item": "mcdf.pipeline.item",
    **dict.fromkeys(("Plan", "WorkItem", "plan", "remove_stale_temporaries", "stamp_path"), "mcdf.pipeline.planning"),
    "run": "mcdf.pipeline.runner",
    **dict.fromkeys(("check_stages", "trial_run"), "mcdf.pipeline.trial"),
    **dict.fromkeys(("EXECUTORS", "STAMP_DIR", "STEPS", "SUMMARY_NAME", "ConfigError", "EncodeConfig", "ExportConfig",
                     "InputConfig", "OutputConfig", "PipelineConfig", "RenderConfig", "RunConfig", "StageConfig",
                     "StagesConfig"), "mcdf.pipeline.schema"),
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mcdf.pipeline' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
