"""Imported first by every benchmark: puts this checkout ahead of any installed jaxclunk on
sys.path, so a benchmark measures the code beside it. (`pip install .`, which `.ci/run`
does, leaves a copy in site-packages that a script outside the repository root would
otherwise import: a benchmark of a change then measured the code before it.)"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path[:2]:
    sys.path.insert(1, ROOT)
