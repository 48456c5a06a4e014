"""``loopbend validate``: the paper's FE cases against the model, and the hold-out check."""

from __future__ import annotations

import argparse
import json

from app.cli.common import StatusLine, progress_counter


def cmd_validate(args: argparse.Namespace) -> int:
    if getattr(args, "holdout", False):
        return cmd_validate_holdout(args)
    from solver.api import moment_driven_table, validate_against_paper

    if args.json and args.moments:
        columns = moment_driven_table(progress=progress_counter("moment-driven columns"))
        print(json.dumps([c.as_dict() for c in columns], indent=2))
        return 0
    rows = [row.as_dict() for row in validate_against_paper()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print("The paper's FE cases with the bend angles it prints:\n")
    print(_paper_table(rows))
    columns = moment_driven_table(progress=progress_counter("moment-driven columns"))
    print(
        "\nThe FE's own controls, the moment pairs m1 / m2 (N mm, h = "
        "case.mechanics.bend_element_length_mm), one column per mechanism of MODEL.md 5.2:\n"
    )
    print(_moment_table(columns))
    return 0


def _moment_table(columns: list) -> str:
    """Markdown: FE case x quantity rows, FE then one column per model variant."""
    from solver.api import FE_BODILY_LIMIT_DEG, FE_LEG_ANGLES_DEG, FE_OPTIMUM_NMM

    def cell(value: object, fmt: str) -> str:
        return "-" if value is None else fmt.format(value)

    names = [c.name for c in columns]
    lines = [
        "| FE case (m1 / m2, N mm) | quantity | FE | " + " | ".join(names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    quantities = (
        ("tip (deg)", "tip_deg", "fe_tip_deg", "{:+.2f}"),
        ("rotation (deg)", "rotation_deg", "fe_rotation_deg", "{:+.2f}"),
        ("mesial (mm)", "mesial_mm", "fe_mesial_mm", "{:.2f}"),
        ("net force (N)", "net_force_N", "fe_net_force_N", "{:.2f}"),
        ("anchorage mesial (mm)", "anchorage_mesial_mm", None, "{:+.2f}"),
        ("anchorage tip (deg)", "anchorage_tip_deg", None, "{:+.2f}"),
    )
    for i, first in enumerate(columns[0].rows):
        for label, key, fe_key, fmt in quantities:
            fe = cell(getattr(first, fe_key), fmt) if fe_key else "-"
            if first.fe_tip_deg is None and key in ("tip_deg", "rotation_deg"):
                fe = f"under {FE_BODILY_LIMIT_DEG:g}"
            model = [cell(getattr(c.rows[i], key), fmt) for c in columns]
            lines.append(f"| {first.label} | {label} | {fe} | " + " | ".join(model) + " |")
    for k, name in enumerate(("m1", "m2")):
        model = [cell(c.optimal_m1_Nmm if k == 0 else c.optimal_m2_Nmm, "{:.0f}") for c in columns]
        lines.append(
            f"| optimum (bodily) | {name} (N mm) | {FE_OPTIMUM_NMM[k]:.0f} | "
            + " | ".join(model)
            + " |"
        )
    for j, (pair, fe) in enumerate(FE_LEG_ANGLES_DEG.items()):
        model = [
            f"{c.leg_angles[j]['tip_back_deg']:.1f} / {c.leg_angles[j]['toe_in_deg']:.2f}"
            for c in columns
        ]
        lines.append(
            f"| {pair[0]:.0f} / {pair[1]:.0f} | leg angles TB / TI (deg) | {fe[0]} / {fe[1]} | "
            + " | ".join(model)
            + " |"
        )
    return "\n".join(lines)


def _paper_table(rows: list[dict]) -> str:
    def cell(value: object, fmt: str = "{:+.2f}") -> str:
        return "-" if value is None else fmt.format(value)

    lines = ["| bends TB / TI (deg) | quantity | paper (FE) | model |", "|---|---|---|---|"]
    for row in rows:
        label = row["label"]
        for key, unit in (
            ("tip", "deg"),
            ("rotation", "deg"),
            ("mesial", "mm"),
            ("net_force", "N"),
        ):
            paper, model = row.get(f"paper_{key}_{unit}"), row.get(f"model_{key}_{unit}")
            if paper is None and model is None:
                continue
            lines.append(f"| {label} | {key} ({unit}) | {cell(paper)} | {cell(model)} |")
    return "\n".join(lines)


def cmd_validate_holdout(args: argparse.Namespace) -> int:
    from solver.api import COUPLING_FIT, coupling_holdout, holdout, holdout_table

    progress = StatusLine("hold-out")
    folds = holdout(progress=lambda k, n: progress.update(f"fold {k} of {n} fitted"))
    coupling = coupling_holdout(
        progress=lambda k, n: progress.update(f"coupling fold {k} of {n} fitted")
    )
    progress.done("done")
    if args.json:
        from dataclasses import asdict

        out = {"default": [asdict(f) for f in folds]}
        out.update({f"coupling_{frame}": [asdict(f) for f in fs] for frame, fs in coupling.items()})
        print(json.dumps(out, indent=2))
    else:
        print(holdout_table(folds))
        for frame, fs in coupling.items():
            print(f"\nFitted {', '.join(COUPLING_FIT)}; the {frame} frame's angles:\n")
            print(holdout_table(fs))
    return 0


def add_validate_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend validate``: paper against model."""
    p = sub.add_parser(
        "validate",
        help="the paper's three FE cases, paper against model: with its bend angles, and "
        "driven by its moment pairs for each mechanism of MODEL.md 5.2",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--moments",
        action="store_true",
        help="with --json: the moment-driven columns instead of the angle table",
    )
    p.add_argument(
        "--holdout",
        action="store_true",
        help="fit on two FE cases (driven by the FE's moments), predict the third",
    )
    p.set_defaults(func=cmd_validate)
