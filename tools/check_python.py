"""Is this Python one the project runs on? One line and exit code 1 where it is not (the README's install line runs
this first, so that a Python 3.12 says why instead of failing in pip's resolver). Standard library only."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "oprl_cleanrl"))
from benchmark.stacks import require_supported_python  # noqa: E402  (stdlib only at import)

require_supported_python()
