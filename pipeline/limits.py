"""Size limits: work whose memory grows with the input is estimated first and refused, with
the estimate and the key to change, when it would not fit (docs/robustness.md).

The estimates are peak bytes per unit of input, measured by `python -m bench faults` (which
checks each against a measured peak): detection per image pixel, a rectified view per output
pixel, an adjustment per observation. The budget is config key `memory_gb` (rectify:
--memory-gb); 0 means half the memory available when the stage starts, leaving the rest to
the system and to whatever else runs.
"""

from pathlib import Path

from pipeline.errors import InputError
from pipeline.parallel import WORKER_BASE_BYTES, available_memory

DETECT_BYTES_PER_PX = 20           # float32 copies of the image, filters, labels, overlay
RECTIFY_BYTES_PER_PX = 12          # remap tables (2 x float32), output image, mask
# Jacobian blocks, residual tables, results.json text: `fisheye adjust` with its default
# eccentricity re-adjustment peaks at 3.7 kB per observation plus WORKER_BASE_BYTES for 1.2
# million observations (bench faults; 2.9 kB without it), so 4 kB leaves a margin.
ADJUST_BYTES_PER_OBSERVATION = 4000
GB = 2**30


AVAILABLE_SHARE = 0.5


def budget_bytes(memory_gb=0.0):
    """The memory a stage may use: memory_gb, else a share of what is available (None:
    unknown, no limit)."""
    if memory_gb:
        return memory_gb * GB
    available = available_memory()
    return None if available is None else AVAILABLE_SHARE * available


def _refuse(what, need, budget, change):
    raise InputError(f"{what} needs about {need / GB:.1f} GB, more than the "
                     f"{budget / GB:.1f} GB it may use; {change}")


def detection_bytes(camera_cfg):
    """Peak memory of detecting one image of the camera's size, beyond a worker's own."""
    return DETECT_BYTES_PER_PX * camera_cfg.width_px * camera_cfg.height_px


def check_detection(camera_cfg, memory_gb=0.0):
    """Refuse, before any image is read, images too large to detect even one at a time."""
    budget = budget_bytes(memory_gb)
    need = detection_bytes(camera_cfg) + WORKER_BASE_BYTES
    if budget is not None and need > budget:
        _refuse(f"detection of {camera_cfg.width_px} x {camera_cfg.height_px} px images", need,
                budget, "raise memory_gb if the machine has it, or detect on smaller images "
                "(camera.width_px, height_px)")


def check_image_header(path, camera_cfg):
    """An image whose size (from its header, before decoding) is not the camera's: refused
    without decoding it, so a huge stray image costs nothing."""
    size = image_size(path)
    if size is not None and size != (camera_cfg.width_px, camera_cfg.height_px):
        raise InputError(f"image {Path(path).stem} is {size[0]} x {size[1]} px but "
                         f"camera.width_px x height_px is {camera_cfg.width_px} x "
                         f"{camera_cfg.height_px}")


def image_size(path):
    """(width, height) from the file header, None where it cannot be read cheaply (RAW)."""
    try:
        from PIL import Image
    except ImportError:
        return None
    guard, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None  # header only: ours apply
    try:
        with Image.open(path) as image:
            return image.size
    except Exception:  # noqa: BLE001 - not a format PIL knows: the decoder will say
        return None
    finally:
        Image.MAX_IMAGE_PIXELS = guard


def estimated_rows(path, sample_bytes=1 << 16):
    """Rows of a CSV file estimated from its size and the mean row length of its start: the
    adjustment's size is known before the file is read."""
    path = Path(path)
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            head = handle.read(sample_bytes)
    except OSError:
        return 0  # the reader reports it
    rows = head.count(b"\n")
    if size <= len(head) or rows < 2:
        return max(rows - 1, 0)
    return int(size / (len(head) / rows)) - 1


def check_observation_file(path, memory_gb=0.0):
    """check_adjustment on observations.csv's estimated rows, before it is read."""
    check_adjustment(estimated_rows(path), memory_gb, f" (estimated from {Path(path).name})")


def check_adjustment(n_observations, memory_gb=0.0, source=""):
    budget = budget_bytes(memory_gb)
    need = ADJUST_BYTES_PER_OBSERVATION * n_observations + WORKER_BASE_BYTES
    if budget is not None and need > budget:
        _refuse(f"an adjustment of {n_observations} observations{source}", need, budget,
                "raise memory_gb if the machine has it, or thin observations.csv")


def check_view(width_px, height_px, memory_gb=0.0):
    budget = budget_bytes(memory_gb)
    need = RECTIFY_BYTES_PER_PX * width_px * height_px + WORKER_BASE_BYTES
    if budget is not None and need > budget:
        _refuse(f"a {width_px} x {height_px} px view", need, budget,
                "give a smaller --size or --px-per-deg (or --memory-gb if the machine has it)")
