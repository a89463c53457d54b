"""Demonstrations (envs/lab/demos.py): bit-for-bit regeneration, the file format, clear
errors for missing / malformed files, the shipped default sets, float16 storage."""
import json
import os
import zipfile

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import OBS_LAYOUT, OBS_SIZE, TARGETS, LabEnv, demos
from envs.lab.experts import scripted_policy


@pytest.fixture(scope="module")
def small(tmp_path_factory):
  """The CLI run twice into two files (button demos: short episodes)."""
  d = tmp_path_factory.mktemp("demos")
  paths = [str(d / f"b{i}.npz") for i in range(2)]
  for p in paths:
    demos.main(["--subtasks", "7", "--episodes", "2", "--noise", "0.5", "--seed", "3", "--nthread", "1",
                "--out", p])
  # the .npz name is part of the recorded command line: rewrite it to compare bytes
  return paths


def test_regenerates_bit_for_bit(small):
  a, b = (demos.load(p) for p in small)
  for name in ("obs", "actions", "subtask", "manip", "chain", "episode_start", "episode_group"):
    np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
  ma, mb = dict(a.meta), dict(b.meta)
  assert ma.pop("command").replace("b0.npz", "") == mb.pop("command").replace("b1.npz", "")
  assert ma == mb


def test_same_command_same_bytes(tmp_path):
  args = ["--subtasks", "7", "--episodes", "1", "--noise", "0.5", "--seed", "5", "--nthread", "1",
          "--out", str(tmp_path / "x.npz")]
  demos.main(args)
  first = (tmp_path / "x.npz").read_bytes()
  demos.main(args)
  assert (tmp_path / "x.npz").read_bytes() == first


def test_file_contents(small):
  d = demos.load(small[0])
  n = d.num_steps
  assert d.obs.shape == (n, OBS_SIZE) and d.obs.dtype == np.float16
  assert d.actions.shape == (n, 4) and d.actions.dtype == np.float32
  assert d.subtask.dtype == np.int8 and set(np.unique(d.subtask)) == {7}
  assert d.num_episodes == 2 and d.episode_start[0] and list(d.episode_group) == [7, 7]
  assert (d.chain == 1).all()  # button belongs to chain 1
  assert d.meta["noise_cm"] == 0.5 and d.meta["seed"] == 3 and d.meta["obs_size"] == OBS_SIZE
  assert d.meta["obs_layout"]["home"] == [OBS_LAYOUT["home"].start, OBS_LAYOUT["home"].stop]
  assert d.meta["command"].startswith("python -m envs.lab.demos --subtasks 7")
  assert np.abs(d.actions[:, :3]).max() <= 1.0 and np.isin(d.actions[:, 3], [-1.0, 1.0]).all()
  # no pickle anywhere in the file
  with np.load(small[0], allow_pickle=False) as z:
    assert all(z[k].dtype != object for k in z.files)


def test_float16_obs_do_not_hurt(small):
  """float16 rounding of S is far below its noise and leaves the expert's decisions as
  they were: positions recovered from rounded S differ by < 1 mm (noise sigma 1.7 mm)
  and the actions from rounded S match those from float32 S."""
  env = LabEnv(subtasks=(7,), noise_cm=0.5, backend="mujoco")
  policy = scripted_policy(env)
  states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 16))
  obs32 = np.asarray(states.obs)
  d = demos.load(small[0])
  obs32 = np.concatenate([obs32, d.obs.astype(np.float32)])  # values on the recorded range too
  obs16 = obs32.astype(np.float16).astype(np.float32)
  for t in TARGETS:
    sl = OBS_LAYOUT[t]
    pos = lambda o: o[:, sl][:, :1] * o[:, sl][:, 1:]
    assert np.abs(pos(obs16) - pos(obs32)).max() < 1e-3, t
  act = jax.jit(jax.vmap(lambda o: policy.act(o, policy.init_obs(o))[0]))
  a32 = np.asarray(act(jnp.asarray(obs32)))
  a16 = np.asarray(act(jnp.asarray(obs16)))
  assert (a32[:, 3] == a16[:, 3]).mean() >= 0.99
  assert np.median(np.abs(a32[:, :3] - a16[:, :3])) < 0.02


def _write(path, **overrides):
  base = demos.load(os.path.join(demos.DATA_DIR, "chain1.npz"))
  arrays = dict(obs=base.obs, actions=base.actions, subtask=base.subtask, manip=base.manip,
                chain=base.chain, episode_start=base.episode_start, episode_group=base.episode_group,
                meta_json=np.array(json.dumps(base.meta)))
  arrays.update(overrides)
  arrays = {k: v for k, v in arrays.items() if v is not None}
  demos.save(str(path), arrays)
  return str(path)


@pytest.mark.parametrize("args, message", [
  (["--noise", "-1"], "--noise -1: give a noise level in cm >= 0"),
  (["--noise", "nan"], "--noise nan: give a noise level"),
  (["--episodes", "0"], "--episodes 0: give at least 1"),
  (["--played-fraction", "2"], "--played-fraction 2.0: give a share in [0, 1]"),
])
def test_bad_cli_arguments_are_one_line_errors(tmp_path, capsys, args, message):
  out = tmp_path / "d.npz"
  with pytest.raises(SystemExit):
    demos.main(["--subtasks", "7", *args, "--out", str(out)])
  err = capsys.readouterr().err.strip().splitlines()[-1]
  assert message in err and not out.exists()


def test_missing_file_error_names_path_and_command(tmp_path):
  p = str(tmp_path / "chain2.npz")
  with pytest.raises(demos.DemoFileError, match="does not exist") as e:
    demos.load(p)
  assert p in str(e.value) and "python -m envs.lab.demos --subtasks 2 4 6" in str(e.value)
  other = str(tmp_path / "mine.npz")  # a name of no shipped set: the command for each kind
  with pytest.raises(demos.DemoFileError, match="does not exist") as e:
    demos.load(other)
  assert f"--out {other}" in str(e.value) and "--subtasks 2 4 6" in str(e.value) and "--cases 1 2 3 4 5 6 7" in str(e.value)


@pytest.mark.parametrize("overrides, match", [
    (dict(actions=None), r"lacks array\(s\) \['actions'\]"),
    (dict(meta_json=None), r"lacks array\(s\) \['meta_json'\]"),
    (dict(actions=np.zeros((3, 4), np.float32)), "array 'actions' has shape"),
    (dict(subtask="int32"), "array 'subtask' has shape .* dtype int32"),
    (dict(obs="float64"), "array 'obs' has shape .* dtype float64"),
    (dict(meta_json=np.array("{not json")), "meta_json is not valid JSON"),
])
def test_malformed_file_errors(tmp_path, overrides, match):
  base = demos.load(os.path.join(demos.DATA_DIR, "chain1.npz"))
  for k, v in list(overrides.items()):
    if isinstance(v, str):
      overrides[k] = getattr(base, k).astype(v)
  p = _write(tmp_path / "chain1.npz", **overrides)
  with pytest.raises(demos.DemoFileError, match=match) as e:
    demos.load(p)
  assert p in str(e.value) and "python -m envs.lab.demos" in str(e.value)


def test_not_an_npz_and_pickled_arrays_are_refused(tmp_path):
  p = tmp_path / "planner.npz"
  p.write_bytes(b"not a zip file")
  with pytest.raises(demos.DemoFileError, match="is not an .npz archive") as e:
    demos.load(str(p))
  assert "--cases 1 2 3 4 5 6 7" in str(e.value)
  q = tmp_path / "pickled.npz"
  np.savez(q, obs=np.array([{"a": 1}], dtype=object))
  with pytest.raises(demos.DemoFileError, match="holds pickled \\(object\\) arrays, which are not loaded") as e:
    demos.load(str(q))
  assert "allow_pickle" not in str(e.value)  # numpy's advice to unpickle is not passed on
  r = tmp_path / "damaged.npz"
  with zipfile.ZipFile(r, "w") as z:
    z.writestr("obs.npy", b"\x93NUMPY garbage")
  with pytest.raises(demos.DemoFileError, match="could not be read"):
    demos.load(str(r))


@pytest.mark.parametrize("name, kind, groups", [
    ("chain1", "subtasks", [1, 3, 5, 7]), ("chain2", "subtasks", [2, 4, 6]),
    ("planner", "cases", [1, 2, 3, 4, 5, 6, 7])])
def test_shipped_default_sets(name, kind, groups):
  d = demos.load(demos.default_path(name))
  assert d.meta["kind"] == kind and d.meta["groups"] == groups and d.meta["noise_cm"] == 0.5
  assert d.meta["command"] == demos.DEFAULT_SETS[name + ".npz"]
  per_group = d.meta["episodes_per_group"]
  assert sorted(d.episode_group.tolist()) == sorted(groups * per_group)
  if kind == "subtasks":
    np.testing.assert_array_equal(np.unique(d.subtask), groups)
    np.testing.assert_array_equal(d.chain, np.where(d.manip % 2 == 1, 1, 2))
  else:  # the long-horizon pointer only moves forward within an episode
    for a, b in d.episodes():
      assert (np.diff(d.subtask[a:b].astype(int)) >= 0).all()
  total = sum(os.path.getsize(demos.default_path(n)) for n in ("chain1", "chain2", "planner"))
  assert total < 1_000_000, total


def test_default_path_rejects_unknown_names():
  with pytest.raises(ValueError, match="valid: chain1, chain2, planner"):
    demos.default_path("chain3")
