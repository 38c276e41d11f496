"""File formats: the ``.mcdf`` container (``mcdf_container``)."""

from mcdf.formats.mcdf_container import decode_bytes, encode_bytes, read_mcdf, write_mcdf

__all__ = ["decode_bytes", "encode_bytes", "read_mcdf", "write_mcdf"]
