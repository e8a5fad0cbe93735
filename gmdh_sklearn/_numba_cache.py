"""Where numba caches this package's compiled kernels: a user folder, never the install.

With ``cache=True`` numba writes its cache into the ``__pycache__`` folder
beside the source when that folder is writable. For a regular (non-editable)
install that is inside ``site-packages``, and pip's record of the installed
files does not list those cache files: uninstalling, or switching to an
editable install, leaves ``site-packages/gmdh_sklearn/`` behind with only
cache files in it. Python then imports that leftover folder as an empty
namespace package ahead of the editable install (``ImportError: cannot
import name 'GMDHRegressor' from 'gmdh_sklearn' (unknown location)``).

Importing this module (``gmdh_sklearn/__init__.py`` does it first) makes
numba cache every kernel whose source lies in this package in numba's
user-wide cache folder instead (``~/.cache/numba`` on Linux, the place numba
itself uses when the source folder is read-only). A folder chosen with
``NUMBA_CACHE_DIR``, or locators chosen with ``NUMBA_CACHE_LOCATOR_CLASSES``,
still win, and code outside this package is not affected. The cache is keyed
by the source folder and a hash of the source, so an installed and an
editable copy, or two versions, never share entries.
"""

import os

try:
    from numba.core.caching import CacheImpl as _CacheImpl
    from numba.core.caching import InTreeCacheLocator as _InTreeLocator
    from numba.core.caching import UserWideCacheLocator as _UserWideLocator
except ImportError:  # older numba: the same classes, underscored
    from numba.core.caching import _CacheImpl
    from numba.core.caching import _InTreeCacheLocator as _InTreeLocator
    from numba.core.caching import _UserWideCacheLocator as _UserWideLocator

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def _in_package(py_file):
    try:
        path = os.path.abspath(py_file)
        return os.path.commonpath([path, PACKAGE_DIR]) == PACKAGE_DIR
    except ValueError:  # another drive on Windows, or a placeholder name
        return False


class PackageCacheLocator(_UserWideLocator):
    """numba's user-wide cache locator, for this package's source files only."""

    @classmethod
    def from_function(cls, py_func, py_file):
        """A locator for ``py_func``, or None when it lives outside the package."""
        if not _in_package(py_file):
            return None
        return super().from_function(py_func, py_file)


def install():
    """Put :class:`PackageCacheLocator` before numba's in-tree locator (once)."""
    classes = _CacheImpl._locator_classes
    if PackageCacheLocator in classes:
        return
    at = classes.index(_InTreeLocator) if _InTreeLocator in classes else 0
    classes.insert(at, PackageCacheLocator)


install()
