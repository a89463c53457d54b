"""Tests that share a module- or session-scoped fixture of this project run on the same
pytest-xdist worker (pyproject's addopts: --dist loadgroup), so an expensive fixture (a
trained planner, a compiled lab rollout) is built once per test run, not once on each
worker that draws one of its tests. Without xdist the marks are inert.

The test programs are small and run for moments, so on a CPU their time goes to XLA's
compiler, not to running them: tests compile with XLA's backend optimisations off (884 ->
528 s for the suite on 2 cores, measured once; subprocesses the tests start inherit it). Set
HIKER_TEST_XLA_OPT=1 to test with the default optimisation instead."""
import os

import pytest

# before any test module imports jax (XLA reads its flags once, at backend start)
FAST_COMPILE = os.environ.get("HIKER_TEST_XLA_OPT") != "1"
if FAST_COMPILE:
  _FLAGS = "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true"
  os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {_FLAGS}".strip()


@pytest.fixture
def xla_fast_compile() -> bool:
  """Whether this run compiles with the fast-compile flags above (float32 results may then
  round differently from a reference recorded under XLA's default optimisation)."""
  return FAST_COMPILE


def _shared_fixtures(item) -> list[str]:
    """The project's module/session-scoped fixtures the test uses ("file::name")."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return []
    return sorted(f"{defs[-1].baseid}::{name}" for name, defs in info.name2fixturedefs.items()
                  if defs and defs[-1].baseid and defs[-1].scope in ("module", "session"))


def pytest_collection_modifyitems(config, items):
    # fixtures used by one test together belong to one group (union-find over fixtures)
    parent: dict[str, str] = {}

    def root(name):
        while parent.setdefault(name, name) != name:
            name = parent[name]
        return name

    uses = {item.nodeid: _shared_fixtures(item) for item in items}
    for names in uses.values():
        for other in names[1:]:
            parent[root(other)] = root(names[0])
    for item in items:
        if uses[item.nodeid]:
            item.add_marker(pytest.mark.xdist_group(root(uses[item.nodeid][0])))
