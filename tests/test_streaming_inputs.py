"""Input rules of the streaming diagnoser: shapes, lost samples and non-finite inputs.

The fused (compiled) and the generic path of :class:`fdi.diagnosis.OnlineDiagnoser`
must accept and refuse the same samples and give the same numbers, and both must
agree with the batch path (generator ``residuals`` + detector ``predict``).
"""

from __future__ import annotations

import numpy as np
import pytest

from fdi.decision import CUSUM
from fdi.diagnosis.online import OnlineDiagnoser
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants import DCMotor
from fdi.residuals import KalmanResidual, LuenbergerObserver, record_signals
from fdi.simulate import simulate

FS = 2000.0
PATHS = [pytest.param(True, id="fused"), pytest.param(False, id="plain")]


@pytest.fixture(scope="module")
def chain():
    """Two generators on (voltage, load) -> (current, speed), a CUSUM on each, a record."""
    motor = DCMotor()
    outs = ("current", "speed")
    healthy = [simulate(motor, duration=1.0, fs=FS, snr_db=30.0, seed=200 + s) for s in range(3)]
    Yh = np.concatenate([r.y[:, [0, 2]] for r in healthy])
    gens = [
        LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=outs).fit(motor),
        KalmanResidual(fs=FS, outputs=outs, whiten=True).fit(motor, Y=Yh),
    ]
    dets = []
    for g in gens:
        R = np.concatenate([g.residuals(*record_signals(r, g.model_)) for r in healthy])
        dets.append(CUSUM(drift=0.5, false_alarm_rate=1e-2).fit(R))
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.03, onset=0.15)
    rec = simulate(motor, duration=0.3, fs=FS, snr_db=30.0, seed=11, faults=[f])
    U, Y = record_signals(rec, gens[0].model_)
    return gens, dets, np.ascontiguousarray(U), np.ascontiguousarray(Y)


def _run(online, U, Y):
    """Patterns and CUSUM statistics after every sample."""
    pats, stats = [], []
    for u, y in zip(U, Y, strict=True):
        online.update(u, y)
        pats.append(online.pattern_.copy())
        stats.append(online.cusum_statistics().copy())
    return np.array(pats), np.array(stats)


def test_paths_are_the_ones_asked_for(chain):
    gens, dets, _, _ = chain
    assert OnlineDiagnoser(gens, dets, fused=True)._fused is not None
    assert OnlineDiagnoser(gens, dets, fused=False)._fused is None


@pytest.mark.parametrize("fused", PATHS)
@pytest.mark.parametrize(
    ("u", "y", "match"),
    [
        (
            [10.0, 0.0],
            [1.0, 2.0, 3.0, 4.0, 5.0],
            r"dimensions of y; expected \(2,\).* found length 5",
        ),
        ([10.0, 0.0], [1.0], r"dimensions of y; expected \(2,\).* found length 1"),
        ([10.0, 0.0], 1.0, r"dimensions of y; expected \(2,\).* found shape \(\)"),
        ([10.0, 0.0], [[1.0, 2.0]], r"dimensions of y; expected \(2,\).* found shape \(1, 2\)"),
        ([10.0, 0.0], ["a", "b"], r"y must hold 2 numbers \(one per model output\); found list"),
        ([10.0, 0.0, 0.0], [1.0, 2.0], r"dimensions of u; expected \(2,\).* found length 3"),
        ([10.0], [1.0, 2.0], r"dimensions of u; expected \(2,\).* found length 1"),
        (10.0, [1.0, 2.0], r"dimensions of u; expected \(2,\).* found shape \(\)"),
        (np.zeros(3, dtype=np.float32), [1.0, 2.0], r"dimensions of u; .* found length 3"),
    ],
)
@pytest.mark.parametrize("at", [0, 5], ids=["first-sample", "later-sample"])
def test_wrong_shapes_raise_on_both_paths_and_change_nothing(chain, fused, u, y, match, at):
    gens, dets, U, Y = chain
    online = OnlineDiagnoser(gens, dets, fused=fused)
    for k in range(at):
        online.update(U[k], Y[k])
    with pytest.raises(ShapeError, match=match):
        online.update(u, y)
    # The refused sample left no trace: the run goes on as if it had not been offered.
    got = _run(online, U[at:], Y[at:])
    # Built after the run: the generic path keeps its state in the shared generators.
    want = _run(OnlineDiagnoser(gens, dets, fused=fused), U, Y)
    np.testing.assert_array_equal(got[0], want[0][at:])
    np.testing.assert_array_equal(got[1], want[1][at:])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
def test_nonfinite_measurement_is_a_lost_sample_on_both_paths_and_in_batch(chain, bad):
    gens, dets, U, Y = chain
    Y = Y.copy()
    lost = [3, 40, 41, 200, 350, 351, 352]
    Y[lost[:4], 0] = bad
    Y[lost[4:], 1] = bad
    fused_pat, fused_g = _run(OnlineDiagnoser(gens, dets, fused=True), U, Y)
    plain_pat, plain_g = _run(OnlineDiagnoser(gens, dets, fused=False), U, Y)
    assert np.all(np.isfinite(fused_g))
    np.testing.assert_array_equal(fused_pat, plain_pat)
    # The fused path interleaves (g+, g-) per channel; a CUSUM keeps all g+ then all g-.
    blocks, i = [], 0
    for d in dets:
        n = d.n_residuals_
        blocks.append(fused_g[:, i : i + 2 * n].reshape(-1, n, 2).transpose(0, 2, 1))
        i += 2 * n
    as_plain = np.concatenate([b.reshape(len(b), -1) for b in blocks], axis=1)
    np.testing.assert_allclose(as_plain, plain_g, rtol=1e-9, atol=1e-9)
    for k in lost:  # statistics and alarms hold over a lost sample
        np.testing.assert_array_equal(fused_g[k], fused_g[k - 1])
        np.testing.assert_array_equal(fused_pat[k], fused_pat[k - 1])
    for i, (g, d) in enumerate(zip(gens, dets, strict=True)):
        batch = d.predict(g.residuals(U, Y)).astype(bool)
        np.testing.assert_array_equal(fused_pat[:, i], batch)
    assert fused_pat[-50:].any()  # the fault is still found


@pytest.mark.parametrize("fused", PATHS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("at", [0, 7], ids=["first-sample", "later-sample"])
def test_nonfinite_known_input_raises_on_both_paths_and_changes_nothing(chain, fused, bad, at):
    gens, dets, U, Y = chain
    online = OnlineDiagnoser(gens, dets, fused=fused)
    for k in range(at):
        online.update(U[k], Y[k])
    u_bad = U[at].copy()
    u_bad[0] = bad
    with pytest.raises(ParameterError, match=r"u must be finite \(the known inputs"):
        online.update(u_bad, Y[at])
    with pytest.raises(ParameterError, match=r"u must be finite \(the known inputs"):
        online.update(list(u_bad), list(Y[at]))
    got = _run(online, U[at:], Y[at:])
    want = _run(OnlineDiagnoser(gens, dets, fused=fused), U, Y)
    np.testing.assert_array_equal(got[0], want[0][at:])
    np.testing.assert_array_equal(got[1], want[1][at:])
    # The batch path refuses the same input.
    U_bad = U.copy()
    U_bad[at, 0] = bad
    with pytest.raises(ParameterError, match="U must be finite"):
        gens[0].residuals(U_bad, Y)


@pytest.mark.parametrize("fused", PATHS)
def test_sequences_and_other_array_layouts_give_the_array_numbers(chain, fused):
    gens, dets, U, Y = chain
    want = _run(OnlineDiagnoser(gens, dets, fused=fused), U, Y)
    Yr = Y.copy()
    Yr.flags.writeable = False
    runs = {
        "lists": (U.tolist(), Y.tolist()),
        "tuples": ([tuple(u) for u in U], [tuple(y) for y in Y]),
        "strided rows": (list(np.asfortranarray(U)), list(np.asfortranarray(Y))),
        "read-only": (list(U), list(Yr)),
    }
    for name, (A, B) in runs.items():
        got = _run(OnlineDiagnoser(gens, dets, fused=fused), A, B)
        np.testing.assert_array_equal(got[1], want[1], err_msg=name)
        np.testing.assert_array_equal(got[0], want[0], err_msg=name)
    U32 = U.astype(np.float32)
    got = _run(OnlineDiagnoser(gens, dets, fused=fused), list(U32), list(Y))
    want = _run(OnlineDiagnoser(gens, dets, fused=fused), U32.astype(float), Y)
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("fused", PATHS)
def test_scalars_are_accepted_for_one_input_and_one_output(fused):
    motor = DCMotor()
    gen = LuenbergerObserver(
        fs=FS, bandwidth_hz=50.0, inputs=("voltage",), outputs=("speed",)
    ).fit(motor)
    rec = simulate(motor, duration=0.5, fs=FS, snr_db=30.0, seed=3)
    U, Y = (np.ascontiguousarray(a) for a in record_signals(rec, gen.model_))
    det = CUSUM(drift=0.5, false_alarm_rate=1e-2).fit(gen.residuals(U, Y))
    want = _run(OnlineDiagnoser([gen], [det], fused=fused), U, Y)
    got = _run(OnlineDiagnoser([gen], [det], fused=fused), U[:, 0].tolist(), Y[:, 0].tolist())
    np.testing.assert_array_equal(got[1], want[1])
    np.testing.assert_array_equal(got[0], want[0])
    online = OnlineDiagnoser([gen], [det], fused=fused)
    with pytest.raises(ShapeError, match=r"dimensions of y; expected \(1,\).* found length 2"):
        online.update(1.0, [1.0, 2.0])


def test_generator_update_refuses_a_nonfinite_known_input_like_residuals(chain):
    gens, _, U, Y = chain
    for g in gens:
        g.reset()
        with pytest.raises(ParameterError, match=r"u must be finite \(the known inputs\)"):
            g.update([np.nan, 0.0], Y[0])
        with pytest.raises(ParameterError, match=r"u must be finite \(the known inputs\)"):
            g.update([10.0, np.inf], Y[0])
        r = g.update(U[0], [np.inf, Y[0, 1]])  # inf measurement: a lost sample
        assert np.all(np.isnan(r)) and g.missing_
