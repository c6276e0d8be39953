"""Safe persistence of fitted baselines: one safetensors file, arrays + JSON metadata.

Loading never unpickles: safetensors stores raw little-endian arrays and a
JSON header.  The header's metadata carries the estimator kind, its
hyper-parameters and fitted facts (classes, channels, scaling), package
versions and a SHA-256 digest of every array and of the metadata (the
estimator kind and ``meta`` as canonical JSON), so a corrupted, tampered or
foreign file is refused with a clear error.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi import __version__
from fdi.data.record import atomic_write
from fdi.exceptions import ParameterError

__all__ = ["FORMAT", "read_bundle", "write_bundle"]

FORMAT = "fdi-lab-baseline"
#: Layout version; version 2 digests the metadata as well as the arrays.
VERSION = 2


def _canonical(obj: Any) -> bytes:
    """Return ``obj`` as canonical JSON (sorted keys, no whitespace), UTF-8."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()


def _digest(arrays: dict[str, NDArray[Any]], kind: str, meta: Any) -> str:
    """SHA-256 of the estimator kind, the canonical JSON of ``meta`` and every array."""
    h = hashlib.sha256()
    h.update(b"kind\0")
    h.update(kind.encode())
    h.update(b"\0meta\0")
    h.update(_canonical(meta))
    h.update(b"\0arrays\0")
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _versions() -> dict[str, str]:
    import sklearn

    out = {"fdi-lab": __version__, "numpy": np.__version__, "scikit-learn": sklearn.__version__}
    try:
        import torch

        out["torch"] = torch.__version__
    except ImportError:  # pragma: no cover - torch is a dependency
        pass
    return out


def write_bundle(
    path: str | os.PathLike[str], kind: str, arrays: dict[str, NDArray[Any]], meta: dict[str, Any]
) -> Path:
    """Write ``arrays`` and JSON-serialisable ``meta`` to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Destination, conventionally ``*.safetensors``.
    kind : str
        Estimator class name, checked by :func:`read_bundle`.
    arrays : dict of str to ndarray
        Weights and other numeric state (any numeric dtype).
    meta : dict
        Hyper-parameters and fitted facts; must be JSON-serialisable.
    """
    from safetensors.numpy import save_file

    clean = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    try:
        # Round-trip first: the digest covers the metadata exactly as a reader decodes it.
        meta_json = json.loads(json.dumps(meta))
        header = {
            "format": FORMAT,
            "version": VERSION,
            "kind": kind,
            "meta": meta_json,
            "versions": _versions(),
            "sha256": _digest(clean, kind, meta_json),
        }
        text = json.dumps(header)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"metadata of {kind} is not JSON-serialisable: {exc}") from exc
    return atomic_write(path, lambda tmp: save_file(clean, str(tmp), metadata={"fdi": text}))


def read_bundle(
    path: str | os.PathLike[str], kind: str
) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    """Read a file written by :func:`write_bundle`; refuse anything else.

    Parameters
    ----------
    path : path-like
        The model file.
    kind : str
        Estimator class name the file must hold.

    Returns
    -------
    arrays : dict of str to ndarray
    meta : dict

    Raises
    ------
    ParameterError
        Naming the file: missing, unreadable, not an fdi-lab model, of
        another layout version (files written before the metadata digest
        included), of another kind, or failing the SHA-256 check of its
        arrays and metadata (edited or corrupted).
    """
    from safetensors import SafetensorError
    from safetensors.numpy import load_file, safe_open

    src = Path(path)
    if not src.is_file():
        raise ParameterError(f"No saved model at {str(src)!r}")
    try:
        with safe_open(str(src), framework="np") as fh:
            raw = (fh.metadata() or {}).get("fdi")
        arrays = load_file(str(src))
    except (SafetensorError, OSError, ValueError) as exc:
        raise ParameterError(f"{str(src)!r} is not a readable fdi-lab model file: {exc}") from exc
    if raw is None:
        raise ParameterError(f"{str(src)!r} is not an fdi-lab model file (no fdi metadata)")
    try:
        header = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise ParameterError(f"{str(src)!r} has a corrupted metadata header") from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        found = header.get("format") if isinstance(header, dict) else type(header).__name__
        raise ParameterError(
            f"{str(src)!r} is not an fdi-lab model file; expected format {FORMAT!r}, "
            f"found {found!r}"
        )
    if header.get("version") != VERSION:
        hint = (
            " (written by an older fdi-lab whose digest did not cover the metadata: "
            "fit and save the model again)"
            if header.get("version") == 1
            else ""
        )
        raise ParameterError(
            f"{str(src)!r} is an fdi-lab model file of version {header.get('version')!r}; "
            f"this version reads {VERSION}{hint}"
        )
    if header.get("kind") != kind:
        raise ParameterError(
            f"{str(src)!r} holds a {header.get('kind')!r}, not a {kind!r}; load it with its "
            "own class"
        )
    meta = header.get("meta")
    if not isinstance(meta, dict):
        raise ParameterError(f"{str(src)!r} has no metadata object; found {type(meta).__name__}")
    try:
        digest = _digest(arrays, kind, meta)
    except (TypeError, ValueError) as exc:  # e.g. NaN smuggled into the JSON
        raise ParameterError(f"{str(src)!r} has malformed metadata: {exc}") from exc
    if digest != header.get("sha256"):
        raise ParameterError(
            f"{str(src)!r} failed its integrity check (SHA-256), which covers the arrays "
            "and the metadata: tampered or corrupted"
        )
    return arrays, dict(meta)
