"""LabEnv(apart_start_fraction=...): placed skill starts with home drawn apart from the
hand, some with the fingers closed."""
import jax
import numpy as np
import pytest

from envs.lab import LabEnv
from envs.lab.experts import scripted_policy
from envs.lab.experts_rollout import make_rollout
from envs.lab.starts import GRIPPER_JITTER

KEYS = jax.random.split(jax.random.PRNGKey(5), 16)


def _reset(env):
    return jax.jit(jax.vmap(env.reset))(KEYS)


def test_only_home_and_fingers_move_and_home_is_a_draw_of_its_own():
    placed = _reset(LabEnv(subtasks=(2, 4, 6), backend="mujoco"))
    apart = _reset(LabEnv(subtasks=(2, 4, 6), backend="mujoco", apart_start_fraction=1.0))
    env = LabEnv(subtasks=(2, 4, 6), backend="mujoco")
    q_placed = np.asarray(placed.pipeline_state.physics.view.qpos)
    q_apart = np.asarray(apart.pipeline_state.physics.view.qpos)
    fingers = slice(env.scene.q_fingers, env.scene.q_fingers + 2)
    others = np.ones(q_placed.shape[1], bool)
    others[fingers] = False
    # the scene and the hand are the placed start's, bit for bit
    np.testing.assert_array_equal(q_apart[:, others], q_placed[:, others])
    np.testing.assert_array_equal(np.asarray(apart.info["subtask"]), np.asarray(placed.info["subtask"]))

    # fingers: closed (commanded and physical) or open, both present
    closed = np.asarray(apart.pipeline_state.episode.closed)
    assert set(closed.tolist()) == {0.0, 1.0}
    want = np.repeat(env.scene.finger_travel * (1 - closed)[:, None], 2, 1)
    np.testing.assert_allclose(q_apart[:, fingers], want, atol=1e-7)
    np.testing.assert_array_equal(np.asarray(placed.pipeline_state.episode.closed), 0.0)

    # an apart home is its own draw in the jitter box around the placed home point
    home_placed = np.asarray(placed.pipeline_state.episode.start)
    home_apart = np.asarray(apart.pipeline_state.episode.start)
    hand_offset = q_placed[:, env.scene.q_hand:env.scene.q_hand + 3]
    home_point = home_placed - hand_offset  # the same point in every episode
    np.testing.assert_allclose(home_point, np.broadcast_to(home_point[0], home_point.shape), atol=1e-6)
    offset = home_apart - home_point
    assert np.all(np.abs(offset) <= np.asarray(GRIPPER_JITTER) + 1e-6)
    assert np.min(np.linalg.norm(home_apart - home_placed, axis=1)) > 1e-3
    # S shows the new home
    assert not np.allclose(np.asarray(apart.obs), np.asarray(placed.obs))


def test_a_share_of_the_starts_is_apart():
    env = LabEnv(subtasks=(1,), backend="mujoco", apart_start_fraction=0.5)
    placed = LabEnv(subtasks=(1,), backend="mujoco")
    keys = jax.random.split(jax.random.PRNGKey(6), 200)
    a = jax.jit(jax.vmap(env.reset))(keys).pipeline_state.episode.start
    p = jax.jit(jax.vmap(placed.reset))(keys).pipeline_state.episode.start
    share = float(np.mean(np.any(np.asarray(a) != np.asarray(p), axis=1)))
    assert 0.35 < share < 0.65, share


def test_the_expert_opens_the_fingers_and_returns_to_the_drawn_home():
    """Success needs the hand back within 10 cm of the drawn home: the scripted expert reads
    home from S and gets there from every apart start, closed fingers included."""
    env = LabEnv(subtasks=(1, 2, 3, 4, 5, 6, 7), backend="mujoco", apart_start_fraction=1.0)
    keys = jax.random.split(jax.random.PRNGKey(7), 8)
    out = make_rollout(env, scripted_policy(env))(keys)
    assert np.all(np.asarray(out["success"])), np.asarray(out["subtask"])


def test_bad_fractions_error():
    with pytest.raises(ValueError, match="apart_start_fraction"):
        LabEnv(subtasks=(2,), backend="mujoco", apart_start_fraction=1.5)
    with pytest.raises(ValueError, match="skill episodes"):
        LabEnv(case=7, backend="mujoco", apart_start_fraction=0.5)
