"""Run scenes START..STOP-1 of a sweep, appending each row to a JSONL file as it finishes.

The rows are ``hqp-dmp sweep``'s own (``hqp_dmp.sweep._sweep_star``, drawn 12 s, run with the
default settle time), so a campaign cut short keeps every finished scene, and another range of
the same seed can be run beside it.

usage: campaign_rows.py SEED START STOP STACK JOBS OUT.jsonl  (STACK '' for the default stack)
"""
import json
import multiprocessing
import sys

from hqp_dmp import sweep


def main() -> None:
    """Run the scenes the command line names."""
    seed, start, stop, stack, jobs, out = (int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]),
                                           sys.argv[4], int(sys.argv[5]), sys.argv[6])
    settle = sweep.settle_time(12.0, None)
    tasks = [(seed, i, 12.0, stack, 'ur10', settle) for i in range(start, stop)]
    with multiprocessing.get_context('spawn').Pool(jobs, maxtasksperchild=20) as pool, \
            open(out, 'a') as sink:
        for row in pool.imap_unordered(sweep._sweep_star, tasks):
            sink.write(json.dumps(row, default=str) + '\n')
            sink.flush()


if __name__ == '__main__':
    main()
