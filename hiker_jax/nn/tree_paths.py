"""Reading and functionally replacing one entry of a nested dict by its key path."""
from __future__ import annotations


def get_path(tree, path):
    """tree[path[0]][path[1]]..."""
    for key in path:
        tree = tree[key]
    return tree


def set_path(tree, path, value):
    """A copy of `tree` with the entry at `path` replaced (copies along the path only)."""
    if not path:
        return value
    out = dict(tree)
    out[path[0]] = set_path(tree[path[0]], path[1:], value)
    return out
