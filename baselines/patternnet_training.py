"""Training algorithms of the PatternNet classifier: initnw, trainlm, trainscg and Adam.

:class:`_Trainers` holds the training loops that
:class:`baselines.patternnet.PatternNet` inherits: the Nguyen--Widrow
initialisation (MATLAB ``initnw``), Levenberg--Marquardt (``trainlm``),
scaled conjugate gradient (``trainscg``) and full-batch Adam, with MATLAB's
validation check and early stopping.  They read the estimator's
hyper-parameters and record the training outcome on it; the
:mod:`baselines.patternnet` module docstring describes the algorithms.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.patternnet_network import _gn_rows, _lm_step, _Net, _sse

#: Møller (1993) / MATLAB trainscg defaults.
_SCG_SIGMA, _SCG_LAMBDA = 5e-5, 5e-7


class _Trainers:
    """The trainers of :class:`~baselines.patternnet.PatternNet` (a mixin it inherits)."""

    # Hyper-parameters the trainers read, set by PatternNet.__init__.
    epochs: int
    max_fail: int
    mu: float
    mu_dec: float
    mu_inc: float
    mu_max: float
    min_grad: float
    goal: float
    learning_rate: float

    @staticmethod
    def _initnw(net: _Net, rng: np.random.RandomState) -> NDArray[np.float64]:
        """Nguyen--Widrow (MATLAB initnw) for the hidden layer, rands for the output layer."""
        h, d, k = net.h, net.d, net.k
        beta = 0.7 * h ** (1.0 / d)
        W1 = rng.uniform(-1.0, 1.0, size=(h, d))
        W1 *= beta / np.sqrt((W1**2).sum(axis=1, keepdims=True))
        b1 = beta * np.linspace(-1.0, 1.0, h) * np.sign(W1[:, 0]) if h > 1 else np.zeros(1)
        W2 = rng.uniform(-1.0, 1.0, size=(k, h))
        b2 = rng.uniform(-1.0, 1.0, size=k)
        return np.concatenate([W1.ravel(), b1, W2.ravel(), b2])

    def _early_stop(
        self, state: dict[str, Any], epoch: int, vloss: float, w: NDArray[np.float64]
    ) -> bool:
        """MATLAB's validation check; returns True when max_fail is reached."""
        if not state["has_val"]:
            state["best_w"], state["best_epoch"] = w.copy(), epoch
            return False
        if vloss < state["best_v"]:
            state["best_v"], state["best_w"], state["best_epoch"] = vloss, w.copy(), epoch
            state["fails"] = 0
        elif vloss > state["best_v"]:
            state["fails"] += 1
        return bool(state["fails"] >= self.max_fail)

    def _finish(
        self,
        state: dict[str, Any],
        hist: dict[str, list[float]],
        reason: str,
        w: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Record the training outcome; return the weights to keep.

        Without a validation split the final weights are kept, else the
        best-validation ones.
        """
        if not state["has_val"]:
            state["best_w"], state["best_epoch"] = w, len(hist["train_loss"]) - 1
        self.history_ = hist
        self.best_epoch_ = int(state["best_epoch"])
        self.stop_reason_ = reason
        self.n_epochs_ = len(hist["train_loss"]) - 1
        return np.asarray(state["best_w"])

    def _train_lm(
        self,
        net: _Net,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        Xv: NDArray[np.float64],
        Tv: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Levenberg--Marquardt as MATLAB trainlm (Hagan & Menhaj 1994).

        Per epoch: the stopping tests, then one :math:`J^T J` and :math:`J^T e`
        (:meth:`_Net.gauss_newton`, from the forward pass of the accepted
        step), then the mu loop, which only solves and evaluates trial SSEs.
        """
        nk, nkv = T.size, max(Tv.size, 1)
        mu = float(self.mu)
        if _gn_rows is not None:  # structured J^T J on feature-major arrays
            Xt, Tt = np.ascontiguousarray(X.T), np.ascontiguousarray(T.T)

            def fwd(v: NDArray[np.float64]) -> tuple[Any, float]:
                at, yt = net.forward_t(v, Xt)
                return (at, yt), _sse(yt, Tt)

            def gn(v: NDArray[np.float64], ay: Any) -> tuple[NDArray[np.float64], ...]:
                return net.gauss_newton_t(v, Xt, Tt, *ay)
        else:  # explicit Jacobian (no numba)

            def fwd(v: NDArray[np.float64]) -> tuple[Any, float]:
                return None, net.sse(v, X, T)

            def gn(v: NDArray[np.float64], ay: Any) -> tuple[NDArray[np.float64], ...]:
                return net.gauss_newton(v, X, T, engine="numpy")

        ay, sse = fwd(w)
        vloss = net.sse(w, Xv, Tv) / nkv if Tv.size else float("nan")
        hist: dict[str, list[float]] = {"train_loss": [sse / nk], "val_loss": [vloss], "mu": [mu]}
        state: dict[str, Any] = {
            "has_val": Tv.size > 0,
            "best_v": vloss,
            "best_w": w.copy(),
            "best_epoch": 0,
            "fails": 0,
        }
        reason = "epochs"
        for epoch in range(1, int(self.epochs) + 1):
            if sse / nk <= self.goal:
                reason = "goal"
                break
            jj, je = gn(w, ay)
            if np.linalg.norm(2.0 * je) < self.min_grad:  # gradient of the SSE is 2 J^T e
                reason = "min_grad"
                break
            accepted = False
            while mu <= self.mu_max:
                dx = _lm_step(jj, je, mu)
                if dx is None:
                    mu *= self.mu_inc
                    continue
                w2 = w + dx
                ay2, sse2 = fwd(w2)
                if sse2 < sse:
                    w, ay, sse = w2, ay2, sse2
                    mu = max(mu * self.mu_dec, 1e-20)  # MATLAB's floor on mu
                    accepted = True
                    break
                mu *= self.mu_inc
            if not accepted:
                reason = "mu_max"
                break
            vloss = net.sse(w, Xv, Tv) / nkv if Tv.size else float("nan")
            hist["train_loss"].append(sse / nk)
            hist["val_loss"].append(vloss)
            hist["mu"].append(mu)
            if self._early_stop(state, epoch, vloss, w):
                reason = "max_fail"
                break
        return self._finish(state, hist, reason, w)

    def _train_scg(
        self,
        net: _Net,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        Xv: NDArray[np.float64],
        Tv: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Scaled conjugate gradient, Møller (1993) steps 1-9, as MATLAB trainscg."""
        f, g = net.ce_grad(w, X, T)
        r = -g
        p = r.copy()
        lam, lam_bar, success = _SCG_LAMBDA, 0.0, True
        delta = 0.0
        vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
        hist: dict[str, list[float]] = {"train_loss": [f], "val_loss": [vloss]}
        state: dict[str, Any] = {
            "has_val": Tv.size > 0,
            "best_v": vloss,
            "best_w": w.copy(),
            "best_epoch": 0,
            "fails": 0,
        }
        n_par = net.n_params
        reason = "epochs"
        for epoch in range(1, int(self.epochs) + 1):
            if f <= self.goal:
                reason = "goal"
                break
            if np.linalg.norm(g) < self.min_grad:
                reason = "min_grad"
                break
            p2 = float(p @ p)
            if success:  # step 2: second-order information by a finite difference
                sigma_k = _SCG_SIGMA / np.sqrt(p2)
                _, g_s = net.ce_grad(w + sigma_k * p, X, T)
                s = (g_s - g) / sigma_k
                delta = float(p @ s)
            # step 3: scale; step 4: make the Hessian approximation positive definite
            delta += (lam - lam_bar) * p2
            if delta <= 0:
                lam_bar = 2.0 * (lam - delta / p2)
                delta = -delta + lam * p2
                lam = lam_bar
            mu_k = float(p @ r)  # step 5
            alpha = mu_k / delta
            w_new = w + alpha * p
            f_new = net.ce(w_new, X, T)
            Delta = 2.0 * delta * (f - f_new) / mu_k**2  # step 6: comparison parameter
            if Delta >= 0:  # step 7: a successful reduction
                w, f = w_new, f_new
                r_old = r
                f, g = net.ce_grad(w, X, T)
                r = -g
                lam_bar, success = 0.0, True
                if epoch % n_par == 0:  # restart
                    p = r.copy()
                else:
                    beta = (float(r @ r) - float(r @ r_old)) / mu_k
                    p = r + beta * p
                if Delta >= 0.75:
                    lam = 0.25 * lam
            else:
                lam_bar, success = lam, False
            if Delta < 0.25:  # step 8
                lam = lam + delta * (1.0 - Delta) / p2
            lam = min(max(lam, 1e-300), 1e300)
            vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
            hist["train_loss"].append(f)
            hist["val_loss"].append(vloss)
            if self._early_stop(state, epoch, vloss, w):
                reason = "max_fail"
                break
        return self._finish(state, hist, reason, w)

    def _train_adam(
        self,
        net: _Net,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        Xv: NDArray[np.float64],
        Tv: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Full-batch torch Adam (float64) on the normalised cross-entropy."""
        import torch

        W1, b1, W2, b2 = (torch.tensor(a.copy(), requires_grad=True) for a in net.unpack(w))
        params = [W1, b1, W2, b2]
        opt = torch.optim.Adam(params, lr=float(self.learning_rate))
        Xt, Tt = torch.from_numpy(X), torch.from_numpy(T)

        def loss_fn(Xa: torch.Tensor, Ta: torch.Tensor) -> torch.Tensor:
            z = torch.tanh(Xa @ W1.T + b1) @ W2.T + b2
            return -(Ta * torch.log_softmax(z, dim=1)).sum() / max(float(Ta.numel()), 1.0)

        def packed() -> NDArray[np.float64]:
            return np.concatenate([p.detach().numpy().ravel() for p in params])

        with torch.no_grad():
            f = float(loss_fn(Xt, Tt))
        vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
        hist: dict[str, list[float]] = {"train_loss": [f], "val_loss": [vloss]}
        state: dict[str, Any] = {
            "has_val": Tv.size > 0,
            "best_v": vloss,
            "best_w": w.copy(),
            "best_epoch": 0,
            "fails": 0,
        }
        reason = "epochs"
        for epoch in range(1, int(self.epochs) + 1):
            if f <= self.goal:
                reason = "goal"
                break
            opt.zero_grad()
            loss = loss_fn(Xt, Tt)
            loss.backward()
            gnorm = float(
                np.sqrt(sum(float((p.grad**2).sum()) for p in params if p.grad is not None))
            )
            if gnorm < self.min_grad:
                reason = "min_grad"
                break
            opt.step()
            w = packed()
            f = net.ce(w, X, T)
            vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
            hist["train_loss"].append(f)
            hist["val_loss"].append(vloss)
            if self._early_stop(state, epoch, vloss, w):
                reason = "max_fail"
                break
        return self._finish(state, hist, reason, w)
