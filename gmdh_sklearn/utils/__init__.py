"""Utilities: excitation signals, checks for dynamic estimators, compiled trees."""

from .._tree_eval import CompiledTrees, compile_trees
from ._signals import aprbs

__all__ = ["CompiledTrees", "aprbs", "compile_trees"]
