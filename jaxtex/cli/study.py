"""``jaxtex study``: the preprint's design studies as ensemble grids of drapes.

    jaxtex study shear --out DIR [--seeds 3] [--workers N] [drape options...]
    jaxtex study anisotropy|bending|inclusions|sphere|sphere-bending --out DIR ...
    jaxtex study inclusions-frame --out DIR [--seeds 3] [--sample A] [--element 5mm]
                                 [--steps 8]

Studies (optimize/studies.py): ``shear`` a1212/a1111 (3/1000, 1/1000, 3/10000) x cut
angle 0/10/20/30 deg; ``anisotropy`` a1111/a2222 x 1/2/4 x cut angle; ``bending`` D x
1/4/16/64; ``inclusions`` 0..3 x 0..3 stiff square inclusions; ``sphere``
a1212/a1111 (3/1000, 1/1000, 3/10000) and ``sphere-bending`` D x 1/4/16, a 440 mm sheet
draped over a rigid sphere under gravity (``jaxtex drape --mold sphere``). Sample A's sheet in the
seed physics (the preprint's model) at 10 mm elements unless drape options say
otherwise. Every member runs on the sweep runner (parallel, resumable) into DIR; then
DIR/study.json (per cell: members and ensemble statistics) and DIR/study.png (the grid of
height maps). Exit 1 if a member did not complete.

``inclusions-frame`` is the study's shear-frame half (optimize/frame_inclusions.py): the
400 mm picture frame of the sample's unit-cell shear law with 0..3 x 0..3 stiff
inclusions, sheared to 40 deg; members run one after another in this process
(resumable), ``--workers`` and ``--scheduler`` do not apply.
"""

from __future__ import annotations

import argparse

from jaxtex.cli.sweep import add_runner_options

FRAME_STUDY = "inclusions-frame"


def register(subparsers) -> None:
    from optimize.studies import STUDIES

    p = subparsers.add_parser("study", help="the preprint's design studies as ensemble "
                              "grids of drapes", description=__doc__, allow_abbrev=False,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", choices=sorted(STUDIES) + [FRAME_STUDY], help="which study")
    p.add_argument("--seeds", default="3", metavar="N",
                   help="imperfection seeds per cell (default 3)")
    add_runner_options(p)
    # options this parser does not know go to jaxtex drape (jaxtex.cli.main)
    p.set_defaults(func=run, pass_through=True)


def run(args) -> int:
    from jaxtex.cli._common import integer, print_table
    from optimize.studies import run_study, study_table
    from optimize.sweep import options_from_argv

    options = options_from_argv(getattr(args, "extra", []) or [])
    if args.name == FRAME_STUDY:
        return _run_frame_study(args, options)
    rep = run_study(args.name, args.out, seeds=integer("--seeds", args.seeds),
                    options=options, workers=integer("--workers", args.workers),
                    scheduler=args.scheduler, retry_failed=args.retry_failed,
                    progress=not args.quiet)
    print_table(*study_table(rep))
    print(f"study {args.name}: {len(rep['cells'])} cells x {rep['seeds']} seeds, "
          f"{rep['failed']} not completed -> {args.out}/study.json, study.png")
    return 1 if rep["failed"] else 0


def _run_frame_study(args, options: dict) -> int:
    from jaxtex.cli._common import integer, print_table
    from jaxtex.errors import JaxtexError
    from jaxtex.units import parse_length
    from optimize.frame_inclusions import run_frame_study, study_table

    extra = sorted(set(options) - {"sample", "element", "steps"})
    if extra:
        raise JaxtexError(f"study {FRAME_STUDY}: options {extra} do not apply (it takes "
                          "--seeds, --sample, --element, --steps)")
    kw = {"sample": str(options.get("sample", "A"))}
    if "element" in options:
        kw["element_m"] = parse_length(options["element"], "--element")
    if "steps" in options:
        kw["n_steps"] = integer("--steps", options["steps"], minimum=2)
    rep = run_frame_study(args.out, seeds=integer("--seeds", args.seeds),
                          retry_failed=args.retry_failed, progress=not args.quiet, **kw)
    print_table(*study_table(rep))
    print(f"study {FRAME_STUDY}: {len(rep['cells'])} cells x {rep['seeds']} seeds, "
          f"{rep['failed']} cells incomplete -> {args.out}/study.json, study.png")
    return 1 if rep["failed"] else 0
