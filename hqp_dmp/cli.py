"""The ``hqp-dmp`` command: one entry point, a subcommand per application module."""

import importlib
import sys

# Each module exposes ``main(argv: list[str] | None) -> int`` with its own argparse parser.
SUBCOMMANDS = {
    'run': ('hqp_dmp.run', 'run a scenario end to end (sim bridge in lockstep) and record it'),
    'record': ('hqp_dmp_ros.recorder', 'record topics of a running graph to MCAP'),
    'replay': ('hqp_dmp.replay', 'republish a recorded MCAP run with its original timing'),
    'report': ('hqp_dmp.report', 'metrics and plots of a recorded run, offline'),
    'experiments': ('hqp_dmp.experiments', "rerun the thesis's experiments and tabulate them"),
    'sweep': ('hqp_dmp.sweep', 'run seeded random scenes and tabulate contacts and failures'),
}


def _usage() -> str:
    lines = ['usage: hqp-dmp <command> [options]', '', 'commands:']
    lines += [f'  {name:<12} {help_text}' for name, (_, help_text) in SUBCOMMANDS.items()]
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``hqp-dmp <command> ...`` to the command's module."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] in ('-h', '--help'):
        print(_usage())
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f'hqp-dmp: unknown command {name!r}\n\n{_usage()}', file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == '__main__':
    sys.exit(main())
