"""Limits that guard memory and time, shared by the API, the CLI, the pipeline and the plugins.

Each is a default: the API and the CLI take an explicit value where a user may need more.
"""

#: Longest side of the fields, in texels.
MAX_FIELD_SIZE = 8192
#: Inputs (and SVG renders) of more pixels than this are refused from their header, before decoding.
MAX_INPUT_PIXELS = 64 * 1024 * 1024
#: Longest side an SVG may be rasterised at.
MAX_INPUT_SIZE = 16384
#: Longest side of a render.
MAX_RENDER_SIZE = 32768
