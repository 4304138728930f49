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
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import pinocchio as pin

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


def clear() -> None:
    """Forget every remembered text (tests; the cache never needs it for correctness)."""
    with _lock:
        _texts.clear()


__all__ = ["CACHE_SIZE", "binary_archive", "clear", "model_text"]
