"""Controller files: an export run again, as the description or as its compiled C.

``smismo simulate|compare|study --controller-file FILE`` takes

- a description, ``controller.json`` (or the export folder holding it): its realisation,
  the built-in controller's law to the last bit;
- the exported C, ``smismo_controller.c`` (its header and ``controller.json`` beside it):
  compiled with the system's compiler and run in the loop
  (:mod:`smismo.export.in_the_loop`). The C may have been edited; what runs is the file.

A file's controller is named ``file:<name>``, ``<name>`` the export folder's name for the
files an export writes (the file's stem otherwise), with ``-c`` for the C, so that it
stands apart from the catalogue's controllers in every table. A :class:`ControllerSource`
holds the files' text, so that a study's definition carries it to every worker and its
fingerprint changes when a file does.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

from smismo.config import read_text
from smismo.control.controller import Controller
from smismo.errors import ConfigError
from smismo.export.c_code import HEADER, SOURCE, CCode, Precision
from smismo.export.description import ControllerDescription, loads_description
from smismo.export.in_the_loop import compile_controller

__all__ = ["DESCRIPTION", "ControllerSource", "load_controller_file", "read_controller_file"]

DESCRIPTION = "controller.json"
"""The description's file name in an export folder."""
PREFIX = "file:"

Kind = Literal["description", "c"]


@dataclass(frozen=True, slots=True)
class ControllerSource:
    """The text of a controller file, and what it is.

    Attributes
    ----------
    label : str
        ``file:<name>`` (see the module notes).
    kind : {"description", "c"}
    description : str
        The JSON description.
    header, source : str
        The C (``kind == "c"``), else empty.
    path : str
        Where it was read (for messages).
    """

    label: str
    kind: Kind
    description: str
    header: str = ""
    source: str = ""
    path: str = ""

    def build(self) -> Controller:
        """The controller the file holds, named :attr:`label`.

        Raises
        ------
        ConfigError
            If the description is not one (wrong keys, shapes, NaN).
        ToolError
            If the C cannot be compiled.
        """
        read = loads_description(self.description, source=self.path or self.label)
        if self.kind == "description":
            return replace(read.build(), name=self.label)
        _check_header(self.header, read, self.description, self.path)
        named = replace(read, controller=replace(read.controller, name=self.label))
        return compile_controller(
            named, _precision(self.header, self.path), CCode(self.header, self.source)
        )

    def document(self) -> dict[str, str]:
        """The source as plain data (a study's definition)."""
        return {
            "label": self.label,
            "kind": self.kind,
            "description": self.description,
            "header": self.header,
            "source": self.source,
        }


def _define(header: str, name: str, path: str) -> str:
    found = re.search(rf"^#define {name} (\S+)", header, flags=re.MULTILINE)
    if found is None:
        raise ConfigError(f"{path}: its {HEADER} does not define {name}")
    return found.group(1)


def _check_header(header: str, description: ControllerDescription, text: str, path: str) -> None:
    """Refuse a C whose header was generated from another description.

    The C is run on the description's interface (its number of inputs and states): a
    header of another controller would make the C read and write beyond its arrays.
    """
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    if _define(header, "SMISMO_DESCRIPTION_SHA256", path).strip('"') != digest:
        raise ConfigError(
            f"{path} was not exported with the {DESCRIPTION} beside it (its header names "
            "another description): export both again, into one folder"
        )
    ny, nz = len(description.measurements), description.controller.order
    for name, expected in (("SMISMO_NY", ny), ("SMISMO_NZ", nz)):
        value = _define(header, name, path)
        if value != str(expected):
            raise ConfigError(
                f"{path}: {name} is {value} but its {DESCRIPTION} has {expected}: the C and "
                "the description are of different controllers"
            )


def _precision(header: str, path: str) -> Precision:
    found = re.search(r"struct smismo_controller\s*\{\s*(double|float)\b", header)
    if found is None:
        raise ConfigError(f"{path}: {HEADER} does not define struct smismo_controller")
    return "double" if found.group(1) == "double" else "single"


def read_controller_file(path: str | os.PathLike[str]) -> ControllerSource:
    """The controller file ``path`` (``.json``, ``.c`` or an export folder), read.

    Raises
    ------
    ConfigError
        If it is none of these, or a file it needs is missing.
    """
    given = Path(path)
    if not str(path):
        raise ConfigError("--controller-file: none given (an empty path)")
    if given.is_dir():
        given = given / DESCRIPTION
    if given.suffix not in (".json", ".c"):
        raise ConfigError(
            f"{path}: a controller file is {DESCRIPTION} (or another .json description), "
            f"an export folder, or the exported C ({SOURCE})"
        )
    exported = given.name in (DESCRIPTION, SOURCE)
    name = given.resolve().parent.name if exported else given.stem
    if given.suffix == ".json":
        return ControllerSource(
            label=PREFIX + name,
            kind="description",
            description=read_text(given, "controller description"),
            path=str(given),
        )
    beside = given.with_name(DESCRIPTION)
    return ControllerSource(
        label=PREFIX + name + "-c",
        kind="c",
        description=read_text(beside, f"controller description (beside {SOURCE})"),
        header=read_text(given.with_name(HEADER), f"header (beside {given.name})"),
        source=read_text(given, "exported C"),
        path=str(given),
    )


def load_controller_file(path: str | os.PathLike[str]) -> Controller:
    """The controller of a controller file (:func:`read_controller_file`, then build)."""
    return read_controller_file(path).build()
