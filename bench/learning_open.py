"""Learning benchmark on `open`: ``bench/learning.py --task open`` (its targets and
its ``BEST`` setting; attempts 0-50 in docs/learning-log.md, "open").

    python bench/learning_open.py --minutes 20 [--set key=value ...] [--seed 0] [--average-taus 0.001]
"""

from __future__ import annotations

import sys

from learning import main  # bench/ is on sys.path when this file is run

if __name__ == "__main__":
    sys.argv[1:1] = ["--task", "open"]
    sys.exit(main())
