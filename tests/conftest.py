"""Tests that share a module- or session-scoped fixture of this project run on the same
pytest-xdist worker (pyproject's addopts: --dist loadgroup), so an expensive fixture (a
trained planner, a compiled lab rollout) is built once per test run, not once on each
worker that draws one of its tests. Without xdist the marks are inert."""
import pytest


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
