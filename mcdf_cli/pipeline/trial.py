"""``mcdf pipeline check``'s proof that a config's stages can run, on a tiny synthetic sprite.

Checking names and parameters says a stage exists, not that it works: a quality metric whose
package is not installed, a renderer without its library or a plugin that raises on every
image pass that check and fail every item of the run. :func:`trial_run` runs the configured
pipeline end to end on a small sprite (:mod:`mcdf.testing`): encode with the configured
stages, parameters and settings (at a small ``size``), each configured render with the
configured renderer (at a small width), each quality metric on a render against the
sprite, each export into a temporary folder. A stage that fails is a :class:`ConfigError`
naming the key that chose it, the stage and its plugin. Nothing is written outside the
temporary folder.
"""

from __future__ import annotations

import functools
import math
import re
import tempfile
from pathlib import Path

from mcdf.errors import McdfError
from mcdf.pipeline.checker import Checker
from mcdf.pipeline.schema import ConfigError, PipelineConfig
from mcdf.stages import StageRegistry

#: The sprite's side and the trial encode's size: small, so a check takes a fraction of a second.
SPRITE_SIZE = 48
TRIAL_SIZE = 24
TRIAL_WIDTH = 32


def trial_sprite():
    """A small outlined disc with an inner colour: every built-in stage has something to do."""
    from mcdf import testing

    k = SPRITE_SIZE / 48
    return testing.draw(SPRITE_SIZE, [
        testing.disc(24 * k, 24 * k, 19 * k, testing.YELLOW),
        testing.disc(24 * k, 24 * k, 19 * k, testing.BLACK, thickness=3 * k),
        testing.disc(24 * k, 30 * k, 6 * k, testing.RED),
    ])


class _Failed(Exception):
    def __init__(self, kind: str, name: str, plugin: str, cause: BaseException):
        super().__init__(kind, name)
        self.kind, self.name, self.plugin, self.cause = kind, name, plugin, cause


class _Recording:
    """A view of a registry whose stages raise :class:`_Failed` (kind, name, plugin) for any exception."""

    def __init__(self, registry: StageRegistry):
        self._registry = registry

    def get(self, kind: str, name: str):
        import dataclasses

        stage = self._registry.get(kind, name)

        @functools.wraps(stage.function)
        def call(*args, **kwargs):
            try:
                return stage.function(*args, **kwargs)
            except _Failed:
                raise
            except Exception as exc:
                raise _Failed(kind, name, stage.plugin, exc) from exc

        return dataclasses.replace(stage, function=call)

    def names(self, kind: str) -> list[str]:
        return self._registry.names(kind)

    def all(self):
        return self._registry.all()


def _reason(exc: BaseException) -> str:
    cause = exc.cause if isinstance(exc, _Failed) else exc
    text = str(cause) or type(cause).__name__
    if not isinstance(cause, McdfError):
        text = f"{type(cause).__name__}: {text}"
    return text.splitlines()[0] if text else type(cause).__name__


#: The config key that chose a stage of each encode kind.
_ENCODE_KEYS = {"flatten": ("stages", "flatten", "name"), "outline": ("stages", "outline", "name"),
                "field_metric": ("encode", "outline_metric"), "colouring": ("stages", "colouring", "name"),
                "regions": ("stages", "regions", "name")}


def trial_run(config: PipelineConfig, registry: StageRegistry | None = None) -> list[ConfigError]:
    """Run ``config``'s stages, renderer, metrics and exporters on a tiny sprite; the errors (empty: all ran)."""
    import mcdf
    from mcdf import layouts
    from mcdf.colours import composite_over

    if registry is None:
        from mcdf.pluginmanager import default_registry

        registry = default_registry()
    text = None
    if config.source is not None:
        try:
            text = Path(config.source).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            text = None
    ck = Checker(Path(config.source) if config.source is not None else None, text)
    errors: list[ConfigError] = []
    recording = _Recording(registry)

    def fail(key: tuple, what: str, exc: BaseException, needle: str | None = None) -> None:
        errors.append(ck.error(key, f"{what} failed on a test sprite: {_reason(exc)}", needle=needle))

    rgba = trial_sprite()
    enc, st = config.encode, config.stages
    settings = dict(size=min(enc.size, TRIAL_SIZE), spread=enc.spread, reach=enc.reach, cutoff=enc.cutoff,
                    bits=enc.bits, min_region_area=min(enc.min_region_area, 4), outline_metric=enc.outline_metric,
                    relsdf_base=enc.relsdf_base, relsdf_rate=enc.relsdf_rate)
    stages = dict(flatten=st.flatten.name, flatten_options=st.flatten.params, outline=st.outline.name,
                  outline_options=st.outline.params, colouring=st.colouring.name, regions=st.regions.name)
    image = None
    try:
        image = mcdf.encode(rgba, **settings, **stages, registry=recording)
    except _Failed as exc:
        fail(_ENCODE_KEYS.get(exc.kind, ("encode",)), f"{exc.kind} stage {exc.name!r} (plugin {exc.plugin})", exc)
    except Exception as exc:  # the encoder refused what a stage returned: its message names the stage
        named = re.match(r"(\w+) stage '([^']*)'", str(exc))
        key = _ENCODE_KEYS.get(named[1], ("encode",)) if named else ("encode",)
        errors.append(ck.error(key, f"failed on a test sprite: {_reason(exc)}"))
    if image is None:  # the rest still gets its trial, on an image the built-in stages encode
        try:
            image = mcdf.encode(rgba, size=TRIAL_SIZE, registry=registry)
        except Exception:
            return errors

    renderer = st.renderer.name
    renderer_key = ("stages", "renderer", "name")
    plugin = _plugin(registry, "renderer", renderer)
    for i, render in enumerate(config.output.renders):
        try:
            mcdf.render(image, width=TRIAL_WIDTH, cutoff=render.cutoff, background=render.background,
                        renderer=renderer, registry=recording)
        except Exception as exc:
            fail(renderer_key, f"renderer stage {renderer!r} (plugin {plugin})", exc)
            break
    if config.output.metrics:
        h, w = rgba.shape[:2]
        background = config.output.metrics_background
        test = None
        try:
            test = mcdf.render(image, width=w, height=h, background=background, renderer=renderer,
                               registry=recording)[..., :3]
        except Exception as exc:
            if not any(e.key == "stages.renderer.name" for e in errors):
                fail(renderer_key, f"renderer stage {renderer!r} (plugin {plugin})", exc)
        if test is not None:
            reference = composite_over(rgba, background)
            for name in config.output.metrics:
                what = f"quality_metric stage {name!r} (plugin {_plugin(registry, 'quality_metric', name)})"
                try:
                    value = float(recording.get("quality_metric", name).function(reference, test))
                except Exception as exc:
                    fail(("output", "metrics"), what, exc, needle=name)
                    continue
                if math.isnan(value):
                    errors.append(ck.error(("output", "metrics"), f"{what} gave NaN on a test sprite", needle=name))
    if config.output.exports:
        with tempfile.TemporaryDirectory(prefix="mcdf-check-") as tmp:
            for i, export in enumerate(config.output.exports):
                key = ("output", "export", i)
                if export.layout in layouts.LAYOUTS and layouts.unsupported_reason(image, export.layout):
                    continue  # the item's data decides (the run fails such an item alone, with the reason)
                target = Path(tmp) / f"trial{i}{export.extension}"
                try:
                    mcdf.export_image(image, target, format=export.format, layout=export.layout, registry=recording)
                except Exception as exc:
                    fail((*key, "format"), f"exporter stage {export.format!r} "
                                           f"(plugin {_plugin(registry, 'exporter', export.format)})", exc)
    return errors


def _plugin(registry: StageRegistry, kind: str, name: str) -> str:
    try:
        return registry.get(kind, name).plugin
    except Exception:
        return "?"


def check_stages(config: PipelineConfig, registry: StageRegistry | None = None) -> None:
    """Raise a :class:`ConfigError` holding every failure of :func:`trial_run`; None when all ran."""
    errors = trial_run(config, registry)
    if errors:
        raise ConfigError.of(errors)
