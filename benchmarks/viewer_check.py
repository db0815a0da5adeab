"""Open a recording in the real Rerun viewer, headless, time how long it takes to load, and take
screenshots at a few simulated times (the check that a recording opens on a useful layout).

    python benchmarks/viewer_check.py OUT_DIR_OR_RRD [--shots DIR] [--times 0.5,end] [--size 1600x900]

No screen or GPU is needed: the viewer of the rerun-sdk wheel runs with ``--headless`` (an offscreen
egui harness) on Mesa's software Vulkan driver (lavapipe). This script installs nothing; on Debian 12
the driver comes from

    apt-get install -y mesa-vulkan-drivers libvulkan1

(``WGPU_BACKEND=vulkan`` is set for the viewer unless already set; Mesa's GL driver does not work:
the viewer needs R32Float render targets that llvmpipe's GL lacks.)

What it measures, from the moment the viewer is asked to open the file (``ViewerClient.open``):

- ``index``: the viewer lists the recording with its timelines (the chunk index is in);
- ``loaded``: the picture at the last of ``--times`` is final: the time of the first of ``--stable``
  (3) identical rounds in a row of screenshots of the 3-D view and of the plot on screen (the viewer
  fetches the chunks on demand, so the picture keeps changing until the data it shows is in; it is
  rechecked at the end). A round takes 1.5-3 s under software rendering on 2 cores, so the time has
  about that resolution.

Then it moves the time cursor (``sim_time``) to each of ``--times`` (seconds, or ``end``), pauses,
waits until that picture is final (two identical rounds: the scrub time) and saves a full-window
screenshot per time as ``DIR/<stem>_t<time>.png``. It prints the views of
the blueprint the viewer shows (class, name, origin) with any errors they report, and a JSON line
``VIEWER_CHECK {...}`` with the numbers. Exit status 1 when a view reports an error or the file
does not load within ``--timeout`` seconds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _rrd_path(arg: str) -> Path:
    p = Path(arg)
    return p / "recording.rrd" if p.is_dir() else p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("recording", help="a tdem output folder or an .rrd file")
    ap.add_argument("--shots", default="viewer_shots", help="folder for the screenshots")
    ap.add_argument("--times", default="0.5,end",
                    help="comma-separated simulated times [s] (or 'end') to screenshot")
    ap.add_argument("--size", default="1600x900", help="viewer window size in points")
    ap.add_argument("--max-size", type=int, default=1600, help="longest side of a saved screenshot [px]")
    ap.add_argument("--timeout", type=float, default=180.0, help="give up loading after this [s]")
    ap.add_argument("--interval", type=float, default=0.5, help="pause between stability screenshots [s]")
    ap.add_argument("--stable", type=int, default=3, help="identical screenshot rounds that mean 'loaded'")
    args = ap.parse_args(argv)

    from rerun.experimental import ViewerClient

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from viz.viewer import rerun_executable

    rrd = _rrd_path(args.recording).resolve()
    if not rrd.is_file():
        sys.stderr.write(f"viewer_check: {rrd}: no such recording\n")
        return 2
    shots = Path(args.shots)
    shots.mkdir(parents=True, exist_ok=True)
    stem = rrd.parent.name if rrd.name == "recording.rrd" else rrd.stem

    port = _free_port()
    env = dict(os.environ)
    env.setdefault("WGPU_BACKEND", "vulkan")
    log = open(shots / f"{stem}_viewer.log", "w")
    t_spawn = time.perf_counter()
    proc = subprocess.Popen([rerun_executable(), "--headless", "--hide-welcome-screen", "--port", str(port),
                             "--window-size", args.size, "--renderer", env["WGPU_BACKEND"]],
                            stdout=log, stderr=subprocess.STDOUT, env=env)
    result: dict = {"recording": str(rrd), "size_mb": rrd.stat().st_size / 1e6, "window": args.size}
    status = 0
    try:
        viewer = None
        while viewer is None:
            try:
                viewer = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                viewer.get_state()
            except Exception:  # not listening yet
                viewer = None
                if proc.poll() is not None or time.perf_counter() - t_spawn > 60:
                    raise RuntimeError(f"the viewer did not start; see {log.name}")
                time.sleep(0.2)
        result["spawn_s"] = time.perf_counter() - t_spawn

        t0 = time.perf_counter()
        viewer.open(str(rrd))
        rec = None
        while rec is None:
            state = viewer.get_state()
            recs = [r for r in state.recordings if r.timelines and r.store_id.startswith("Recording:")]
            if recs and not state.loading:
                rec = recs[0]
            elif time.perf_counter() - t0 > args.timeout:
                raise RuntimeError("the recording did not load")
            else:
                time.sleep(0.05)
        result["index_s"] = time.perf_counter() - t0
        timelines = {tl.name: tl for tl in rec.timelines}
        sim = timelines.get("sim_time")
        if sim is None or sim.end is None:
            raise RuntimeError(f"no sim_time timeline in {rrd} (timelines: {sorted(timelines)})")
        end_s = sim.end * 1e-9
        result["sim_time_end_s"] = end_s
        result["opened_on_timeline"] = rec.current_timeline

        views = state.views
        print(f"{rrd}: {result['size_mb']:.2f} MB, sim_time 0 .. {end_s:.3f} s, "
              f"opened on timeline {rec.current_timeline!r}")
        for v in views:
            print(f"  view {v.view_class:<10} {v.name!r:<34} origin {v.origin}"
                  + ("" if v.visible else " (hidden)")
                  + "".join(f"\n      {r.severity}: {r.summary}" for r in v.reports))
        result["views"] = [{"class": v.view_class, "name": v.name, "origin": v.origin} for v in views]

        def when(spec: str) -> float:
            return end_s if spec.strip() == "end" else min(end_s, float(spec))

        times = [when(s) for s in args.times.split(",") if s.strip()]
        # Load: at the last time asked for (trails and plots show most there), until stable. Watch the
        # 3-D view and the first plot that is on screen (a view in a tab behind another has no picture).
        viewer.set_time("sim_time", duration=times[-1], play_state="paused")
        watch = [v.view_id for v in views if v.view_class == "3D"][:1]
        for v in views:
            if v.view_class == "TimeSeries":
                try:
                    viewer.take_screenshot(v.view_id, max_size=100)
                except ConnectionError:
                    continue
                watch.append(v.view_id)
                break
        def settle(need: int, since0: float) -> tuple[float, str, list[float]]:
            """Screenshot rounds until ``need`` identical ones in a row: (seconds after since0 at which
            the final picture was first seen, its digest, the duration of each round)."""
            last, since, same, rounds = None, 0.0, 0, []
            while same < need:
                ts = time.perf_counter()
                digest = hashlib.sha1(b"".join(viewer.take_screenshot(w, max_size=800) for w in watch)).hexdigest()
                rounds.append(time.perf_counter() - ts)
                if digest == last:
                    same += 1
                else:
                    last, since, same = digest, time.perf_counter() - since0, 1
                if time.perf_counter() - since0 > args.timeout:
                    raise RuntimeError("the picture did not settle")
                time.sleep(args.interval)
            return since, last, rounds

        # Loaded: the first of --stable identical rounds in a row at the last time asked for.
        since, final, shot_s = settle(args.stable, t0)
        result["loaded_s"] = since
        result["screenshot_round_s"] = shot_s
        print(f"  index in {result['index_s']:.2f} s, picture final {since:.1f} s after open "
              f"(then unchanged for {args.stable - 1} more rounds; {len(shot_s)} rounds of screenshots of "
              f"{len(watch)} views, {min(shot_s):.1f}-{max(shot_s):.1f} s each)")

        # Scrubbing: jump to each time, wait until its picture settles (2 identical rounds), save it.
        result["screenshots"], result["scrub_s"] = [], []
        for t in times:
            ts = time.perf_counter()
            viewer.set_time("sim_time", duration=t, play_state="paused")
            scrub, _, _ = settle(2, ts)
            png = viewer.take_screenshot(max_size=args.max_size)
            path = shots / f"{stem}_t{t:.2f}.png"
            path.write_bytes(png)
            result["screenshots"].append(str(path))
            result["scrub_s"].append(scrub)
            print(f"  t = {t:.2f} s: picture final {scrub:.1f} s after the jump -> {path} ({len(png) / 1e3:.0f} kB)")
        # The picture judged final must still be the same after everything else was drawn.
        viewer.set_time("sim_time", duration=times[-1], play_state="paused")
        _, again, _ = settle(2, time.perf_counter())
        result["stable_on_recheck"] = again == final
        if again != final:
            print("  warning: the picture changed after it was judged final: the load time is a lower bound")
        state = viewer.get_state()
        errors = [f"{v.name}: {r.summary}" for v in state.views for r in v.reports if r.severity == "error"]
        result["view_errors"] = errors
        status = 1 if errors else 0
    except RuntimeError as exc:
        sys.stderr.write(f"viewer_check: {exc}\n")
        result["error"] = str(exc)
        status = 1
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
    print("VIEWER_CHECK " + json.dumps(result))
    return status


if __name__ == "__main__":
    sys.exit(main())
