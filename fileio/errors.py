"""Errors of the file layer (a leaf: it imports no project package)."""

from __future__ import annotations


class StorageError(Exception):
    """A file cannot be written: the disk is full, read-only or not permitted.

    The message names the file and says why in one line."""
