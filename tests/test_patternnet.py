"""Tests of baselines.patternnet.PatternNet (MATLAB patternnet equivalent)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import parametrize_with_checks

import baselines.patternnet_network as pn_net
import baselines.patternnet_training as pn_train
from baselines.patternnet import PatternNet
from baselines.patternnet_network import _lm_step, _Net
from fdi.exceptions import ParameterError, ShapeError


@pytest.fixture
def seed() -> int:
    return 0


def _blobs(n: int = 300, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.RandomState(seed)
    X = rng.randn(n, 5)
    y = (X[:, 0] + X[:, 1] > 0).astype(int) + 2 * (X[:, 2] > 0)
    return X, y


def _windows(n: int = 120, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.RandomState(seed)
    y = rng.randint(0, 3, size=n)
    X = rng.randn(n, 40, 7) * 0.3
    X[:, :, 0] += y[:, None]  # class shifts channel 0
    X[:, :, 2] += np.sin(np.arange(40))[None, :] * (y[:, None] == 2)
    return X, y


# --------------------------------------------------------------------- sklearn contract
# All checks run on 2-D input, which PatternNet takes as is; nothing is skipped.
@parametrize_with_checks(
    [
        PatternNet(trainer="trainlm", epochs=30, random_state=0),
        PatternNet(trainer="trainscg", epochs=100, random_state=0),
        # n_threads=1: torch's intra-op threads only cost time on a network this small.
        PatternNet(trainer="adam", epochs=60, learning_rate=0.05, n_threads=1, random_state=0),
    ]
)
def test_sklearn_compatible(estimator, check):
    check(estimator)


# --------------------------------------------------------------------- known answers
def test_trainlm_linearly_separable_reaches_full_accuracy(seed):
    rng = np.random.RandomState(seed)
    X = np.vstack([rng.randn(50, 2) + 3.0, rng.randn(50, 2) - 3.0])
    y = np.repeat([0, 1], 50)
    m = PatternNet(random_state=seed).fit(X, y)
    assert (m.predict(X) == y).mean() == 1.0


def test_trainlm_xor_converges_within_bound():
    X = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=float)
    y = np.array([0, 1, 1, 0])

    def run(hidden: int, s: int) -> PatternNet:
        # divide=(1, 0, 0): all four points train (MATLAB divideFcn = ''), no early stopping.
        return PatternNet(hidden=hidden, divide=(1, 0, 0), goal=1e-4, random_state=s).fit(X, y)

    # Observed: hidden=2, seed 0 reaches the MSE goal 1e-4 in 6 epochs.  LM converges
    # quadratically near a solution, so a bound of 20 epochs (3x the observation) only
    # fails if the method degrades to gradient-descent speed.
    m = run(2, 0)
    assert m.stop_reason_ == "goal"
    assert m.n_epochs_ < 20
    assert (m.predict(X) == y).all()
    # hidden=4, seeds 0..19: observed 19/20 reach the goal, each within 10 epochs (one
    # stops on min_grad in a flat region).  The 2-2 XOR net has known local minima, so
    # the wider net is the fair test of "converges".
    runs = [run(4, s) for s in range(20)]
    ok = [r for r in runs if r.stop_reason_ == "goal"]
    assert len(ok) >= 18
    assert max(r.n_epochs_ for r in ok) < 20
    assert all((r.predict(X) == y).all() for r in ok)


def test_mapminmax_matches_matlab_formula():
    rng = np.random.RandomState(1)
    X = rng.randn(80, 4) * [1, 10, 100, 0.1] + [0, 5, -3, 2]
    X[:, 3] = 7.0  # a constant feature: removeconstantrows drops it
    y = (X[:, 0] > 0).astype(int)
    m = PatternNet(epochs=2, divide=(1, 0, 0), random_state=0).fit(X, y)
    np.testing.assert_array_equal(m.keep_, [0, 1, 2])
    xmin, xmax = X[:, :3].min(0), X[:, :3].max(0)
    # MATLAB: y = (ymax - ymin) * (x - xmin) / (xmax - xmin) + ymin, ymin=-1, ymax=1
    expected = 2.0 * (X[:, :3] - xmin) / (xmax - xmin) - 1.0
    np.testing.assert_allclose(m._mapminmax(X), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m._mapminmax(X).min(0), -1.0, atol=1e-12)
    np.testing.assert_allclose(m._mapminmax(X).max(0), 1.0, atol=1e-12)


def test_jacobian_matches_finite_differences():
    rng = np.random.RandomState(2)
    net = _Net(3, 4, 3)
    w = rng.randn(net.n_params)
    X, T = rng.randn(6, 3), np.eye(3)[rng.randint(0, 3, 6)]
    _, J = net.residuals_jacobian(w, X, T)
    eps = 1e-6
    Jn = np.empty_like(J)
    for i in range(net.n_params):
        d = np.zeros_like(w)
        d[i] = eps
        ep, _ = net.residuals_jacobian(w + d, X, T)
        em, _ = net.residuals_jacobian(w - d, X, T)
        Jn[:, i] = (ep - em) / (2 * eps)
    np.testing.assert_allclose(J, Jn, atol=1e-8)
    _, g = net.ce_grad(w, X, T)
    gn = np.array(
        [
            (
                net.ce(w + eps * np.eye(net.n_params)[i], X, T)
                - net.ce(w - eps * np.eye(net.n_params)[i], X, T)
            )
            / (2 * eps)
            for i in range(net.n_params)
        ]
    )
    np.testing.assert_allclose(g, gn, atol=1e-8)


@pytest.mark.parametrize(
    ("n", "d", "h", "k"),
    # block size 256: one partial block, exact blocks, a partial last block; h=1, k=2 edges
    [(7, 3, 4, 3), (512, 5, 10, 4), (601, 2, 6, 5), (300, 1, 1, 2)],
)
def test_gauss_newton_matches_explicit_jacobian(n, d, h, k):
    # Oracle: J^T J and J^T e from the explicit (nK, P) Jacobian, itself checked against
    # finite differences above.
    rng = np.random.RandomState(n + d + h + k)
    net = _Net(d, h, k)
    w = rng.randn(net.n_params)
    X, T = rng.randn(n, d), np.eye(k)[rng.randint(0, k, n)]
    e, J = net.residuals_jacobian(w, X, T)
    jj, je = net.gauss_newton(w, X, T)
    np.testing.assert_allclose(jj, J.T @ J, rtol=0, atol=1e-12 * np.abs(J.T @ J).max())
    np.testing.assert_allclose(je, J.T @ e, rtol=0, atol=1e-12 * np.abs(J.T @ e).max())
    np.testing.assert_array_equal(jj, jj.T)  # exactly symmetric, for the Cholesky step
    jn, en = net.gauss_newton(w, X, T, engine="numpy")
    np.testing.assert_array_equal(jn, J.T @ J)
    np.testing.assert_array_equal(en, J.T @ e)
    with pytest.raises(ParameterError, match="engine must be 'auto', 'numba' or 'numpy'"):
        net.gauss_newton(w, X, T, engine="cuda")


def test_forward_t_is_forward_transposed():
    rng = np.random.RandomState(4)
    net = _Net(3, 5, 4)
    w, X = rng.randn(net.n_params) * 3, rng.randn(50, 3)
    a, y = net.forward(w, X)
    at, yt = net.forward_t(w, np.ascontiguousarray(X.T))
    np.testing.assert_allclose(at, a.T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(yt, y.T, rtol=0, atol=1e-14)


def test_lm_step_solves_and_falls_back():
    rng = np.random.RandomState(5)
    J = rng.randn(30, 6)
    jj, je = J.T @ J, rng.randn(6)
    dx = _lm_step(jj, je, 0.1)
    assert dx is not None
    np.testing.assert_allclose(dx, -np.linalg.solve(jj + 0.1 * np.eye(6), je), rtol=1e-12)
    # Cholesky fails (indefinite after rounding), the LU solve still answers, as
    # MATLAB's backslash does
    ind = np.array([[1.0, 2.0], [2.0, 1.0]])
    dx = _lm_step(ind, np.array([1.0, 0.0]), 1e-30)
    assert dx is not None
    np.testing.assert_allclose(dx, -np.linalg.solve(ind, [1.0, 0.0]), rtol=1e-12)
    # exactly singular even with mu added: no step (trainlm then raises mu)
    assert _lm_step(np.ones((2, 2)), np.array([1.0, 1.0]), 1e-30) is None


def _reference_trainlm(
    X: np.ndarray, T: np.ndarray, w: np.ndarray, hidden: int, epochs: int
) -> tuple[list[float], list[float]]:
    """Textbook trainlm (Hagan & Menhaj 1994; MATLAB defaults), explicit J, LU solves."""
    net = _Net(X.shape[1], hidden, T.shape[1])
    mu, losses, mus = 0.001, [], []
    e, J = net.residuals_jacobian(w, X, T)
    sse = float(e @ e)
    losses.append(sse / T.size)
    mus.append(mu)
    for _ in range(epochs):
        jj, je = J.T @ J, J.T @ e
        while True:
            w2 = w - np.linalg.solve(jj + mu * np.eye(len(w)), je)
            sse2 = float(np.sum((net.forward(w2, X)[1] - T) ** 2))
            if sse2 < sse:
                w, sse, mu = w2, sse2, max(mu * 0.1, 1e-20)
                break
            mu *= 10.0
        e, J = net.residuals_jacobian(w, X, T)
        losses.append(sse / T.size)
        mus.append(mu)
    return losses, mus


def test_trainlm_matches_textbook_loop(seed):
    X, y = _blobs(n=200, seed=seed)
    flip = np.random.RandomState(seed + 1).rand(200) < 0.15  # label noise: the MSE stays > 0
    y = np.where(flip, (y + 1) % 4, y)
    m = PatternNet(epochs=25, divide=(1, 0, 0), min_grad=0.0, random_state=seed).fit(X, y)
    init = PatternNet(epochs=0, divide=(1, 0, 0), random_state=seed).fit(X, y)
    w0 = np.concatenate([init.W1_.ravel(), init.b1_, init.W2_.ravel(), init.b2_])
    losses, mus = _reference_trainlm(init._mapminmax(X), np.eye(4)[y], w0, 10, 25)
    assert m.n_epochs_ == 25
    np.testing.assert_allclose(m.history_["train_loss"], losses, rtol=1e-9)
    np.testing.assert_allclose(m.history_["mu"], mus, rtol=1e-12)


def test_trainlm_numpy_fallback_same_history(monkeypatch, seed):
    calls = []
    explicit = _Net.residuals_jacobian

    def counted(self, *args, **kwargs):
        calls.append(1)
        return explicit(self, *args, **kwargs)

    monkeypatch.setattr(_Net, "residuals_jacobian", counted)
    X, y = _blobs(seed=seed)
    fast = PatternNet(epochs=30, random_state=seed).fit(X, y)
    assert not calls  # the structured J^T J never forms J
    # as without numba: the explicit-J path
    monkeypatch.setattr(pn_net, "_gn_rows", None)
    monkeypatch.setattr(pn_train, "_gn_rows", None)
    slow = PatternNet(epochs=30, random_state=seed).fit(X, y)
    assert len(calls) == slow.n_epochs_
    assert slow.n_epochs_ == fast.n_epochs_ and slow.stop_reason_ == fast.stop_reason_
    np.testing.assert_allclose(slow.history_["train_loss"], fast.history_["train_loss"], rtol=1e-9)
    np.testing.assert_allclose(slow.history_["val_loss"], fast.history_["val_loss"], rtol=1e-9)
    np.testing.assert_allclose(slow.history_["mu"], fast.history_["mu"], rtol=1e-12)


def test_lm_every_epoch_lowers_sse_and_history_lengths(seed):
    X, y = _blobs(seed=seed)
    m = PatternNet(epochs=40, random_state=seed).fit(X, y)
    h = m.history_
    assert set(h) == {"train_loss", "val_loss", "mu"}
    assert len(h["train_loss"]) == len(h["val_loss"]) == len(h["mu"]) == m.n_epochs_ + 1
    # trainlm only accepts steps that lower the SSE: strictly decreasing per epoch.
    assert np.all(np.diff(h["train_loss"]) < 0)
    # mu after an epoch is mu_dec * (mu before, times mu_inc per rejected try): a power of 10.
    ratios = np.array(h["mu"][1:]) / np.array(h["mu"][:-1])
    k = np.log10(ratios)
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert np.all(np.round(k) >= -1)


@pytest.mark.parametrize("trainer", ["trainscg", "adam"])
def test_other_trainers_learn_and_record(trainer, seed):
    X, y = _blobs(seed=seed)
    m = PatternNet(
        trainer=trainer, epochs=150, learning_rate=0.05, n_threads=1, random_state=seed
    ).fit(X, y)
    assert set(m.history_) == {"train_loss", "val_loss"}
    assert len(m.history_["train_loss"]) == len(m.history_["val_loss"]) == m.n_epochs_ + 1
    assert m.history_["train_loss"][-1] < 0.5 * m.history_["train_loss"][0]
    assert (m.predict(X) == y).mean() > 0.9


@pytest.mark.parametrize("trainer", ["trainlm", "trainscg", "adam"])
def test_early_stopping_on_noise(trainer, seed):
    rng = np.random.RandomState(seed)
    X, y = rng.randn(300, 5), rng.randint(0, 2, 300)  # labels carry no information
    m = PatternNet(
        trainer=trainer,
        hidden=20,
        epochs=2000,
        learning_rate=0.05,
        n_threads=1,
        random_state=seed,
    ).fit(X, y)
    assert m.stop_reason_ == "max_fail"
    v = np.array(m.history_["val_loss"])
    assert m.best_epoch_ == int(np.argmin(v))
    assert m.n_epochs_ >= m.best_epoch_ + m.max_fail
    # the returned weights are those of the best epoch: its val loss is reproduced
    Xv, yv = X[m.divide_indices_["val"]], y[m.divide_indices_["val"]]
    P = m.predict_proba(Xv)
    T = np.eye(2)[yv]
    got = np.mean((P - T) ** 2) if trainer == "trainlm" else -np.mean(T * np.log(P))
    np.testing.assert_allclose(got, v[m.best_epoch_], rtol=1e-9)


def test_dividerand_split_sizes_and_disjoint(seed):
    X, y = _blobs(n=200, seed=seed)
    m = PatternNet(epochs=3, random_state=seed).fit(X, y)
    d = m.divide_indices_
    assert (len(d["train"]), len(d["val"]), len(d["test"])) == (140, 30, 30)
    allidx = np.concatenate([d["train"], d["val"], d["test"]])
    np.testing.assert_array_equal(np.sort(allidx), np.arange(200))


# --------------------------------------------------------------------- inputs
@pytest.mark.parametrize("features", ["sample", "window"])
def test_windows_input(features, seed):
    X, y = _windows(seed=seed)
    m = PatternNet(features=features, epochs=50, random_state=seed).fit(X, y)
    assert m.n_features_in_ == 7
    assert (m.predict(X) == y).mean() > 0.8
    if features == "sample":
        const = np.repeat(X[0:1, :1], 2, axis=1)  # a window whose mean is the sample itself
        assert m.predict_one(X[0, 0]) == m.predict(const)[0]
    else:
        assert m.predict_one(X[3]) == m.predict(X[3:4])[0]


def test_predict_one_matches_predict(seed):
    X, y = _blobs(seed=seed)
    m = PatternNet(epochs=20, random_state=seed).fit(X, y)
    np.testing.assert_array_equal([m.predict_one(x) for x in X], m.predict(X))


def test_string_labels(seed):
    X, y = _blobs(seed=seed)
    names = np.array(["healthy", "actuator", "sensor", "mechanical"])[y]
    m = PatternNet(epochs=20, random_state=seed).fit(X, names)
    assert set(m.predict(X)) <= set(names)
    assert m.predict_one(X[0]) in set(names)


def test_flops(seed):
    X, y = _blobs(seed=seed)
    m = PatternNet(epochs=2, random_state=seed).fit(X, y)
    f = m.flops()
    assert f["eq12"] == 5 * 10 + 10 + 10 * 4 + 4
    assert f["honest"] == sum(f["breakdown"].values())
    assert f["breakdown"]["tanh"] == 10 and f["breakdown"]["softmax_exp"] == 4
    assert f["honest"] > f["eq12"]


# --------------------------------------------------------------------- determinism
def test_determinism_and_clone(seed):
    X, y = _blobs(seed=seed)
    for trainer in ("trainlm", "trainscg", "adam"):
        a = PatternNet(trainer=trainer, epochs=20, n_threads=1, random_state=seed).fit(X, y)
        b = clone(a).fit(X, y)
        np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))
        assert a.history_ == b.history_


def test_n_threads_restored(seed):
    import torch

    before = torch.get_num_threads()
    X, y = _blobs(seed=seed)
    PatternNet(trainer="adam", epochs=3, n_threads=1, random_state=seed).fit(X, y)
    assert torch.get_num_threads() == before


@pytest.mark.parametrize("trainer", ["trainlm", "adam"])
@pytest.mark.parametrize("n_threads", [1, None])
def test_n_threads_limits_blas_and_torch_during_fit(monkeypatch, trainer, n_threads, seed):
    import torch
    from threadpoolctl import threadpool_info, threadpool_limits

    seen: dict[str, object] = {}
    name = "_train_lm" if trainer == "trainlm" else "_train_adam"
    orig = getattr(PatternNet, name)

    def spy(self, *args):
        seen["blas"] = {
            i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"
        }
        seen["torch"] = torch.get_num_threads()
        return orig(self, *args)

    monkeypatch.setattr(PatternNet, name, spy)
    X, y = _blobs(n=60, seed=seed)

    def blas() -> dict[str, int]:
        return {
            i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"
        }

    with threadpool_limits(limits=2, user_api="blas"):  # a known outside setting
        torch_before = torch.get_num_threads()
        before = blas()
        PatternNet(trainer=trainer, epochs=2, n_threads=n_threads, random_state=seed).fit(X, y)
        # Every library loaded before the fit gets its setting back (one that a
        # first fit loads lazily was never under the outside limit).
        after = blas()
        assert {k: after[k] for k in before} == before
    assert torch.get_num_threads() == torch_before
    inside = seen["blas"]
    assert isinstance(inside, dict)
    if n_threads == 1:
        assert set(inside.values()) == {1}
    else:  # None leaves every library as it was
        assert {k: inside[k] for k in before} == before
    if trainer == "adam":
        assert seen["torch"] == (1 if n_threads == 1 else torch_before)


# --------------------------------------------------------------------- persistence, ONNX
@pytest.mark.parametrize("features", ["sample", "window", None])
def test_save_load_bit_exact(tmp_path, features, seed):
    if features is None:
        X, y = _blobs(seed=seed)
        m = PatternNet(epochs=10, random_state=seed).fit(X, y)
    else:
        X, y = _windows(seed=seed)
        m = PatternNet(features=features, epochs=10, random_state=seed).fit(X, y)
    path = tmp_path / "pn.safetensors"
    m.save(path)
    r = PatternNet.load(path)
    np.testing.assert_array_equal(r.predict_proba(X), m.predict_proba(X))
    for attr in ("W1_", "b1_", "W2_", "b2_", "gain_", "xoffset_", "keep_", "classes_"):
        np.testing.assert_array_equal(getattr(r, attr), getattr(m, attr))
    assert r.get_params() == m.get_params()
    assert r.history_ == m.history_ and r.stop_reason_ == m.stop_reason_


def test_tampered_or_foreign_file_refused(tmp_path, seed):
    X, y = _blobs(seed=seed)
    m = PatternNet(epochs=5, random_state=seed).fit(X, y)
    path = tmp_path / "pn.safetensors"
    m.save(path)
    raw = bytearray(path.read_bytes())
    raw[-3] ^= 0xFF  # flip bits in the last weight
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(bytes(raw))
    with pytest.raises(ParameterError, match="integrity check"):
        PatternNet.load(bad)
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a model")
    with pytest.raises(ParameterError, match="not a readable fdi-lab model file"):
        PatternNet.load(junk)
    with pytest.raises(ParameterError, match="No saved model"):
        PatternNet.load(tmp_path / "missing.safetensors")


@pytest.mark.parametrize("features", ["sample", "window", None])
def test_onnx_matches_numpy(tmp_path, features, seed):
    if features is None:
        X, y = _blobs(seed=seed)
        m = PatternNet(epochs=20, random_state=seed).fit(X, y)
    else:
        X, y = _windows(seed=seed)
        m = PatternNet(features=features, epochs=20, random_state=seed).fit(X, y)
    path = tmp_path / "pn.onnx"
    m.to_onnx(path)
    np.testing.assert_allclose(m.onnx_predict_proba(path, X), m.predict_proba(X), atol=1e-5)


# --------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"hidden": 0}, "hidden must be an int >= 1; found 0"),
        ({"trainer": "trainbr"}, "trainer must be one of .*found 'trainbr'"),
        ({"features": "fft"}, "features must be one of .*found 'fft'"),
        ({"epochs": -1}, "epochs must be an int >= 0; found -1"),
        ({"max_fail": 0}, "max_fail must be an int >= 1; found 0"),
        ({"mu": 0.0}, "mu must be a finite number > 0; found 0.0"),
        ({"mu_dec": 2.0}, r"mu_dec must be in \(0, 1\); found 2.0"),
        ({"mu_inc": 0.5}, "mu_inc must be > 1; found 0.5"),
        ({"min_grad": -1.0}, "min_grad must be a number >= 0; found -1.0"),
        ({"divide": (0.5, 0.5)}, r"divide must be 3 ratios .*found \(0.5, 0.5\)"),
        ({"divide": (0.0, 0.5, 0.5)}, "divide must be 3 ratios"),
        ({"n_threads": 0}, "n_threads must be None or an int >= 1; found 0"),
        ({"learning_rate": float("nan")}, "learning_rate must be a finite number > 0"),
    ],
)
def test_parameter_errors(params, match, seed):
    X, y = _blobs(n=40, seed=seed)
    with pytest.raises(ParameterError, match=match):
        PatternNet(**params).fit(X, y)


def test_input_errors(seed):
    X, y = _blobs(n=60, seed=seed)
    with pytest.raises(NotFittedError):
        PatternNet().predict(X)
    with pytest.raises(NotFittedError):
        PatternNet().predict_one(X[0])
    with pytest.raises(ParameterError, match="at least 2 classes; found 1 class"):
        PatternNet().fit(X, np.zeros(60))
    Xw, yw = _windows(n=30, seed=seed)
    with pytest.raises(ShapeError, match=r"one label per window \(30\); found shape \(29,\)"):
        PatternNet().fit(Xw, yw[:-1])
    m = PatternNet(epochs=2, random_state=seed).fit(X, y)
    with pytest.raises(ValueError, match="X has 4 features, but PatternNet is expecting 5"):
        m.predict(X[:, :4])
    with pytest.raises(ValueError, match="Found array with dim 3"):
        m.predict(np.zeros((2, 3, 5)))
    with pytest.raises(ShapeError, match=r"x must have shape \(5,\); found \(4,\)"):
        m.predict_one(X[0, :4])
    with pytest.raises(ValueError, match="Input X contains NaN"):
        m.predict(np.full((1, 5), np.nan))
    mw = PatternNet(epochs=2, random_state=seed).fit(Xw, yw)
    with pytest.raises(ShapeError, match=r"x must have shape \(7,\); found \(5,\)"):
        mw.predict_one(np.zeros(5))
    with pytest.raises(ShapeError, match=r"X has 6 channels; expected 7 as in fit"):
        mw.predict(Xw[:, :, :6])
    with pytest.raises(ShapeError, match=r"X must be windows .* found shape \(30, 7\)"):
        mw.predict(Xw[:, 0, :])
    with pytest.raises(ParameterError, match="channels must be indices"):
        PatternNet(channels=(0, 9)).fit(Xw, yw)
