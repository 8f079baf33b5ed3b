"""A griffe extension for the API reference: classes made by ``ssp.records.record``
are documented as the dataclasses they are (their fields as the signature).

griffe writes a dataclass's ``__init__`` from its fields when the class's decorator is
``dataclasses.dataclass``; ``record`` is that decorator with the methods written once
(see ``ssp/records.py``), so in every module that imports it the name is read as
``dataclasses.dataclass``, with the same arguments (``frozen=True``).
"""
from __future__ import annotations

from typing import Any

from griffe import Extension

RECORD = "ssp.records.record"
DATACLASS = "dataclasses.dataclass"


class RecordsAsDataclasses(Extension):
    def on_module_members(self, *, mod, **kwargs: Any) -> None:
        for name, target in list(mod.imports.items()):
            if target == RECORD:
                mod.imports[name] = DATACLASS
                member = mod.members.get(name)
                if member is not None and member.is_alias:  # the name resolves through it
                    member.target_path = DATACLASS

    def on_class_members(self, *, cls, **kwargs: Any) -> None:
        if any(str(d.value).split("(")[0] == "record" for d in cls.decorators):
            cls.labels.add("dataclass")
