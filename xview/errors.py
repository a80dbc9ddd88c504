"""The user's mistakes, told apart from xview's bugs.

Every check that reports something the user can fix (a config value, a
missing or corrupt file, a checkpoint of the wrong model, a dataset made by
another config, a world too small for its views) raises one of these. The
entry points print them as one line, ``error: <message>``, and exit with
status 2 (:func:`xview.cli.run_task`); every other exception is a bug and keeps its
traceback. ``HYDRA_FULL_ERROR=1`` shows the traceback of a user error too.

The classes subclass the built-in types they replace (ValueError,
FileNotFoundError), so callers that catch those keep working. This module
imports no other xview module at load time: every layer, geometry included,
may raise them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

#: Exit status of an entry point stopped by a user error (argparse's convention).
USER_ERROR_STATUS = 2


class UserError(Exception):
    """A mistake the user can fix; its message names the key or file and says what to do."""


class ConfigError(UserError, ValueError):
    """An impossible or unknown config value (the message names the key)."""


def whole_number(key: str, value: Any, hint: str, minimum: int = 1) -> int:
    """A config value that must be a whole number >= ``minimum`` (an int or an integral float; not a bool), or a
    :class:`ConfigError` naming ``key`` with ``hint`` (what the values mean)."""
    try:
        ok = not isinstance(value, bool) and float(value).is_integer() and int(value) >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ConfigError(f"{key}={value!r}: give a whole number >= {minimum} ({hint})")
    return int(value)


def refuse_unknown_keys(group: str, keys: Any, known: Any, where: str) -> None:
    """A key of config group ``group`` outside ``known`` is a ConfigError naming it, ``where`` the group is written, and the keys it has."""
    _refuse_unknown(group, keys, known, f"{group} ({where})")


def _refuse_unknown(group: str, keys: Any, known: Any, of: str) -> None:
    """The ConfigError of a key of ``group`` outside ``known``: ``group.key: not a key of <of>; its keys: …``."""
    unknown = sorted(set(keys) - set(known))
    if unknown:
        raise ConfigError(f"{group}.{unknown[0]}: not a key of {of}; its keys: {', '.join(sorted(known))}")


def settings_from(cls: type, keys: Mapping[str, Any], where: str) -> Any:
    """The settings dataclass ``cls`` built from a config group's keys (``where``: e.g. ``model=scene_polar``); a key it does
    not have is a :class:`ConfigError` that names it and the keys it has. The dataclass checks its values itself."""
    _refuse_unknown(where.split("=", 1)[0], keys, {f.name for f in fields(cls)}, where)
    return cls(**keys)


class DataError(UserError, ValueError):
    """A file or folder that exists but is wrong: corrupt, inconsistent, of another config or model."""


class DataNotFoundError(UserError, FileNotFoundError):
    """A file or folder the run needs is missing (the message names it and how to make it)."""
