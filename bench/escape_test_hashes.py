"""SHA-256 of the controller's commands on test/test_pinch_escape.py's scenes, for one tree.

Run from the tree to hash (its modules first on ``sys.path``: ``PYTHONPATH=<tree>``, cwd the
tree); it runs the test module's own scene loops (``_run``: the two-sphere pincer held at Q0;
``_run_frozen_scene``: the frozen sweep scenes 47/91, 59/338 and 61/86 with the default stack)
and hashes every command the controller returns (``Controller.step``'s ``output.command``, the
exact bytes, in order). Two trees' lines must be the same when a change is meant not to alter
behaviour::

    PYTHONPATH=/tmp/base .venv/bin/python bench/escape_test_hashes.py   # in /tmp/base
    .venv/bin/python bench/escape_test_hashes.py
"""

import hashlib
import os
import sys
from typing import Any


def main() -> None:
    """Run the scenes and print one ``name sha256`` line each."""
    sys.path.insert(0, os.getcwd())
    sys.path.insert(0, os.path.join(os.getcwd(), 'test'))
    from hqp_controller.controller import Controller
    import test_pinch_escape as scenes
    digest = {'sha': hashlib.sha256()}
    step = Controller.step

    def hashed(self: Controller, *args: Any, **kwargs: Any) -> Any:
        output = step(self, *args, **kwargs)
        digest['sha'].update(output.command.tobytes())
        return output

    Controller.step = hashed
    kinematics = Controller({'stack': scenes._stack(True)}).robot.forward(scenes.Q0)
    middle = 0.5 * (kinematics.capsule_starts[0] + kinematics.capsule_ends[0])
    runs = [('pincer, default stack', lambda: scenes._run(scenes._stack(True), middle)),
            ('pincer, 1 s horizon', lambda: scenes._run(scenes._stack(True, horizon=1.0),
                                                        middle))]
    runs += [(f'frozen {os.path.basename(path)}, {seconds:g} s',
              lambda path=path, seconds=seconds: scenes._run_frozen_scene('table_4_4_smooth',
                                                                          seconds, path))
             for path, seconds in ((scenes.SCENE, 3.0), (scenes.SCENE_59_0338, 3.6),
                                   (scenes.SCENE_61_0086, 4.6))]
    for name, run in runs:
        digest['sha'] = hashlib.sha256()
        result = run()
        shown = tuple(r for r in result if not isinstance(r, dict))
        print(f'{name}: {digest["sha"].hexdigest()} {shown}', flush=True)


if __name__ == '__main__':
    main()
