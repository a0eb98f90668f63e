"""Episodes per second of the benchmark engine against the number of workers.

Run: python tests/speed/bench_suite.py [--episodes N] [--workers 1 2 4] [--no-ray]
Runs the ``smoke`` suite with N seeds per cell (2 cells x 2 planners x N episodes) into a
fresh store on the local backend (1, 2, ... worker processes) and on a local Ray cluster
(as many CPUs as workers), and prints episodes/s and the ratio to one local worker, all
in one run. Wall times include starting the workers (and the Ray cluster), as a user
sees them. Past the machine's cores the ratio stops growing.
"""

from __future__ import annotations

import argparse
import os
import tempfile

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from vo_gym.evaluation.backends import LocalBackend, RayBackend
from vo_gym.evaluation.suite import load_suite
from vo_gym.evaluation.suite_runs import run_suite


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8, help="seeds per cell (default 8)")
    parser.add_argument(
        "--workers", type=int, nargs="+", default=None,
        help="worker counts (default 1, 2 and the machine's cores if more)",
    )  # fmt: skip
    parser.add_argument("--no-ray", action="store_true", help="local backend only")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    workers = args.workers or sorted({1, 2, cores})
    suite = load_suite("smoke").select(episodes=args.episodes)
    total = len(suite.cells) * len(suite.planners) * args.episodes
    print(f"smoke suite, {total} episodes per run, {cores} cores")
    print(f"{'backend':8s} {'workers':>7s} {'wall [s]':>9s} {'episodes/s':>11s} {'ratio':>6s}")
    base = None
    configs = [("local", n) for n in workers]
    if not args.no_ray:
        configs += [("ray", n) for n in workers]
    for name, n in configs:
        backend = LocalBackend(n) if name == "local" else RayBackend(workers=n, num_cpus=n)
        with tempfile.TemporaryDirectory() as out:
            stats = run_suite(suite, out, backend)
        rate = stats.episodes_per_s
        base = base or rate
        print(f"{name:8s} {n:7d} {stats.wall_time_s:9.1f} {rate:11.2f} {rate / base:6.2f}")


if __name__ == "__main__":
    main()
