"""An on-disk cache of the bundled schema's parse tree, so start-up skips the ASN.1 parser.

``asn1tools.parse_files`` (pyparsing) takes about a second per process on the bundled
subset schema, every time a process builds its first codec.  The parse tree is plain
data, so it is stored once as JSON (tuples tagged, so the tree comes back exactly as
parsed) under the user's cache directory, named by a hash of the schema text and the
asn1tools version: an edited schema or another asn1tools gets its own entry, never a stale one.

Where: ``$CARMA_CACHE_DIR``, else ``$XDG_CACHE_HOME/carma``, else ``~/.cache/carma``.
``CARMA_CACHE_DIR=`` (empty) turns the cache off.  Any failure to read or write the cache
(read-only home, corrupt file) falls back to parsing, silently: the cache only saves time.
JSON rather than pickle, so a file planted in the cache directory cannot run code.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import asn1tools

__all__ = ["cache_dir", "cached_parse"]

_TUPLE = "\u0000tuple"
_FORMAT = 1


def cache_dir(environ: dict[str, str] | None = None) -> Path | None:
    """The cache directory (not created here), or None when ``CARMA_CACHE_DIR`` is set empty."""
    env = os.environ if environ is None else environ
    if "CARMA_CACHE_DIR" in env:
        value = env["CARMA_CACHE_DIR"].strip()
        return Path(value) if value else None
    base = env.get("XDG_CACHE_HOME", "").strip()
    return (Path(base) if base else Path.home() / ".cache") / "carma"


def _encode(x: Any) -> Any:
    if isinstance(x, tuple):
        return {_TUPLE: [_encode(v) for v in x]}
    if isinstance(x, list):
        return [_encode(v) for v in x]
    if isinstance(x, dict):
        return {k: _encode(v) for k, v in x.items()}
    return x


def _decode_hook(d: dict[str, Any]) -> Any:
    if len(d) == 1 and _TUPLE in d:
        return tuple(d[_TUPLE])
    return d


def cached_parse(path: str, parse: Callable[[str], dict[str, Any]], directory: Path | None = None) -> dict[str, Any]:
    """``parse(path)``, through the cache in ``directory`` (default :func:`cache_dir`)."""
    directory = cache_dir() if directory is None else directory
    try:
        text = Path(path).read_bytes()
    except OSError:
        return parse(path)  # parse() reports the missing file its own way
    if directory is None:
        return parse(path)
    key = hashlib.sha256(text + f"\0{asn1tools.__version__}\0{_FORMAT}".encode()).hexdigest()[:24]
    entry = directory / f"asn1-parse-{key}.json"
    try:
        with entry.open(encoding="utf-8") as f:
            tree = json.load(f, object_hook=_decode_hook)
        if isinstance(tree, dict):
            return tree
    except (OSError, ValueError):
        pass
    tree = parse(path)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=entry.name, suffix=".tmp", dir=directory)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(_encode(tree), f, separators=(",", ":"))
            os.replace(tmp, entry)  # atomic: a concurrent reader sees the old file or the whole new one
        except BaseException:
            os.unlink(tmp)
            raise
    except (OSError, TypeError, ValueError):
        pass
    return tree
