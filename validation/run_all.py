"""Run every validation (engine and rheology) at its standard resolution and print one table.

    python validation/run_all.py            # writes validation/output/<name>/
Each case writes its figure (PNG), tables (CSV) and result.json; this script prints the JSON
lines and exits non-zero if any case fails its criterion.
"""

import json
import subprocess
import sys

from snowmps.cli import VALIDATIONS as NAMES  # every name `snowmps validate` knows


def main() -> int:
    failed = 0
    for name in NAMES:
        out = subprocess.run(["snowmps", "validate", name, "--quiet"], capture_output=True,
                             text=True)
        line = out.stdout.strip().splitlines()[-1] if out.stdout.strip() else "{}"
        print(line, flush=True)
        result = json.loads(line) if line.startswith("{") else {}
        failed += not result.get("passed", False)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
