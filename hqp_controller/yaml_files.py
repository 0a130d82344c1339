"""YAML read with libyaml's parser where PyYAML was built with it: the same data, faster.

``yaml.CSafeLoader`` is ``yaml.SafeLoader`` with the scanner, parser and composer in C: the same
constructor and resolver, so the same Python data (checked on every file of ``config/``), in
about a tenth of the time (the default stack's file: 85 ms of a node's start-up in pure Python,
7 ms in C; ``bench/results/startup.md``). Without libyaml it is ``yaml.SafeLoader`` itself.
"""

from typing import Any, IO, Union

import yaml

#: The safe loader used: libyaml's where available.
SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def safe_load(stream: Union[str, IO]) -> Any:
    """Return the data of one YAML document (text or an open file), as ``yaml.safe_load``."""
    return yaml.load(stream, Loader=SAFE_LOADER)
