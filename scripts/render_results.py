"""Regenerate docs/results.md from docs/results.template.md and the committed metrics JSON.

    python scripts/render_results.py            # write docs/results.md
    python scripts/render_results.py --check    # exit 1 if docs/results.md is not current
"""

import argparse
import sys

from warp_humanoid.analysis.results_page import OUTPUT, ROOT, render_results
from warp_humanoid.cli.errors import add_debug_option, tool_main


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 if the committed page differs")
    add_debug_option(ap)
    args = ap.parse_args(argv)
    text = render_results(ROOT)
    path = ROOT / OUTPUT
    if args.check:
        if not path.is_file() or path.read_text() != text:
            print(f"{OUTPUT} is not current: run python scripts/render_results.py", file=sys.stderr)
            return 1
        print(f"{OUTPUT} is current")
        return 0
    path.write_text(text)
    print(f"wrote {OUTPUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
