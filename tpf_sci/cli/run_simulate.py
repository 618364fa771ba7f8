"""The work of ``tpf-sci simulate`` (its parser is `tpf_sci.cli.simulate`, standard library only):
build the model, simulate the variant (`tpf_sci.analysis.timedomain.simulate_variant`), write
``history.npz``, ``history.csv`` and ``history.png``."""

from __future__ import annotations

import argparse
import math

from blocks.execution import progress_bar
from tpf_sci.analysis import timedomain
from tpf_sci.cli.args import loaded_vectors, reporter
from tpf_sci.cli.outputs import check_output_dir
from tpf_sci.model.simulation import build_model
from tpf_sci.model.variants import components_of

__all__ = ["simulate_main"]


def simulate_main(args: argparse.Namespace) -> None:
    """``tpf-sci simulate``: build the model, simulate, write npz, CSV and a figure."""
    components_of(args.variant)
    _check_options(args)
    profile = timedomain.parse_profile(args.profile)
    duration = args.duration or (profile.t_s[-1] if profile and profile.t_s[-1] > 0 else None)
    if duration is None:
        raise ValueError("--duration is needed for this profile")
    out = check_output_dir(args.out, "--out")
    design, constants = loaded_vectors(args)
    model = build_model(design, constants, cache_dir=args.cache, progress=reporter(not args.quiet))
    out.mkdir(exist_ok=True)
    f_top = timedomain.top_frequency(model, timedomain.wheel_assembly(model), profile)
    dt = args.dt or 1.0 / (timedomain.DEFAULT_STEPS_PER_CYCLE * f_top)
    n_steps = max(1, round(duration / dt))
    with progress_bar(n_steps, None if not args.quiet else False, "steps") as bar:
        last = [0]

        def tick(done: int) -> None:
            bar.update(done - last[0])
            last[0] = done

        result = timedomain.simulate_variant(
            model,
            args.variant,
            duration,
            profile,
            dt,
            args.seed,
            args.record_every,
            tick,
            fade_in_s=args.fade_in,
        )
    paths = timedomain.write_history(result, out)
    print(f"wrote {', '.join(str(p) for p in paths)}")


def _check_options(args: argparse.Namespace) -> None:
    """Refuse option values that cannot mean anything, naming the option."""
    for name, value in (("--duration", args.duration), ("--dt", args.dt)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number of seconds, got {value}")
    if not (math.isfinite(args.fade_in) and args.fade_in >= 0):
        raise ValueError(f"--fade-in must be >= 0 seconds, got {args.fade_in}")
    if args.record_every < 1:
        raise ValueError(f"--record-every must be >= 1, got {args.record_every}")
