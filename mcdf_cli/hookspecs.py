"""Hook specifications: the whole plugin contract of mcdf, documented where it is declared.

A plugin is a module (or object) with functions marked ``@mcdf.hookimpl``, exposed
through the ``mcdf`` entry-point group in its distribution's ``pyproject.toml``::

    [project.entry-points.mcdf]
    posterise = "my_package.posterise"

mcdf's own stages are registered exactly this way (see mcdf's ``pyproject.toml``).
An implementation may accept any subset of a hook's parameters.

Stage kinds
-----------
Every stage is a plain function registered under a *kind* and a *name*. The kind fixes
its call signature; the built-in implementation of each kind is a worked example.

``source``
    ``load(path, *, target_size, max_pixels) -> (H, W, 4) uint8 RGBA``. Reads an input
    file. ``target_size`` is the working resolution's longest side: vector inputs are
    rasterised at it, larger rasters reduced to it (area filter, premultiplied), smaller
    ones kept. Registered with ``suffixes=(".png", ...)``. A source of animated files also
    registers ``frames=count_function`` (``count(path) -> int``) and takes ``frame=k``
    (passed only for files of more than one frame: see ``mcdf.input_frames``).
``flatten``
    ``flatten(rgba, **params) -> FlatImage``: an antialiased RGBA raster to a label map of
    flat colours plus palette (``mcdf.stages.FlatImage``).
``outline``
    ``extract(flat, **params) -> Outline``: outline mask, skeleton, half-width per pixel,
    outline colour, and the flat image with the outline removed (``mcdf.stages.Outline``).
``field_metric``
    ``metric(outline, *, spread, base, rate) -> (H, W) float32 in [0, 1]``: the outline
    field at input resolution; ``spread`` is in input pixels.
``colouring``
    ``colour(regions, region_colours, *, reach) -> Colouring``: region IDs 1-4 such that
    no two regions closer than ``reach`` input pixels share an ID (``mcdf.stages.Colouring``).
``regions``
    ``build(layer, regions, region_ids, region_lut_index, *, spread, size) -> (fields, indices)``:
    the RegSDF channels at field resolution, ``fields`` float32 (4, h, w) in [0, 1] and
    ``indices`` uint8 (4, h, w).
``corners``
    ``find(layer, slot_map, fields, *, spread) -> (2, h, w) float32 or None``: corner channels
    for sharp region corners (spec ``#chunk-crnr``), in [0, 1] at field resolution, or None
    for an image without corners. Opt-in: ``encode(corners=NAME)``, ``--corners NAME``. A
    stage that also takes ``outline`` and ``outline_field`` gets them with a RelSDF 3 outline
    (the ``Outline`` and its quantised samples) and may write the strokes' corners too
    (spec ``#outline-corners``), lowering saturated samples of ``outline_field`` in place.
``renderer``
    ``render(image, *, width, height, cutoff, background) -> (height, width, 4) uint8``.
    Renderers that draw the effects of ``spec/mcdf-v1.md#effects`` also take
    ``outline_colour``, ``shadow`` and ``palette`` (as ``mcdf.render`` documents them; see
    ``mcdf.effects.resolve_effects``); ``mcdf.render`` passes them only when given,
    and tells the user when the chosen renderer does not take one.
``quality_metric``
    ``metric(reference, test) -> float`` on (H, W, 3) uint8 images; registered with
    ``higher_is_better=True|False``.
``exporter``
    ``export(image, path, *, layout=None) -> None``: writes an ``McdfImage`` to ``path`` (a
    file or a folder) in a texture format, atomically, for ``mcdf export`` and
    ``mcdf.export_image``; ``layout`` names a texture layout (``mcdf.layouts``), None for the
    format's default. Registered with ``load=read_function`` (``read(path) -> McdfImage``, the
    exact inverse, raising ``McdfFormatError`` naming the file), ``accept=sniff_function``
    (``accept(path) -> bool``: cheap, never raises; ``mcdf import`` reads a path with the
    first exporter that accepts it), ``layouts=(...)`` (the layouts it writes, ``()`` for
    none), ``default_layout=...`` and ``suffix=".ext"`` (appended to each input's stem in a
    batch; ``""`` for a folder). The built-ins (``mcdf.plugins.exporters``: ``png-set``,
    ``exr``, ``ktx2``) are specified in ``spec/exports.md``.
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("mcdf")


# --------------------------------------------------------------------------- stages


@hookspec
def mcdf_register_stages(register):
    """Register pipeline stages.

    :param register: call ``register(kind, name, function, *, description="", **attributes)``
        once per stage. ``kind`` is one of :data:`mcdf.stages.STAGE_KINDS`; ``name`` must be
        unique within its kind across all plugins (a clash raises an error naming both
        plugins); ``function`` follows the signature of its kind (see this module's
        docstring); ``attributes`` carry kind-specific facts (``suffixes`` for sources,
        ``higher_is_better`` for quality metrics, ``load``, ``accept``, ``layouts``,
        ``default_layout`` and ``suffix`` for exporters).

    Return value is ignored.

    .. versionadded:: 0.1
    """


# --------------------------------------------------------------------------- command line


@hookspec
def mcdf_register_commands(cli):
    """Add commands to the ``mcdf`` command line.

    :param cli: the root :class:`click.Group`; call ``cli.add_command(...)`` or use
        ``@cli.command()``.

    Return value is ignored.

    .. versionadded:: 0.1
    """
