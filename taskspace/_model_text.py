"""A Pinocchio model's exact text (``pin.Model.saveToString``), remembered by its content.

The text archive is what a run description keeps (``meta["run"]``) and what the compiled
loop is handed; writing it costs ~0.7 ms for a 7-joint arm, and a run writes up to four
(the plant's and the controller's arm in the description, the stepper's and the
controller's model for the C++ loop). The binary archive of the same model
(``saveToBinary``) costs ~15× less: :func:`model_text` writes that first and returns the
text remembered for exactly those bytes, else writes the text and remembers it.

Why this cannot return a stale text: both archives are written by the same Boost
serialisation of every field of the model; the binary one stores each double's bytes
and each string whole, so two models with equal binary archives have equal fields bit for
bit, and the text (a function of those fields) is equal. A model changed in any way
(a mass, a placement, a limit, a name, the armature) has other binary bytes: a new key.
The cache is keyed by content, never by the model object, so mutating a model in place
is safe. It holds the last :data:`CACHE_SIZE` texts.

:func:`by_content` applies the same key to anything else computed from a model alone (a
run's ``meta`` entries: the URDF limits, the joint layout, the joint labels), handed out
as copies (:func:`fresh`) so that a caller changing its ``meta`` changes nothing kept here.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

import pinocchio as pin

_T = TypeVar("_T")

CACHE_SIZE = 32
"""Texts remembered (least recently used dropped first); ~30 kB each for a 7-joint arm."""
_texts: OrderedDict[bytes, str] = OrderedDict()
_lock = threading.Lock()


def binary_archive(model: pin.Model) -> bytes | None:
    """The model's Boost binary archive, or ``None`` where Pinocchio cannot write it here."""
    try:
        buffer = pin.serialization.StreamBuffer()
        model.saveToBinary(buffer)
        return bytes(buffer.tobytes())
    except (AttributeError, TypeError, RuntimeError):
        return None


def model_text(model: pin.Model) -> str:
    """``model.saveToString()``, from the cache when the model's content was seen before."""
    key = binary_archive(model)
    if key is None:
        return str(model.saveToString())
    with _lock:
        text = _texts.get(key)
        if text is not None:
            _texts.move_to_end(key)
            return text
    text = str(model.saveToString())
    with _lock:
        _texts[key] = text
        while len(_texts) > CACHE_SIZE:
            _texts.popitem(last=False)
    return text


_values: OrderedDict[tuple[Hashable, bytes], Any] = OrderedDict()


def by_content(model: pin.Model, what: Hashable, compute: Callable[[], _T]) -> _T:
    """``compute()``, a function of the model's content alone, remembered by that content.

    The same argument as for :func:`model_text`: the key is the model's binary archive
    (every field), with ``what`` naming the function (and any other input it reads). The
    value is shared between calls: copy it before handing it out (:func:`fresh`).
    """
    key = binary_archive(model)
    if key is None:
        return compute()
    with _lock:
        if (what, key) in _values:
            _values.move_to_end((what, key))
            return _values[(what, key)]  # type: ignore[no-any-return]
    value = compute()
    with _lock:
        _values[(what, key)] = value
        while len(_values) > CACHE_SIZE:
            _values.popitem(last=False)
    return value


def fresh(value: _T) -> _T:
    """A copy of nested ``dict`` / ``list`` / ``tuple`` of scalars (JSON data), fast."""
    if isinstance(value, dict):
        return {k: fresh(v) for k, v in value.items()}  # type: ignore[return-value]
    if isinstance(value, list):
        return [fresh(v) for v in value]  # type: ignore[return-value]
    if isinstance(value, tuple):
        return tuple(fresh(v) for v in value)  # type: ignore[return-value]
    return value


def clear() -> None:
    """Forget every remembered text and value (tests; never needed for correctness)."""
    with _lock:
        _texts.clear()
        _values.clear()


__all__ = ["CACHE_SIZE", "binary_archive", "by_content", "clear", "fresh", "model_text"]
