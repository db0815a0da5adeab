"""Make throw_and_roll_measured.csv: the tutorial's "field" track. It is synthetic, made honestly
with the model itself and an effect the scenario does not have (rolling resistance mu_r = 0.04),
then 1 cm of Gaussian noise per coordinate, positions only, 50 Hz, and the clock started 0.1 s
before the release (so compare has an offset to find).

    python scenarios/measurement/make_measured.py
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def main():
    import dsl
    import tdem
    from tdem import effects as fx
    from tdem.app.comparison import Trials, model_at
    from tdem.app.measurement import Track, write
    from tdem.world import World

    tdem.init("cpu")
    c = dsl.compile(dsl.load(HERE / "throw_and_roll.yaml"))
    world = World(c.model, dt=c.timestep, safety=c.safety,
                  effects=[fx.builtin_class("rolling_resistance")({"coefficient": 0.04})])
    track = Trials(world, c.duration, c.output_every).run()
    rng = np.random.default_rng(2014)
    t = np.arange(0.0, 3.8, 0.02)
    p = model_at(track, 0, t) + rng.normal(0.0, 0.01, (t.size, 3))
    p[t < 0.1] = model_at(track, 0, np.zeros(1))[0] + rng.normal(0.0, 0.01, (int((t < 0.1).sum()), 3))
    p[t >= 0.1] = model_at(track, 0, t[t >= 0.1] - 0.1) + rng.normal(0.0, 0.01, (int((t >= 0.1).sum()), 3))
    write(HERE / "throw_and_roll_measured.csv", {"ball": Track(t, p)})


if __name__ == "__main__":
    main()
