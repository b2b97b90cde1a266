"""The `fisheye synth` config: room, truth camera, target layout, stations, renderer.

Strict like every config (pipeline.config): unknown keys, wrong types and out-of-range values
are errors naming the key. Defaults describe the paper's calibration room (section 3.1) seen
with its equisolid 8 mm lens on a 4500 x 3000 px, 8 um sensor (docs/conventions.md, Camera models).
"""

from dataclasses import dataclass, field

from pipeline.camera import MODEL_NAMES
from pipeline.camera import PAPER_LENS as PAPER_TABLE_2
from pipeline.config import CharucoConfig, OutputConfig, TargetsConfig, build, load, option

# The paper's lens; B and C are small additions (a few hundredths of a pixel at the image
# edge, as the paper found them barely significant) so every term is exercised.
PAPER_LENS = {**PAPER_TABLE_2, "B1": 2.4e-6, "B2": -1.6e-6, "C1": 2.0e-5, "C2": -1.0e-5}


@dataclass(frozen=True)
class RoomConfig:
    x_min_m: float = option(-2.0, "room wall at the smallest X", unit="m")
    x_max_m: float = option(2.0, "room wall at the largest X", unit="m")
    y_min_m: float = option(-2.5, "room wall at the smallest Y", unit="m")
    y_max_m: float = option(2.5, "room wall at the largest Y", unit="m")
    height_m: float = option(3.0, "ceiling height above the floor (Z = 0)", min=0.5, unit="m")
    reflectance: float = option(0.5, "wall, ceiling and floor reflectance (linear)",
                                min=0.0, max=1.0)


@dataclass(frozen=True)
class TruthCameraConfig:
    model: str = option("equisolid", "projection (docs/conventions.md)", choices=MODEL_NAMES)
    width_px: int = option(4500, "sensor width", min=16, unit="px")
    height_px: int = option(3000, "sensor height", min=16, unit="px")
    pixel_size_mm: float = option(0.008, "pixel pitch (keep width_px * pixel_size_mm for the "
                                  "same lens geometry at another resolution)", min=1e-4, unit="mm")
    c: float | None = option(None, "principal distance; null: the paper's 7.9983 mm for "
                             "equisolid, for other models the c with the same image radius at "
                             "60 deg, reduced where needed so the field of view fits the "
                             "sensor height", min=0.1, unit="mm")
    x0: float = option(PAPER_LENS["x0"], "principal point x", unit="mm")
    y0: float = option(PAPER_LENS["y0"], "principal point y", unit="mm")
    A1: float = option(PAPER_LENS["A1"], "radial distortion", unit="mm^-2")
    A2: float = option(PAPER_LENS["A2"], "radial distortion", unit="mm^-4")
    A3: float = option(PAPER_LENS["A3"], "radial distortion", unit="mm^-6")
    B1: float = option(PAPER_LENS["B1"], "decentering distortion", unit="mm^-1")
    B2: float = option(PAPER_LENS["B2"], "decentering distortion", unit="mm^-1")
    C1: float = option(PAPER_LENS["C1"], "affinity")
    C2: float = option(PAPER_LENS["C2"], "shear")
    field_of_view_deg: float = option(180.0, "full field of view; beyond it the image is dark "
                                      "(190 for the 190-degree lens variant)",
                                      min=1.0, max=360.0, unit="deg")
    drift: bool = option(False, "image-variant interior orientation: c, x0, y0 differ per image")
    drift_c_mm: float = option(0.020, "range of c over the block when drift is on",
                               min=0.0, unit="mm")
    drift_x0_mm: float = option(0.020, "range of x0 over the block", min=0.0, unit="mm")
    drift_y0_mm: float = option(0.065, "range of y0 over the block", min=0.0, unit="mm")


@dataclass(frozen=True)
class TargetDesignConfig:
    """The printed targets (docs/conventions.md); the keys of the run config's `targets`."""

    dictionary: str = option(TargetsConfig.dictionary, "cv2.aruco predefined dictionary")
    dot_diameter_m: float = option(TargetsConfig.dot_diameter_m, "disc diameter d",
                                   min=1e-4, unit="m")
    marker_side: float = option(TargetsConfig.marker_side, "ArUco marker side incl. border",
                                min=0.5, unit="d")
    marker_offset: float = option(TargetsConfig.marker_offset, "marker centre below the disc "
                                  "centre", min=0.0, unit="d")
    polarity: str = option(TargetsConfig.polarity, "bright discs on black squares, or dark "
                           "discs on white squares", choices=("bright", "dark"))


@dataclass(frozen=True)
class LayoutConfig:
    n_targets: int = option(141, "number of targets", min=1, max=2000)
    ring_step_deg: float = option(5.0, "incidence step between rings seen from the central "
                                  "upward station", min=0.5, unit="deg")
    max_incidence_deg: float = option(85.0, "incidence angle of the outermost ring",
                                      min=0.0, max=89.0, unit="deg")
    coded_max_incidence_deg: float = option(60.0, "rings up to this incidence carry ArUco "
                                            "markers, rings beyond are uncoded",
                                            min=-1.0, max=90.0, unit="deg")
    first_uncoded_id: int = option(1000, "ids of uncoded targets count up from here (must "
                                   "exceed every marker id)", min=0)
    check_every: int = option(10, "every n-th target gets role check (0: none)", min=0)
    gap: float = option(1.0, "least free space between two targets", min=0.0, unit="d")


@dataclass(frozen=True)
class SurveyConfig:
    """What the block's run config is given of the target field."""

    reference: bool = option(True, "the run config names reference.csv; false: a block "
                             "without surveyed coordinates (the reference is kept as "
                             "truth/reference.csv)")
    distances: int = option(0, "taped distances between coded targets on one face, longest "
                            "first, written to distances.csv and named in the run config",
                            min=0)
    distance_sd_m: float = option(0.0001, "sd_m of the taped distances (the distances "
                                  "themselves are exact)", min=1e-9, unit="m")
    sheets: int = option(0, "board sheets of `fisheye targets --board` at random poses on the "
                         "walls and the floor instead of the layout's targets, with boards.csv "
                         "named in the run config (targets.dot_diameter_m: the sheets' d)",
                         min=0, max=40)
    sheet_page: str = option("A4", "page of the board sheets (A4 .. A0, letter or WxH mm)")


@dataclass(frozen=True)
class StationsConfig:
    height_m: float = option(1.35, "height of the central upward station", min=0.0, unit="m")
    convergent: bool = option(True, "add the 9 convergent stations (paper Fig. 8)")
    offset: float = option(0.5, "horizontal offset of the convergent stations as a fraction "
                           "of the room's half size", min=0.0, max=0.9)
    tilt_deg: float = option(40.0, "tilt of the convergent stations away from vertical, "
                             "towards the room centre", min=0.0, max=90.0, unit="deg")
    height_step_m: float = option(0.25, "convergent stations alternate this far above and "
                                  "below the central height", min=0.0, unit="m")


@dataclass(frozen=True)
class RenderConfig:
    supersample: int = option(6, "sub-samples per axis in pixels near a texture edge",
                              min=1, max=32)
    blur_sigma_px: float = option(0.6, "Gaussian optical blur (0: off)", min=0.0, unit="px")
    vignetting: float = option(0.4, "falloff cos^4(k * incidence) with this k (0: off)",
                               min=0.0, max=0.99)
    chromatic_aberration: float = option(2e-4, "red and blue use c * (1 +/- this); green is "
                                         "the geometric truth (0: off)", min=0.0, max=0.01)
    noise: bool = option(True, "Poisson shot noise plus Gaussian read noise")
    full_well_e: float = option(20000.0, "electrons at full scale", min=1.0, unit="e-")
    read_noise_e: float = option(8.0, "read noise", min=0.0, unit="e-")
    exposure: float = option(0.85, "fraction of full scale reached by white (0.9) on the axis",
                             min=0.01, max=1.0)
    bit_depth: int = option(8, "8: sRGB-encoded, 16: linear", choices=(8, 16))
    format: str = option("png", "image file format", choices=("png", "tiff", "jpg"))
    jpeg_quality: int = option(95, "JPEG quality (format jpg)", min=1, max=100)
    png_compression: int = option(3, "PNG compression level (noisy images gain little "
                                  "from more)", min=0, max=9)


@dataclass(frozen=True)
class CharucoViewsConfig:
    """A ChArUco board moved in front of the lens instead of the room (docs/charuco.md)."""

    board: CharucoConfig = field(default_factory=CharucoConfig)
    views: int = option(20, "images, one board pose each", min=1, max=500)
    distance_m: float = option(0.5, "mean distance of the board centre from the camera",
                               min=0.05, unit="m")
    distance_spread: float = option(0.3, "distances vary by this fraction either side",
                                    min=0.0, max=0.9)
    max_incidence_deg: float = option(65.0, "board centres spread over incidences up to this",
                                      min=0.0, max=89.0, unit="deg")
    max_tilt_deg: float = option(50.0, "board normal up to this from the line of sight",
                                 min=0.0, max=80.0, unit="deg")
    background: float = option(0.3, "reflectance around the board's white margin",
                               min=0.0, max=1.0)


@dataclass(frozen=True)
class SynthConfig:
    seed: int = option(1, "seeds sensor noise and the interior orientation drift", min=0)
    jobs: int = option(0, "render processes (0: one per core)", min=0)
    room: RoomConfig = field(default_factory=RoomConfig)
    camera: TruthCameraConfig = field(default_factory=TruthCameraConfig)
    targets: TargetDesignConfig = field(default_factory=TargetDesignConfig)
    layout: LayoutConfig = field(default_factory=LayoutConfig)
    survey: SurveyConfig = field(default_factory=SurveyConfig)
    stations: StationsConfig = field(default_factory=StationsConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    charuco: CharucoViewsConfig | None = option(None, "render a ChArUco board in front of the "
                                                "lens instead of the room (docs/charuco.md)")
    output: OutputConfig = field(default_factory=OutputConfig)


def synth_config(data=None, base_dir="."):
    """A SynthConfig from a nested mapping (missing keys take their defaults)."""
    return build(SynthConfig, data or {}, "", base_dir)


def load_synth_config(path):
    return load(path, SynthConfig)
