"""Writes docs/metrics.md, the table of every key of metrics.json, from the registry of metrics
(host/omnitrack/logs/metric_registry.py); test/log/test_metric_registry.py fails when the
committed file is not what this writes.

usage: gen_metrics_doc.py [OUT.md]     (default: docs/metrics.md of this checkout)
"""

import sys
from pathlib import Path

from genio import write_atomic

from omnitrack.logs import metric_registry

DEFAULT = Path(__file__).resolve().parent.parent / "docs" / "metrics.md"


def main(argv) -> int:
    if len(argv) > 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    out = argv[1] if len(argv) == 2 else str(DEFAULT)
    try:
        write_atomic(out, metric_registry.markdown())
    except OSError as exc:
        print(f"error: {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
