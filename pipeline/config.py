"""The pipeline's configuration: checked against ``config/schema.yaml`` before any job runs.

A wrong key, a wrong type or a missing input file ends the run at parse time with one line naming
the offending key (``shapes.bunny.facez: ...``), not with Snakemake's dump of the whole schema.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match


class ConfigError(Exception):
    """A one-line description of what is wrong with the configuration."""


def check_config(config: dict, schema_path: str | Path) -> None:
    """Raise :class:`ConfigError` naming the first problem of ``config`` against the schema."""
    schema = yaml.safe_load(Path(schema_path).read_text())
    error = best_match(Draft202012Validator(schema).iter_errors(config))
    if error is not None:
        where = ".".join(str(p) for p in error.absolute_path) or "config"
        raise ConfigError(f"{where}: {error.message}")


def needed_files(shape: dict) -> list[str]:
    """The input files a shape reads: a mesh file source, a user's layout cage or quad mesh."""
    need = [] if shape["source"].startswith("builtin:") else [shape["source"]]
    lay = shape.get("layout", {})
    if lay.get("method") in ("file", "from_quads"):
        if "path" not in lay:
            raise ConfigError(f"layout method '{lay['method']}' needs a 'path'")
        need.append(lay["path"])
    return need


def usable_pairs(config: dict, shapes: dict) -> tuple[dict, list[str]]:
    """The co-segmentation pairs whose two shapes are usable, and a message per skipped one.

    Raises
    ------
    ConfigError
        A pair naming a shape that the configuration does not have, or one shape twice.
    """
    pairs, skipped = {}, []
    for name, pair in config.get("pairs", {}).items():
        for side in ("a", "b"):
            if pair[side] not in config["shapes"]:
                raise ConfigError(f"pairs.{name}.{side}: no shape named {pair[side]!r}")
        if pair["a"] == pair["b"]:
            raise ConfigError(f"pairs.{name}: a and b are the same shape")
        if pair["a"] in shapes and pair["b"] in shapes:
            pairs[name] = pair
        else:
            skipped.append(f"skipping pair {name}: one of its shapes was skipped")
    return pairs, skipped


def usable_shapes(config: dict, skip_missing: bool) -> tuple[dict, list[str]]:
    """The shapes whose input files exist, and a message per skipped one.

    Raises
    ------
    ConfigError
        A missing file when ``skip_missing`` is false.
    """
    shapes, skipped = {}, []
    for name, shape in config["shapes"].items():
        try:
            missing = [p for p in needed_files(shape) if not os.path.isfile(p)]
        except ConfigError as exc:
            raise ConfigError(f"shapes.{name}: {exc}") from None
        if missing and not skip_missing:
            raise ConfigError(f"shapes.{name}: file not found: {missing[0]}")
        if missing:
            skipped.append(f"skipping shape {name}: file not found: {missing[0]}")
        else:
            shapes[name] = shape
    return shapes, skipped
