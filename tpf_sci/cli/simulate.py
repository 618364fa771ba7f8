"""The ``tpf-sci simulate`` parser (standard library only: usage errors come before the
numerical stack is imported); the work is `tpf_sci.cli.run_simulate.simulate_main`."""

from __future__ import annotations

import argparse

__all__ = ["add_simulate_parser"]


def add_simulate_parser(sub, common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``simulate`` subcommand."""
    p = sub.add_parser(
        "simulate",
        parents=[common],
        help="time histories of the 15 outputs of a variant (wheel speed profile or noise)",
    )
    p.add_argument("variant", help="model name, e.g. OL or CL_ISO_ACS_SN_OC")
    p.add_argument(
        "--profile",
        default="ramp:3000:0:600",
        help="stochastic, constant:RPM or ramp:START:STOP:SECONDS "
        "(default ramp:3000:0:600, a 10-minute run-down)",
    )
    p.add_argument("--duration", type=float, help="simulated seconds (default: the profile's)")
    p.add_argument("--dt", type=float, help="step, s (default 1/(20 f_top))")
    p.add_argument("--record-every", type=int, default=10, help="keep every N-th step")
    p.add_argument(
        "--fade-in",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="raise the wheel loads from 0 over this time (avoids the ringing of a sudden start)",
    )
    p.add_argument("--seed", type=int, default=0, help="white-noise seed (stochastic)")
    p.add_argument(
        "--out",
        default="simulation",
        metavar="DIR",
        help="folder for history.npz, history.csv and history.png",
    )
    p.set_defaults(func=_simulate)
    return p


def _simulate(args: argparse.Namespace) -> None:
    from tpf_sci.cli.run_simulate import simulate_main

    simulate_main(args)
