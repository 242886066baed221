"""Shared test configuration.

The markers (registered in pyproject.toml):

* ``slow``: a test that takes more than a few seconds; ``python -m pytest -m "not slow"`` is the
  quick run, ``python -m pytest`` runs everything.
* ``ray``: a test that needs Ray (the ``ray`` extra); such tests skip where Ray is not installed,
  and ``-m "not ray"`` leaves them out.

Most tests carry their markers themselves. The hook below marks the tests that reach Ray through a
fixture (those that take the ``local_ray`` fixture, and the ``rllib`` variant of a test parametrized
over the training ``backend``) ``ray`` and, since starting a local Ray takes several seconds,
``slow``.

Parallel runs (pytest-xdist, ``python -m pytest -n auto``; ``--dist loadgroup`` is in the configured
options): every ``ray`` test is put in the xdist group ``ray``, so that they all run in one worker, one
Ray instance at a time, while the other workers run the rest.
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        callspec = getattr(item, "callspec", None)
        uses_ray = "local_ray" in getattr(item, "fixturenames", ())
        if callspec is not None and callspec.params.get("backend") == "rllib":
            uses_ray = True
        if uses_ray:
            for mark in (pytest.mark.ray, pytest.mark.slow):
                if item.get_closest_marker(mark.name) is None:
                    item.add_marker(mark)
        if item.get_closest_marker("ray") is not None:
            item.add_marker(pytest.mark.xdist_group("ray"))
