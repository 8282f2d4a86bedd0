"""Shared fixtures: paths of the shipped domains, a CLI runner."""

from __future__ import annotations

import os

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOMAINS = os.path.join(REPO, "domains")


@pytest.fixture
def runner():
    from click.testing import CliRunner

    try:
        return CliRunner(mix_stderr=False)
    except TypeError:  # click >= 8.2 keeps stderr apart already
        return CliRunner()


@pytest.fixture(scope="session", autouse=True)
def compiled_hype_loop():
    """Compile HYPE's numba loop and the search kernel's evaluator once, in this process, before any test runs.

    The first compile (no cache yet) takes 20-90 s on this 2-core machine;
    numba then caches the machine code beside the module. Done here, every
    later process -- the servers and ``symbio run`` subprocesses the tests
    start, each of which warms up as a robot session does -- loads the cache
    in about a second instead of compiling under a test's timeout.
    """
    from symbio.backends.hype_mc import compiled
    from symbio.compiler.mdp.kernel import warm_search_kernel

    compiled.warm()
    # the online planners' search kernel too (UCT's factored world, HYPE's factored path): compiled here, every
    # test sees the same default (the kernel where it is compiled), on a fresh machine as on a warm one
    warm_search_kernel()
    yield
