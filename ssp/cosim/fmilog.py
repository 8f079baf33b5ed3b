"""The FMUs' log messages, kept per instance for the master's error reports."""
from __future__ import annotations

import ctypes
import re
from collections import deque

from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

from ..errors import one_line


class FmiLog:
    """Collects the FMUs' log messages per instance, for error reports."""

    def __init__(self, sink: list | None = None):
        self.messages: dict[str, deque] = {}
        self._sink = sink  # also gets every message as (instance, status, text)
        self.callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            addLoggerProxy(ctypes.byref(self.callbacks))
        except Exception:  # without the proxy messages arrive unformatted; still usable
            pass

    def _log(self, env, instance, status, category, message):
        name = instance.decode("utf-8", "replace") if instance else "?"
        text = message.decode("utf-8", "replace") if message else ""
        self.add(name, int(status), text)
        if self._sink is not None:
            self._sink.append((name, int(status), text))

    def add(self, instance: str, status: int, text: str) -> None:
        """Keep one message of ``instance`` (also one from an isolated FMU's process)."""
        self.messages.setdefault(instance, deque(maxlen=20)).append((int(status), text))

    def last_error(self, instance: str) -> str | None:
        """The FMU's own last error message; pythonfmu's wrapper text as a fallback."""
        return self._last(instance, 3)

    def last_warning(self, instance: str) -> str | None:
        """The FMU's last message of status warning, if any."""
        return self._last(instance, 1, 1)

    def _last(self, instance: str, lowest: int, highest: int = 4) -> str | None:
        found = [one_line(text) for status, text in self.messages.get(instance, ())
                 if lowest <= status <= highest]
        own = [e for e in found if not e.startswith("Fatal py exception")]
        if own:
            return _without_place(instance, own[-1])
        if found:
            return re.sub(r"^Fatal py exception encountered: \[\w+\] PyObject_CallMethod ",
                          "", found[-1])
        return None


def _without_place(instance: str, message: str) -> str:
    """``message`` without a leading "instance: function at t = 1.2 s: " (our slaves
    say where; the master's message says it already)."""
    return re.sub(rf"^{re.escape(instance)}: [\w ()]+ at t = [^:]* s: ", "", message) or message
