"""SAC building blocks against independent references: torch Adam, densities, init, buffer."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import norm

from mjxgrasp.agent import (
    NetworkConfig,
    SACConfig,
    Transition,
    actor_apply,
    adam_init,
    adam_update,
    buffer_add,
    buffer_init,
    buffer_sample,
    critic_apply,
    init_actor,
    init_critic,
    learner_init,
    sgd_step,
)
from mjxgrasp.agent.distributions import sample_tanh_gaussian, tanh_gaussian_log_prob


def torch_adam_numpy(p, grads, lr, b1=0.9, b2=0.999, eps=1e-8):
    """torch.optim.Adam (amsgrad off, no weight decay) in float64, from its documented algorithm."""
    p = p.astype(np.float64)
    m = np.zeros_like(p)
    v = np.zeros_like(p)
    out = []
    for t, g in enumerate(grads, start=1):
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        m_hat = m / (1 - b1**t)
        v_hat = v / (1 - b2**t)
        p = p - lr * m_hat / (np.sqrt(v_hat) + eps)
        out.append(p.copy())
    return out


def test_adam_matches_torch_formula():
    rng = np.random.default_rng(0)
    p0 = rng.normal(size=(5, 3)).astype(np.float32)
    grads = [rng.normal(size=(5, 3)) * 10.0 ** rng.uniform(-6, 1) for _ in range(25)]
    ref = torch_adam_numpy(p0, grads, lr=1e-2, b1=0.8, b2=0.99, eps=1e-6)
    params = {"w": jnp.asarray(p0)}
    state = adam_init(params)
    for t, g in enumerate(grads):
        params, state = adam_update(
            {"w": jnp.asarray(g, jnp.float32)}, state, params, 1e-2, b1=0.8, b2=0.99, eps=1e-6
        )
        np.testing.assert_allclose(np.asarray(params["w"]), ref[t], rtol=1e-5, atol=1e-6)
    assert int(state.count) == 25


def test_adam_first_step_is_lr_times_sign():
    g = jnp.array([3.0, -0.5, 1e-2])
    p, _ = adam_update(g, adam_init(jnp.zeros(3)), jnp.zeros(3), 1e-4)
    np.testing.assert_allclose(np.asarray(p), -1e-4 * np.sign(np.asarray(g)), rtol=1e-5)


def test_tanh_gaussian_density_matches_numerical_derivative_of_cdf():
    mean, log_std = 0.4, np.log(0.7)
    a = np.linspace(-0.999, 0.999, 401)
    u = np.arctanh(a)
    ours = np.exp(
        np.asarray(tanh_gaussian_log_prob(jnp.asarray(u)[:, None], mean, jnp.float32(log_std)))
    )
    # P(A <= a) = Phi((atanh(a) - mean) / std); its central difference is the density of A.
    h = 1e-5

    def cdf(x):
        return norm.cdf((np.arctanh(x) - mean) / np.exp(log_std))

    numeric = (cdf(a + h) - cdf(a - h)) / (2 * h)
    np.testing.assert_allclose(ours, numeric, rtol=2e-3, atol=1e-5)


def test_tanh_gaussian_monte_carlo_histogram_and_sum_over_dims():
    key = jax.random.PRNGKey(3)
    mean = jnp.array([[-0.3, 1.2]])
    log_std = jnp.array([[0.1, -0.6]])
    a, logp = sample_tanh_gaussian(key, jnp.broadcast_to(mean, (400_000, 2)), log_std)
    a = np.asarray(a, np.float64)
    # 2-D density = product of the two 1-D densities: check log pi of a sample by parts.
    u = np.arctanh(np.clip(a[:10], -1 + 1e-7, 1 - 1e-7))
    parts = [
        norm.logpdf(u[:, i], float(mean[0, i]), np.exp(float(log_std[0, i])))
        - np.log(1 - np.tanh(u[:, i]) ** 2)
        for i in range(2)
    ]
    np.testing.assert_allclose(np.asarray(logp[:10]), parts[0] + parts[1], rtol=1e-3, atol=1e-3)
    # Histogram of the first action dimension against the density integrated over each bin.
    edges = np.linspace(-0.95, 0.95, 20)
    hist, _ = np.histogram(a[:, 0], bins=edges)
    m0 = float(mean[0, 0])
    fine = np.linspace(-0.95, 0.95, 19 * 200 + 1)
    dens = np.exp(
        np.asarray(
            tanh_gaussian_log_prob(jnp.asarray(np.arctanh(fine))[:, None], m0, log_std[0, 0])
        )
    )
    prob = [
        np.trapezoid(dens[i * 200 : (i + 1) * 200 + 1], fine[i * 200 : (i + 1) * 200 + 1])
        for i in range(19)
    ]
    np.testing.assert_allclose(hist / a.shape[0], prob, atol=2.5e-3)


def test_tanh_gaussian_log_prob_stable_when_saturated():
    u = jnp.array([[30.0], [-30.0]])
    logp = tanh_gaussian_log_prob(u, jnp.zeros((2, 1)), jnp.zeros((2, 1)))
    # log N(30; 0, 1) - log(1 - tanh(30)^2), the latter = -(2*30 - 2 log 2) asymptotically.
    expected = norm.logpdf(30.0) + 2 * 30.0 - 2 * np.log(2.0)
    np.testing.assert_allclose(np.asarray(logp), [expected, expected], rtol=1e-5)


def test_init_is_torch_uniform_and_shapes():
    cfg = NetworkConfig(obs_size=70, act_size=9)
    actor = init_actor(jax.random.PRNGKey(0), cfg)
    critic = init_critic(jax.random.PRNGKey(1), cfg)
    assert [layer["w"].shape for layer in actor["trunk"]] == [(70, 256), (256, 256)]
    assert actor["head"]["w"].shape == (256, 18)
    assert [layer["w"].shape for layer in critic["layers"]] == [
        (2, 79, 256),
        (2, 256, 256),
        (2, 256, 1),
    ]
    for w, fan_in in [(actor["trunk"][0]["w"], 70), (critic["layers"][1]["w"], 256)]:
        bound = 1 / np.sqrt(fan_in)
        w = np.asarray(w)
        assert np.abs(w).max() <= bound and np.abs(w).max() > 0.99 * bound
        np.testing.assert_allclose(w.std(), bound / np.sqrt(3), rtol=0.02)
    # The two critics are independently initialised.
    w1 = np.asarray(critic["layers"][1]["w"])
    assert abs(np.corrcoef(w1[0].ravel(), w1[1].ravel())[0, 1]) < 0.01


def test_networks_match_plain_numpy_mlps():
    cfg = NetworkConfig(obs_size=5, act_size=3, hidden=(16, 8))
    actor = init_actor(jax.random.PRNGKey(0), cfg)
    critic = init_critic(jax.random.PRNGKey(1), cfg)
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(7, 5)).astype(np.float32)
    act = rng.uniform(-1, 1, size=(7, 3)).astype(np.float32)

    def mlp(x, layers):
        for i, (w, b) in enumerate(layers):
            x = x @ w + b
            if i < len(layers) - 1:
                x = np.maximum(x, 0)
        return x

    np_actor = [(np.asarray(x["w"]), np.asarray(x["b"])) for x in [*actor["trunk"], actor["head"]]]
    out = mlp(obs.astype(np.float64), np_actor)
    mean, log_std = actor_apply(actor, jnp.asarray(obs))
    np.testing.assert_allclose(np.asarray(mean), out[:, :3], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(log_std), out[:, 3:], rtol=1e-5, atol=1e-5)
    q = np.asarray(critic_apply(critic, jnp.asarray(obs), jnp.asarray(act)))
    assert q.shape == (2, 7)
    for k in range(2):
        layers = [(np.asarray(x["w"][k]), np.asarray(x["b"][k])) for x in critic["layers"]]
        ref = mlp(np.concatenate([obs, act], 1).astype(np.float64), layers)[:, 0]
        np.testing.assert_allclose(q[k], ref, rtol=1e-5, atol=1e-5)


def _batch(key, n=64, obs=4, act=2):
    k1, k2, k3, k4 = jax.random.split(key, 4)
    return Transition(
        obs=jax.random.normal(k1, (n, obs)),
        action=jax.random.uniform(k2, (n, act), minval=-1, maxval=1),
        reward=jax.random.normal(k3, (n,)),
        next_obs=jax.random.normal(k4, (n, obs)),
        done=(jax.random.uniform(k4, (n,)) < 0.2).astype(jnp.float32),
    )


def test_sgd_step_polyak_and_fixed_alpha():
    cfg = SACConfig(hidden=(32, 32), tau=0.25)
    state = learner_init(jax.random.PRNGKey(0), 4, 2, cfg)
    step = jax.jit(lambda s, b, k: sgd_step(s, b, k, cfg))
    new, metrics = step(state, _batch(jax.random.PRNGKey(1)), jax.random.PRNGKey(2))
    for t_old, t_new, c_new in zip(
        jax.tree.leaves(state.target_critic),
        jax.tree.leaves(new.target_critic),
        jax.tree.leaves(new.critic),
        strict=True,
    ):
        np.testing.assert_allclose(t_new, 0.75 * t_old + 0.25 * c_new, rtol=1e-6, atol=1e-7)
    assert float(jnp.exp(new.log_alpha)) == pytest.approx(0.01)
    assert float(metrics["ent_coef"]) == pytest.approx(0.01)
    assert int(new.num_updates) == 1 and int(new.actor_opt.count) == 1
    assert not np.allclose(new.actor["trunk"][0]["w"], state.actor["trunk"][0]["w"])


def test_critic_loss_decreases_on_fixed_batch_and_alpha_moves_toward_target_entropy():
    cfg = SACConfig(
        hidden=(32, 32), learning_rate=1e-3, gamma=0.0, ent_coef="auto", target_entropy=50.0
    )
    state = learner_init(jax.random.PRNGKey(0), 4, 2, cfg)
    batch = _batch(jax.random.PRNGKey(1))
    step = jax.jit(lambda s, k: sgd_step(s, batch, k, cfg))
    losses = []
    for k in jax.random.split(jax.random.PRNGKey(2), 300):
        state, m = step(state, k)
        losses.append(float(m["critic_loss"]))
    # gamma = 0: the target is the batch's reward, which the critics can fit exactly.
    assert np.mean(losses[-10:]) < 0.3 * np.mean(losses[:10])
    # Target entropy 50 is far above what the policy has: alpha must grow from 1.
    assert float(jnp.exp(state.log_alpha)) > 1.05


def test_buffer_writes_only_valid_rows_in_order_and_wraps():
    buf = buffer_init(5, 1, 1)

    def tr(vals):
        v = jnp.asarray(vals, jnp.float32)
        return Transition(v[:, None], v[:, None], v, v[:, None], jnp.zeros_like(v))

    buf = buffer_add(buf, tr([1, 2, np.nan, 4]), jnp.array([True, True, False, True]))
    assert int(buf.size) == 3 and int(buf.insert) == 3
    np.testing.assert_array_equal(np.asarray(buf.data.reward)[:3], [1, 2, 4])
    buf = buffer_add(buf, tr([5, 6, 7]), jnp.array([True, True, True]))
    assert int(buf.size) == 5 and int(buf.insert) == 1
    np.testing.assert_array_equal(np.asarray(buf.data.reward), [7, 2, 4, 5, 6])
    sample = buffer_sample(buf, jax.random.PRNGKey(0), 1000)
    assert set(np.asarray(sample.reward).tolist()) == {2.0, 4.0, 5.0, 6.0, 7.0}
    with pytest.raises(ValueError, match="capacity"):
        buffer_init(0, 1, 1)


def test_config_errors_name_the_argument():
    with pytest.raises(ValueError, match="ent_coef"):
        SACConfig(ent_coef="automatic")
    with pytest.raises(ValueError, match="tau"):
        SACConfig(tau=0.0)
    with pytest.raises(ValueError, match="batch_size"):
        SACConfig(batch_size=0)
    with pytest.raises(ValueError, match="obs_size"):
        NetworkConfig(obs_size=0, act_size=2)
