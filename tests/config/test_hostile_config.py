"""Hostile configs are refused in bounded time and memory with a short one-line message."""

import subprocess
import sys
import time

import pytest

from pipeline import config
from pipeline.errors import ConfigError


def alias_bomb(levels=9, width=9, key="camera:\n  width_px: "):
    """The 'billion laughs' of YAML: level k is a list of `width` aliases of level k-1."""
    rows = ['&x0 [' + ", ".join(['"lol"'] * width) + ']']
    rows += [f'&x{k} [' + ", ".join([f"*x{k - 1}"] * width) + ']' for k in range(1, levels)]
    return key + "[" + ", ".join(rows) + "]\n"


def test_alias_bomb_is_refused_in_bounded_time_and_memory(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb(levels=12), encoding="utf-8")  # 9^12 values expanded
    # A fresh process, so its peak memory is the loader's own: VmHWM belongs to the exec'd
    # image (ru_maxrss would carry the forked test runner's peak).
    code = ("import sys, time\n"
            "from pipeline import config\n"
            "t = time.perf_counter()\n"
            "try:\n    config.load(sys.argv[1])\n"
            "except Exception as exc:\n    print(type(exc).__name__, exc, sep='|')\n"
            "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]\n"
            "print(time.perf_counter() - t, hwm.split()[1])\n")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                         text=True, timeout=120).stdout.splitlines()
    kind, message = out[0].split("|", 1)
    seconds, peak_kb = map(float, out[1].split())
    assert kind == "ConfigError" and "alias" in message
    assert len(message) < 300
    assert seconds < 2.0 and peak_kb < 200 * 1024, (seconds, peak_kb)


def test_shared_value_within_the_limit_is_reported_briefly(tmp_path):
    # 9^4 = 6561 values: allowed by the loader, but a wrong type; the message must not repr it.
    path = tmp_path / "wide.yaml"
    path.write_text(alias_bomb(levels=4), encoding="utf-8")
    start = time.perf_counter()
    with pytest.raises(ConfigError, match="camera.width_px: expected an integer") as err:
        config.load(path)
    assert len(str(err.value)) < 300 and time.perf_counter() - start < 2.0


@pytest.mark.parametrize("text, message", [
    ("camera: &a [*a]\n", "undefined alias|recursive alias"),
    ("camera:\n  model: " + "[" * 5000 + "]" * 5000 + "\n", "not valid YAML|expected a string"),
    ("camera:\n  model: " + "k" * 100_000 + "\n", "is not one of"),
    ("camera:\n  ? " + "k" * 100_000 + "\n  : 1\n", "unknown config key"),
])
def test_odd_structures_give_short_config_errors(tmp_path, text, message):
    path = tmp_path / "odd.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message) as err:
        config.load(path)
    assert len(str(err.value)) < 300


def test_huge_file_is_refused_before_it_is_parsed(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("# " + "x" * (config.MAX_CONFIG_BYTES + 10) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="is not a config"):
        config.load(path)


def test_short_repr_is_bounded_for_shared_nested_values():
    from pipeline.errors import short_repr

    level = ["lol"] * 9
    for _ in range(30):  # 9^30 elements if expanded
        level = [level] * 9
    assert len(short_repr(level)) <= 60
