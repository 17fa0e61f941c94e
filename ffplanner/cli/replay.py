"""``ffplanner replay RUN_DIR``: replay the planned controls in an independent simulator.

Writes ``replay.json`` and ``replay.png`` into the run folder and prints the output
deviation (max and RMS per output). With ``--kp/--kd`` it also replays the same PD
feedback with and without the feed-forward.
"""

from __future__ import annotations

from ..errors import ConfigError
from ..replay import METHODS, ReplayOptions, replay, system_for_run, write_replay


def _gains(text: str | None, flag: str) -> tuple[float, ...]:
    if text is None:
        return (0.0,)
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"got {text!r}", field=flag,
                          expected="a number or comma-separated numbers, one per actuator") from None
    return vals


def register(sub) -> None:
    p = sub.add_parser("replay", help="replay the planned u(t) by forward simulation "
                                      "(Pinocchio ABA + SciPy) and report the output deviation")
    p.add_argument("run", help="run folder (with result.npz)")
    p.add_argument("--task", help="task file the run was planned from (default: recorded in the "
                                  "run, else system.yaml beside the URDF)")
    p.add_argument("--system", help="system file, if no task is given")
    p.add_argument("--method", default="DOP853", choices=METHODS, help="solve_ivp method")
    p.add_argument("--rtol", type=float, default=1e-10, help="relative tolerance (1e-10)")
    p.add_argument("--atol", type=float, default=1e-10, help="absolute tolerance (1e-10)")
    p.add_argument("--kp", help="PD stiffness on the actuated joints (one or per actuator)")
    p.add_argument("--kd", help="PD damping on the actuated joints (one or per actuator)")
    p.add_argument("--samples", type=int, default=None,
                   help="output samples per grid interval (default 4 when the task is known, "
                        "else 1 = the nodes)")
    p.add_argument("--no-plot", action="store_true", help="do not write replay.png")
    p.set_defaults(func=run)


def run(args) -> int:
    result, system, reference = system_for_run(args.run, task=args.task, system_file=args.system)
    samples = args.samples if args.samples is not None else (4 if reference is not None else 1)
    kp, kd = _gains(args.kp, "--kp"), _gains(args.kd, "--kd")
    base = dict(method=args.method, rtol=args.rtol, atol=args.atol, samples_per_interval=samples)
    replays = {"feedforward": replay(result, system, ReplayOptions(**base), reference=reference)}
    opts_fb = ReplayOptions(**base, kp=kp, kd=kd)
    if opts_fb.has_feedback:
        replays["feedforward+pd"] = replay(result, system, opts_fb, reference=reference,
                                           check=False)
        replays["pd_only"] = replay(result, system,
                                    ReplayOptions(**base, kp=kp, kd=kd, feedforward=False),
                                    reference=reference, check=False)
    written = write_replay(args.run, replays, plot=not args.no_plot)
    if not result.converged:
        print(f"warning: the run did not converge (status {result.status.value})")
    print(f"replay of {args.run} ({result.meta.get('nodes', len(result.t))} nodes, "
          f"{args.method}, rtol {args.rtol:g}, u piecewise linear)")
    for name, r in replays.items():
        print(f"  {name}:")
        for out, s in r.stats["outputs"].items():
            unit = "m" + s.get("unit", "m")  # mm or mrad
            print(f"    {out:12s} max {s['max'] * 1e3:10.4f} {unit:4s} rms {s['rms'] * 1e3:10.4f} "
                  f"{unit:4s} (max at t = {s['t_max']:.3f} s)")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
