"""``sct_drake.tsr``: the Task Space Region module under its contract name (``sct_drake.geometry.tsr``)."""

import sys

from sct_drake.geometry import tsr as _tsr

sys.modules[__name__] = _tsr
