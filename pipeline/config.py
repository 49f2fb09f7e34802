"""The pipeline's configuration, read once before any job runs: checked against
``config/schema.yaml``, completed with the schema's defaults, a folder of meshes
(``shapes_from``) turned into shapes, and the inputs that can be checked without running a job
(files exist, a built-in name is known, a mesh file is a readable manifold mesh, the two shapes
of a pair have the same genus) checked.

A wrong key, a wrong type or a bad input ends the run at parse time with one line naming the
offending key (``shapes.bunny.facez: ...``), not with Snakemake's dump of the whole schema.
"""

from __future__ import annotations

import functools
import glob
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from layoutopt.errors import LayoutoptError

#: What a shape's name (its output folder) may contain; the schema's ``propertyNames`` pattern.
SHAPE_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


class ConfigError(Exception):
    """A one-line description of what is wrong with the configuration."""


@dataclass
class Plan:
    """What the workflow runs, from a checked configuration.

    Attributes
    ----------
    results : str
        The output folder.
    shapes : dict
        Name -> shape entry (``source``, ``faces``, ``layout``, ...) of every shape to run.
    pairs : dict
        Name -> pair entry (``a``, ``b``, ``k``, ...) of every co-segmentation pair to run.
    defaults : dict
        Group (``quads``, ``pairs``) -> the schema's defaults of its keys.
    collections : dict
        Name -> collection entry (``reference``, ``shapes``, ...) of every collection of
        compatible quad meshes to run.
    notes : list of str
        One line per shape or pair left out (printed on stderr).
    failed : dict
        Name -> one-line reason of each ``shapes_from`` file refused at parse time; the report
        lists them.
    """

    results: str
    shapes: dict
    pairs: dict
    defaults: dict
    notes: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    collections: dict = field(default_factory=dict)

    def setting(self, config: dict, shape: str, group: str) -> dict:
        """The options of ``group`` (``optimize``, ``quads``) for ``shape``: the schema's
        defaults, overridden by the config's global entry, overridden by the shape's own."""
        return {
            **self.defaults.get(group, {}),
            **config.get(group, {}),
            **self.shapes[shape].get(group, {}),
        }

    def feature_args(self, config: dict, shape: str) -> list[str]:
        """The sharp-feature options every command of ``shape`` gets (``layoutopt
        --no-features`` or ``--feature-angle DEG``; none: on at the default angle), from the
        shape's own ``features`` entry, else the config's."""
        spec = self.shapes[shape].get("features", config.get("features", True))
        if spec is False:
            return ["--no-features"]
        if isinstance(spec, dict) and "angle" in spec:
            return ["--feature-angle", str(spec["angle"])]
        return []

    def pair(self, name: str) -> dict:
        """The pair's entry with the schema's defaults (``k``) filled in."""
        return {**self.defaults["pairs"], **self.pairs[name]}


def read_config(config: dict, schema_path: str | Path, inspect_sources: bool = True) -> Plan:
    """Check ``config`` once and plan the run.

    Parameters
    ----------
    config : dict
        The parsed configuration (Snakemake's ``config``); its top-level defaults (``results``,
        ``skip_missing``) are filled in place.
    schema_path : str or Path
        ``config/schema.yaml``.
    inspect_sources : bool
        Load every mesh file source to check it is a manifold triangle mesh, and check the genus
        of the pairs (the workflow's main process does; its jobs need not).

    Raises
    ------
    ConfigError
        The first problem found, in one line.
    """
    schema = yaml.safe_load(Path(schema_path).read_text())
    check_schema(config, schema)
    for key, prop in schema["properties"].items():
        if "default" in prop:
            config.setdefault(key, prop["default"])
    results = config["results"]
    if Path(results).resolve() == Path(results).resolve().parent:
        raise ConfigError(f"results: {results!r} is the file-system root; name a folder")
    shapes = dict(config.get("shapes", {}))
    shapes.update(shapes_from(config.get("shapes_from"), set(shapes)))
    if not shapes:
        raise ConfigError("shapes: no shapes (give `shapes`, or a `shapes_from` glob that matches)")
    plan = Plan(results, {}, {}, defaults=schema_defaults(schema))
    batch = set(shapes) - set(config.get("shapes", {}))
    for name, shape in shapes.items():
        where = f"shapes.{name}" if name not in batch else f"shapes_from ({shape['source']})"
        reason = _unusable(shape, config["skip_missing"] or name in batch, where)
        if reason is None and inspect_sources:
            reason = _bad_source(shape, where, refuse=name not in batch)
        if reason is None:
            plan.shapes[name] = shape
        else:
            plan.notes.append(f"skipping shape {name}: {reason}")
            if name in batch:
                plan.failed[name] = reason
    _plan_pairs(plan, config, shapes, inspect_sources)
    _plan_collections(plan, config, shapes, inspect_sources)
    return plan


def check_schema(config: dict, schema: dict) -> None:
    """Raise :class:`ConfigError` naming the first problem of ``config`` against ``schema``."""
    error = best_match(Draft202012Validator(schema).iter_errors(config))
    if error is not None:
        where = ".".join(str(p) for p in error.absolute_path) or "config"
        raise ConfigError(f"{where}: {error.message}")


def schema_defaults(schema: dict) -> dict:
    """Group -> {key: default} of the shared option groups and of a pair's keys."""
    pair = schema["properties"]["pairs"]["additionalProperties"]["properties"]
    groups = {name: schema["$defs"][name]["properties"] for name in ("optimize", "quads")}
    groups["pairs"] = pair
    return {
        name: {k: p["default"] for k, p in props.items() if "default" in p}
        for name, props in groups.items()
    }


def shapes_from(spec: dict | None, taken: set[str]) -> dict:
    """One shape per file that ``spec["glob"]`` matches, each with the spec's other keys.

    A shape is named after its file's stem, with every character that a shape name cannot hold
    replaced by ``_``.

    Raises
    ------
    ConfigError
        Two files, or a file and a shape of ``shapes``, that get the same name.
    """
    if spec is None:
        return {}
    options = {k: v for k, v in spec.items() if k != "glob"}
    shapes: dict[str, dict] = {}
    for path in sorted(glob.glob(spec["glob"])):
        name = re.sub(r"[^A-Za-z0-9_-]", "_", Path(path).stem) or "_"
        if name in taken or name in shapes:
            raise ConfigError(f"shapes_from: {path} gets the shape name {name!r}, already taken")
        shapes[name] = {"source": path, **options}
    return shapes


def needed_files(shape: dict) -> list[str]:
    """The input files a shape reads: a mesh file source, a user's layout cage or quad mesh."""
    need = [] if shape["source"].startswith("builtin:") else [shape["source"]]
    lay = shape.get("layout", {})
    if lay.get("method") in ("file", "from_quads"):
        if "path" not in lay:
            raise ConfigError(f"layout method '{lay['method']}' needs a 'path'")
        need.append(lay["path"])
    return need


def _unusable(shape: dict, skip: bool, where: str) -> str | None:
    """Why ``shape`` cannot run for a missing file (None if it can); raises unless ``skip``."""
    try:
        missing = [p for p in needed_files(shape) if not os.path.isfile(p)]
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if not missing:
        return None
    if not skip:
        raise ConfigError(f"{where}: file not found: {missing[0]}")
    return f"file not found: {missing[0]}"


def _bad_source(shape: dict, where: str, refuse: bool) -> str | None:
    """Why ``shape``'s source is not a usable surface (None if it is); raises if ``refuse``."""
    try:
        source_genus(shape["source"], load=not shape["source"].startswith("builtin:"))
    except LayoutoptError as exc:
        if refuse:
            raise ConfigError(f"{where}: source: {exc}") from None
        return str(exc)
    return None


@functools.cache
def source_genus(source: str, load: bool = True) -> int | None:
    """The genus of a shape's source: a built-in name is checked, and built (``load``) or not;
    a mesh file is loaded and validated (:func:`layoutopt.surface.mesh.load_mesh`).

    Raises
    ------
    LayoutoptError
        An unknown built-in name, or a file that is not a readable manifold triangle mesh.
    """
    from layoutopt.errors import MeshError
    from layoutopt.surface import shapes
    from layoutopt.surface.mesh import TriMesh, load_mesh

    if source.startswith("builtin:"):
        name = source.removeprefix("builtin:")
        if name not in shapes.builtin_names():
            raise MeshError(
                f"unknown built-in shape {name!r}; choose one of {', '.join(shapes.builtin_names())}"
            )
        return TriMesh(*shapes.builtin(name), name=source).genus if load else None
    return load_mesh(source, normalize=False).genus


def _plan_pairs(plan: Plan, config: dict, shapes: dict, inspect_sources: bool) -> None:
    """The pairs whose two shapes run, a note per one left out; the genus of both checked."""
    for name, pair in config.get("pairs", {}).items():
        for side in ("a", "b"):
            if pair[side] not in shapes:
                raise ConfigError(f"pairs.{name}.{side}: no shape named {pair[side]!r}")
        if pair["a"] == pair["b"]:
            raise ConfigError(f"pairs.{name}: a and b are the same shape")
        if not (pair["a"] in plan.shapes and pair["b"] in plan.shapes):
            plan.notes.append(f"skipping pair {name}: one of its shapes was skipped")
            continue
        if inspect_sources:
            ga, gb = (source_genus(plan.shapes[pair[s]]["source"]) for s in ("a", "b"))
            if ga != gb:
                raise ConfigError(
                    f"pairs.{name}: {pair['a']} has genus {ga} and {pair['b']} genus {gb}; a "
                    "layout can only be carried between surfaces of the same genus"
                )
        plan.pairs[name] = pair


def _plan_collections(plan: Plan, config: dict, shapes: dict, inspect_sources: bool) -> None:
    """The collections whose shapes all run, a note per one left out; every shape's genus
    checked against the reference's."""
    for name, coll in config.get("collections", {}).items():
        ref, others = coll["reference"], coll["shapes"]
        for i, s in enumerate([ref, *others]):
            if s not in shapes:
                key = "reference" if i == 0 else f"shapes[{i - 1}]"
                raise ConfigError(f"collections.{name}.{key}: no shape named {s!r}")
        if ref in others:
            raise ConfigError(f"collections.{name}: the reference {ref!r} is among its shapes")
        if not all(s in plan.shapes for s in [ref, *others]):
            plan.notes.append(f"skipping collection {name}: one of its shapes was skipped")
            continue
        if inspect_sources:
            g = source_genus(plan.shapes[ref]["source"])
            for s in others:
                gs = source_genus(plan.shapes[s]["source"])
                if gs != g:
                    raise ConfigError(
                        f"collections.{name}: {ref} has genus {g} and {s} genus {gs}; a layout "
                        "can only be carried between surfaces of the same genus"
                    )
        plan.collections[name] = coll
