"""A closed loop through fmpy: a heart FMU drives a network FMU, Gauss-Seidel; PNG plots.

    .venv/bin/python examples/closed_loop.py [NET.fmu] [--step 0.001] [--cycles 10] [--heart-rate 75]
        [--implicit | --monolithic | --coupled] [-o OUTDIR]

Without a network FMU it exports the hand-sized aorto-iliac bifurcation of testkit/ (input Q_in,
output P_in: any network FMU rom2fmu writes). The heart is ``rom2fmu heart`` with its
defaults; ``--heart-rate`` sets its ``period`` parameter (the same FMU serves every rate). The
master (rom2fmu.closed_loop.masters.gauss_seidel, fmpy's FMU2Slave) steps the heart with
the network's last inlet pressure, then the network with the heart's new aortic flow, at the
communication step ``--step``; ``--implicit`` repeats each step until heart and network agree
(needed for networks with a stiff inlet, such as the FMU of ``rom2fmu demo``); ``--monolithic``
writes the loop as one network FMU (``rom2fmu.fmu.couple.couple``'s default) and runs it with
``fmpy.simulate_fmu`` instead of a master; ``--coupled`` writes the coupling FMU
(``couple(..., mode="implicit")``: the two FMUs inside one FMU that iterates every step to
agreement) and runs it the same way. Writes OUTDIR/cap_pressures.png (every cap's pressure over the
run) and OUTDIR/pv_loop.png (the ventricle's pressure-volume loop of the last cycle; the volume
is the initial volume plus the integral of mitral inflow minus aortic outflow).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testkit/ is at the repository root

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import fmpy  # noqa: E402
import numpy as np  # noqa: E402

from testkit.demo_network import demo_network  # noqa: E402
from rom2fmu.closed_loop.heart import HeartParameters  # noqa: E402
from rom2fmu.closed_loop.masters import gauss_seidel  # noqa: E402
from rom2fmu.fmu.couple import couple  # noqa: E402
from rom2fmu.fmu.export import build_fmu  # noqa: E402
from rom2fmu.fmu.heart import build_heart_fmu  # noqa: E402
from rom2fmu.physics import MMHG  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("network", nargs="?", help="network FMU (default: the built-in bifurcation)")
    parser.add_argument("-o", "--outdir", default="closed_loop_example", help="output folder")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step in s (default 0.001)")
    parser.add_argument("--cycles", type=int, default=10, help="heart beats to simulate (default 10)")
    parser.add_argument("--heart-rate", type=float, default=75.0, help="beats per minute (default 75)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--implicit", action="store_true", help="iterate every step to agreement (stable for any network)")
    mode.add_argument("--monolithic", action="store_true", help="one network FMU of the whole loop, run by fmpy")
    mode.add_argument("--coupled", action="store_true", help="the coupling FMU (heart and network iterated to "
                      "agreement inside its doStep), run by fmpy")
    args = parser.parse_args()

    outdir = Path(args.outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    heart_params = HeartParameters()
    heart = outdir / "heart.fmu"
    build_heart_fmu(heart, heart_params)
    heart_params.period = 60.0 / args.heart_rate
    network = Path(args.network) if args.network else outdir / "network.fmu"
    if not args.network:
        build_fmu(demo_network(), network)

    t_end = args.cycles * heart_params.period
    if args.monolithic or args.coupled:
        loop = couple(heart, network, outdir / "loop.fmu", mode="monolithic" if args.monolithic else "implicit",
                      step=min(args.step, 1e-3))
        start = time.perf_counter()
        r = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=args.step,
                              start_values={"heart.period": heart_params.period})
        wall = time.perf_counter() - start
        t, v = r["time"], {name: r[name] for name in r.dtype.names}
        kind = "one network FMU" if args.monolithic else "the coupling FMU"
        print(f"{args.cycles} beats as {kind}, output every {args.step * 1e3:g} ms: {wall:.1f} s wall time")
    else:
        result = gauss_seidel(heart, network, t_end=t_end, step=args.step, implicit=args.implicit,
                              parameters={"heart": {"period": heart_params.period}})
        t, v = result.time, result.values
        print(f"{args.cycles} beats, {len(t) - 1} communication steps of {args.step * 1e3:g} ms "
              f"({result.passes_per_step:.2f} passes each): {result.wall_time:.1f} s wall time")

    caps = sorted(k for k in v if k.startswith("network.P_") and k != "network.P_in")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for name in caps:
        ax.plot(t, v[name] / MMHG, label=name.removeprefix("network.P_"))
    ax.set(xlabel="time [s]", ylabel="pressure [mmHg]", title=f"cap pressures, closed loop at {args.step * 1e3:g} ms")
    ax.legend()
    fig.tight_layout()
    fig.savefig(outdir / "cap_pressures.png", dpi=120)

    inflow = v["heart.Q_mv"] - v["heart.Q_ao"]  # mL/s into the ventricle
    volume = heart_params.V_initial + np.concatenate([[0.0], np.cumsum(0.5 * (inflow[1:] + inflow[:-1]) * np.diff(t))])
    last = t >= t_end - heart_params.period - 1e-9
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(volume[last], v["heart.P_lv"][last] / MMHG)
    ax.set(xlabel="ventricular volume [mL]", ylabel="ventricular pressure [mmHg]", title="pressure-volume loop, last beat")
    fig.tight_layout()
    fig.savefig(outdir / "pv_loop.png", dpi=120)
    q = v["heart.Q_ao"][last]
    p_in = v["network.P_in"][last] / MMHG
    print(f"last beat: cardiac output {q.mean() * 0.06:.2f} L/min, inlet pressure {p_in.max():.0f}/{p_in.min():.0f} mmHg, "
          f"stroke volume {np.ptp(volume[last]):.0f} mL")
    print(f"wrote {outdir / 'cap_pressures.png'} and {outdir / 'pv_loop.png'}")


if __name__ == "__main__":
    main()
