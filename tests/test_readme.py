"""The README works as written: its Python snippets run, its commands in order.

The full sequence of the README's two shell commands (non-editable install, a
compiled run, editable install, the test suite) runs in a throw-away venv in
``.ci/readme_sequence.sh``; here is what it depends on, checked in-process.
"""

import importlib
import os
import pkgutil
import re
from pathlib import Path

import pytest
from numba.core.dispatcher import Dispatcher

import gmdh_sklearn
from gmdh_sklearn._numba_cache import PACKAGE_DIR, PackageCacheLocator

README = Path(__file__).resolve().parents[1] / "README.md"
SNIPPETS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)


def test_readme_has_snippets():
    assert len(SNIPPETS) >= 3


@pytest.mark.parametrize(
    "code", SNIPPETS, ids=[f"snippet{i}" for i in range(len(SNIPPETS))]
)
@pytest.mark.slow
def test_readme_snippet_runs(code, capsys):
    exec(compile(code, str(README), "exec"), {"__name__": "__readme__"})
    assert capsys.readouterr().out.strip(), "a README snippet should print its result"


def _cached_kernels():
    """Every ``cache=True`` numba kernel of the package, by qualified name."""
    kernels = {}
    for info in pkgutil.walk_packages(gmdh_sklearn.__path__, "gmdh_sklearn."):
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if isinstance(obj, Dispatcher) and hasattr(obj._cache, "_cache_path"):
                kernels[f"{info.name}.{name}"] = obj._cache
    return kernels


def test_numba_caches_no_kernel_inside_the_package():
    # A cache file inside an installed package outlives its uninstall and
    # turns the leftover folder into a namespace package that shadows the
    # next (editable) install; see gmdh_sklearn._numba_cache.
    kernels = _cached_kernels()
    assert any(".damadics._actuator." in k for k in kernels)
    assert any("._neurons.narx." in k for k in kernels)
    for name, cache in kernels.items():
        path = os.path.abspath(cache._cache_path)
        assert os.path.commonpath([path, PACKAGE_DIR]) != PACKAGE_DIR, (name, path)
        if not os.environ.get("NUMBA_CACHE_DIR"):
            assert isinstance(cache._impl.locator, PackageCacheLocator), name


def test_cache_locator_leaves_other_code_alone(tmp_path):
    def f():
        return 1

    outside = tmp_path / "user_module.py"
    outside.write_text("")
    assert PackageCacheLocator.from_function(f, str(outside)) is None
    inside = PackageCacheLocator.from_function(f, gmdh_sklearn.__file__)
    assert inside is not None
    assert not inside.get_cache_path().startswith(PACKAGE_DIR)
