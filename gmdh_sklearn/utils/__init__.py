"""Utilities: excitation signals and checks for dynamic estimators."""

from ._signals import aprbs

__all__ = ["aprbs"]
