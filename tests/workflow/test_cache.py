"""Stage keys: settings, input files and the stage's code all change the key."""

import types

from pipeline.workflow.cache import code_digest, stage_key


def _module(path):
    return types.SimpleNamespace(__file__=str(path))


def test_code_digest_follows_every_source_file_of_a_package(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "fit.py").write_text("RATIO = 0.5\n")
    before = code_digest(_module(package / "__init__.py"))
    assert code_digest(_module(package / "__init__.py")) == before
    (package / "sub" / "fit.py").write_text("RATIO = 0.6\n")
    assert code_digest(_module(package / "__init__.py")) != before


def test_code_digest_of_a_module_reads_only_that_file(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 1\n")
    before = code_digest(_module(tmp_path / "a.py"))
    (tmp_path / "b.py").write_text("y = 2\n")
    assert code_digest(_module(tmp_path / "a.py")) == before


def test_stage_key_changes_with_settings_and_file_content(tmp_path):
    image = tmp_path / "img.png"
    image.write_bytes(b"one")
    key = stage_key("detect", {"code": "x", "ratio": 1}, [image])
    assert stage_key("detect", {"code": "y", "ratio": 1}, [image]) != key
    assert stage_key("detect", {"code": "x", "ratio": 2}, [image]) != key
    image.write_bytes(b"two")
    assert stage_key("detect", {"code": "x", "ratio": 1}, [image]) != key
