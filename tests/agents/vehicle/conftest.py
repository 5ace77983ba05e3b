import sys
from pathlib import Path

# Make the repository importable however pytest is started (python -m pytest adds it anyway).
_ROOT = str(Path(__file__).resolve().parents[3])
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)
