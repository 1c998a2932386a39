"""The test suite's own set-up: the `vm` marker is registered and an unknown marker is an error."""

import subprocess
import sys

from flexarm import paths

INI = paths.ROOT / "tests" / "host" / "pytest.ini"


def _run(tmp_path, marker):
    test = tmp_path / "test_marked.py"
    test.write_text(f"import pytest\n\n\n@pytest.mark.{marker}\ndef test_it():\n    pass\n")
    return subprocess.run([sys.executable, "-m", "pytest", "-c", str(INI), "-q", "-p", "no:cacheprovider",
                           str(test)], capture_output=True, text=True, cwd=tmp_path)


def test_vm_marker_is_registered(tmp_path):
    assert _run(tmp_path, "vm").returncode == 0


def test_an_unknown_marker_fails_the_run(tmp_path):
    res = _run(tmp_path, "vmm")
    assert res.returncode != 0 and "'vmm' not found in `markers`" in res.stdout + res.stderr
