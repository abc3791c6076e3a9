"""tests/eval: make the paper-table data module (eval_paper_tables.py) importable.

The suite runs with ``--import-mode=importlib``, which puts no test folder on sys.path.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
