"""Reading a YAML file a person wrote (parameter files, rig files): one error line.

PyYAML's errors span several lines (the context, the problem, each with its mark and
a snippet of the text); a person at the bench needs one: the file, the line and
column, and what is wrong there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from elhs_core.errors import ParameterError

__all__ = ["parse_yaml", "read_text", "read_yaml", "yaml_error_text"]


def yaml_error_text(exc: yaml.YAMLError) -> str:
    """``line L, column C: <problem> (<context>)`` from a PyYAML error, on one line."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None)
    context = getattr(exc, "context", None)
    what = " ".join(str(problem or exc).split())
    if context:
        what += f" ({' '.join(str(context).split())})"
    if mark is None:
        return what
    return f"line {mark.line + 1}, column {mark.column + 1}: {what}"


def read_text(path: Path, option: str) -> str:
    """The text of ``path``; :class:`ParameterError` for ``option`` when unreadable."""
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
        raise ParameterError(option, str(path), f"must be a readable file ({why})") from exc


def parse_yaml(text: str, path: Path, option: str) -> Any:
    """The document in ``text`` (read from ``path``); :class:`ParameterError` for
    ``option`` on one line when it is not valid YAML."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError(
            option, str(path), f"must be valid YAML: {yaml_error_text(exc)}"
        ) from exc


def read_yaml(path: Path, option: str) -> Any:
    """The document of ``path`` (``option``: ``--params``, ``--rig``), errors on one line."""
    return parse_yaml(read_text(path, option), path, option)
