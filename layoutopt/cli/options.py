"""Option types and option groups shared by the commands."""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import math
from dataclasses import dataclass

#: What the message calls each option type.
_KIND_NAMES = {int: "an integer", float: "a number"}


def number(kind: type, low: float | None = None, strict: bool = False, high: float | None = None):
    """An argparse type: a finite ``kind`` number, ``> low`` (``strict``) or ``>= low``, ``<= high``.

    A bad value ends in argparse's one-line error and exit status 2, e.g.
    ``layoutopt optimize: error: argument --iterations: must be >= 1, got 0``.
    """

    def parse(text: str):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {_KIND_NAMES.get(kind, kind.__name__)}: {text!r}"
            ) from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if low is not None and (x <= low if strict else x < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {low}, got {text}")
        if high is not None and x > high:
            raise argparse.ArgumentTypeError(f"must be <= {high}, got {text}")
        return x

    return parse


@dataclass(frozen=True)
class Bound:
    """The range of one numeric option: ``kind``, ``>= low`` (``> low`` if ``strict``),
    ``<= high``."""

    kind: type
    low: float | None = None
    high: float | None = None
    strict: bool = False

    def parser(self):
        """The argparse type that enforces the range (:func:`number`)."""
        return number(self.kind, self.low, self.strict, self.high)

    def text(self) -> str:
        """The range for a help string, e.g. ``1 to 1024``."""
        return f"{self.low:g} to {self.high:g}"


#: The ranges of the numeric options that both the command line and the pipeline's
#: configuration (``config/schema.yaml``, whose ``minimum``/``maximum`` a test checks against
#: this table) accept. ``threads``: more only oversubscribe (torch starts them all); ``w_align``,
#: ``w_corner``: beyond a thousand the distortion term no longer counts; ``sample_spacing``
#: (unit-area units): finer than the collapse length makes no more samples, and at 1 every arc
#: keeps its minimum of samples; ``faces``: the remeshing target of a shape; ``patches``, ``k``: beyond them a layout has more patches than a mesh
#: this tool handles has room for (each patch needs a few dozen triangles); ``segments``: the co-segmentation's clusters;
#: ``rounds``: Laplacian smoothing rounds (``baseline laplacian``), a time bound: a round costs an
#: overlay build (about 10 ms at 5k faces, growing with the mesh), the comparisons use 10, and
#: smoothing a closed layout contracts it until its arcs cross within tens of rounds (25 on the
#: perturbed test cube), or converges; a smoothing that does neither stops within 1000 rounds;
#: ``feature_angle``: a dihedral angle in degrees.
BOUNDS = {
    "threads": Bound(int, 1, 1024),
    "iterations": Bound(int, 1, 100_000),
    "refine_iterations": Bound(int, 1, 100_000),
    "w_align": Bound(float, 0.0, 1000.0),
    "w_corner": Bound(float, 0.0, 1000.0),
    "sample_spacing": Bound(float, 0.001, 1.0),
    "faces": Bound(int, 100, 10_000_000),
    "patches": Bound(int, 1, 100_000),
    "k": Bound(int, 1, 100),
    "perturb": Bound(float, 0.0, 1.0),
    "segments": Bound(int, 1, 64),
    "rounds": Bound(int, 0, 1000),
    "feature_angle": Bound(float, 0.0, 180.0),
}


class ConfigDefault(str):
    """A help string that ends in the default of a configuration dataclass field (or of a module
    constant, with ``name`` empty), looked up only when the help is printed: building the parser
    must not load the library (torch).

    ``ConfigDefault("iteration cap, at least 1", "optimize.optimizer.OptimizerConfig",
    "iterations")`` prints ``iteration cap, at least 1 (default 200)``.
    """

    def __new__(cls, text: str, dataclass_path: str, name: str):
        obj = super().__new__(cls, text)
        obj.dataclass_path, obj.name = dataclass_path, name
        return obj

    def __mod__(self, params):
        # argparse expands a help string with ``help % params`` when it prints it
        module, _, attr = self.dataclass_path.rpartition(".")
        value = getattr(importlib.import_module(f"layoutopt.{module}"), attr)
        if isinstance(value, type):  # a dataclass: the default of its field ``name``
            value = value()
        for part in self.name.split(".") if self.name else ():
            value = getattr(value, part)
        return f"{self} (default {value:g})" % params


def optimizer_default(text: str, name: str) -> ConfigDefault:
    """``text`` and the default of :class:`OptimizerConfig`'s field ``name``."""
    return ConfigDefault(text, "optimize.optimizer.OptimizerConfig", name)


def add_threads(p: argparse.ArgumentParser) -> None:
    """``--threads``, which every command has (:func:`layoutopt.threads.set_threads`)."""
    p.add_argument(
        "--threads",
        type=BOUNDS["threads"].parser(),
        default=1,
        help=f"threads for torch, numba and BLAS, {BOUNDS['threads'].text()} (default 1; "
        "results depend on it)",
    )


def add_features(p: argparse.ArgumentParser, when: str = "", edges: bool = False) -> None:
    """The sharp-feature knobs every command that uses them shares (issue 22): features are on,
    the creases detected above ``--feature-angle DEG``; ``--no-features`` turns them off; with
    ``edges``, ``--features EDGES`` gives the user's edge list instead. ``when`` starts each help
    (what the features do in this command). :func:`feature_curves` reads them."""
    f = p.add_mutually_exclusive_group()
    f.add_argument(
        "--feature-angle",
        type=BOUNDS["feature_angle"].parser(),
        metavar="DEG",
        help=f"{when}dihedral angle in degrees above which a mesh edge is a crease, "
        f"{BOUNDS['feature_angle'].text()} (default: layoutopt.surface.features.FEATURE_ANGLE, "
        "35; folds are left out, docs/evaluation.md)",
    )
    f.add_argument(
        "--no-features",
        dest="features",
        action="store_false",
        help="no sharp features: no crease is detected or used",
    )
    if edges:
        f.add_argument(
            "--features",
            dest="feature_edges",
            metavar="EDGES",
            help="the feature edges instead of detected creases: vertex index pairs of --mesh, "
            "one per line, or a (k, 2) .npy array",
        )


def feature_curves(args: argparse.Namespace, mesh):
    """The feature curves of ``mesh`` that :func:`add_features`' options ask for: ``None`` with
    ``--no-features``, the ``--features`` edge list, else the creases detected above
    ``--feature-angle`` (possibly none: a smooth surface)."""
    from layoutopt.surface.features import FEATURE_ANGLE, detect_features, read_feature_edges

    if not args.features:
        return None
    if getattr(args, "feature_edges", None) is not None:
        return read_feature_edges(args.feature_edges, mesh)
    return detect_features(
        mesh, FEATURE_ANGLE if args.feature_angle is None else args.feature_angle
    )


#: What the notice of a deprecated feature flag says (:func:`add_deprecated`).
FEATURES_ON = "features are on by default (--no-features turns them off)"


class _Deprecated(argparse.Action):
    """A flag kept as a no-op: seeing it prints one notice on stderr."""

    def __init__(self, option_strings, dest, note: str, **kwargs):
        self.note = note
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        import sys

        print(
            f"layoutopt: warning: {option_string} is deprecated and does nothing: {self.note}",
            file=sys.stderr,
        )


def add_deprecated(p: argparse.ArgumentParser, flag: str, note: str) -> None:
    """``flag``, accepted and ignored with a one-line notice ending in ``note`` (the features
    became the default, issue 22)."""
    p.add_argument(flag, action=_Deprecated, note=note, help=argparse.SUPPRESS)


def add_mesh_layout(p: argparse.ArgumentParser) -> None:
    """``--mesh``, ``--layout`` and ``--tjunctions`` (and ``--threads``)."""
    p.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    p.add_argument("--layout", required=True, help="polygon-cage OBJ, cage JSON or embedding JSON")
    add_tjunctions(p)
    add_threads(p)


def add_tjunctions(p: argparse.ArgumentParser) -> None:
    """``--tjunctions``: T-junctions of an OBJ cage (:mod:`layoutopt.layout.tjunctions`)."""
    p.add_argument(
        "--tjunctions",
        help="OBJ cage: mark T-junctions, 'auto' (every valence-3 vertex where exactly one patch "
        "goes straight on, cage angle >= 150 degrees) or node ids N,M,... (0-based cage vertices)",
    )


def add_w_align(p: argparse.ArgumentParser) -> None:
    """``--w-align``, the weight of the alignment term (Section 5.2), and ``--w-corner``, the
    weight of the corner regularizer (:mod:`layoutopt.energy.corners`)."""
    align, corner = BOUNDS["w_align"], BOUNDS["w_corner"]
    p.add_argument(
        "--w-align",
        type=align.parser(),
        help=optimizer_default(
            f"alignment weight, {align.low:g} (off) to {align.high:g}", "weights.w_align"
        ),
    )
    p.add_argument(
        "--w-corner",
        type=corner.parser(),
        help=optimizer_default(
            f"corner-angle regularizer weight, {corner.low:g} (off: the paper's energy) to "
            f"{corner.high:g}",
            "weights.w_corner",
        ),
    )


def config_from(args: argparse.Namespace):
    """:class:`OptimizerConfig` with the options the user gave, the defaults elsewhere."""
    from layoutopt.optimize.optimizer import OptimizerConfig

    cfg = OptimizerConfig()
    given = {
        k: getattr(args, k)
        for k in ("iterations", "sample_spacing")
        if getattr(args, k, None) is not None
    }
    weights = cfg.weights
    for key in ("w_align", "w_corner"):
        if getattr(args, key, None) is not None:
            weights = dataclasses.replace(weights, **{key: getattr(args, key)})
    return dataclasses.replace(cfg, weights=weights, **given)


def load_inputs(args: argparse.Namespace):
    """The mesh of ``--mesh`` and the layout and embedding of ``--layout``."""
    from layoutopt.embedding.embedding import load_layout
    from layoutopt.layout.tjunctions import parse_tjunctions
    from layoutopt.surface.mesh import load_mesh

    mesh = load_mesh(args.mesh)
    layout, emb = load_layout(args.layout, mesh, parse_tjunctions(args.tjunctions))
    return mesh, layout, emb


def memory_size(text: str) -> int:
    """An argparse type: a size in bytes such as ``4G`` (:func:`layoutopt.limits.parse_size`)."""
    from layoutopt.limits import parse_size

    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_max_memory(p: argparse.ArgumentParser) -> None:
    """``--max-memory``: the limit of the size-estimate guard (:mod:`layoutopt.limits`)."""
    p.add_argument(
        "--max-memory",
        type=memory_size,
        help="refuse a request whose memory estimate exceeds this, e.g. 4G or 512M (default: the "
        "memory the machine has available)",
    )
