"""flexarm.numenv: the pin reaches numpy and OpenBLAS in the child, and verify() notices when it
does not. (That the pinned tables are byte-identical under other outer environments is
tests/host/test_tables.py's matrix.)"""

import json
import os
import subprocess
import sys

import pytest

from flexarm import numenv

x86_only = pytest.mark.skipif(not numenv.is_x86_64(), reason="the SIMD/BLAS pin is x86-64 only")


def _python(code: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=120)


@x86_only
def test_pinned_child_runs_numpy_and_openblas_on_baseline_paths():
    code = ("import json; from flexarm import numenv; numenv.verify();"
            "from numpy._core import _multiarray_umath as um;"
            "print(json.dumps({'cores': numenv._openblas_corenames(),"
            "'active': [f for f in um.__cpu_dispatch__ if um.__cpu_features__.get(f)]}))")
    r = _python(code, numenv.pinned_environ())
    assert r.returncode == 0, r.stderr
    seen = json.loads(r.stdout)
    assert seen["active"] == []
    # numpy's and scipy's OpenBLAS are both loaded, and both took the pinned core type
    assert len(seen["cores"]) == 2 and set(seen["cores"].values()) == {numenv.OPENBLAS_CORE_X86}


@x86_only
def test_verify_notices_an_openblas_core_that_is_not_the_pin():
    env = numenv.pinned_environ()
    env["OPENBLAS_CORETYPE"] = "Sandybridge"
    # the child believes Sandybridge is the pin (is_active passes); the core check must still fail
    code = ("from flexarm import numenv; numenv.PIN['OPENBLAS_CORETYPE'] = 'Sandybridge';"
            "numenv.verify()")
    r = _python(code, env)
    assert r.returncode != 0 and "OpenBLAS core type is not Nehalem" in r.stderr


@x86_only
def test_verify_notices_numpy_dispatch_that_is_still_on():
    from numpy._core import _multiarray_umath as um
    if not um.__cpu_features__.get("AVX2"):
        pytest.skip("this CPU has no AVX2: numpy's X86_V3 paths cannot be on anyway")
    env = numenv.pinned_environ()
    env["NPY_DISABLE_CPU_FEATURES"] = "X86_V4 AVX512_ICL AVX512_SPR"     # X86_V3 left on
    code = ("from flexarm import numenv;"
            "numenv.PIN['NPY_DISABLE_CPU_FEATURES'] = 'X86_V4 AVX512_ICL AVX512_SPR';"
            "numenv.verify()")
    r = _python(code, env)
    assert r.returncode != 0 and "numpy still uses ['X86_V3']" in r.stderr


def test_verify_refuses_an_unpinned_process():
    env = dict(os.environ)
    for k in numenv.PIN:
        env.pop(k, None)
    r = _python("from flexarm import numenv; numenv.verify()", env)
    assert r.returncode != 0 and "not pinned" in r.stderr


def test_description_names_the_pin_and_versions_not_the_cpu():
    d = numenv.describe()
    assert d["pinned"] == numenv.PIN and set(d) == {"arch", "pinned", "numpy", "scipy"}
