#!/usr/bin/env python3
"""Checks the test image's steps (QEMU) against the host build's and summarises the counts.

usage: check_image.py HOST_OUT TARGET_OUT [--cpi CPI] [--scalar double|float|float-vs-double]
Every "step" line must exist on both sides with the same status and tau and commands equal
to RTOL relative (ATOL absolute near zero), the tolerances of --scalar: both sides double,
both float, or a float build against the double one (TARGET_OUT the float side). "count" lines
are SysTick ticks at the processor clock under -icount, converted to instructions with the
image's calibration loop."""
import argparse
import statistics
import struct
import sys

# (rtol, atol in rad, N, s where a command crosses zero, status bits allowed to differ)
TOLERANCES = {
    # libm (glibc / newlib) and Eigen's SSE2 sums differ in ulps
    "double": (1e-9, 1e-12, 0),
    # the same float code: libm's float functions (glibc / newlib) differ in ulps
    "float": (1e-5, 1e-6, 0x10 | 0x20 | 0x40 | 0x80),
    # float against double: the projection's float tolerances (tau to 1e-5 s) and float
    # rounding in the law; near the figure8's rest ends (|z_d'| below float's
    # degenerate_speed) the projection's diagnostics differ: clamped, degenerate, fallback,
    # not converged (embedded/README.md)
    "float-vs-double": (2e-3, 2e-4, 0x10 | 0x20 | 0x40 | 0x80),
}


def bits_to_double(h: str) -> float:
    return struct.unpack(">d", bytes.fromhex(h))[0]


def parse(path):
    steps, counts, info = {}, {}, []
    with open(path) as f:
        for line in f:
            w = line.split()
            if not w:
                continue
            if w[0] == "step":
                steps[(w[1], int(w[2]))] = ([bits_to_double(x) for x in w[3:8]], int(w[8]))
            elif w[0] == "count":
                counts.setdefault(w[1], []).append(int(w[3]))
            else:
                info.append(w)
    return steps, counts, info


def percentile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("host")
    ap.add_argument("target")
    ap.add_argument("--cpi", type=float, default=1.25,
                    help="cycles per instruction of the cycle model (embedded/README.md)")
    ap.add_argument("--scalar", choices=sorted(TOLERANCES), default="double")
    args = ap.parse_args()
    RTOL, ATOL, status_free = TOLERANCES[args.scalar]
    host, _, _ = parse(args.host)
    target, counts, info = parse(args.target)
    if not host or set(host) != set(target):
        print(f"FAIL: step sets differ (host {len(host)}, target {len(target)})")
        return 1
    names = ["tau", "thrust", "roll", "pitch", "yaw_rate"]
    worst = [0.0] * 5
    bad = 0
    status_diffs = 0
    for key in sorted(host):
        (hv, hs), (tv, ts) = host[key], target[key]
        status_diffs += hs != ts
        if (hs ^ ts) & ~status_free:
            print(f"FAIL {key}: status host {hs} target {ts}")
            bad += 1
            continue
        for i, (a, b) in enumerate(zip(hv, tv)):
            err = abs(a - b)
            scale = max(abs(a), abs(b))
            if err > ATOL + RTOL * scale:
                print(f"FAIL {key} {names[i]}: host {a!r} target {b!r}")
                bad += 1
            if scale > 0:
                worst[i] = max(worst[i], err / max(scale, ATOL / RTOL))
    print(f"steps compared ({args.scalar}): {len(host)}, mismatches: {bad} (rtol {RTOL:g}, atol {ATOL:g})")
    if status_free:
        print(f"steps whose projection diagnostics (0x{status_free:x}) differ: {status_diffs}")
    print("largest relative difference: " + ", ".join(f"{n} {w:.2e}" for n, w in zip(names, worst)))
    calib = [w for w in info if w[0] == "calibration"]
    if calib and counts:
        insns, ticks = int(calib[-1][1]), int(calib[-1][2])
        per_tick = insns / ticks
        print(f"calibration: {insns} instructions = {ticks} ticks ({per_tick:.4f} instructions/tick)")
        print(f"{'case':14s} {'steps':>5s} {'median insns':>12s} {'p99':>9s} {'max':>9s}"
              f" {'median cyc':>10s} {'max cyc':>9s}  (cycles = {args.cpi} x instructions)")
        # Warm: a moving reference and the warm projection held (not the first step, no
        # fallback to the global search, not at rest, not arrived).
        slow = 0x40 | 0x200 | 0x800
        for name, c in counts.items():
            c = [x * per_tick for x in c[:-1]]  # the last step is the non-finite state
            warm = [x for k, x in enumerate(c) if k > 0 and not target[(name, k)][1] & slow]
            for label, xs in ((name, c), (name + " warm", warm)):
                if not xs:
                    continue
                med, p99, mx = statistics.median(xs), percentile(xs, 0.99), max(xs)
                print(f"{label:14s} {len(xs):5d} {med:12.0f} {p99:9.0f} {mx:9.0f}"
                      f" {med * args.cpi:10.0f} {mx * args.cpi:9.0f}")
    for w in info:
        if w[0] in ("sizeof", "heap", "allocations", "stack", "done", "error", "terminate:"):
            print(" ".join(w))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
