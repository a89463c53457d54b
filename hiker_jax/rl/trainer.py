"""One PPO + GAIL + behaviour-cloning training iteration as a single pure function.

`Trainer.iteration(state, demos) -> (state, metrics)` does, inside one jit:
  1. rollout: `unroll_length` steps of all worlds (lax.scan over the vmapped env, fresh
     auto-reset), actions sampled from the Gaussian policy;
  2. intrinsic reward r_i = GAIL(s_t), values of both critics, GAE per reward stream
     (extrinsic_strength * r_e with the extrinsic critic, gail_strength * r_i with the
     intrinsic critic) and the combined advantage A = A_e + A_i (ML-Agents' way of
     summing reward signals);
  3. num_epochs x num_minibatches Adam steps on the PPO loss, each followed by one
     behaviour-cloning step on the actor (its own Adam, rate decaying over bc_steps to bc_floor),
     each network's `update` (DyKAN: Algorithm 1; KAN: grid refit from the rollout's
     states; identity for MLPs) and one discriminator step on the same policy minibatch
     and a demo batch. `update`'s step counts optimiser steps, as ML-Agents counts the
     network updates Algorithm 1 runs after;
  4. the observation normaliser absorbs this rollout (so acting and learning within one
     iteration used the same statistics).
Metrics are sums and means the Python loop aggregates; nothing here touches the host.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Optional

import jax
import jax.numpy as jnp
import optax
from hiker_jax import _quiet_mjx  # noqa: F401  (before brax, which imports mujoco.mjx)
from brax.envs.base import Env, State
from flax import struct

from hiker_jax import configs
from hiker_jax.rl import bc, gae, gail, normalize, ppo, rollout
from hiker_jax.rl.actor_critic import ActorCritic


@struct.dataclass
class TrainState:
    params: dict  # {"actor", "log_std", "critic_e", "critic_i"}: what Adam trains
    net_state: dict  # {"actor", "critic_e", "critic_i"}: grid collections, changed by `update`
    opt_state: Any
    bc_opt_state: Any  # behaviour cloning's own Adam over params["actor"]
    disc_params: Any
    disc_opt_state: Any
    obs_stats: normalize.RunningStats
    env_state: State  # batched over worlds (B, ...)
    episode_return: jax.Array  # (B,) running extrinsic return of each world's episode
    env_steps: jax.Array  # () int32, environment steps (decisions) taken so far
    iteration: jax.Array  # () int32
    rng: jax.Array


@dataclasses.dataclass(frozen=True)
class Trainer:
    """config: TrainConfig; env: the unbatched Brax env; agent: ActorCritic. Frozen and
    hashable, so compiled programs can be cached per trainer."""

    config: Any
    env: Env
    agent: ActorCritic
    num_envs: int
    observation_size: int
    use_demos: bool

    @property
    def batched_env(self) -> Env:
        from brax.envs.wrappers.training import VmapWrapper

        return VmapWrapper(self.env)

    @property
    def discriminator(self) -> gail.Discriminator:
        return gail.Discriminator(hidden=tuple(self.config.gail_hidden))

    @property
    def optimizer(self) -> optax.GradientTransformation:
        """Adam with the gradient norm clipped per network (the actor with its log-std,
        each critic on its own): the critics' gradients scale with the returns (a success
        is worth 0.1 x 1000), and one global clip would let them shrink the actor's step."""
        def clipped_adam(learning_rate):
            return optax.chain(
                optax.clip_by_global_norm(self.config.max_grad_norm),
                optax.adam(learning_rate),
            )

        cfg = self.config
        actor_rate = cfg.learning_rate if cfg.actor_learning_rate is None else cfg.actor_learning_rate
        critic_rate = cfg.learning_rate
        if cfg.anneal_learning_rate:
            # one Adam step per minibatch of every epoch of every iteration up to total_env_steps
            updates = (configs.total_iterations(cfg, self.num_envs)
                       * cfg.num_epochs * cfg.num_minibatches)
            actor_rate = optax.linear_schedule(actor_rate, 0.0, updates)
            critic_rate = optax.linear_schedule(critic_rate, 0.0, updates)
        labels = {"actor": "actor", "log_std": "actor", "critic_e": "critic_e", "critic_i": "critic_i"}
        return optax.multi_transform(
            {"actor": clipped_adam(actor_rate), "critic_e": clipped_adam(critic_rate),
             "critic_i": clipped_adam(critic_rate)},
            lambda params: {key: jax.tree.map(lambda _: labels[key], value) for key, value in params.items()},
        )

    @property
    def bc_optimizer(self) -> optax.GradientTransformation:
        return bc.bc_optimizer(self.config.learning_rate, self.config.bc_strength)

    @property
    def disc_optimizer(self) -> optax.GradientTransformation:
        return optax.adam(self.config.gail_learning_rate)

    @property
    def steps_per_iteration(self) -> int:
        return self.num_envs * self.config.unroll_length

    # ----------------------------------------------------------------------------------
    def init(self, rng: jax.Array) -> TrainState:
        rng, net_rng, disc_rng, env_rng = jax.random.split(rng, 4)
        params, net_state = self.agent.init(net_rng, self.observation_size)
        disc_params = self.discriminator.init(disc_rng, jnp.zeros((1, self.observation_size)))
        env_state = self.batched_env.reset(jax.random.split(env_rng, self.num_envs))
        return TrainState(
            params=params,
            net_state=net_state,
            opt_state=self.optimizer.init(params),
            bc_opt_state=self.bc_optimizer.init(params["actor"]),
            disc_params=disc_params,
            disc_opt_state=self.disc_optimizer.init(disc_params),
            obs_stats=normalize.init(self.observation_size),
            env_state=env_state,
            episode_return=jnp.zeros((self.num_envs,), jnp.float32),
            env_steps=jnp.zeros((), jnp.int32),
            iteration=jnp.zeros((), jnp.int32),
            rng=rng,
        )

    def _normalize(self, stats, obs):
        return normalize.normalize(stats, obs, self.config.normalize_observations)

    # ----------------------------------------------------------------------------------
    def _bc_loss(self, actor_params, net_state, demo_x, demo_a):
        mean = self.agent.policy_mean({"actor": actor_params}, net_state, demo_x)
        return bc.bc_loss(mean, demo_a)

    def _ppo_loss(self, params, net_state, mb):
        cfg = self.config
        mean = self.agent.policy_mean(params, net_state, mb["x"])
        log_prob = ppo.gaussian_log_prob(mean, params["log_std"], mb["action"])
        policy_loss, aux = ppo.clipped_surrogate_loss(
            log_prob, mb["log_prob"], mb["advantage"], cfg.clip_epsilon
        )
        v_e, v_i = self.agent.values(params, net_state, mb["x"], mb["subtask"])
        value_clip = cfg.clip_epsilon if cfg.value_clip else None
        value_loss_e = ppo.value_loss(v_e, mb["value_e"], mb["target_e"], value_clip)
        value_loss_i = ppo.value_loss(v_i, mb["value_i"], mb["target_i"], value_clip)
        entropy = ppo.gaussian_entropy(params["log_std"])
        total = (
            policy_loss
            + cfg.value_cost * (value_loss_e + value_loss_i)
            - cfg.entropy_cost * entropy
        )
        aux = dict(
            aux,
            loss=total,
            policy_loss=policy_loss,
            value_loss_e=value_loss_e,
            value_loss_i=value_loss_i,
            entropy=entropy,
        )
        return total, aux

    def pretrain(self, ts: TrainState, demos: dict) -> tuple[TrainState, dict]:
        """config.bc_pretrain_steps supervised BC steps on the actor before any rollout
        (Adam at bc_pretrain_learning_rate, minibatches of the PPO minibatch size, each
        followed by the networks' `update`, as in training). The
        normaliser first absorbs the demonstration states so the actor learns on the
        inputs it will see. A KAN's refit sees an iteration's worth of demonstration states
        (steps_per_iteration, as its refits in training see a rollout), not the minibatch.
        Returns the state and {"bc_pretrain_loss": (steps,)}."""
        cfg = self.config
        bc_obs, bc_actions = _bc_keys(demos)
        demos = {"obs": demos[bc_obs], "actions": demos[bc_actions]}  # BC's own set, where given
        stats = normalize.update(ts.obs_stats, demos["obs"]) if cfg.normalize_observations else ts.obs_stats
        batch = self.steps_per_iteration // cfg.num_minibatches
        optimizer = optax.adam(cfg.bc_pretrain_learning_rate)
        n_demo = demos["obs"].shape[0]

        def step(carry, inputs):
            params, net_state, opt_state = carry
            key, i = inputs
            idx = jax.random.randint(key, (batch,), 0, n_demo)
            x = self._normalize(stats, demos["obs"][idx])
            a = jnp.clip(demos["actions"][idx], -1.0, 1.0)
            loss, grads = jax.value_and_grad(self._bc_loss)(params["actor"], net_state, x, a)
            updates, opt_state = optimizer.update(grads, opt_state)
            params = dict(params, actor=optax.apply_updates(params["actor"], updates))
            # (networks whose update ignores its input, DyKAN and MLPs, never compute this)
            # (fold_in: the minibatches' draws stay those of runs before this refit sample)
            refit_x = self._normalize(stats, demos["obs"][jax.random.randint(
                jax.random.fold_in(key, 1), (self.steps_per_iteration,), 0, n_demo)])
            params, net_state = self.agent.update_state(params, net_state, i, refit_x)
            return (params, net_state, opt_state), loss

        rng, key = jax.random.split(ts.rng)
        steps = cfg.bc_pretrain_steps
        (params, net_state, _), losses = jax.lax.scan(
            step, (ts.params, ts.net_state, optimizer.init(ts.params["actor"])),
            (jax.random.split(key, steps), jnp.arange(1, steps + 1)))
        return ts.replace(params=params, net_state=net_state, obs_stats=stats, rng=rng), {
            "bc_pretrain_loss": losses}

    def iteration(self, ts: TrainState, demos: Optional[dict]) -> tuple[TrainState, dict]:
        """demos: {"obs": (N, D), "actions": (N, A)} or None (then no GAIL and no BC), and
        optionally {"bc_obs": (M, D), "bc_actions": (M, A)}: behaviour cloning's own set
        (config.bc_demos), GAIL keeping obs."""
        cfg, agent = self.config, self.agent
        bc_obs, bc_actions = _bc_keys(demos)
        rng, rollout_rng, epoch_rng = jax.random.split(ts.rng, 3)
        stats = ts.obs_stats

        def policy(obs, key):
            mean = agent.policy_mean(ts.params, ts.net_state, self._normalize(stats, obs))
            action = ppo.sample_action(key, mean, ts.params["log_std"])
            return action, ppo.gaussian_log_prob(mean, ts.params["log_std"], action)

        env_state, episode_return, tr = rollout.rollout(
            self.batched_env, policy, ts.env_state, ts.episode_return, rollout_rng, cfg.unroll_length
        )
        T, B = tr.reward.shape
        flat = lambda a: a.reshape((T * B,) + a.shape[2:])  # noqa: E731
        x = self._normalize(stats, flat(tr.obs))
        subtask = flat(tr.subtask)
        # Values of every visited state and of the states after the last step, in one pass.
        v_e, v_i = agent.values(
            ts.params, ts.net_state,
            jnp.concatenate([x, self._normalize(stats, env_state.obs)]),
            jnp.concatenate([subtask, env_state.info["subtask"].astype(jnp.int32)]),
        )
        (v_e, boot_e), (v_i, boot_i) = (v_e[: T * B], v_e[T * B:]), (v_i[: T * B], v_i[T * B:])
        if self.use_demos:
            r_i = gail.gail_reward(self.discriminator.apply(ts.disc_params, x)).reshape(T, B)
        else:
            r_i = jnp.zeros((T, B))
        adv_e, target_e = gae.compute_gae(
            cfg.extrinsic_strength * tr.reward, v_e.reshape(T, B), boot_e,
            tr.termination, tr.truncation, cfg.gamma, cfg.gae_lambda,
        )
        adv_i, target_i = gae.compute_gae(
            cfg.gail_strength * r_i, v_i.reshape(T, B), boot_i,
            tr.termination, tr.truncation, cfg.gamma, cfg.gae_lambda,
        )
        advantage = flat(adv_e + adv_i)
        if cfg.normalize_advantage:
            advantage = ppo.normalize_advantages(advantage)
        batch = {
            "x": x, "action": flat(tr.action), "log_prob": flat(tr.log_prob),
            "advantage": advantage, "subtask": subtask,
            "value_e": v_e, "value_i": v_i, "target_e": flat(target_e), "target_i": flat(target_i),
        }
        bc_decay = bc.bc_decay(ts.env_steps, cfg.bc_steps, cfg.bc_floor) if cfg.bc_strength > 0 else jnp.zeros(())
        # 0 during the critic warm-up: the actor's gradients (and BC steps) are zeroed and
        # its optimiser states held, so its parameters do not move and its Adam starts
        # afresh after the warm-up (an Adam whose step count ran on with zero gradients
        # takes its first real steps without bias correction: up to ~6x the rate)
        train_actor = (ts.iteration >= cfg.critic_warmup_iterations).astype(jnp.float32)

        def hold_unless_training(new, old):
            return jax.tree.map(lambda n, o: jnp.where(train_actor > 0, n, o), new, old)
        num_mb = cfg.num_minibatches
        mb_size = (T * B) // num_mb
        updates_per_iteration = cfg.num_epochs * num_mb

        def minibatch_step(carry, inputs):
            params, net_state, opt_state, bc_opt_state, disc_params, disc_opt_state = carry
            mb, demo_idx, bc_idx, disc_key, update_step = inputs
            grads, aux = jax.grad(self._ppo_loss, has_aux=True)(params, net_state, mb)
            aux["grad_norm"] = optax.tree.norm(grads)
            if cfg.critic_warmup_iterations > 0:
                grads = dict(grads, **{k: jax.tree.map(lambda g: train_actor * g, grads[k])
                                       for k in ("actor", "log_std")})
            updates, new_opt_state = self.optimizer.update(grads, opt_state, params)
            if cfg.critic_warmup_iterations > 0:  # multi_transform: one state per label (actor + log std share one)
                inner = dict(new_opt_state.inner_states)
                inner["actor"] = hold_unless_training(inner["actor"], opt_state.inner_states["actor"])
                new_opt_state = new_opt_state._replace(inner_states=inner)
            opt_state = new_opt_state
            params = optax.apply_updates(params, updates)
            if self.use_demos:
                demo_x = self._normalize(stats, demos["obs"][demo_idx])
                bc_x = self._normalize(stats, demos[bc_obs][bc_idx]) if bc_obs != "obs" else demo_x
                bc_a = jnp.clip(demos[bc_actions][bc_idx], -1.0, 1.0)
                bc_value, bc_grads = jax.value_and_grad(self._bc_loss)(
                    params["actor"], net_state, bc_x, bc_a
                )
                if cfg.critic_warmup_iterations > 0:
                    bc_grads = jax.tree.map(lambda g: train_actor * g, bc_grads)
                bc_updates, new_bc_state = self.bc_optimizer.update(bc_grads, bc_opt_state)
                bc_opt_state = (hold_unless_training(new_bc_state, bc_opt_state)
                                if cfg.critic_warmup_iterations > 0 else new_bc_state)
                bc_updates = jax.tree.map(lambda u: bc_decay * u, bc_updates)
                params = dict(params, actor=optax.apply_updates(params["actor"], bc_updates))
                aux["bc_loss"] = bc_value
            # Grid update after the network update (KAN refits read the rollout's states).
            params, net_state = agent.update_state(params, net_state, update_step, x)
            if self.use_demos:
                disc_grads, disc_aux = jax.grad(gail.discriminator_loss, has_aux=True)(
                    disc_params, self.discriminator, demo_x, mb["x"], disc_key,
                    cfg.gail_gradient_penalty,
                )
                disc_updates, disc_opt_state = self.disc_optimizer.update(
                    disc_grads, disc_opt_state, disc_params
                )
                disc_params = optax.apply_updates(disc_params, disc_updates)
                aux.update(disc_aux)
            return (params, net_state, opt_state, bc_opt_state, disc_params, disc_opt_state), aux

        def epoch(carry, inputs):
            key, epoch_index = inputs
            perm_key, demo_key, disc_key = jax.random.split(key, 3)
            perm = jax.random.permutation(perm_key, T * B)
            mbs = jax.tree.map(lambda a: a[perm].reshape((num_mb, mb_size) + a.shape[1:]), batch)
            n_demo = demos["obs"].shape[0] if self.use_demos else 1
            demo_idx = jax.random.randint(demo_key, (num_mb, mb_size), 0, n_demo)
            bc_idx = (demo_idx if bc_obs == "obs" else jax.random.randint(
                jax.random.fold_in(demo_key, 1), (num_mb, mb_size), 0, demos[bc_obs].shape[0]))
            disc_keys = jax.random.split(disc_key, num_mb)
            # 1-based count of optimiser steps over the whole run
            steps = ts.iteration * updates_per_iteration + epoch_index * num_mb + jnp.arange(1, num_mb + 1)
            return jax.lax.scan(minibatch_step, carry, (mbs, demo_idx, bc_idx, disc_keys, steps))

        carry = (ts.params, ts.net_state, ts.opt_state, ts.bc_opt_state, ts.disc_params, ts.disc_opt_state)
        carry, aux = jax.lax.scan(
            epoch, carry, (jax.random.split(epoch_rng, cfg.num_epochs), jnp.arange(cfg.num_epochs))
        )
        params, net_state, opt_state, bc_opt_state, disc_params, disc_opt_state = carry

        env_steps = ts.env_steps + T * B
        if cfg.normalize_observations and not cfg.freeze_obs_stats:
            obs_stats = normalize.update(stats, flat(tr.obs))
            if cfg.critic_warmup_iterations > 0:  # the actor's inputs stay as its start saw them
                obs_stats = hold_unless_training(obs_stats, stats)
        else:
            obs_stats = stats

        # Per-subtask episode statistics of the episodes that ended in this rollout.
        ended = jnp.maximum(tr.termination, tr.truncation)
        onehot = jax.nn.one_hot(agent.head_index(tr.subtask), len(agent.subtasks)) * ended[..., None]
        metrics = {key: jnp.mean(value) for key, value in aux.items()}
        metrics.update(
            reward_extrinsic=jnp.mean(tr.reward),
            reward_intrinsic=jnp.mean(r_i),
            bc_decay=bc_decay,
            log_std=jnp.mean(params["log_std"]),
            episodes=jnp.sum(onehot, axis=(0, 1)),
            episode_return_sum=jnp.sum(onehot * tr.episode_return[..., None], axis=(0, 1)),
            success_sum=jnp.sum(onehot * tr.success[..., None], axis=(0, 1)),
            **agent.stats(params, net_state),
        )
        new_state = TrainState(
            params=params, net_state=net_state, opt_state=opt_state, bc_opt_state=bc_opt_state,
            disc_params=disc_params, disc_opt_state=disc_opt_state, obs_stats=obs_stats,
            env_state=env_state, episode_return=episode_return, env_steps=env_steps,
            iteration=ts.iteration + 1, rng=rng,
        )
        return new_state, metrics


def _bc_keys(demos: Optional[dict]) -> tuple[str, str]:
    """The demos' keys behaviour cloning reads: bc_obs / bc_actions where given, else GAIL's."""
    return ("bc_obs", "bc_actions") if demos is not None and "bc_obs" in demos else ("obs", "actions")


def make_trainer(config, base_env: Env, agent: ActorCritic, num_envs: int, use_demos: bool) -> Trainer:
    """Bind the config, an unbatched Brax env (run as `num_envs` vmapped worlds) and the agent.
    The trainer keeps the config's program part (configs.program_part): configs that differ
    only in when the host logs, checkpoints or stops give equal trainers, one compile."""
    obs_size = base_env.observation_size
    if not isinstance(obs_size, int):
        raise TypeError(f"observation_size must be an int, got {obs_size!r}")
    return Trainer(
        config=configs.program_part(config),
        env=base_env,
        agent=agent,
        num_envs=num_envs,
        observation_size=obs_size,
        use_demos=use_demos,
    )
