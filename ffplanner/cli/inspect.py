"""``ffplanner inspect (--robot NAME | URDF | system.yaml) [--json]``: joints, frames,
masses, DOF and a ``system.yaml`` skeleton to start from."""

from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser(
        "inspect",
        help="list a robot's joints, frames and masses; print a system.yaml skeleton",
        description="List the joints (type, axis, limits, nq/nv), frames, body masses and DOF "
        "of a robot by name (--robot), a URDF or a system file (then also its "
        "actuated, passive and locked joints and the counts), and a system.yaml "
        "skeleton to start from. --json prints one JSON object for scripts.",
    )
    p.add_argument("source", nargs="?", metavar="FILE", help="a URDF or a system.yaml")
    p.add_argument("--robot", metavar="NAME", help="an example-robot-data robot (ur5, panda, ...)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the listing")
    p.set_defaults(func=run)


def run(args) -> int:
    from ffplanner.errors import ConfigError
    from ffplanner.model.inspect import as_json_ready, describe, text

    if (args.robot is None) == (args.source is None):
        raise ConfigError(
            "give either FILE or --robot NAME",
            field="inspect",
            expected="a URDF, a system.yaml, or --robot NAME",
        )
    desc = describe(args.source, robot=args.robot)
    print(json.dumps(as_json_ready(desc), indent=1) if args.json else text(desc))
    return 0
