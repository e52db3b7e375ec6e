"""Atomic file writing (kept for compatibility): see :mod:`ringrail._atomic`."""

from ringrail._atomic import atomic_path, atomic_write_bytes, atomic_write_text

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes"]
