"""The results table of a sweep (one row per release: per run and block body; a failed run is
one row with its error) and the hazard statistics computed from it."""

from __future__ import annotations

import json
import math

import numpy as np

PERCENTILES = (50, 95, 99)


def _num(x):
    if x is None:
        return math.nan
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _value(v):
    return json.dumps(v) if isinstance(v, (list, dict)) else v


def rows(record: dict, columns: list[str]) -> list[dict]:
    """Table rows of one run record."""
    head = {"run_id": record["run_id"], "index": record["index"], "point": record["point"],
            "replicate": record["replicate"],
            "seed": -1 if record.get("seed") is None else int(record["seed"]),
            "status": record["status"], "error": record.get("error") or ""}
    head.update({c: _value(record["values"].get(c)) for c in columns})
    head.update({"dt": _num(record.get("dt")), "batch_size": record.get("batch_size", 0) or 0,
                 "simulated_time": _num(record.get("simulated_time")),
                 "wall_time": _num(record.get("wall_time"))})
    d = record.get("drapery")
    head["broken_wires"] = (int(d["broken_wires"]) if d else -1)
    head["max_tension_ratio"] = _num(d["max_tension_ratio"]) if d else math.nan
    if not record.get("bodies"):
        return [{**head, "body": "", "block": ""}]
    out = []
    for b in record["bodies"]:
        row = dict(head)
        row.update({"body": b["body"], "block": b.get("block") or "",
                    "mc_index": -1 if b.get("mc_index") is None else int(b["mc_index"]),
                    "mass": b["mass"], "state": b["state"], "run_out": _num(b["run_out"]),
                    "drop_height": _num(b["drop_height"]), "peak_speed": b["peak_speed"],
                    "peak_kinetic_energy": b["peak_kinetic_energy"], "impacts": b["impacts"],
                    "crossings": b.get("crossings", 0)})
        for name, key in (("release", "release_position"), ("final", "final_position"),
                          ("rest", "rest_position")):
            p = b.get(key) or [math.nan] * 3
            for axis, v in zip("xyz", p):
                row[f"{name}_{axis}"] = _num(v)
        for g, c in b.get("gauges", {}).items():
            row[f"{g}.crossed"] = c is not None
            for k in ("t", "speed", "kinetic_energy", "passing_height"):
                row[f"{g}.{k}"] = _num(c[k]) if c else math.nan
            pos = (c.get("position") if c else None) or [math.nan] * 3
            row[f"{g}.x"], row[f"{g}.y"] = _num(pos[0]), _num(pos[1])  # where it crossed
        for p, v in b.get("points", {}).items():
            row[f"{p}.reached"] = bool(v["reached"])
            row[f"{p}.min_distance"] = _num(v["min_distance"])
            row[f"{p}.kinetic_energy"] = _num(v["kinetic_energy_closest"])
        out.append(row)
    return out


def frame(records: list[dict], columns: list[str]):
    """A pandas DataFrame of every record's rows, sorted by run index then body."""
    import pandas as pd

    data = [r for rec in records for r in rows(rec, columns)]
    df = pd.DataFrame(data)
    if len(df):
        df = df.sort_values(["index", "body"], kind="stable").reset_index(drop=True)
    return df


def gauge_names(df) -> list[str]:
    return [c[: -len(".crossed")] for c in df.columns if c.endswith(".crossed")
            and f"{c[: -len('.crossed')]}.kinetic_energy" in df.columns]


def point_names(df) -> list[str]:
    return [c[: -len(".reached")] for c in df.columns if c.endswith(".reached")]


def _pct(values: np.ndarray) -> dict:
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    out = {f"p{p}": (float(np.percentile(v, p)) if v.size else None) for p in (50, 90, 95, 99)}
    out.update({"mean": float(v.mean()) if v.size else None, "max": float(v.max()) if v.size else None,
                "count": int(v.size)})
    return out


def _zone(x: np.ndarray, y: np.ndarray) -> dict:
    """Extent of a set of plan positions [m]: the P5-P95 range in x and in y and its widths."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return {"count": 0, "x_range_p5_p95": None, "y_range_p5_p95": None,
                "x_extent": None, "y_extent": None}
    xr = [float(np.percentile(x[ok], 5)), float(np.percentile(x[ok], 95))]
    yr = [float(np.percentile(y[ok], 5)), float(np.percentile(y[ok], 95))]
    return {"count": int(ok.sum()), "x_range_p5_p95": xr, "y_range_p5_p95": yr,
            "x_extent": xr[1] - xr[0], "y_extent": yr[1] - yr[0]}


def hazard(df) -> dict:
    """Hazard statistics over the successful releases of a results table: per gauge the
    probability of crossing it and percentiles of kinetic energy [J], speed [m/s] and passing
    height [m] of the releases that crossed; per point of interest the probability of reaching it;
    the run-out [m] distribution with its exceedance curve; the impact zone (percentiles of the
    final positions); broken wires when there is a drapery. Percentiles are numpy's (linear)."""
    ok = df[df["status"] == "ok"] if len(df) else df
    runs = df.drop_duplicates("run_id") if len(df) else df
    out: dict = {"runs": int(len(runs)),
                 "runs_ok": int((runs["status"] == "ok").sum()) if len(runs) else 0,
                 "runs_failed": int((runs["status"] != "ok").sum()) if len(runs) else 0,
                 "releases": int(len(ok)), "gauges": {}, "points": {}}
    n = len(ok)
    for g in gauge_names(df):
        crossed = ok[f"{g}.crossed"].astype(bool).to_numpy() if n else np.zeros(0, bool)
        sel = ok[crossed] if n else ok
        out["gauges"][g] = {
            "probability": float(crossed.mean()) if n else None,
            "crossed": int(crossed.sum()),
            "kinetic_energy": _pct(sel[f"{g}.kinetic_energy"].to_numpy() if n else []),
            "passing_height": _pct(sel[f"{g}.passing_height"].to_numpy() if n else []),
            "speed": _pct(sel[f"{g}.speed"].to_numpy() if n else []),
        }
        if f"{g}.x" in df.columns:  # where the releases that crossed it crossed it
            out["gauges"][g]["crossing_zone"] = _zone(sel[f"{g}.x"].to_numpy() if n else [],
                                                      sel[f"{g}.y"].to_numpy() if n else [])
    for p in point_names(df):
        reached = ok[f"{p}.reached"].astype(bool).to_numpy() if n else np.zeros(0, bool)
        out["points"][p] = {"probability": float(reached.mean()) if n else None,
                            "reached": int(reached.sum()),
                            "min_distance": _pct(ok[f"{p}.min_distance"].to_numpy() if n else [])}
    if n:
        # blocks that left the model (no run-out: they end outside it) are counted, not measured
        ro = np.sort(ok["run_out"].to_numpy(dtype=np.float64))
        left = int(np.sum(~np.isfinite(ro)))
        ro = ro[np.isfinite(ro)]
        out["run_out"] = {**_pct(ro), "std": float(ro.std()) if ro.size else None,
                          "left_domain": left,
                          "exceedance": {"distance": ro.tolist(),
                                         "probability": (1.0 - np.arange(ro.size) / ro.size).tolist()}}
        out["impact_zone"] = {f"final_{a}": _pct(ok[f"final_{a}"].to_numpy()) for a in "xy"}
        zone = _zone(ok["final_x"], ok["final_y"])
        for a in "xy":
            out["impact_zone"][f"{a}_range_p5_p95"] = zone[f"{a}_range_p5_p95"]
        for g in gauge_names(df):  # where the releases that crossed a gauge came to a stop
            crossed = ok[f"{g}.crossed"].astype(bool).to_numpy()
            out["impact_zone"][f"past_{g}"] = _zone(ok.loc[crossed, "final_x"], ok.loc[crossed, "final_y"])
        out["states"] = {str(k): int(v) for k, v in ok["state"].value_counts().items()}
        bw = ok.drop_duplicates("run_id")["broken_wires"].to_numpy()
        if np.any(bw >= 0):
            bw = bw[bw >= 0]
            out["drapery"] = {"broken_wires": _pct(bw), "probability_any_broken": float(np.mean(bw > 0))}
    return out


def efficiency(with_h: dict, without_h: dict) -> dict:
    """Drapery efficiency from the hazard statistics of a sweep with the drapery and one
    without: per gauge the relative reduction 1 - with/without of the kinetic energy and passing
    height percentiles, of the speed (mean and percentiles) and of the crossing probability, and
    of the extent (P95 - P5) in x and y of where the releases crossed it (``crossing_zone``) and
    came to a stop after crossing it (``stop_zone``); the reduction of the run-out percentiles and
    of the impact zone's x and y extent (P95 of the final positions minus P5)."""

    def red(a, b):
        return None if a is None or b in (None, 0) else float(1.0 - a / b)

    out: dict = {"gauges": {}, "points": {}}
    for g, w in with_h.get("gauges", {}).items():
        o = without_h.get("gauges", {}).get(g)
        if o is None:
            continue
        e = {"probability": {"with": w["probability"], "without": o["probability"],
                             "reduction": red(w["probability"], o["probability"])}}
        for key in ("kinetic_energy", "passing_height", "speed"):
            if key not in w or key not in o:
                continue
            e[key] = {s: {"with": w[key].get(s), "without": o[key].get(s),
                          "reduction": red(w[key].get(s), o[key].get(s))}
                      for s in ("mean", "p50", "p90", "p95", "p99") if s in w[key] and s in o[key]}
        for zone, wz, oz in (("crossing_zone", w.get("crossing_zone"), o.get("crossing_zone")),
                             ("stop_zone", with_h.get("impact_zone", {}).get(f"past_{g}"),
                              without_h.get("impact_zone", {}).get(f"past_{g}"))):
            if wz and oz:
                e[zone] = {f"{a}_extent": {"with": wz[f"{a}_extent"], "without": oz[f"{a}_extent"],
                                           "reduction": red(wz[f"{a}_extent"], oz[f"{a}_extent"])}
                           for a in "xy"}
        out["gauges"][g] = e
    for p, w in with_h.get("points", {}).items():
        o = without_h.get("points", {}).get(p)
        if o is not None:
            out["points"][p] = {"with": w["probability"], "without": o["probability"],
                                "reduction": red(w["probability"], o["probability"])}
    if "run_out" in with_h and "run_out" in without_h:
        out["run_out"] = {f"p{p}": {"with": with_h["run_out"][f"p{p}"], "without": without_h["run_out"][f"p{p}"],
                                    "reduction": red(with_h["run_out"][f"p{p}"], without_h["run_out"][f"p{p}"])}
                          for p in PERCENTILES}
        for a in "xy":
            zw = with_h["impact_zone"].get(f"{a}_range_p5_p95")
            zo = without_h["impact_zone"].get(f"{a}_range_p5_p95")
            if zw and zo:
                out[f"impact_zone_{a}_extent"] = {"with": zw[1] - zw[0], "without": zo[1] - zo[0],
                                                  "reduction": red(zw[1] - zw[0], zo[1] - zo[0])}
    return out
