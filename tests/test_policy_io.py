"""Exported policies: one msgpack file of arrays; the older orbax form still loads and
repacks into it bit for bit; every shipped export is in the one-file form."""
import glob
import os
import shutil

import jax
import numpy as np
import orbax.checkpoint as ocp
import pytest

from hiker_jax import configs, policy_io
from hiker_jax.rl import normalize

SHIPPED = os.path.join(os.path.dirname(policy_io.__file__), "checkpoints")


def _policy(seed=0):
    config = configs.with_overrides(configs.get("skill1"), {"hidden": (8,)})  # DyKAN: grid state too
    stats = normalize.RunningStats(count=np.float32(5.0), mean=np.linspace(-1, 1, 52, dtype=np.float32),
                                   m2=np.linspace(1, 2, 52, dtype=np.float32))
    return policy_io.init_policy(config, 52, 4, jax.random.PRNGKey(seed), obs_stats=stats)


def _arrays(policy):
    return jax.device_get((policy.actor_params, policy.actor_state, policy.log_std, policy.obs_stats))


def _assert_same(a, b):
    ta, tb = _arrays(a), _arrays(b)
    assert jax.tree_util.tree_structure(ta) == jax.tree_util.tree_structure(tb)
    for x, y in zip(jax.tree.leaves(ta), jax.tree.leaves(tb), strict=True):
        assert x.dtype == y.dtype and np.array_equal(x, y)


def _to_legacy(directory):
    """Rewrite an export as the pre-2026-12-22 form: its arrays as an orbax policy/ directory."""
    tree = policy_io._read_exported(str(directory))
    with ocp.StandardCheckpointer() as ckptr:
        ckptr.save(os.path.abspath(os.path.join(directory, policy_io.POLICY_SUBDIR)), tree)
    os.remove(os.path.join(directory, policy_io.POLICY_FILE))


@pytest.mark.parametrize("dtype", ["float32", "int8"])
def test_export_is_one_file_and_loads_back_exactly(tmp_path, dtype):
    policy = _policy()
    out = tmp_path / "p"
    policy_io.export_policy(policy, str(out), weights_dtype=dtype)
    assert sorted(os.listdir(out)) == ["config.json", "policy.json", "policy.msgpack"]
    back = policy_io.load_policy(str(out))
    obs = jax.random.normal(jax.random.PRNGKey(1), (16, 52))
    if dtype == "float32":
        _assert_same(policy, back)
        assert np.array_equal(np.asarray(back.mean(obs)), np.asarray(policy.mean(obs)))
    else:  # int8 weights load as float32, close to the original
        np.testing.assert_allclose(np.asarray(back.mean(obs)), np.asarray(policy.mean(obs)), atol=5e-2)
    with pytest.raises(FileExistsError, match="holds an exported policy"):
        policy_io.export_policy(policy, str(out))


def test_older_orbax_export_loads_and_repacks_bit_for_bit(tmp_path, capsys):
    root = tmp_path / "hierarchy"
    for k in (1, 2):
        policy_io.export_policy(_policy(seed=k), str(root / f"skill{k}"), weights_dtype="int8" if k == 2 else "float32")
    fresh = {k: policy_io.load_policy(str(root / f"skill{k}")) for k in (1, 2)}
    for k in (1, 2):
        _to_legacy(root / f"skill{k}")
        assert policy_io.is_exported(str(root / f"skill{k}"))
        _assert_same(fresh[k], policy_io.load_policy(str(root / f"skill{k}")))

    with pytest.raises(FileExistsError):  # the older form counts as an export too
        policy_io.export_policy(fresh[1], str(root / "skill1"))
    assert policy_io.main(["--repack", str(tmp_path)]) == 0  # every export below: each repacked
    assert capsys.readouterr().out.count("repacked") == 2
    for k in (1, 2):
        assert sorted(os.listdir(root / f"skill{k}")) == ["config.json", "policy.json", "policy.msgpack"]
        _assert_same(fresh[k], policy_io.load_policy(str(root / f"skill{k}")))
    assert policy_io.main(["--repack", str(root / "skill1")]) == 0
    assert "already one file" in capsys.readouterr().out

    _to_legacy(root / "skill2")  # one export named directly
    assert policy_io.main(["--repack", str(root / "skill2")]) == 0
    assert "repacked" in capsys.readouterr().out
    _assert_same(fresh[2], policy_io.load_policy(str(root / "skill2")))

    (tmp_path / "empty").mkdir()
    for bad, message in ((["--repack", str(tmp_path / "empty")], "no exported policy at or below"),
                         (["--repack", str(tmp_path / "missing")], "no such directory"),
                         (["--repack", str(root), "--out", str(tmp_path / "x")], "no --out, --checkpoint or --weights-dtype"),
                         (["--repack", str(root), "--weights-dtype", "int8"], "no --out, --checkpoint or --weights-dtype")):
        with pytest.raises(SystemExit):
            policy_io.main(bad)
        assert message in capsys.readouterr().err.strip().splitlines()[-1]  # not the usage lines


def test_an_export_holding_both_forms(tmp_path):
    """Both forms with the same arrays: the older is dropped. Different arrays: an error, and
    nothing is touched (the one-file form, the one that loads, stays)."""
    same, different = tmp_path / "same", tmp_path / "different"
    for directory in (same, different):
        policy_io.export_policy(_policy(), str(directory))
        kept = (directory / policy_io.POLICY_FILE).read_bytes()
        _to_legacy(directory)
        (directory / policy_io.POLICY_FILE).write_bytes(kept)
    assert policy_io.repack_export(str(same)) is True
    assert not (same / policy_io.POLICY_SUBDIR).exists()
    other = _policy(seed=5)
    (different / policy_io.POLICY_FILE).unlink()
    policy_io.export_policy(other, str(tmp_path / "other"))
    shutil.copy(tmp_path / "other" / policy_io.POLICY_FILE, different / policy_io.POLICY_FILE)
    with pytest.raises(policy_io.PolicyLoadError, match="hold different arrays"):
        policy_io.repack_export(str(different))
    assert (different / policy_io.POLICY_SUBDIR).is_dir()
    _assert_same(other, policy_io.load_policy(str(different)))


def test_a_damaged_export_is_a_clear_error(tmp_path):
    out = tmp_path / "p"
    policy_io.export_policy(_policy(), str(out))
    data = (out / policy_io.POLICY_FILE).read_bytes()
    (out / policy_io.POLICY_FILE).write_bytes(data[: len(data) // 2])
    with pytest.raises(policy_io.PolicyLoadError, match=r"policy.msgpack: unreadable"):
        policy_io.load_policy(str(out))
    assert sorted(os.listdir(out)) == ["config.json", "policy.json", "policy.msgpack"]  # no temporary left


def test_a_repack_that_does_not_match_leaves_the_export_as_it_was(tmp_path, monkeypatch):
    out = tmp_path / "p"
    policy_io.export_policy(_policy(), str(out))
    _to_legacy(out)
    legacy = sorted(os.listdir(out / policy_io.POLICY_SUBDIR))
    real = policy_io.serialization.msgpack_restore

    def corrupt(data):  # what a lossy writer would give back: one leaf changed
        tree = real(data)
        tree["log_std"] = tree["log_std"] + 1.0
        return tree

    monkeypatch.setattr(policy_io.serialization, "msgpack_restore", corrupt)
    with pytest.raises(policy_io.PolicyLoadError, match="differ"):
        policy_io.repack_export(str(out))
    assert sorted(os.listdir(out / policy_io.POLICY_SUBDIR)) == legacy
    assert not os.path.exists(out / policy_io.POLICY_FILE)


def test_shipped_exports_are_one_file():
    """What is shipped under hiker_jax/checkpoints is in the one-file form (the tree's size
    budget depends on it) and every one of them loads."""
    exports = sorted(os.path.dirname(f) for f in glob.glob(os.path.join(SHIPPED, "**", "config.json"), recursive=True))
    assert len(exports) >= 11
    for directory in exports:
        assert os.path.isfile(os.path.join(directory, policy_io.POLICY_FILE)), directory
        assert not os.path.isdir(os.path.join(directory, policy_io.POLICY_SUBDIR)), directory
    for directory in exports:
        policy_io.load_policy(directory)
