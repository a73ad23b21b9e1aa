"""GymnaxMonitor: a gymnax-style JAX environment whose reward is the monitor's.

The environment is written here (gymnax's API: ``step_env``/``reset_env`` and an
auto-resetting ``step``; a second one with ``step``/``reset`` only): a point on a line,
pushed by the action, done when it leaves [-1, 1] or after a horizon. The wrapped
environment runs under ``jit`` + ``vmap`` + ``lax.scan``; its rewards must be the ones
the reference semantics gives on the recorded signals, restarted at every episode end.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

from movemo.lang.loader import loads_model  # noqa: E402
from movemo.monitor import compile_model  # noqa: E402
from movemo.monitor.jaxgen import GymnaxMonitor, GymnaxMonitorState  # noqa: E402
from movemo.semantics import Interpreter  # noqa: E402

MODEL = """
movemo: 1
name: line
dt: 0.5
signals: {pos: [-2, 2], push: [-1, 1]}
variables: {n: {type: int, init: 0}}
clocks: [c]
automata:
  Zone:
    initial: centre
    locations:
      centre: {reward: 1 - abs(pos)}
      edge: {reward: -0.5 - 0.1 * c}
    edges:
      - {from: centre, to: edge, when: "abs(pos) > 0.6", do: ["c = 0", "n = n + 1"]}
      - {from: edge, to: centre, when: "abs(pos) <= 0.6"}
  Effort:
    initial: calm
    locations: {calm: {reward: -0.01 * push * push}}
reward: {weights: {Zone: 1, Effort: 2}}
"""


class LineState(NamedTuple):
    pos: jax.Array
    t: jax.Array


class LineEnv:
    """gymnax's Environment API in miniature: ``step`` resets itself when done."""

    horizon = 12

    @property
    def default_params(self):
        return {"gain": 0.25}

    def reset_env(self, key, params):
        pos = jax.random.uniform(key, (), minval=-0.3, maxval=0.3)
        return jnp.array([pos]), LineState(pos, jnp.int32(0))

    def step_env(self, key, state, action, params):
        pos = state.pos + params["gain"] * action + 0.05 * jax.random.normal(key, ())
        new = LineState(jnp.clip(pos, -2.0, 2.0), state.t + 1)
        done = (jnp.abs(new.pos) > 1.0) | (new.t >= self.horizon)
        return jnp.array([new.pos]), new, -jnp.abs(new.pos), done, {"t": new.t}

    def reset(self, key, params=None):
        return self.reset_env(key, self.default_params if params is None else params)

    def step(self, key, state, action, params=None):
        params = self.default_params if params is None else params
        key, key_reset = jax.random.split(key)
        obs_st, state_st, reward, done, info = self.step_env(key, state, action, params)
        obs_re, state_re = self.reset_env(key_reset, params)
        state = jax.tree.map(lambda x, y: jax.lax.select(done, x, y), state_re, state_st)
        return jax.lax.select(done, obs_re, obs_st), state, reward, done, info


class PlainLineEnv:
    """Only ``step``/``reset`` (no gymnax internals): the wrapper steps it as it is."""

    def __init__(self):
        self.inner = LineEnv()

    def reset(self, key, params=None):
        return self.inner.reset(key, params)

    def step(self, key, state, action, params=None):
        return self.inner.step(key, state, action, params)


def run(env, n_envs: int, n_steps: int, seed: int = 0):
    model = loads_model(MODEL, "line.yaml")
    mon = compile_model(model, backend="jax")

    def signals_of(obs, state, action, params):
        return mon.signals({"pos": state.pos, "push": action})

    wrapped = GymnaxMonitor(env, mon, signals_of)
    keys = jax.random.split(jax.random.PRNGKey(seed), n_envs)
    actions = jax.random.uniform(jax.random.PRNGKey(seed + 1), (n_steps, n_envs), minval=-1, maxval=1)

    def episode(key, acts):
        _obs, state = wrapped.reset(key)

        def body(carry, a):
            key, state = carry
            key, sub = jax.random.split(key)
            before = state.env
            _obs, state, reward, done, info = wrapped.step(sub, state, a, None)
            return (key, state), (reward, done, info["env_reward"], info["movemo"]["rewards"],
                                  info["movemo"]["error"], before.pos, state.env.pos, a)
        return jax.lax.scan(body, (key, state), acts)

    (_, final), out = jax.jit(jax.vmap(episode, in_axes=(0, 1), out_axes=(0, 1)))(keys, actions)
    return model, mon, wrapped, final, [np.asarray(x) for x in out]


def replay(model, pos_after, actions, done, n_envs, n_steps):
    """The reference's combined rewards on the signals each step saw, reset after each end."""
    want = np.zeros((n_steps, n_envs))
    for i in range(n_envs):
        ref = Interpreter(model)
        for k in range(n_steps):
            want[k, i] = ref.step({"pos": float(pos_after[k, i]), "push": float(actions[k, i])}).rewards["reward"]
            if done[k, i]:
                ref.reset()
    return want


def test_the_reward_is_the_monitors_and_the_monitor_restarts_with_the_episode():
    n_envs, n_steps = 4, 40
    model, _mon, wrapped, final, out = run(LineEnv(), n_envs, n_steps)
    reward, done, env_reward, mon_rewards, error, _, _, actions = out
    assert done.any() and not done.all()
    assert not error.any()
    # step_env's state (before the reset) is what the signals describe: replay the pushes
    pos = replay_positions(wrapped, n_envs, n_steps)
    want = replay(model, pos, actions, done, n_envs, n_steps)
    assert np.array_equal(reward.view(np.int64), want.view(np.int64))
    assert np.array_equal(mon_rewards[..., -1], reward)
    assert not np.array_equal(reward, env_reward)  # the environment's own reward is replaced
    assert isinstance(final, GymnaxMonitorState)
    assert np.asarray(final.monitor.k).max() <= LineEnv.horizon  # restarted at each episode end


def replay_positions(wrapped, n_envs, n_steps):
    """The pre-reset positions of each step, recomputed by stepping step_env with the same keys."""
    env = wrapped.env
    keys = jax.random.split(jax.random.PRNGKey(0), n_envs)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (n_steps, n_envs), minval=-1, maxval=1)

    def episode(key, acts):
        _, state = env.reset(key)

        def body(carry, a):
            key, state = carry
            key, sub = jax.random.split(key)
            k_step, k_reset = jax.random.split(sub)
            _, st, _, done, _ = env.step_env(k_step, state, a, env.default_params)
            _, re = env.reset_env(k_reset, env.default_params)
            nxt = jax.tree.map(lambda x, y: jax.lax.select(done, x, y), re, st)
            return (key, nxt), st.pos
        return jax.lax.scan(body, (key, state), acts)[1]

    return np.asarray(jax.jit(jax.vmap(episode, in_axes=(0, 1), out_axes=1))(keys, actions))


def test_an_environment_without_step_env_is_stepped_as_it_is():
    n_envs, n_steps = 3, 30
    model, _mon, wrapped, _final, out = run(PlainLineEnv(), n_envs, n_steps)
    reward, done, _, _, error, _, pos_after, actions = out
    assert not wrapped._auto and done.any() and not error.any()
    # env.step returns the reset state when done: those are the signals the monitor saw
    want = replay(model, pos_after, actions, done, n_envs, n_steps)
    assert np.array_equal(reward.view(np.int64), want.view(np.int64))


def test_attributes_come_from_the_environment():
    mon = compile_model(loads_model(MODEL, "line.yaml"), backend="jax")
    wrapped = GymnaxMonitor(LineEnv(), mon, lambda *a: jnp.zeros(2))
    assert wrapped.default_params == {"gain": 0.25} and wrapped.horizon == 12
    with pytest.raises(AttributeError):
        _ = wrapped.no_such_attribute
