"""Record seeded episodes of the single environments on static fields (no moving obstacles).

    PYTHONPATH=/path/to/other/checkout python tests/envs/make_static_reference.py OUT.npz

writes, for every case of :data:`CASES`, the observations, rewards, terminations, truncations
and info positions / clearances of the episode, so that a test can check that the current code
flies exactly the same trajectories (``tests/envs/static_reference.npz`` was made from the code
before moving obstacles were added). Actions: a pull towards the goal plus fixed pseudo-random
jitter from ``numpy.random.default_rng(seed)``, so that episodes see collisions and successes.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import radar_avoid_gym  # noqa: F401  (registers the ids)

#: (name, env id, env kwargs, seed, steps at most)
CASES = (
    ("forest2d", "RadarAvoid2D-v0", dict(field="forest"), 0, 150),
    (
        "forest2d_dense",
        "RadarAvoid2D-v0",
        dict(field="forest", density=0.2, tree_radius=0.6, start=(0.0, 0.0), goal=(6.0, 0.0), padding=6.0),
        1,
        150,
    ),
    (
        "urban2d",
        "RadarAvoid2D-v0",
        dict(field="urban", radar_bins=5, radar_range_noise=0.1, radar_miss_prob=0.05, radar_false_alarm_prob=0.02),
        2,
        150,
    ),
    ("mixed3d", "RadarAvoid3D-v0", dict(field="mixed"), 3, 150),
    (
        "mixed3d_dense",
        "RadarAvoid3D-v0",
        dict(
            field="mixed", density=5.0, start=(0.0, 0.0, 3.0), goal=(8.0, 0.0, 3.0), padding=6.0, radar_bins=4, dt=0.1
        ),
        4,
        150,
    ),
    ("village3d", "RadarAvoid3D-v0", dict(field="village", max_flight_time=4.0), 5, 150),
)

#: the arrays recorded per case (name_field in the file)
FIELDS = ("obs", "reward", "terminated", "truncated", "position", "clearance")


def record(env_id: str, kwargs: dict, seed: int, steps: int) -> dict[str, np.ndarray]:
    """One episode from ``reset(seed=seed)``, at most ``steps`` steps."""
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    pull = u.goal - u.start
    pull = 0.8 * pull / np.linalg.norm(pull)
    rng = np.random.default_rng(seed)
    out = {k: [] for k in FIELDS}

    def keep(o, r, te, tr, inf):
        out["obs"].append(np.asarray(o))
        out["reward"].append(r)
        out["terminated"].append(te)
        out["truncated"].append(tr)
        out["position"].append(np.asarray(inf["position"], float))
        out["clearance"].append(float(inf["clearance"]))

    keep(obs, 0.0, False, False, info)
    for _ in range(steps):
        a = (pull + rng.uniform(-0.9, 0.9, pull.shape)).astype(np.float32)
        obs, r, te, tr, info = env.step(a)
        keep(obs, float(r), bool(te), bool(tr), info)
        if te or tr:
            break
    env.close()
    return {k: np.array(v) for k, v in out.items()}


def record_all() -> dict[str, np.ndarray]:
    """Every case, flattened to ``{case}_{field}`` arrays."""
    data = {}
    for name, env_id, kwargs, seed, steps in CASES:
        for k, v in record(env_id, kwargs, seed, steps).items():
            data[f"{name}_{k}"] = v
    return data


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    np.savez_compressed(argv[1], **record_all())
    print(f"{argv[1]}: {len(CASES)} episodes recorded with {radar_avoid_gym.__file__}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
