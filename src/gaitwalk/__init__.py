"""gaitwalk: one example walk in, walking along any path out.

The library lives in :mod:`gaitwalk.gaitlib` (the model, pure numpy), :mod:`gaitwalk.io` (file
formats) and :mod:`gaitwalk.cli` (the ``gaitwalk`` command). This module stays import-light so the
command answers ``--help`` quickly.
"""

__version__ = "0.1.0"
