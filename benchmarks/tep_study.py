"""Tennessee Eastman study: the per-fault PCA detection table and the 18-class comparison.

Needs the optional simulator (``pip install 'fdi-lab[tep]'``).  Steps:

1. simulate (or load from the run cache, ``$FDI_CACHE/tep`` or
   ``~/.cache/fdi/tep``) every run the study needs, in ``--n-jobs`` processes;
   every run starts with the presets' 36-h healthy warm-up, simulated and
   discarded (:mod:`fdi.datasets.tep`, Protocol), so that no record holds the
   start-up transient from the Downs & Vogel base case;
2. eight detectors on the ``tep-detect`` preset (52 variables: XMEAS 1-41,
   XMV 1-11; components by parallel analysis):

   * PCA-T², PCA-SPE, DPCA-T², DPCA-SPE (dynamic PCA with 2 lags): fitted on
     the healthy (IDV 0) training and validation runs, analytic limits for
     ``--alpha`` (F for T², Jackson-Mudholkar for SPE);
   * EWMA-PCA-T², EWMA-PCA-SPE (the statistics of the EWMA-filtered
     autoscaled rows, lambda = 0.1, the textbook default; MEWMA on PCA,
     Lowry et al. 1992): fitted on the healthy training runs only; the
     analytic limits are only nominal for the filtered, autocorrelated
     statistic, so the threshold is the empirical ``1 - alpha`` quantile of
     the statistic on the validation split's healthy samples, every run
     scored from its start: the healthy validation run and the samples
     before the onset of every faulty validation run (the one healthy
     validation run alone, 960 samples, is fewer than the 1000 that a 99 %
     quantile needs);

   * MEWMA-PCA-T², MEWMA-PCA-SPE: the same filter, fit and threshold, but the
     statistics come from a second PCA model fitted on the *filtered* healthy
     training rows (``ewma_model="filtered"``): the covariance of the
     filtered process is estimated, as Lowry et al.'s statistic
     z' inv(Sigma_z) z asks, instead of the white-noise value
     lambda / (2 - lambda) Sigma (which over-weights the slow variables of
     the TEP and buries IDV 5's shift of the nearly white XMV 11);

   and count, sample by sample as Chiang, Russell & Braatz do, the detection
   rate on every IDV 1-20 test run, the false-alarm rate on the healthy test
   runs (never used for a limit) and the detection delay (first of 6
   consecutive alarms);
3. run the harness suite ``fdi/bench/suites/tep.toml`` (SVM, kNN,
   PatternNet, LSTM-FNN on the 18-class ``tep`` preset, nominal and
   fresh-seed test runs);
4. write ``OUT/tep.json`` (``table``, ``delay``, ``classification``, ``meta``;
   ``fdi reproduce`` embeds ``table`` and ``classification`` from the results
   folder's ``tep.json``), ``OUT/tep.md`` and the harness folder ``OUT/tep-bench``.

``--quick`` uses the CI-scale presets (24-h runs, one per class and split).

    python benchmarks/tep_study.py [--quick] [--out results] [--n-jobs 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "fdi" / "bench" / "suites" / "tep.toml"

#: EWMA weight of the EWMA-PCA rows: the textbook default, not tuned on these runs.
EWMA_LAMBDA = 0.1

# (label, statistic, lags, ewma, ewma_model): ewma == 1 rows use analytic limits, the
# others a threshold calibrated on the validation split's healthy samples.
DETECTORS = (
    ("PCA-T²", "t2", 0, 1.0, "raw"),
    ("PCA-SPE", "spe", 0, 1.0, "raw"),
    ("DPCA-T²", "t2", 2, 1.0, "raw"),
    ("DPCA-SPE", "spe", 2, 1.0, "raw"),
    ("EWMA-PCA-T²", "t2", 0, EWMA_LAMBDA, "raw"),
    ("EWMA-PCA-SPE", "spe", 0, EWMA_LAMBDA, "raw"),
    ("MEWMA-PCA-T²", "t2", 0, EWMA_LAMBDA, "filtered"),
    ("MEWMA-PCA-SPE", "spe", 0, EWMA_LAMBDA, "filtered"),
)


def _variables(rec: Any) -> np.ndarray:
    """The 52 monitored variables of a record: XMEAS(1-41) then XMV(1-11)."""
    return np.column_stack([rec.y, rec.u])


def _prewarm(presets: list[tuple[str, str]], seed: int, n_jobs: int) -> int:
    from fdi.datasets.tep import generate_runs, run_plan

    n = 0
    for preset, condition in presets:
        plan = run_plan(preset, seed=seed, condition=condition)
        generate_runs(plan, preset, n_jobs=n_jobs, progress=True)
        n += len(plan)
    return n


def _stack(records: list[Any], pre_onset: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The 52 variables of the records, one after another, and each row's record number.

    ``pre_onset``: of a faulty record only the samples taken up to its onset.
    """
    parts, groups = [], []
    for i, r in enumerate(records):
        V = _variables(r)
        if pre_onset and r.faults:
            V = V[r.t <= r.faults[0].onset]
        parts.append(V)
        groups.append(np.full(V.shape[0], i))
    return np.concatenate(parts), np.concatenate(groups)


def detection_study(preset: str, seed: int, alpha: float) -> dict[str, Any]:
    """Fit the eight detectors on healthy runs; tidy rows of every test run."""
    from fdi.bench.tep_tables import detection_rows
    from fdi.datadriven import PCASPE, PCAT2
    from fdi.datasets.tep import load_tep

    ds = load_tep(preset, seed=seed)
    train_val = [r for r in (*ds.train.records, *ds.val.records) if not r.faults]
    train = [r for r in ds.train.records if not r.faults]
    X, groups = _stack(train_val)
    X_train, groups_train = _stack(train)
    # Healthy validation samples: the healthy runs and every faulty run up to its onset.
    X_cal, groups_cal = _stack(list(ds.val.records), pre_onset=True)
    rows: list[dict[str, Any]] = []
    fitted = {}
    for label, stat, lags, lam, model in DETECTORS:
        cls = PCAT2 if stat == "t2" else PCASPE
        limit = "f" if stat == "t2" else "jackson-mudholkar"
        det = cls(
            n_components="parallel",
            lags=lags,
            limit=limit,
            false_alarm_rate=alpha,
            ewma=lam,
            ewma_model=model,
        )
        if lam == 1.0:
            det.fit(X, groups=groups)
            n_fit, n_cal = int(X.shape[0]), 0
        else:
            det.fit(X_train, groups=groups_train)
            det.calibrate(X_cal, groups=groups_cal)
            n_fit, n_cal = int(X_train.shape[0]), int(det.n_calibration_)
        fitted[label] = {
            "n_components": int(det.n_components_),
            "threshold": float(det.threshold_),
            "limit": det.threshold_source_,
            "ewma": lam,
            "ewma_model": model,
            "fit_samples": n_fit,
            "calibration_samples": n_cal,
        }
        runs: dict[int, int] = {}
        for rec in ds.test.records:
            idv = int(rec.meta["idv"])
            run = runs.get(idv, 0)
            runs[idv] = run + 1
            alarms = det.predict(_variables(rec))
            onset = rec.faults[0].onset if rec.faults else None
            rows += detection_rows(label, idv, run, alarms, rec.t, onset, seed=seed)
            if rec.meta.get("shutdown_h") is not None:
                rows.append(
                    {
                        "method": label,
                        "idv": idv,
                        "run": run,
                        "metric": "shutdown_h",
                        "value": float(rec.meta["shutdown_h"]),
                        "seed": seed,
                    }
                )
    return {
        "rows": rows,
        "detectors": fitted,
        "healthy_training_samples": int(X.shape[0]),
        "healthy_train_only_samples": int(X_train.shape[0]),
        "calibration_samples": int(X_cal.shape[0]),
        "calibration_records": len(ds.val.records),
        "healthy_test_runs": sum(1 for r in ds.test.records if not r.faults),
        "test_runs": len(ds.test.records),
    }


def _table_json(t: Any) -> dict[str, Any]:
    return {"header": t.header, "rows": t.rows, "caption": t.caption}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description="Tennessee Eastman study: the per-fault detection table of PCA, DPCA and "
        f"EWMA-PCA (lambda = {EWMA_LAMBDA:g}) and the 18-class comparison of the learned "
        "methods (needs the extra 'tep'). Every run follows a 36-h healthy warm-up. PCA/DPCA: "
        "fitted on the healthy training + validation runs, analytic limits; EWMA-PCA: fitted "
        "on the healthy training runs, threshold = the 1 - alpha quantile on the validation "
        "split's healthy samples; the FAR row comes from the healthy test runs."
    )
    p.add_argument("--quick", action="store_true", help="CI scale: 24-h runs, one per class")
    p.add_argument("--out", default="results", help="results folder (default results/)")
    p.add_argument("--seed", type=int, default=0, help="data-set seed (default 0)")
    p.add_argument("--n-jobs", type=int, default=2, help="processes (default 2)")
    p.add_argument("--alpha", type=float, default=0.01, help="per-sample FAR of the limits")
    p.add_argument("--no-suite", action="store_true", help="detection table only")
    p.add_argument("--suite", default=str(SUITE), help="suite file (default tep.toml)")
    args = p.parse_args(argv)

    from fdi.bench import load_suite, read_tidy, run_suite
    from fdi.bench.tep_tables import classification_table, delay_table, detection_table
    from fdi.datasets.tep import IDV_DESCRIPTIONS, TEP_PRESETS

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    detect = "tep-detect-quick" if args.quick else "tep-detect"
    classify = "tep-quick" if args.quick else "tep"
    t0 = time.perf_counter()
    presets = [(detect, "nominal")]
    if not args.no_suite:
        presets += [(classify, "nominal"), (classify, "fresh-seed")]
    n_runs = _prewarm(presets, args.seed, args.n_jobs)
    t_sim = time.perf_counter() - t0

    t1 = time.perf_counter()
    study = detection_study(detect, args.seed, args.alpha)
    t_detect = time.perf_counter() - t1
    spec = TEP_PRESETS[detect]
    note = (
        f"tep-studio closed loop (Ricker's control), every run after a {spec.warmup_h:g}-h "
        f"healthy warm-up (simulated and discarded), {spec.duration_h:g}-h records sampled "
        f"every 3 min, IDV on at {spec.onset_h:g} h of the record; 52 variables. PCA and DPCA "
        f"(2 lags) fitted on {study['healthy_training_samples']} healthy samples (training + "
        f"validation runs), analytic per-sample limits for alpha = {args.alpha:g} (F for T², "
        f"Jackson-Mudholkar for SPE). EWMA-PCA (lambda = {EWMA_LAMBDA:g}, statistics of the "
        "EWMA-filtered autoscaled rows scaled by (2 - lambda)/lambda; MEWMA-PCA: the same "
        "filter, the statistics from a PCA model of the filtered healthy rows, i.e. the "
        "covariance of the filtered process estimated instead of assumed white) fitted on "
        f"{study['healthy_train_only_samples']} healthy training samples, threshold = the "
        f"{100 * (1 - args.alpha):g} % quantile of the statistic on "
        f"{study['calibration_samples']} healthy validation samples (the healthy validation "
        "run and every faulty validation run up to its onset), not on test runs. Components "
        "by parallel analysis ("
        + ", ".join(f"{k} a={v['n_components']}" for k, v in study["detectors"].items())
        + f"). FAR: the {study['healthy_test_runs']} healthy test runs. Our runs, not the "
        "Braatz data: compare IDV 1-20 by number only."
    )
    shut = sorted({r["idv"] for r in study["rows"] if r["metric"] == "shutdown_h"})
    if shut:
        note += f" Runs of IDV {', '.join(map(str, shut))} tripped the plant's shutdown limits"
        note += " and end there (rates over the samples before the trip)."
    table = detection_table(study["rows"], descriptions=IDV_DESCRIPTIONS, caption=note)
    delays = delay_table(study["rows"], descriptions=IDV_DESCRIPTIONS)
    result: dict[str, Any] = {
        "table": _table_json(table),
        "delay": _table_json(delays),
        "meta": {
            "quick": args.quick,
            "seed": args.seed,
            "detect_preset": detect,
            "warmup_h": spec.warmup_h,
            "duration_h": spec.duration_h,
            "onset_h": spec.onset_h,
            "ewma_lambda": EWMA_LAMBDA,
            "alpha": args.alpha,
            "calibration_samples": study["calibration_samples"],
            "detectors": study["detectors"],
            "runs_simulated_or_loaded": n_runs,
            "simulation_s": t_sim,
            "detection_study_s": t_detect,
        },
        "detection_rows": study["rows"],
    }
    md = [
        "## Tennessee Eastman: per-fault detection\n",
        table.markdown(),
        delays.markdown(),
    ]
    if not args.no_suite:
        t2 = time.perf_counter()
        suite = load_suite(args.suite, quick=args.quick)
        bench_dir = out / "tep-bench"
        run_suite(suite, bench_dir, n_jobs=args.n_jobs, progress=True)
        rows = read_tidy(bench_dir)
        cls = classification_table(
            rows,
            caption=(
                f"Runs after a {TEP_PRESETS[classify].warmup_h:g}-h healthy warm-up. "
                "Our tep-studio runs and splits by run, not the Rieth (2017) data that the "
                "KitchinHUB TEP benchmark uses (which reports LSTM 99.14 %, LSTM-FCN 99.37 %, "
                "XGBoost 93.91 % there): not comparable number for number."
            ),
        )
        result["classification"] = _table_json(cls)
        result["meta"]["suite_s"] = time.perf_counter() - t2
        md += ["## Tennessee Eastman: 18-class classification\n", cls.markdown()]
    result["meta"]["total_s"] = time.perf_counter() - t0
    (out / "tep.json").write_text(json.dumps(result, indent=1, allow_nan=True), encoding="utf-8")
    (out / "tep.md").write_text("\n".join(md), encoding="utf-8")
    print("\n".join(md))
    print(f"wrote {out / 'tep.json'} in {result['meta']['total_s']:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
