"""`fisheye run CONFIG... [--out DIR] [--force]`: configs one after the other, then a summary."""

import sys

from pipeline.commands import config_arguments


def add_arguments(parser):
    config_arguments(parser, many=True)
    parser.add_argument("--force", action="store_true", help="ignore cached stage outputs")


def summary_table(summaries):
    lines = ["| config | status | images | observations | sigma0 px | seconds | report / reason |",
             "|---|---|---|---|---|---|---|"]
    for s in summaries:
        sigma = f"{s.sigma0_px:.4f}" if s.sigma0_px is not None else "-"
        lines.append(f"| {s.config} | {s.status} | {s.images} | {s.observations} | {sigma} | "
                     f"{s.seconds:.1f} | {s.report or s.message} |")
        for failure in s.image_failures:
            lines.append(f"|   image {failure.get('image')} | {failure.get('status')} | | | | | "
                         f"{failure.get('message', '')} |")
    return "\n".join(lines)


def main(args):
    from pipeline.workflow.run import run_config

    if args.out and len(args.configs) > 1:
        print("fisheye run: error: --out takes one config; give each config its output.dir",
              file=sys.stderr)
        return 2
    summaries = []
    for path in args.configs:
        summary = run_config(path, args.out, args.force)
        if summary.exit_code:
            print(f"fisheye run: error: {summary.message}", file=sys.stderr)
        summaries.append(summary)
    if len(summaries) > 1 or summaries[0].status == "ok":
        print(summary_table(summaries))
    for s in summaries:
        if s.report:
            print(f"report: {s.report}")
    return max(s.exit_code for s in summaries)
