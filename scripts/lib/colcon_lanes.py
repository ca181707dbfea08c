"""
Spread the workspace's packages over lanes of `colcon test` by their test time, the longest first.

    colcon list --names-only | python3 scripts/lib/colcon_lanes.py N

Prints N lines, each the package names of one lane (space-separated, possibly empty): a greedy
longest-processing-time split (each package, longest first, to the lane with the least time so
far) of the seconds in SECONDS (measured by `scripts/test --colcon`, one package after another:
colcon's "Finished <<< PKG [Ns]"); a package not listed counts DEFAULT_SECONDS.  Within a lane
the packages keep colcon's order.  Update SECONDS when a package's tests grow or packages change.
"""

import sys

# s of `colcon test` per package: `scripts/test --colcon` in two lanes on this project's 2-core
# machine, load 5-7 from other work (2026-12-22; one package after another they took 0.85-0.9x).
# The packages split from vsfuzzy_experiments that day: the per-test times of the files they
# received, plus their linters.
SECONDS = {
    'vsfuzzy_experiments': 560,
    'vsfuzzy_tuning': 285,
    'scara_cia402': 211,
    'vsfuzzy_bringup': 200,
    'scara_board_link': 124,
    'vsfuzzy_ros': 67,
    'vsfuzzy_controller': 60,
    'scara_fake_hardware': 41,
    'vsfuzzy_analysis': 30,
    'scara_sim': 23,
    'vsfuzzy_msgs': 20,
    'path_planner': 17,
    'vsfuzzy_scenarios': 15,
    'vsfuzzy_bag': 15,
    'vsfuzzy_live': 10,
    'vsfuzzy_inference': 10,
    'scara_model': 10,
    'vsfuzzy_params': 8,
    'scara_hardware': 7,
}
DEFAULT_SECONDS = 20


def lanes(names: list[str], n: int) -> list[list[str]]:
    """Return ``n`` lanes of ``names`` (colcon's order kept within each lane)."""
    order = {name: k for k, name in enumerate(names)}
    load = [0.0] * n
    out: list[list[str]] = [[] for _ in range(n)]
    for name in sorted(names, key=lambda p: (-SECONDS.get(p, DEFAULT_SECONDS), order[p])):
        lane = min(range(n), key=lambda k: (load[k], k))
        load[lane] += SECONDS.get(name, DEFAULT_SECONDS)
        out[lane].append(name)
    return [sorted(lane, key=order.__getitem__) for lane in out]


def main() -> int:
    if len(sys.argv) != 2 or not sys.argv[1].isdigit() or int(sys.argv[1]) < 1:
        print('usage: colcon list --names-only | colcon_lanes.py N (N >= 1)', file=sys.stderr)
        return 2
    names = [line.strip() for line in sys.stdin if line.strip()]
    for lane in lanes(names, int(sys.argv[1])):
        print(' '.join(lane))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
