"""The code digest changes with any file of the package, and only with them."""

import shutil

import simulator.code_digest as code_digest


def digest_of(package_dir, monkeypatch):
    monkeypatch.setattr(code_digest, "PACKAGE_DIR", package_dir)
    return code_digest.simulator_code_digest.__wrapped__()


def test_digest_follows_code_and_shipped_data_not_bytecode(tmp_path, monkeypatch):
    copy = tmp_path / "simulator"
    shutil.copytree(code_digest.PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    original = digest_of(copy, monkeypatch)
    assert original == code_digest.simulator_code_digest()  # the copy is the code that runs
    (copy / "__pycache__").mkdir(exist_ok=True)
    (copy / "__pycache__" / "x.cpython-311.pyc").write_bytes(b"\0")
    assert digest_of(copy, monkeypatch) == original
    calibration = copy / "system" / "default_calibration.json"
    calibration.write_text(calibration.read_text() + " ")
    assert digest_of(copy, monkeypatch) != original
