import sys
from pathlib import Path

# Lets the test modules import the shared synthetic-trial helpers beside them.
sys.path.insert(0, str(Path(__file__).parent))
