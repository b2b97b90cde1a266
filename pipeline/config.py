"""YAML configs -> frozen dataclasses, strictly checked (README, Command line).

One loader for every stage: `yaml.safe_load`, then each mapping is matched against a frozen
dataclass. Unknown keys, wrong types and out-of-range values raise ConfigError naming the key
path and, for a misspelt key, the nearest valid one. Field metadata carries the checks:
``choices``, ``min``, ``max`` and ``path`` (resolved against the config file's folder).
"""

import dataclasses
import difflib
import math
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from pipeline.camera import MODEL_NAMES, PARAM_NAMES
from pipeline.errors import ConfigError, short_repr
from pipeline.io import atomic_write


def option(default, help="", *, choices=None, min=None, max=None, path=False, unit=""):
    """A config field with its default, meaning, unit and checks."""
    meta = {"help": help, "choices": choices, "min": min, "max": max, "path": path, "unit": unit}
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence defaults so configs stay immutable")
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class CameraConfig:
    width_px: int = option(4500, "sensor width", min=1, unit="px")
    height_px: int = option(3000, "sensor height", min=1, unit="px")
    pixel_size_mm: float = option(0.008, "pixel pitch", min=1e-6, unit="mm")
    model: str = option("equisolid", "projection (docs/conventions.md)", choices=MODEL_NAMES)
    c_mm: float = option(8.0, "nominal principal distance, the start value", min=1e-3, unit="mm")


@dataclass(frozen=True)
class CharucoConfig:
    """A ChArUco board (docs/charuco.md): its inner corners are the targets c<N>, numbered as
    OpenCV numbers them (row by row from the board's first corner)."""

    squares_x: int = option(12, "squares along the board's x (OpenCV's size[0])", min=2)
    squares_y: int = option(9, "squares along the board's y (OpenCV's size[1])", min=2)
    square_m: float = option(0.060, "side of a chessboard square as printed", min=1e-4,
                             unit="m")
    marker_m: float = option(0.045, "side of an ArUco marker as printed (less than "
                             "square_m)", min=1e-4, unit="m")
    dictionary: str = option("DICT_4X4_250", "cv2.aruco predefined dictionary of its markers")
    legacy_pattern: bool = option(False, "the board was made by OpenCV before 4.6 (an even "
                                  "squares_y then starts with a white square)")
    refind: bool = option(True, "predict every corner through the camera model and measure "
                          "it there, to the edge of the image circle")

    def validate(self, key_path):
        if self.marker_m >= self.square_m:
            raise ConfigError(f"{key_path}.marker_m: {self.marker_m} m must be smaller than "
                              f"square_m ({self.square_m} m)")
        from pipeline.detect.charuco_board import dictionary  # cv2 only for a board

        size = dictionary(self.dictionary, f"{key_path}.dictionary").bytesList.shape[0]
        need = self.squares_x * self.squares_y // 2
        if size < need:
            raise ConfigError(f"{key_path}.dictionary: {self.dictionary} holds {size} "
                              f"markers; a {self.squares_x} x {self.squares_y} board needs "
                              f"{need}")


@dataclass(frozen=True)
class TargetsConfig:
    dictionary: str = option("DICT_4X4_250", "cv2.aruco predefined dictionary of coded targets")
    dot_diameter_m: float = option(0.020, "disc diameter d", min=1e-4, unit="m")
    marker_side: float = option(5.0, "ArUco marker side incl. border", min=0.5, unit="d")
    marker_offset: float = option(4.5, "marker centre below the disc centre", min=0.0, unit="d")
    polarity: str = option("bright", "bright discs on black, or dark dots on white",
                           choices=("bright", "dark"))
    guide_gate_px: float = option(5.0, "search radius around input.approximate positions",
                                  min=0.1, unit="px")
    min_diameter_px: float = option(3.0, "smallest disc image measured", min=1.0, unit="px")
    max_diameter_px: float = option(120.0, "largest disc image measured", min=2.0, unit="px")
    min_relative_diameter: float = option(0.5, "smallest uncoded disc image (major axis) "
                                          "relative to the median of its 8 nearest discs "
                                          "(one disc size: specks and print are smaller); "
                                          "0: off", min=0.0, max=1.0)
    min_axis_ratio: float = option(0.12, "minor / major axis of the disc image (strong "
                                   "compression near the image circle)", min=0.01, max=1.0)
    threshold_ratio: float = option(1.3, "candidate pixels exceed this x their local mean "
                                    "(bright; dark dots: below the mean / this)", min=1.01)
    min_contrast: float = option(0.25, "disc-to-surround contrast relative to the brighter of "
                                 "the two", min=0.0, max=1.0)
    max_fit_rms: float = option(0.12, "disc model fit residual RMS relative to the contrast",
                                min=0.001)
    max_side_rms: float = option(0.13, "the same on the worst of 8 sides of the disc (partly "
                                 "hidden, clipped, or not an ellipse)", min=0.001)
    min_marker_px: float = option(12.0, "smallest ArUco marker side decoded", min=4.0,
                                  unit="px")
    match_gate: float = option(4.0, "gate of uncoded matching in resection residual RMS",
                               min=1.0)
    min_coded: int = option(6, "coded targets an image needs for its resection", min=4)
    eccentricity: str = option("auto", "correct the measured disc centres to the images of the "
                               "disc centres after a bundle converges, and adjust again "
                               "(docs/adjustment.md)", choices=("auto", "off"))
    charuco: CharucoConfig | None = option(None, "a ChArUco board instead of discs: "
                                           "{squares_x, squares_y, square_m, marker_m, "
                                           "dictionary} (docs/charuco.md)")


@dataclass(frozen=True)
class InputConfig:
    images: str = option("", "folder or glob of calibration images", path=True)
    observations: str = option("", "observations.csv (image,id,u,v[,su,sv])", path=True)
    reference: str = option("", "reference.csv (id,X,Y,Z[,sX,sY,sZ][,role]); without it the "
                            "block is bootstrapped from its coded targets", path=True)
    distances: str = option("", "distances.csv (id1,id2,distance_m[,sd_m]): the scale of a "
                            "run without input.reference", path=True)
    boards: str = option("", "boards.csv (board,id,x,y[,z]): rigid boards of known layout and "
                         "unknown pose (printed sheets); without input.reference they carry "
                         "the block, its frame and its scale", path=True)
    approximate: str = option("", "approximate image positions to measure near", path=True)
    truth: str = option("", "truth/camera.json of a synthetic block: the report compares the "
                        "estimates with it", path=True)


@dataclass(frozen=True)
class AdjustmentConfig:
    mode: str = option("bundle", "spatial resection of one image or bundle adjustment",
                       choices=("resection", "bundle"))
    parameters: tuple = option(PARAM_NAMES, "camera parameters to estimate; others fixed",
                               choices=PARAM_NAMES)
    interior: str = option("common", "one interior orientation, one per image, or c, x0, y0 "
                           "per image with common A, B, C",
                           choices=("common", "per_image", "per_image_io"))
    datum: str = option("free", "inner constraints or control points",
                        choices=("free", "control"))
    sigma_px: float = option(0.1, "a priori measurement sigma", min=1e-6, unit="px")
    outlier_rejection: bool = option(True, "Baarda data snooping")
    critical_value: float = option(3.29, "data snooping threshold on normalised residuals",
                                   min=1.0)
    max_iterations: int = option(50, "Levenberg-Marquardt iteration limit", min=1)
    tolerance: float = option(1e-4, "convergence: largest step of any unknown in units of the "
                              "precision the observations give it", min=1e-15, max=1.0)
    snooping_rounds: int = option(50, "data snooping: most remove-and-re-solve rounds", min=1)


@dataclass(frozen=True)
class OutputConfig:
    dir: str = option("out", "output folder (the --out option overrides it)", path=True)


@dataclass(frozen=True)
class ReportConfig:
    compare: bool = option(False, "`fisheye run` also runs the model comparison into the report")
    overlays: bool = option(True, "embed detection overlays in report.html")


@dataclass(frozen=True)
class CompareConfig:
    models: tuple = option(MODEL_NAMES, "camera models to compare", choices=MODEL_NAMES)
    adjustments: tuple = option(("resection", "bundle", "bundle_per_image"),
                                "adjustments to compare (paper Tables 1, 3-4, 5-6)",
                                choices=("resection", "bundle", "bundle_per_image"))
    resection_image: str = option("", "image for the spatial resection (default: the first)")


@dataclass(frozen=True)
class RunConfig:
    camera: CameraConfig = field(default_factory=CameraConfig)
    targets: TargetsConfig = field(default_factory=TargetsConfig)
    input: InputConfig = field(default_factory=InputConfig)
    adjustment: AdjustmentConfig = field(default_factory=AdjustmentConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    compare: CompareConfig = field(default_factory=CompareConfig)
    jobs: int = option(0, "detection processes (0: one per core); capped at the usable cores "
                       "and at the memory one image needs within memory_gb", min=0)
    memory_gb: float = option(0.0, "memory the run may use (0: half of what is available at "
                              "its start); larger work is refused with its estimate", min=0.0,
                              unit="GB")
    executor: str = option("local", "where detection runs: local processes or a Dask cluster",
                           choices=("local", "dask"))
    scheduler: str = option("", "Dask scheduler address (executor: dask), e.g. tcp://host:8786")


def _nearest(key, valid):
    match = difflib.get_close_matches(key, valid, n=1, cutoff=0.0)
    return f"; did you mean {match[0]!r}?" if match else ""


def _check_scalar(value, kind, key_path):
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key_path}: expected true or false, got {short_repr(value)}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key_path}: expected an integer, got {short_repr(value)}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key_path}: expected a number, got {short_repr(value)}")
        if not math.isfinite(value):
            raise ConfigError(f"{key_path}: expected a finite number, got {short_repr(value)}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key_path}: expected a string, got {short_repr(value)}")
        return value
    return value


def _check_range(value, meta, key_path):
    items = value if isinstance(value, tuple) else (value,)
    for item in items:
        choices = meta.get("choices")
        if choices is not None and item not in choices:
            raise ConfigError(f"{key_path}: {short_repr(item)} is not one of "
                              f"{', '.join(map(str, choices))}"
                              f"{_nearest(str(item)[:80], [str(c) for c in choices])}")
        if meta.get("min") is not None and item < meta["min"]:
            raise ConfigError(f"{key_path}: {short_repr(item)} is below the minimum {meta['min']}")
        if meta.get("max") is not None and item > meta["max"]:
            raise ConfigError(f"{key_path}: {short_repr(item)} is above the maximum {meta['max']}")


def _yaml_word(value, kind, meta):
    """A bare `off` / `on` (or no / yes) is a boolean in YAML 1.1: for a word-valued key with
    such a choice (targets.eccentricity: off) take it as the word the user wrote."""
    if kind is str and isinstance(value, bool) and meta.get("choices"):
        word = "on" if value else "off"
        return word if word in meta["choices"] else value
    return value


def _convert(value, kind, meta, key_path, base_dir):
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        return build(kind, value, key_path, base_dir)
    if kind is tuple or origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key_path}: expected a list, got {short_repr(value)}")
        args = typing.get_args(kind)
        item_kind = args[0] if args else str
        value = tuple(_check_scalar(v, item_kind, f"{key_path}[{i}]") for i, v in enumerate(value))
    elif origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        kind = next(a for a in typing.get_args(kind) if a is not type(None))
        return _convert(value, kind, meta, key_path, base_dir)
    else:
        value = _check_scalar(_yaml_word(value, kind, meta), kind, key_path)
    _check_range(value, meta, key_path)
    if meta.get("path") and value:
        value = os.path.normpath(Path(base_dir) / value) if not Path(value).is_absolute() \
            else value
    return value


def build(cls, data, key_path="", base_dir="."):
    """Instantiate dataclass `cls` from a mapping, checking every key (see module docstring)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{key_path or 'config'}: expected a mapping, got {short_repr(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        path = f"{key_path}.{key}" if key_path else str(key)
        if key not in fields:
            raise ConfigError(f"unknown config key {short_repr(path)}"
                              f"{_nearest(str(key)[:80], list(fields))}")
        kwargs[key] = _convert(value, hints[key], fields[key].metadata, path, base_dir)
    for name, f in fields.items():
        if name in kwargs:
            continue
        path = f"{key_path}.{name}" if key_path else name
        if dataclasses.is_dataclass(hints[name]):  # absent section: its defaults, paths resolved
            kwargs[name] = build(hints[name], {}, path, base_dir)
        elif f.metadata.get("path") and f.default:
            kwargs[name] = _convert(f.default, hints[name], f.metadata, path, base_dir)
    built = cls(**kwargs)
    if hasattr(built, "validate"):  # checks across keys (the class names the key)
        built.validate(key_path or "config")
    return built


# A config is a few kilobytes and a few hundred values; these bounds refuse hostile files
# (a "billion laughs" of nested aliases, a huge file) before any work grows with them.
MAX_CONFIG_BYTES = 1 << 20
MAX_CONFIG_NODES = 100_000


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that refuses a document whose aliases expand to more than MAX_CONFIG_NODES
    values. Composing is cheap (an alias is a reference to the anchored node); the cost comes
    later, in whatever walks the expanded value, so the expanded size is counted here, on the
    node graph, with each shared node's size computed once."""

    def compose_document(self):
        node = super().compose_document()
        if node is not None and _expanded_size(node) > MAX_CONFIG_NODES:
            raise ConfigError(f"its YAML aliases expand to more than {MAX_CONFIG_NODES} values "
                              "(an alias bomb?); write the values out without nested aliases")
        return node


def _expanded_size(root):
    """Values in the node tree once every alias is expanded, by a memoised post-order walk
    (iterative: nesting depth is the attacker's choice too)."""
    sizes, open_nodes, stack = {}, set(), [(root, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in sizes:
            continue
        if not ready and id(node) in open_nodes:
            raise ConfigError("a YAML alias refers to a value that contains it (a recursive "
                              "alias); write the values out")
        children = [] if isinstance(node, yaml.ScalarNode) else \
            [c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode) \
            else list(node.value)
        if not ready:
            open_nodes.add(id(node))
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
            continue
        total = 1 + sum(sizes.get(id(c), 0) for c in children)
        sizes[id(node)] = min(total, MAX_CONFIG_NODES + 1)
    return sizes[id(root)]


def read_yaml(path):
    """The mapping in a YAML file; a missing, malformed or hostile file is a ConfigError."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{path}: {size / 2**20:.1f} MB is not a config (the limit is "
                              f"{MAX_CONFIG_BYTES >> 20} MB); check the file name")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start})") from exc
    try:
        data = yaml.load(text, Loader=_BoundedLoader)  # noqa: S506 - a SafeLoader subclass
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    except (yaml.YAMLError, RecursionError) as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0][:200]
        raise ConfigError(f"{path}: not valid YAML ({first})") from exc
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections")
    return data or {}


def load(path, cls=RunConfig):
    """Load and check a config file into `cls`; relative paths resolve against its folder."""
    path = Path(path)
    data = read_yaml(path)
    try:
        return build(cls, data, "", path.resolve().parent)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


def to_dict(config):
    """Plain nested dict of a config dataclass (tuples as lists), for saving beside results."""
    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        return value
    return plain(config)


def dump(config, path):
    """Write the effective config as YAML (paths absolute, every default spelt out)."""
    text = yaml.safe_dump(to_dict(config), sort_keys=False)
    atomic_write(path, lambda handle: handle.write(text))
